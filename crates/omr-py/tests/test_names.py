"""Every refusal names the argument or field the user wrote, and what would be accepted.

What broke: `Controller(kd=1e300)` was accepted and then every step was refused blaming
`q_d`; `Robot(mass="90")` said `robot: invalid type ...` without the field;
`Simulator.step(1e300)` named `wrench`, not `tau`; `Dormancy(min_width=2, max_width=1)`
blamed the representable range; `Simulator("walker")` and `Controller.from_network(5)`
named no argument at all (pyo3 puts it in an exception note only)."""

import math

import numpy as np
import pytest

import omr

GOOD = dict(q=(0.0, 0.0, 0.1), v=(0.1, 0.0, 0.0), q_d=(0.2, 0.1, 0.0), dq_d=(0.1, 0.0, 0.0),
            ddq_d=(0.0, 0.0, 0.0), dt=0.001)


def refusal(exc, fn):
    with pytest.raises(exc) as info:
        fn()
    return str(info.value)


@pytest.mark.parametrize("arg", ["kd", "lam"])
@pytest.mark.parametrize("value", [1e300, 1e10, (0.0, 0.0, 2e9)])
def test_huge_gains_are_refused_at_construction_naming_them(arg, value):
    v = value if isinstance(value, tuple) else (value, 1.0, 1.0)
    msg = refusal(ValueError, lambda: omr.Controller(**{arg: v}))
    assert msg.startswith(f"{arg}: ") and "1e9" in msg, msg


@pytest.mark.parametrize("arg", ["kp", "kv"])
def test_huge_pd_gains_are_refused_naming_them(arg):
    msg = refusal(ValueError, lambda: omr.PdAssist(**{arg: (1e300, 0.0, 0.0)}))
    assert msg.startswith(f"{arg}: ") and "1e9" in msg, msg


def test_the_largest_accepted_gain_steps_finitely():
    """At the bound, an ordinary step is computed (not refused): the bound is not too tight
    for the products the law forms. Checked against the closed form of the feedback term,
    J^T (kd * s) (control-law.md, eq. 17): J is a rotation about z, so with equal gains its
    planar part has norm kd ||s_xy|| and its z part is kd s_z."""
    kd = 1e9
    c = omr.Controller(kd=(kd, kd, kd), pd=None, dormancy=None)
    tau = c.step(**GOOD)
    assert np.all(np.isfinite(tau))
    fb, s = c.diagnostics["feedback"], c.diagnostics["s"]
    assert np.linalg.norm(fb[:2]) == pytest.approx(kd * np.linalg.norm(s[:2]), rel=1e-12)
    assert fb[2] == pytest.approx(kd * s[2], rel=1e-12)


def test_robot_mass_as_a_string_names_mass():
    msg = refusal((TypeError, ValueError), lambda: omr.Robot(mass="90"))
    assert msg.startswith("mass: ") and ("f64" in msg or "float" in msg), msg


@pytest.mark.parametrize("kwargs,field", [
    (dict(wheel={"radius": "0.1", "inertia": 0.01}), "wheel.radius"),
    (dict(payload={"mass": "1", "inertia": 0.1, "offset": [0.0, 0.0]}), "payload.mass"),
    (dict(name=5), "name"),
    (dict(footprint="wide"), "footprint"),
    (dict(wheels={"kind": "mecanum", "lx": 0.25, "ly": 0.22, "colour": "red"}), "wheels"),
])
def test_robot_fields_are_named(kwargs, field):
    msg = refusal((TypeError, ValueError), lambda: omr.Robot(**kwargs))
    assert msg.startswith(field), msg


@pytest.mark.parametrize("tau", [(1e300, 0.0, 0.0), (0.0, -1e300, 0.0), (0.0, 0.0, 1e12)])
def test_simulator_step_names_tau_and_the_limit(tau):
    sim = omr.Simulator(omr.Robot.preset("walker"))
    msg = refusal(ValueError, lambda: sim.step(tau))
    assert msg.startswith("tau: entry [") and "<=" in msg, msg
    assert sim.t == 0.0


def test_dormancy_min_width_above_max_width():
    msg = refusal(ValueError, lambda: omr.Dormancy(min_width=2, max_width=1))
    assert msg.startswith("min_width: must be <= max_width"), msg
    assert omr.Dormancy(min_width=1, max_width=1).max_width == 1


@pytest.mark.parametrize("fn,arg", [
    (lambda: omr.Simulator("walker"), "robot"),
    (lambda: omr.Controller.from_network(5), "network"),
    (lambda: omr.simulate("paper-fig4", controller=3.5), "controller"),
    (lambda: omr.simulate("paper-fig4", log=5), "log"),
    (lambda: omr.Scenario(5), "source"),
    (lambda: omr.Controller(pd="on"), "pd"),
    (lambda: omr.Controller.from_bytes("x"), "data"),
    (lambda: omr.Simulator.from_bytes(5), "data"),
    (lambda: omr.Robot.from_bytes(None), "data"),
    (lambda: omr.Simulator(omr.Robot.preset("walker"), friction=1), "friction"),
    (lambda: omr.fit(np.zeros((5, 12)), np.zeros((5, 3)), dtype=64), "dtype"),
])
def test_wrong_types_name_the_argument(fn, arg):
    assert refusal(TypeError, fn).startswith(f"{arg}: ")


