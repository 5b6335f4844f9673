"""Sweeps beyond one process: every omr object a worker receives (`Controller`,
`Simulator`, `Run`, `Scenario`, `Robot`) survives cloudpickle (what Ray and Dask pickle
with) and Ray's object store (`ray.put` / `ray.get`) equal, and a `Controller` or
`Simulator` continues bit for bit; the Ray Tune and Dask examples run small and print the
numbers `simulate_many` gives for the same grid in this process. Each part skips only if
its package is missing (`pip install "./crates/omr-py[ray,dask]"`)."""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import omr

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SERIES = ("t", "q", "q_d", "tau", "w_norm", "s_norm", "disturbance")


def assert_same_run(a, b):
    for k in SERIES:
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), k
    assert a.metrics == b.metrics
    for k in ("scenario", "controller", "seed", "dt", "control_dt", "duration"):
        assert getattr(a, k) == getattr(b, k), k


def midway():
    """A Controller and a Simulator part-way through a run (state that matters: learned
    weights, dormancy bookkeeping, contacts, disturbance streams)."""
    sc = omr.Scenario("paper-fig4")
    sim = sc.simulator(seed=3)
    ctrl = omr.Controller(neurons=25)
    for k in range(300):
        t = sim.t
        q_d, dq_d, ddq_d = sc.reference(t)
        sim.step(ctrl.step(sim.q, sim.v, q_d, dq_d, ddq_d, sc.dt))
    return sc, sim, ctrl


def continue_both(sc, sim, ctrl, n=300):
    taus, qs = [], []
    for k in range(n):
        q_d, dq_d, ddq_d = sc.reference(sim.t)
        tau = ctrl.step(sim.q, sim.v, q_d, dq_d, ddq_d, sc.dt).copy()
        sim.step(tau)
        taus.append(tau)
        qs.append(sim.q.copy())
    return np.array(taus).tobytes() + np.array(qs).tobytes() + ctrl.to_bytes()


def check_round_trip(through):
    """`through(obj)` returns obj after a trip (a pickle, the object store)."""
    sc, sim, ctrl = midway()
    robot = omr.Robot.preset("walker")
    run = omr.simulate("paper-fig4", seed=2, duration=0.5)
    sc2, sim2, ctrl2, robot2, run2 = (through(x) for x in (sc, sim, ctrl, robot, run))
    for a, b in ((sc, sc2), (sim, sim2), (ctrl, ctrl2), (robot, robot2), (run, run2)):
        assert type(a) is type(b) and a is not b
    assert sc2.to_toml() == sc.to_toml() and sc2.to_bytes() == sc.to_bytes()
    assert robot2.to_bytes() == robot.to_bytes()
    assert ctrl2.to_bytes() == ctrl.to_bytes() and ctrl2.config == ctrl.config
    assert sim2.to_bytes() == sim.to_bytes()
    assert_same_run(run2, run)
    # The copies continue bit for bit (the originals and the copies, side by side).
    assert continue_both(sc2, sim2, ctrl2) == continue_both(sc, sim, ctrl)
    # The scenario and robot still do what they did.
    assert_same_run(omr.simulate(sc2, seed=2, duration=0.5), run)
    assert omr.Simulator(robot2, seed=0).to_bytes() == omr.Simulator(robot, seed=0).to_bytes()


def test_cloudpickle_round_trips_every_worker_object():
    cloudpickle = pytest.importorskip("cloudpickle")
    check_round_trip(lambda x: cloudpickle.loads(cloudpickle.dumps(x)))


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def test_ray_object_store_round_trips_every_worker_object(ray_local):
    ray = ray_local
    check_round_trip(lambda x: ray.get(ray.put(x)))
    # The workers cannot import this test module: its functions travel by value (Ray
    # pickles functions with its own copy of cloudpickle).
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])

    # And in a Ray worker process: a Controller and a Simulator sent there continue as
    # they would here.
    @ray.remote
    def go_on(sc, sim, ctrl):
        return continue_both(sc, sim, ctrl)

    sc, sim, ctrl = midway()
    remote = ray.get(go_on.remote(sc, sim, ctrl))
    assert remote == continue_both(sc, sim, ctrl)


def run_example(name, *args):
    # As strict as the suite (`filterwarnings = ["error"]`): a warning in the example, or in
    # the Ray or Dask worker processes it starts (they inherit the variable), fails it. None
    # needs filtering with ray 2.61 and distributed 2026.11.
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PYTHONWARNINGS="error"))
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def table_rows(out):
    """(kd, lam, gamma) -> (rms [mm], wrench rms [N]) from an example's table."""
    rows = {}
    for m in re.finditer(r"^\s+([\d.e+]+)\s+([\d.e+]+)\s+([\d.e+]+)\s+([\d.]+)\s+([\d.]+)$", out, re.M):
        kd, lam, gamma, rms, w = map(float, m.groups())
        rows[(kd, lam, gamma)] = (rms, w)
    return rows


def expected(grid_module, points, duration, seed=1):
    """The same grid here, by simulate_many (and its one-by-one equal, test_simulate_many)."""
    jobs = [("paper-fig4", "rbf", seed, grid_module.gains(*p)) for p in points]
    runs = omr.simulate_many(jobs, duration=duration, sample_rate=0.0)
    return {p: (1000 * r.metrics["position_rms_after"], r.metrics["wrench_rms"]) for p, r in zip(points, runs)}


def check_table(module_name, out):
    sys.path.insert(0, str(EXAMPLES))
    try:
        mod = __import__(module_name)
    finally:
        sys.path.remove(str(EXAMPLES))
    g = mod.SMALL_GRID
    points = [(kd, lam, gamma) for kd in g["kd"] for lam in g["lam"] for gamma in g["gamma"]]
    got = table_rows(out)
    assert sorted(got) == sorted(points), out
    want = expected(mod, points, mod.SMALL_DURATION)
    for p in points:
        assert got[p][0] == pytest.approx(want[p][0], abs=6e-5), (p, out)  # printed to 4 decimals
        assert got[p][1] == pytest.approx(want[p][1], abs=6e-4), (p, out)
    # Sorted best first, and the gains matter (a sweep ignoring them would print one number).
    rms = [float(x) for x in re.findall(r"^\s+\S+\s+\S+\s+\S+\s+([\d.]+)\s+[\d.]+$", out, re.M)]
    assert rms == sorted(rms) and len(set(rms)) > 1, out


def test_ray_tune_example_runs_small():
    pytest.importorskip("ray.tune")
    t0 = time.perf_counter()
    out = run_example("ray_sweep.py", "--small")
    print(f"ray_sweep.py --small: {time.perf_counter() - t0:.1f} s")
    assert "Ray Tune grid" in out
    check_table("ray_sweep", out)


def test_dask_example_runs_small():
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    out = run_example("dask_sweep.py", "--small")
    print(f"dask_sweep.py --small: {time.perf_counter() - t0:.1f} s")
    assert "Dask LocalCluster grid" in out
    check_table("dask_sweep", out)
