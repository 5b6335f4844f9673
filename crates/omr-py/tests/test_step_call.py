"""Controller.step and Simulator.step are hand-made METH_FASTCALL methods (src/fastcall.rs),
not pyo3-generated ones: positional, keyword and mixed calls bind the same arguments (results
bit-identical), wrong calls raise TypeError worded as pyo3 words them, every refusal leaves
the state bit-identical, and the method behaves as a method descriptor (unbound calls,
inspect.signature, the docstring)."""

import copy
import inspect

import numpy as np
import pytest

import omr
from law_numpy import NumpyLaw

NAMES = ("q", "v", "q_d", "dq_d", "ddq_d", "dt")
GAINS = dict(kd=(200.0, 200.0, 100.0), lam=(0.5, 0.5, 0.5), gamma=(200.0, 200.0, 100.0),
             zeta=0.01, eps_n=0.5, d_b=5.0, boundary_layer=0.05)


def inputs(k):
    rng = np.random.default_rng(k)
    return [rng.uniform(-1, 1, 3) for _ in range(5)] + [float(rng.uniform(1e-4, 2e-3))]


def calls(c, args, out):
    """The same step written every way Python allows, in turn."""
    kw = dict(zip(NAMES, args))
    return [
        lambda: c.step(*args),
        lambda: c.step(*args, out),
        lambda: c.step(*args, out=out),
        lambda: c.step(**kw),
        lambda: c.step(**kw, out=out),
        lambda: c.step(args[0], args[1], q_d=args[2], dq_d=args[3], ddq_d=args[4], dt=args[5]),
        lambda: c.step(*args[:5], dt=args[5], out=None),
        lambda: omr.Controller.step(c, *args),
        lambda: omr.Controller.step(c, *args, out=out),
        lambda: omr.Controller.step(c, **kw),
        # keyword names built at run time are not interned: matched by text
        lambda: c.step(*args[:5], **{"".join(["d", "t"]): args[5], "".join(["o", "u", "t"]): out}),
    ]


def test_every_way_of_calling_gives_the_positional_result_bit_for_bit():
    n_ways = len(calls(None, inputs(0), None))
    ctrls = [omr.Controller(neurons=25, seed=5) for _ in range(n_ways)]
    ref = omr.Controller(neurons=25, seed=5)
    for k in range(60):
        args = inputs(k)
        want = ref.step(*args).copy()
        for way, c in enumerate(ctrls):
            out = np.full(3, np.nan)
            tau = calls(c, args, out)[way]()
            assert np.array_equal(tau, want), (way, k)
    for c in ctrls:
        assert np.array_equal(c.weights, ref.weights)
        assert c.to_bytes() == ref.to_bytes()


def test_keyword_calls_follow_the_numpy_law():
    """The law check of test_control_law.py (positional calls), here through keywords and out=."""
    ctrl = omr.Controller(neurons=25, pd=None, dormancy=None, **GAINS)
    ref = NumpyLaw(ctrl.centers, ctrl.widths, np.zeros((25, 3)), w_max=np.inf, **GAINS)
    out = np.empty(3)
    rng = np.random.default_rng(11)
    for _ in range(300):
        q, v = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        q_d, dq_d, ddq_d = q + rng.normal(0, 0.2, 3), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        dt = float(rng.uniform(1e-4, 5e-3))
        tau = ctrl.step(dt=dt, ddq_d=ddq_d, dq_d=dq_d, q_d=q_d, v=v, q=q, out=out)
        tau_ref, _ = ref.step(q, v, q_d, dq_d, ddq_d, dt)
        assert tau is out
        assert np.linalg.norm(tau - tau_ref) <= 1e-9 * np.linalg.norm(tau_ref)
    assert np.linalg.norm(ctrl.weights - ref.W) <= 1e-9 * np.linalg.norm(ref.W)


Z = np.zeros(3)
SIX = (Z, Z, np.ones(3), Z, Z, 0.001)


