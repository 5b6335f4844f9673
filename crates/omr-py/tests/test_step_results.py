"""Controller.step without `out` reuses a result array once nobody else holds it (src/
results.rs `Results`): every result a caller keeps -- bound to a name, in a list, through
a view, altered in place and dropped -- keeps its own step's values, and every result is a
writable (3,) float64 array with the value a twin controller stepping into its own `out`
arrays computes."""

import copy
import gc
import sys
import warnings

import numpy as np

import omr


def inputs(k):
    rng = np.random.default_rng(100 + k)
    return [rng.uniform(-1, 1, 3) for _ in range(5)] + [float(rng.uniform(1e-4, 2e-3))]


def pair():
    """A controller and its twin, which steps into `out` arrays (the path without reuse)."""
    return omr.Controller(neurons=25, seed=3), omr.Controller(neurons=25, seed=3)


def twin_step(twin, args):
    out = np.empty(3)
    twin.step(*args, out)
    return out


def fresh(tau):
    assert isinstance(tau, np.ndarray) and type(tau) is np.ndarray
    assert tau.shape == (3,) and tau.dtype == np.float64
    assert tau.flags.writeable and tau.flags.c_contiguous and tau.flags.owndata
    assert tau.base is None


def test_results_dropped_at_once_are_reused_and_still_right():
    c, twin = pair()
    seen = set()
    for k in range(50):
        args = inputs(k)
        tau = c.step(*args)
        fresh(tau)
        assert np.array_equal(tau, twin_step(twin, args)), k
        seen.add(id(tau))
        del tau
    # The reuse is real: far fewer distinct arrays than calls (here one or two).
    assert len(seen) <= 2


def test_every_kept_result_keeps_its_own_values():
    c, twin = pair()
    kept, want = [], []
    for k in range(40):
        args = inputs(k)
        kept.append(c.step(*args))
        want.append(twin_step(twin, args))
    assert len({id(a) for a in kept}) == len(kept), "a kept result was handed out again"
    for k, (a, w) in enumerate(zip(kept, want)):
        fresh(a)
        assert np.array_equal(a, w), k


def test_the_previous_result_bound_to_a_name_survives_the_next_call():
    c, twin = pair()
    prev = prev_want = None
    for k in range(30):
        args = inputs(k)
        tau = c.step(*args)
        if prev is not None:
            assert tau is not prev
            assert np.array_equal(prev, prev_want), k
        prev, prev_want = tau, twin_step(twin, args)
        assert np.array_equal(prev, prev_want)


def test_a_view_or_a_memoryview_keeps_its_array_from_reuse():
    c, twin = pair()
    args = inputs(0)
    view = c.step(*args)[:2]
    view_want = twin_step(twin, args)[:2].copy()
    args = inputs(1)
    mem = memoryview(c.step(*args))
    mem_want = twin_step(twin, args).copy()
    for k in range(2, 20):
        args = inputs(k)
        assert np.array_equal(c.step(*args), twin_step(twin, args))
        assert np.array_equal(view, view_want), k
        assert np.array_equal(np.frombuffer(mem, dtype=np.float64), mem_want), k


def test_a_result_altered_in_place_and_dropped_is_not_handed_out_altered():
    c, twin = pair()
    alterations = [
        lambda a: a.setflags(write=False),
        lambda a: setattr(a, "shape", (1, 3)),
        lambda a: setattr(a, "dtype", np.int64),
        lambda a: setattr(a, "shape", (3, 1)),
    ]
    for k, alter in enumerate(alterations * 3):
        args = inputs(k)
        tau = c.step(*args)
        assert np.array_equal(tau, twin_step(twin, args))
        with warnings.catch_warnings():
            # In-place shape and dtype changes are discouraged (deprecated from NumPy 2.5):
            # exactly what a careless caller might still do.
            warnings.simplefilter("ignore", DeprecationWarning)
            alter(tau)
        del tau
        gc.collect()
        args = inputs(100 + k)
        tau = c.step(*args)
        fresh(tau)
        assert np.array_equal(tau, twin_step(twin, args)), k
        del tau


def test_the_controller_holds_no_more_than_two_result_arrays():
    c, _ = pair()
    args = inputs(0)
    kept = [c.step(*args) for _ in range(10)]
    others = [np.empty(3) for _ in range(10)]
    # References beyond those of arrays held the same way: the controller's slots.
    extra = sum(sys.getrefcount(a) for a in kept) - sum(sys.getrefcount(b) for b in others)
    assert extra == 2
    del kept
    # Copies and pickles start with none of them and step the same.
    c2 = copy.deepcopy(c)
    assert np.array_equal(c2.step(*args), c.step(*args))
