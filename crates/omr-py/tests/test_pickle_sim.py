"""Pickling of Simulator and Run: a Simulator restored mid-run (rapier's world, wheel, sensor
and disturbance state, random streams: omr-sim's plant snapshot) continues bit for bit,
also in another process; a Run round trips exactly; bad blobs and states are refused."""

import copy
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import omr

BUSY = """
name = "busy"
duration = 5.0
robot = "walker"
[reference]
type = "circle"
radius = 0.5
period = 8.0
[sensors]
pose_noise = [1e-3, 1e-3, 1e-3]
encoder_counts = 2048
delay_steps = 3
[[disturbances]]
kind = { type = "random-bounded", bound = [8.0, 8.0, 2.0], hold = 0.02 }
[[walls]]
center = [0.9, 0.0]
half_extents = [0.05, 2.0]
angle = 0.0
"""


def wrench(k, dt=0.001):
    t = k * dt
    return np.array([90.0 + 30.0 * np.sin(2 * t), 20.0 * np.cos(3 * t), 4.0 * np.sin(t)])


def trace(sim, start, steps):
    """Everything observable after each step, as one float64 array."""
    rows = []
    for k in range(start, start + steps):
        sim.step(wrench(k))
        mq, mv = sim.measurement
        rows.append(np.concatenate([sim.q, sim.v, mq, mv, [sim.t, sim.kinetic_energy]]))
    return np.array(rows)


def continue_blob(blob, start, steps):
    """In a worker process: unpickle a simulator and step it on."""
    return trace(pickle.loads(blob), start, steps)


def busy_simulator():
    try:
        sim = omr.Scenario(BUSY).simulator(seed=5)
    except ValueError as e:  # pragma: no cover - a scenario-format change, not a pickling bug
        pytest.fail(f"the test scenario was refused: {e}")
    return sim


def test_simulator_restored_mid_run_continues_bit_for_bit():
    a = busy_simulator()
    trace(a, 0, 600)
    b = pickle.loads(pickle.dumps(a))
    assert np.array_equal(b.q, a.q) and np.array_equal(b.v, a.v) and b.t == a.t
    ta = trace(a, 600, 900)
    tb = trace(b, 600, 900)
    assert np.array_equal(ta, tb)
    # The run did touch the wall (its face at 0.85 m, the chassis half length 0.35 m).
    assert ta[:, 0].max() > 0.45
    # The measurement is noisy (the sensor streams were restored, not just the pose).
    assert not np.array_equal(ta[:, 6:9], ta[:, 0:3])


def test_copy_and_bytes_round_trip():
    a = omr.Simulator(omr.Robot.preset("walker"), dt=0.001, friction=True, seed=2)
    a.reset(q=[0.1, -0.2, 0.3], v=[0.2, 0.0, 0.1])
    trace(a, 0, 100)
    for b in (copy.copy(a), copy.deepcopy(a), omr.Simulator.from_bytes(a.to_bytes())):
        assert b is not a
        assert np.array_equal(trace(b, 100, 200), trace(copy.deepcopy(a), 100, 200))
    # The copies are independent of the original.
    c = copy.deepcopy(a)
    trace(a, 100, 50)
    assert c.t == pytest.approx(0.1) and a.t == pytest.approx(0.15)


def test_simulator_continues_in_a_worker_process():
    a = busy_simulator()
    trace(a, 0, 300)
    blob = pickle.dumps(a)
    with ProcessPoolExecutor(max_workers=2) as pool:
        remote = pool.submit(continue_blob, blob, 300, 500).result()
    assert np.array_equal(remote, trace(a, 300, 500))


def test_bad_simulator_blobs_are_refused():
    a = busy_simulator()
    trace(a, 0, 10)
    good = a.to_bytes()
    q = a.q
    for bad in (b"", b"OMRSIM1", good[:-1], good[:40], b"x" + good[1:], omr.Controller().to_bytes()):
        with pytest.raises(ValueError, match="^data"):
            omr.Simulator.from_bytes(bad)
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0x10
    with pytest.raises(ValueError, match="^data: CRC"):
        omr.Simulator.from_bytes(bytes(flipped))
    with pytest.raises(TypeError, match="^data"):
        omr.Simulator.from_bytes("not bytes")
    assert np.array_equal(a.q, q)  # the original is untouched


def test_run_round_trips_exactly():
    ctrl = omr.Controller(neurons=25, seed=1)
    run = omr.simulate("paper-fig4", controller=ctrl, seed=2, duration=1.0)
    back = pickle.loads(pickle.dumps(run))
    for name in ("t", "q", "q_d", "tau", "w_norm", "s_norm", "disturbance"):
        a, b = getattr(run, name), getattr(back, name)
        assert b.dtype == np.float64 and b.shape == a.shape, name
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), name
    assert back.metrics == run.metrics
    for name in ("scenario", "controller", "seed", "dt", "control_dt", "duration"):
        assert getattr(back, name) == getattr(run, name), name
    assert repr(back) == repr(run)


def simulate_in_worker(seed):
    return omr.simulate("paper-fig4", controller="pd", seed=seed, duration=0.5)


def test_run_comes_back_from_a_worker_process():
    with ProcessPoolExecutor(max_workers=2) as pool:
        remote = list(pool.map(simulate_in_worker, [0, 1]))
    for seed, r in zip([0, 1], remote):
        local = simulate_in_worker(seed)
        assert np.array_equal(r.q, local.q) and np.array_equal(r.tau, local.tau)
        assert r.metrics == local.metrics


def test_bad_run_state_is_refused():
    run = omr.simulate("paper-fig4", controller="pd", duration=0.1)
    f, (state,) = run.__reduce__()
    assert f(dict(state)).duration == run.duration
    for key, value, err in [
        ("q", np.zeros((len(run.t), 2)), ValueError),
        ("w_norm", np.zeros(len(run.t) + 1), ValueError),
        ("t", "text", TypeError),
        ("metrics", [1, 2], TypeError),
        ("seed", -1, TypeError),
    ]:
        bad = dict(state, **{key: value})
        with pytest.raises(err, match=f"^{key}"):
            f(bad)
    missing = dict(state)
    del missing["tau"]
    with pytest.raises(ValueError, match="tau"):
        f(missing)