@pytest.mark.parametrize("call,message", [
    (lambda c: c.step(), "Controller.step() missing 6 required positional arguments: "
                         "'q', 'v', 'q_d', 'dq_d', 'ddq_d', and 'dt'"),
    (lambda c: c.step(Z, Z, Z, Z, Z), "Controller.step() missing 1 required positional argument: 'dt'"),
    (lambda c: c.step(Z, Z, Z, Z, dt=0.1), "Controller.step() missing 1 required positional argument: 'ddq_d'"),
    (lambda c: c.step(Z, Z, Z, dt=0.1), "Controller.step() missing 2 required positional arguments: "
                                        "'dq_d' and 'ddq_d'"),
    (lambda c: c.step(*SIX, None, 1), "Controller.step() takes from 6 to 7 positional arguments but 8 were given"),
    (lambda c: c.step(*SIX, output=None), "Controller.step() got an unexpected keyword argument 'output'"),
    (lambda c: c.step(*SIX, **{"o" + "ut_": None}), "Controller.step() got an unexpected keyword argument 'out_'"),
    (lambda c: c.step(*SIX, q=Z), "Controller.step() got multiple values for argument 'q'"),
    (lambda c: c.step(*SIX, None, out=None), "Controller.step() got multiple values for argument 'out'"),
    (lambda c: c.step(*SIX[:5], 0.1, **{"d" + "t": 0.1}), "Controller.step() got multiple values for argument 'dt'"),
])
def test_a_wrong_call_raises_type_error_and_changes_nothing(call, message):
    c = omr.Controller(neurons=25)
    c.step(*SIX)
    before = c.to_bytes()
    with pytest.raises(TypeError) as info:
        call(c)
    assert str(info.value) == message
    assert c.to_bytes() == before


@pytest.mark.parametrize("name", NAMES)
def test_a_bad_keyword_argument_is_named_and_changes_nothing(name):
    c = omr.Controller(neurons=25)
    c.step(*SIX)
    before, w = c.to_bytes(), c.weights.copy()
    kw = dict(zip(NAMES, SIX))
    kw[name] = -1.0 if name == "dt" else np.array([0.0, np.nan, 0.0])
    out = np.full(3, 7.0)
    with pytest.raises(ValueError, match=f"^{name}: "):
        c.step(**kw, out=out)
    assert c.to_bytes() == before and np.array_equal(c.weights, w)
    assert np.array_equal(out, np.full(3, 7.0))


def test_the_method_is_a_descriptor_of_the_class():
    assert isinstance(inspect.getattr_static(omr.Controller, "step"), type(str.join))  # method_descriptor
    sig = inspect.signature(omr.Controller.step)
    assert list(sig.parameters) == ["self", *NAMES, "out"]
    assert sig.parameters["out"].default is None
    assert all(sig.parameters[n].default is inspect.Parameter.empty for n in NAMES)
    assert list(inspect.signature(omr.Controller().step).parameters) == [*NAMES, "out"]
    assert omr.Controller.step.__qualname__ == "Controller.step"
    assert "control step" in omr.Controller.step.__doc__
    assert list(inspect.signature(omr.Simulator.step).parameters) == ["self", "tau"]
    with pytest.raises(TypeError, match="doesn't apply to a 'int' object"):
        omr.Controller.step(1, *SIX)
    with pytest.raises(TypeError):
        omr.Controller.step()
    # The class is final (not subclassable), so the descriptor only ever sees a Controller.
    with pytest.raises(TypeError):
        type("Sub", (omr.Controller,), {})


def test_a_reentrant_call_runs_before_the_refused_outer_one():
    """A step whose argument converts through Python code that steps the same controller:
    arguments are converted before the controller is borrowed, so the inner step runs
    (one step, as a copy stepped once shows); the outer call is then refused for its NaN
    and changes nothing more."""
    c = omr.Controller(neurons=25)
    c.step(*SIX)
    once = copy.copy(c)
    once.step(*SIX)
    seen = []

    class Sneaky:
        def __array__(self, dtype=None, copy=None):
            seen.append(c.step(*SIX).copy())
            return np.array([0.0, np.nan, 0.0])

    with pytest.raises(ValueError, match="^q: "):
        c.step(Sneaky(), *SIX[1:])
    assert len(seen) == 1 and c.to_bytes() == once.to_bytes()


def test_simulator_step_by_keyword_and_its_errors():
    robot = omr.Robot.preset("walker")
    a, b = omr.Simulator(robot), omr.Simulator(robot)
    for k in range(50):
        tau = np.array([10.0, -5.0, 1.0]) * np.cos(0.02 * k)
        assert a.step(tau) is None
        assert b.step(tau=tau) is None
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v) and a.t == b.t
    before = a.to_bytes()
    for call, message in [
        (lambda: a.step(), "Simulator.step() missing 1 required positional argument: 'tau'"),
        (lambda: a.step(Z, Z), "Simulator.step() takes 1 positional arguments but 2 were given"),
        (lambda: a.step(wrench=Z), "Simulator.step() got an unexpected keyword argument 'wrench'"),
        (lambda: a.step(Z, tau=Z), "Simulator.step() got multiple values for argument 'tau'"),
    ]:
        with pytest.raises(TypeError) as info:
            call()
        assert str(info.value) == message
    with pytest.raises(ValueError, match="^tau: "):
        a.step(tau=np.array([np.inf, 0.0, 0.0]))
    assert a.to_bytes() == before
