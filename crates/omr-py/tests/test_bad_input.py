"""Every bad input raises ValueError / TypeError naming the argument, and a refused call
leaves the controller's (or simulator's) state bit-identical."""

import math
import threading
import time

import numpy as np
import pytest

import omr

GOOD = dict(q=(0.0, 0.0, 0.1), v=(0.1, 0.0, 0.0), q_d=(0.2, 0.1, 0.0), dq_d=(0.1, 0.0, 0.0),
            ddq_d=(0.0, 0.0, 0.0), dt=0.001)


@pytest.fixture
def ctrl():
    c = omr.Controller(neurons=25, w_max=50.0)
    for _ in range(20):  # adapted, non-trivial state
        c.step(**GOOD)
    return c


def refused(c, exc, name, fn):
    before = c.to_bytes()
    w = c.weights.copy()
    with pytest.raises(exc) as info:
        fn()
    assert str(info.value).startswith(name), (name, str(info.value))
    assert c.to_bytes() == before
    assert np.array_equal(c.weights, w)
    return info.value


@pytest.mark.parametrize("arg", ["q", "v", "q_d", "dq_d", "ddq_d"])
@pytest.mark.parametrize("bad", [(0.0, 0.0), (0.0, 0.0, 0.0, 0.0), np.zeros((3, 1)), (0.0, math.nan, 0.0),
                                 np.array([0.0, 0.0, math.inf]), (-math.inf, 0.0, 0.0)])
def test_step_refuses_bad_vectors(ctrl, arg, bad):
    kw = dict(GOOD, **{arg: bad})
    refused(ctrl, ValueError, arg, lambda: ctrl.step(**kw))


@pytest.mark.parametrize("arg", ["q", "v", "q_d", "dq_d", "ddq_d"])
@pytest.mark.parametrize("bad", ["abc", None, object(), ("a", "b", "c")])
def test_step_refuses_non_numbers(ctrl, arg, bad):
    kw = dict(GOOD, **{arg: bad})
    refused(ctrl, TypeError, arg, lambda: ctrl.step(**kw))


@pytest.mark.parametrize("arg", ["q", "v", "q_d", "dq_d", "ddq_d"])
@pytest.mark.parametrize("huge", [1e200, -1e300, 1.7e308])
def test_step_refuses_finite_values_near_overflow(ctrl, arg, huge):
    """Finite but absurd: omr-core refuses the step (state unchanged); the error names the argument."""
    kw = dict(GOOD, **{arg: (huge, 0.0, 0.0)})
    refused(ctrl, ValueError, arg, lambda: ctrl.step(**kw))


def test_a_huge_dt_is_clamped_not_refused(ctrl):
    """dt above dt_max (0.05 s) runs as dt_max (omr-core's DtPolicy::Clamp), as documented."""
    before = ctrl.elapsed
    ctrl.step(**dict(GOOD, dt=1e300))
    assert ctrl.elapsed == pytest.approx(before + 0.05)
    assert "DT_ABOVE_MAX" in ctrl.diagnostics["flags"]


@pytest.mark.parametrize("dt", [0.0, -0.001, math.nan, math.inf, -math.inf])
def test_step_refuses_bad_dt(ctrl, dt):
    kw = dict(GOOD, dt=dt)
    refused(ctrl, ValueError, "dt", lambda: ctrl.step(**kw))


def test_step_refuses_dt_of_wrong_type(ctrl):
    kw = dict(GOOD, dt="fast")
    refused(ctrl, TypeError, "dt: expected a real number", lambda: ctrl.step(**kw))


def test_float32_array_input_is_accepted_like_float64(ctrl):
    a = omr.Controller.from_bytes(ctrl.to_bytes())
    b = omr.Controller.from_bytes(ctrl.to_bytes())
    kw32 = {k: (np.asarray(v, dtype=np.float64).astype(np.float32) if k != "dt" else v) for k, v in GOOD.items()}
    kw64 = {k: (np.asarray(v, dtype=np.float32).astype(np.float64) if k != "dt" else v) for k, v in GOOD.items()}
    assert np.array_equal(a.step(**kw32), b.step(**kw64))


@pytest.mark.parametrize("name,value,exc", [
    ("centers", np.zeros((25, 11)), ValueError),
    ("centers", np.zeros((24, 12)), ValueError),
    ("centers", np.full((25, 12), math.nan), ValueError),
    ("centers", "zeros", TypeError),
    ("widths", np.ones(24), ValueError),
    ("widths", np.r_[np.ones(24), 0.0], ValueError),
    ("widths", np.r_[np.ones(24), -1.0], ValueError),
    ("widths", np.r_[np.ones(24), math.inf], ValueError),
    ("widths", np.r_[np.ones(24), 1e-200], ValueError),
    ("weights", np.zeros((25, 2)), ValueError),
    ("weights", np.full((25, 3), math.nan), ValueError),
    ("weights", np.full((25, 3), 100.0), ValueError),   # ||W||_F above w_max = 50
])
def test_setters_refuse(ctrl, name, value, exc):
    err = refused(ctrl, exc, name, lambda: setattr(ctrl, name, value))
    if name == "widths" and isinstance(value, np.ndarray) and value.shape == (25,):
        assert "24" in str(err)  # the bad index is named


