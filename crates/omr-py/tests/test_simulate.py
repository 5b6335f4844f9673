"""simulate: the whole run in Rust is deterministic for a seed, depends on the seed, and
equals the same run stepped from Python (Scenario.simulator + Controller.step, the runner's
zero-order hold written out here); custom scenarios from TOML text and dicts."""

import numpy as np
import pytest

import omr

NOISY = {
    "name": "py-loop",
    "robot": "walker",
    "duration": 1.0,
    "control_rate": 250.0,
    "reference": {"type": "circle", "radius": 1.0, "period": 20.0, "facing": "tangent"},
    "initial": {"offset": [0.05, -0.05, 0.02]},
    "sensors": {"pose_noise": [0.001, 0.001, 0.002], "velocity_noise": [0.01, 0.01, 0.01]},
    "disturbances": [{"kind": {"type": "random-bounded", "bound": [3.0, 3.0, 2.0], "hold": 0.05}}],
}


def python_loop(sc, ctrl, seed, duration, sample_rate=100.0):
    """omr-sim's runner (crates/omr-sim/src/runner.rs) written out in Python."""
    sim = sc.simulator(seed=seed)
    ctrl.reset()
    dt, ratio, cdt = sc.dt, sc.control_ratio, sc.control_dt
    steps = max(round(duration / dt), 1)
    every = max(round(1.0 / (sample_rate * dt)), 1)
    t, q, q_d, taus = [0.0], [sim.q], [sc.reference(0.0)[0]], [np.zeros(3)]
    tau = np.zeros(3)
    for k in range(steps):
        if k % ratio == 0:
            mq, mv = sim.measurement
            tau = ctrl.step(mq, mv, *sc.reference(k * dt), cdt)
        sim.step(tau)
        if (k + 1) % every == 0:
            t.append((k + 1) * dt)
            q.append(sim.q)
            q_d.append(sc.reference((k + 1) * dt)[0])
            taus.append(tau)
    return np.array(t), np.array(q), np.array(q_d), np.array(taus)


@pytest.mark.parametrize("source,kw", [
    ("paper-fig4", dict(neurons=25)),
    (NOISY, dict(neurons=50, pd=None, dormancy=None)),
    (NOISY, dict(neurons=25, dtype="float32")),
])
def test_simulate_equals_the_run_stepped_from_python(source, kw):
    sc = omr.Scenario(source)
    a, b = omr.Controller(**kw), omr.Controller(**kw)
    run = omr.simulate(sc, controller=a, seed=4, duration=1.0)
    t, q, q_d, tau = python_loop(sc, b, seed=4, duration=1.0)
    assert run.q.shape == (101, 3) and run.controller == "python"
    assert np.array_equal(run.t, t)
    assert np.array_equal(run.q, q)
    assert np.array_equal(run.q_d, q_d)
    assert np.array_equal(run.tau, tau)
    # the controller passed in adapted during the run, exactly like the one stepped here
    assert np.array_equal(a.weights, b.weights) and a.elapsed == b.elapsed > 0


@pytest.mark.parametrize("controller", ["rbf", "rbf-paper", "pd", "ct"])
def test_simulate_is_deterministic_for_a_seed(controller):
    r1 = omr.simulate("paper-fig4", controller=controller, seed=2, duration=0.5)
    r2 = omr.simulate("paper-fig4", controller=controller, seed=2, duration=0.5)
    r3 = omr.simulate("paper-fig4", controller=controller, seed=3, duration=0.5)
    assert r1.controller == controller and r1.seed == 2
    for name in ("t", "q", "q_d", "tau", "w_norm", "s_norm", "disturbance"):
        assert np.array_equal(getattr(r1, name), getattr(r2, name)), name
    assert r1.metrics == r2.metrics
    assert not np.array_equal(r1.disturbance, r3.disturbance)  # the seed drives the disturbance


def test_metrics_agree_with_the_series():
    """Metrics come from every physics step; the 1 kHz series must give nearly the same RMS."""
    run = omr.simulate("paper-fig4", controller="pd", seed=1, duration=2.0, sample_rate=1000.0)
    e = run.q_d[1:, :2] - run.q[1:, :2]
    rms = np.sqrt(np.mean(np.sum(e**2, axis=1)))
    assert run.metrics["position_rms"] == pytest.approx(rms, rel=1e-9)
    assert run.metrics["steps"] == 2000 and run.duration == pytest.approx(2.0)
    assert run.t.shape == (2001,) and run.tau.shape == (2001, 3)


def test_custom_scenario_from_toml_and_dict_agree():
    toml_text = """
name = "py-loop"
robot = "walker"
duration = 1.0
control_rate = 250.0
reference = { type = "circle", radius = 1.0, period = 20.0, facing = "tangent" }
initial = { offset = [0.05, -0.05, 0.02] }
sensors = { pose_noise = [0.001, 0.001, 0.002], velocity_noise = [0.01, 0.01, 0.01] }

[[disturbances]]
kind = { type = "random-bounded", bound = [3.0, 3.0, 2.0], hold = 0.05 }
"""
    r1 = omr.simulate(toml_text, controller="rbf-paper", seed=1)
    r2 = omr.simulate(NOISY, controller="rbf-paper", seed=1)
    r3 = omr.simulate(omr.Scenario(NOISY).to_toml(), controller="rbf-paper", seed=1)
    assert r1.scenario == "py-loop"
    assert np.array_equal(r1.q, r2.q) and np.array_equal(r1.q, r3.q)
    assert r1.control_dt == pytest.approx(0.004)


def test_numpy_values_in_a_dict_scenario():
    d = dict(NOISY, initial={"offset": np.array([0.05, -0.05, 0.02])}, duration=np.float64(0.2))
    run = omr.simulate(d, controller="pd", seed=1)
    assert run.duration == pytest.approx(0.2)


def test_scenarios_lists_the_builtins():
    names = omr.scenarios()
    assert "paper-fig4" in names and len(names) == len(set(names)) >= 8
    for n in names:
        assert omr.Scenario(n).name == n
