"""Controller.step's fast paths: float64 (3,) arrays read straight from their buffer, and
`out=` filled in place, give exactly what the general path gives (lists, other dtypes and
byte orders, strided views); a bad `out` is refused naming it, with nothing changed."""

import numpy as np
import pytest

import omr

ARGS = (
    [0.1, -0.2, 0.3],
    [0.2, 0.1, -0.1],
    [0.15, -0.1, 0.25],
    [0.1, 0.2, 0.0],
    [0.0, 0.1, 0.0],
)


def pair():
    return (omr.Controller(neurons=25, seed=3), omr.Controller(neurons=25, seed=3))


def as_strided_view(x):
    """The same values as a non-contiguous view (every other element of a longer array)."""
    buf = np.zeros(6)
    buf[::2] = x
    return buf[::2]


@pytest.mark.parametrize(
    "convert",
    [
        lambda x: list(x),
        lambda x: tuple(x),
        lambda x: np.array(x, dtype=">f8"),  # big-endian: not numpy's native descriptor
        lambda x: np.array(x, dtype=np.float64, order="F").copy(),
        lambda x: np.asarray(x, dtype=np.longdouble),  # another dtype, converted exactly
        as_strided_view,
        lambda x: np.array([x])[0],  # a row of a 2-d array
        lambda x: np.frombuffer(np.array(x).tobytes(), dtype=np.float64),  # read-only buffer
    ],
)
def test_every_input_form_gives_the_fast_path_result(convert):
    fast, slow = pair()
    for k in range(50):
        a = [np.array(x) * (1 + 0.01 * k) for x in ARGS]
        b = [convert(x) for x in a]
        t1 = fast.step(*a, 0.001)
        t2 = slow.step(*b, 0.001)
        assert np.array_equal(t1, t2)
    assert np.array_equal(fast.weights, slow.weights)


def test_out_is_filled_and_returned():
    a, b = pair()
    out = np.full(3, np.nan)
    for k in range(100):
        x = [np.array(v) * (1 + 0.01 * k) for v in ARGS]
        r = a.step(*x, 0.001, out=out)
        assert r is out
        assert np.array_equal(out, b.step(*x, 0.001))
    assert np.array_equal(a.weights, b.weights)
    assert np.array_equal(a.diagnostics["tau"], out)


def test_out_may_be_a_strided_view():
    a, b = pair()
    buf = np.zeros(6)
    view = buf[1::2]
    assert a.step(*ARGS, 0.001, out=view) is view
    assert np.array_equal(view, b.step(*ARGS, 0.001))
    assert np.array_equal(buf[0::2], np.zeros(3))  # the other elements are untouched


def test_out_none_is_a_new_array():
    a, _ = pair()
    r1 = a.step(*ARGS, 0.001, out=None)
    r2 = a.step(*ARGS, 0.001)
    assert r1 is not r2 and r1.shape == (3,) and r1.dtype == np.float64


@pytest.mark.parametrize(
    "bad,err",
    [
        (np.zeros(3, dtype=np.float32), TypeError),
        (np.zeros(4), TypeError),
        (np.zeros((1, 3)), TypeError),
        ([0.0, 0.0, 0.0], TypeError),
        ("out", TypeError),
        (np.zeros(3, dtype=">f8"), TypeError),
    ],
)
def test_bad_out_is_refused_and_changes_nothing(bad, err):
    a, b = pair()
    a.step(*ARGS, 0.001)
    b.step(*ARGS, 0.001)
    w, last = a.weights.copy(), a.diagnostics["tau"].copy()
    with pytest.raises(err, match="^out"):
        a.step(*ARGS, 0.001, out=bad)
    assert np.array_equal(a.weights, w) and np.array_equal(a.diagnostics["tau"], last)
    # The next accepted step is the one the refused call would have made.
    assert np.array_equal(a.step(*ARGS, 0.001), b.step(*ARGS, 0.001))


def test_read_only_out_is_refused():
    a, _ = pair()
    out = np.zeros(3)
    out.flags.writeable = False
    w = a.weights.copy()
    with pytest.raises(ValueError, match="^out: .*read-only"):
        a.step(*ARGS, 0.001, out=out)
    assert np.array_equal(out, np.zeros(3)) and np.array_equal(a.weights, w)


def test_bad_inputs_leave_out_untouched():
    a, _ = pair()
    out = np.full(3, 7.0)
    bad = list(ARGS)
    bad[2] = np.array([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="^q_d"):
        a.step(*bad, 0.001, out=out)
    with pytest.raises(ValueError, match="^dt"):
        a.step(*ARGS, 0.0, out=out)
    assert np.array_equal(out, np.full(3, 7.0))


def test_simulator_step_takes_the_fast_path_too():
    robot = omr.Robot.preset("walker")
    s1, s2 = omr.Simulator(robot), omr.Simulator(robot)
    for k in range(100):
        tau = np.array([10.0, -5.0, 1.0]) * np.sin(0.01 * k)
        s1.step(tau)
        s2.step(tau.tolist())
    assert np.array_equal(s1.q, s2.q) and np.array_equal(s1.v, s2.v)