@pytest.mark.parametrize("kwargs,arg,accepted", [
    (dict(ridge=-1.0), "ridge", "> 0"),
    (dict(width=-1.0), "width", "> 0"),
    (dict(width_factor=0.0), "width_factor", "> 0"),
    (dict(learning_rate=-0.3), "learning_rate", ">= 0"),
    (dict(target_error=math.nan), "target_error", ">= 0"),
    (dict(center_range=-1.0), "center_range", ">= 0"),
    (dict(input_scale=-np.ones(12)), "input_scale", ">= 0"),
    (dict(kmeans_iterations=10**7, centers="kmeans"), "kmeans_iterations", "1000000"),
])
def test_fit_refusals_say_what_is_accepted(kwargs, arg, accepted):
    X = np.random.default_rng(1).uniform(-1, 1, (20, 12))
    msg = refusal(ValueError, lambda: omr.fit(X, np.ones((20, 3)), **kwargs))
    assert msg.startswith(f"{arg}: ") and accepted in msg, msg


def test_fit_never_returns_a_non_finite_network():
    """Targets above 1e155 gave NaN weights reported as converged. Now the fit scales them:
    the network for tau * 2^600 is the network for tau, times 2^600 (exactly the same
    normalized problem), and its report is the same."""
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (300, 12))
    tau = np.c_[np.sin(X[:, 0]), X[:, 1] * X[:, 2], np.cos(X[:, 3])]
    c = 2.0 ** 600
    a, b = omr.fit(X, tau, max_epochs=20), omr.fit(X, tau * c, max_epochs=20)
    assert np.all(np.isfinite(b.weights))
    np.testing.assert_allclose(b.weights / c, a.weights, rtol=1e-9, atol=1e-12)
    assert b.converged == a.converged and b.final_error == pytest.approx(a.final_error, rel=1e-9)
    spike = np.zeros((300, 3))
    spike[0, 0] = np.finfo(float).max
    try:
        net = omr.fit(X, spike, max_epochs=2)
    except ValueError as e:
        assert str(e).startswith("tau: "), str(e)
    else:
        assert np.all(np.isfinite(net.weights))


def test_fit_inputs_that_would_overflow_the_centers_name_x():
    """k-means sums of inputs near the float range overflow: refused naming `X` (and never
    a network with non-finite centers); random centers do not sum the inputs, so the same
    data fits to a finite network."""
    rng = np.random.default_rng(3)
    X = np.where(rng.uniform(-1, 1, (50, 12)) > 0, 1.7e308, -1.7e308)
    tau = np.ones((50, 3))
    msg = refusal(ValueError, lambda: omr.fit(X, tau, centers="kmeans", max_epochs=2))
    assert msg.startswith("X: ") and "scale the data down" in msg, msg
    net = omr.fit(X, tau, centers="random", max_epochs=2)
    for a in (net.centers, net.widths, net.weights):
        assert np.all(np.isfinite(a))


@pytest.mark.parametrize("kwargs,field,given,expected", [
    (dict(footprint=[0.3, 0.3, 99.0]), "footprint", 3, 2),
    (dict(payload={"mass": 1.0, "inertia": 0.1, "offset": [0.0, 0.0, 5.0]}), "payload.offset", 3, 2),
])
def test_robot_arrays_longer_than_their_length_are_refused(kwargs, field, given, expected):
    """A fixed-length array with extra entries was cut to its length silently (serde reads
    the first entries): refused naming the field, with both counts."""
    msg = refusal(ValueError, lambda: omr.Robot(**kwargs))
    assert msg.startswith(f"{field}: ") and f"{given} values given, expected exactly {expected}" in msg, msg
    text = omr.Robot.preset("walker").to_toml().replace("footprint = [", "footprint = [7.0, ")
    msg = refusal(ValueError, lambda: omr.Robot.from_toml(text))
    assert msg.startswith("text: ") and "footprint" in msg and "3 values given" in msg, msg
    # The exact length is accepted and kept.
    assert omr.Robot(footprint=[0.3, 0.25]).footprint == (0.3, 0.25)


def test_a_scenario_dict_key_that_is_unknown_or_missing_is_named():
    sc = {"name": "x", "robot": "walker", "duration": 1.0,
          "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}
    msg = refusal(ValueError, lambda: omr.Scenario(dict(sc, colour="red")))
    assert msg.startswith("colour: unknown field"), msg
    msg = refusal(ValueError, lambda: omr.Scenario({k: v for k, v in sc.items() if k != "duration"}))
    assert msg.startswith("duration: missing field"), msg
    msg = refusal(TypeError, lambda: omr.Scenario(dict(sc, duration="10")))
    assert msg.startswith("duration: invalid type"), msg
    msg = refusal(ValueError, lambda: omr.Scenario(dict(sc, reference=dict(sc["reference"], radius=-1.0))))
    assert msg.startswith("reference.radius: "), msg


@pytest.mark.parametrize("kwargs,field", [
    (dict(wheels={"kind": "mecanum", "lx": "0.25", "ly": 0.22}), "wheels.lx"),
    (dict(wheels={"kind": "omni", "angles_deg": [0.0, 120.0, 240.0], "distance": True}), "wheels.distance"),
    (dict(payload={"mass": 1.0, "inertia": 0.1, "offset": [0.0, 0.0],
                   "mount": {"kind": "spring", "stiffness": "stiff", "damping": [1.0, 1.0, 1.0]}}), "payload.mount.stiffness"),
])
def test_a_wrong_kind_inside_a_tagged_table_names_the_key(kwargs, field):
    """serde reports a wrong kind inside a tagged table (`wheels`, `payload.mount`) on the
    table itself: `Robot(wheels={..., "lx": "0.25"})` said `wheels: invalid type`. The key
    holding the value of that kind is named."""
    msg = refusal(TypeError, lambda: omr.Robot(**kwargs))
    assert msg.startswith(f"{field}: invalid type"), msg