def test_nan_entry_index_is_row_major(ctrl):
    c = ctrl.centers
    c[3, 7] = math.nan
    err = refused(ctrl, ValueError, "centers", lambda: setattr(ctrl, "centers", c))
    assert "[3, 7]" in str(err)


def test_setters_accept_good_values(ctrl):
    rng = np.random.default_rng(0)
    c, w, W = rng.normal(size=(25, 12)), rng.uniform(0.5, 2, 25), rng.normal(size=(25, 3))
    ctrl.centers, ctrl.widths, ctrl.weights = c, w, W.tolist()
    assert np.array_equal(ctrl.centers, c) and np.array_equal(ctrl.widths, w) and np.array_equal(ctrl.weights, W)


@pytest.mark.parametrize("kwargs,name", [
    (dict(neurons=30), "neurons"),
    (dict(neurons=0), "neurons"),
    (dict(dtype="float16"), "dtype"),
    (dict(kd=(1, 2)), "kd"),
    (dict(kd=(-1, 0, 0)), "kd"),
    (dict(lam=(math.nan, 0, 0)), "lam"),
    (dict(gamma=(0, 0, -5)), "gamma"),
    (dict(zeta=-0.1), "zeta"),
    (dict(eps_n=math.inf), "eps_n"),
    (dict(d_b=math.nan), "d_b"),
    (dict(boundary_layer=-1.0), "boundary_layer"),
    (dict(w_max=0.0), "w_max"),
    (dict(w_max=math.nan), "w_max"),
    (dict(input_scale=np.ones(11)), "input_scale"),
    (dict(input_scale=-np.ones(12)), "input_scale"),
])
def test_constructor_refuses(kwargs, name):
    with pytest.raises(ValueError) as info:
        omr.Controller(**kwargs)
    assert str(info.value).startswith(name), str(info.value)


@pytest.mark.parametrize("kwargs,name,exc", [
    (dict(neurons=2.5), "neurons", TypeError),
    (dict(neurons="25"), "neurons", TypeError),
    (dict(seed=-1), "seed", ValueError),
    (dict(seed="x"), "seed", TypeError),
    (dict(zeta="x"), "zeta", TypeError),
    (dict(w_max=None), "w_max", TypeError),
    (dict(dtype=32), "dtype", TypeError),
    (dict(kd="abc"), "kd", TypeError),
])
def test_constructor_refuses_wrong_types(kwargs, name, exc):
    with pytest.raises(exc) as info:
        omr.Controller(**kwargs)
    assert str(info.value).startswith(name), str(info.value)


def test_neuron_error_lists_the_choices():
    with pytest.raises(ValueError, match="25, 50, 100, 200, 400"):
        omr.Controller(neurons=64)


@pytest.mark.parametrize("kwargs,name", [(dict(pd="on"), "pd"), (dict(dormancy=1), "dormancy")])
def test_constructor_refuses_wrong_part_types(kwargs, name):
    with pytest.raises(TypeError, match=f"^{name}"):
        omr.Controller(**kwargs)


def test_parameters_are_keyword_only():
    with pytest.raises(TypeError):
        omr.Controller(25)  # type: ignore[misc]
    with pytest.raises(TypeError):
        omr.PdAssist((1, 1, 1))  # type: ignore[misc]


@pytest.mark.parametrize("kwargs,name", [
    (dict(kp=(-1, 0, 0)), "kp"), (dict(kv=(0, math.nan, 0)), "kv"), (dict(fade=0.0), "fade")])
