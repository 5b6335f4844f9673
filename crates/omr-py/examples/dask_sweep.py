"""The gain grid of `ray_sweep.py` (Kd, lambda, Gamma on paper-fig4, scored by the steady
RMS position error after the transient) on a Dask `distributed.LocalCluster` of two worker
processes through `Client.map`, printed as the same table, best first.

    pip install "./crates/omr-py[dask]"
    python examples/dask_sweep.py [--small] [--duration 20] [--seed 1]

`--small` (or OMR_SWEEP_SMALL=1) runs a short grid over 2 s runs (the test's). The
`omr.Scenario` is scattered to the workers once (pickled) and each task gets it from
there."""

import argparse
import os
import itertools

from distributed import Client, LocalCluster

import omr

GRID = {"kd": [100.0, 200.0, 400.0], "lam": [0.5, 1.0], "gamma": [100.0, 200.0]}
SMALL_GRID = {"kd": [100.0, 400.0], "lam": [0.5, 1.0], "gamma": [200.0]}
SMALL_DURATION = 2.0


def gains(kd, lam, gamma):
    """The controller overrides of one grid point (the paper's shape of each gain)."""
    return {"controller.kd": [kd, kd, kd / 2], "controller.lam": [lam, lam, lam],
            "controller.gamma": [gamma, gamma, gamma / 2]}


def score(point, scenario, seed, duration):
    """One grid point (kd, lam, gamma): (position RMS after the transient [m], wrench RMS [N])."""
    (run,) = omr.simulate_many([(scenario, "rbf", seed, gains(*point))], duration=duration, sample_rate=0.0)
    return run.metrics["position_rms_after"], run.metrics["wrench_rms"]


def sweep(grid, seed=1, duration=None, n_workers=2):
    """[(kd, lam, gamma, rms, wrench_rms)] sorted by rms."""
    points = list(itertools.product(grid["kd"], grid["lam"], grid["gamma"]))
    # Processes, one thread each: a run holds one core (the GIL is released, but a worker
    # per core is what LocalCluster(n_workers=2) means here).
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        scenario = client.scatter(omr.Scenario("paper-fig4"), broadcast=True)
        futures = client.map(score, points, scenario=scenario, seed=seed, duration=duration, pure=False)
        results = client.gather(futures)
    rows = [(*p, rms, w) for p, (rms, w) in zip(points, results)]
    return sorted(rows, key=lambda row: row[3])


def table(rows, title):
    lines = [title, f"  {'kd':>7} {'lam':>5} {'gamma':>7} {'rms [mm]':>10} {'wrench rms [N]':>15}"]
    lines += [f"  {kd:7g} {lam:5g} {gamma:7g} {1000 * rms:10.4f} {w:15.3f}" for kd, lam, gamma, rms, w in rows]
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", default=os.environ.get("OMR_SWEEP_SMALL") == "1",
                   help=f"a short grid of {SMALL_DURATION:g} s runs")
    p.add_argument("--duration", type=float, default=None, help="seconds per run (default: the scenario's)")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    grid = SMALL_GRID if a.small else GRID
    duration = a.duration if a.duration is not None else (SMALL_DURATION if a.small else None)
    rows = sweep(grid, a.seed, duration)
    seconds = duration if duration is not None else omr.Scenario("paper-fig4").duration
    print(table(rows, f"paper-fig4, seed {a.seed}, {seconds:g} s runs: Dask LocalCluster grid, best first"))
    return rows


if __name__ == "__main__":
    main()