def test_pd_assist_refuses(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        omr.PdAssist(**kwargs)


@pytest.mark.parametrize("kwargs,name", [
    (dict(activation_threshold=1.0), "activation_threshold"), (dict(novelty_threshold=-0.1), "novelty_threshold"),
    (dict(min_width=2.0, max_width=1.0), "min_width: must be <= max_width"), (dict(width_factor=0.0), "width_factor")])
def test_dormancy_refuses(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        omr.Dormancy(**kwargs)


def test_simulator_refuses_and_keeps_state():
    robot = omr.Robot.preset("walker")
    for dt in (0.0, -1.0, math.nan, 0.5):
        with pytest.raises(ValueError, match="^dt"):
            omr.Simulator(robot, dt=dt)
    sim = omr.Simulator(robot, dt=0.001)
    sim.step((10.0, 0.0, 0.0))
    q, v, t = sim.q, sim.v, sim.t
    for bad, exc, name in [((1.0, math.nan, 0.0), ValueError, "tau"), ((1.0, 2.0), ValueError, "tau"),
                           ("x", TypeError, "tau"), ((1e12, 0.0, 0.0), ValueError, "tau"), ((1e300, 0.0, 0.0), ValueError, "tau")]:
        with pytest.raises(exc, match=f"^{name}"):
            sim.step(bad)
        assert np.array_equal(sim.q, q) and np.array_equal(sim.v, v) and sim.t == t
    with pytest.raises(ValueError, match="^q"):
        sim.reset(q=(0.0, math.inf, 0.0))
    assert np.array_equal(sim.q, q) and sim.t == t


@pytest.mark.parametrize("kwargs,name", [(dict(mass=-1.0), "mass"), (dict(inertia=math.nan), "inertia"),
                                         (dict(wheel={"radius": 0.0, "inertia": 0.01}), "wheel.radius")])
def test_robot_refuses(kwargs, name):
    with pytest.raises(ValueError) as info:
        omr.Robot(**kwargs)
    assert name in str(info.value)


def test_robot_preset_unknown():
    with pytest.raises(ValueError, match="^name.*walker"):
        omr.Robot.preset("r2d2")


def test_simulate_refuses():
    with pytest.raises(ValueError, match="^scenario.*paper-fig4"):
        omr.simulate("no-such-scenario")
    with pytest.raises(ValueError, match="^controller"):
        omr.simulate("paper-fig4", controller="mpc", duration=0.01)
    with pytest.raises(TypeError, match="^controller"):
        omr.simulate("paper-fig4", controller=3.5, duration=0.01)
    with pytest.raises(TypeError, match="^scenario"):
        omr.simulate(42)
    with pytest.raises(ValueError, match="^duration"):
        omr.simulate("paper-fig4", duration=-1.0)
    with pytest.raises(ValueError, match="^sample_rate"):
        omr.simulate("paper-fig4", duration=0.01, sample_rate=math.nan)


def test_bad_scenario_names_the_field():
    with pytest.raises(ValueError, match="duraton"):
        omr.simulate({"name": "x", "robot": "walker", "duraton": 1.0,
                      "reference": {"type": "circle", "radius": 1.0, "period": 10.0}})
    with pytest.raises(ValueError, match="duration"):
        omr.Scenario('name = "x"\nrobot = "walker"\nduration = -1.0\n'
                     'reference = { type = "circle", radius = 1.0, period = 10.0 }\n')


def test_simulate_refuses_a_bad_scenario_and_keeps_the_controller():
    c = omr.Controller(neurons=25)
    before = c.to_bytes()
    with pytest.raises(ValueError):
        omr.simulate("no-such-scenario", controller=c)
    assert c.to_bytes() == before


def test_simulate_refuses_a_controller_in_use_and_keeps_it():
    """A second simulate of a controller that a first one (another thread) is running is
    refused with BusyError, and the first run ends as an undisturbed run does, bit for bit."""
    c = omr.Controller(neurons=25)
    result = {}
    t = threading.Thread(target=lambda: result.setdefault(
        "run", omr.simulate("paper-fig4", controller=c, duration=60.0, sample_rate=0.0)))
    t.start()
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                c.elapsed
            except omr.BusyError:
                break
            assert time.monotonic() < deadline, "simulate never held the controller"
            time.sleep(0.001)
        with pytest.raises(omr.BusyError, match="^omr.Controller is in use by another call"):
            omr.simulate("paper-fig4", controller=c, duration=0.01)
        assert t.is_alive(), "the first run ended before the refusal was tried: make it longer"
    finally:
        t.join()
    quiet = omr.Controller(neurons=25)
    omr.simulate("paper-fig4", controller=quiet, duration=60.0, sample_rate=0.0)
    assert c.to_bytes() == quiet.to_bytes()


@pytest.mark.parametrize("kwargs,name", [
    (dict(X=np.zeros((10, 11)), tau=np.zeros((10, 3))), "X"),
    (dict(X=np.zeros((0, 12)), tau=np.zeros((0, 3))), "X"),
    (dict(X=np.full((10, 12), math.nan), tau=np.zeros((10, 3))), "X"),
    (dict(X=np.zeros((10, 12)), tau=np.zeros((9, 3))), "tau"),
    (dict(X=np.zeros((10, 12)), tau=np.zeros((10, 3)), neurons=7), "neurons"),
    (dict(X=np.zeros((10, 12)), tau=np.zeros((10, 3)), centers="grid"), "centers"),
    (dict(X=np.zeros((10, 12)), tau=np.zeros((10, 3)), ridge=-1.0), "ridge"),
])
def test_fit_refuses(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        omr.fit(**kwargs)
