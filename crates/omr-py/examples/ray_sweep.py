"""A Ray Tune grid over the adaptive controller's gains Kd, lambda and Gamma on paper-fig4:
every point is one omr run (in a Ray worker process), scored by the steady RMS position
error after the transient (`Run.metrics["position_rms_after"]`), and the results are
printed as a table, best first.

    pip install "./crates/omr-py[ray]"
    python examples/ray_sweep.py [--small] [--duration 20] [--seed 1]

`--small` (or OMR_SWEEP_SMALL=1) runs a two-point grid over 2 s runs (the test's).

The scenario reaches the workers as an `omr.Scenario` object (through `tune.with_parameters`,
which puts it in Ray's object store: pickled once, shared by every trial); each trial sets
its gains with `simulate_many`'s overrides, as `omr-sim run --set controller.kd=...` would."""

import argparse
import os
import tempfile

import ray
from ray import tune

import omr

# Kd = (k, k, k/2), lambda = (l, l, l), Gamma = (g, g, g/2): the paper's shape of each gain.
GRID = {"kd": [100.0, 200.0, 400.0], "lam": [0.5, 1.0], "gamma": [100.0, 200.0]}
SMALL_GRID = {"kd": [100.0, 400.0], "lam": [0.5], "gamma": [200.0]}
SMALL_DURATION = 2.0


def gains(kd, lam, gamma):
    """The controller overrides of one grid point."""
    return {"controller.kd": [kd, kd, kd / 2], "controller.lam": [lam, lam, lam],
            "controller.gamma": [gamma, gamma, gamma / 2]}


def score(scenario, kd, lam, gamma, seed, duration):
    """One grid point: {position RMS after the transient [m], wrench RMS [N]}."""
    (run,) = omr.simulate_many([(scenario, "rbf", seed, gains(kd, lam, gamma))], duration=duration,
                               sample_rate=0.0)
    return {"rms": run.metrics["position_rms_after"], "wrench_rms": run.metrics["wrench_rms"]}


def trial(config, scenario, seed, duration):
    """A Tune function trainable: its returned dict is the trial's final result."""
    return score(scenario, config["kd"], config["lam"], config["gamma"], seed, duration)


def sweep(grid, seed=1, duration=None, num_cpus=2):
    """[(kd, lam, gamma, rms, wrench_rms)] sorted by rms."""
    scenario = omr.Scenario("paper-fig4")
    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        with tempfile.TemporaryDirectory() as storage:
            tuner = tune.Tuner(
                tune.with_parameters(trial, scenario=scenario, seed=seed, duration=duration),
                param_space={k: tune.grid_search(v) for k, v in grid.items()},
                tune_config=tune.TuneConfig(metric="rms", mode="min"),
                run_config=tune.RunConfig(storage_path=storage, name="omr_gains", verbose=0),
            )
            results = tuner.fit()
            rows = []
            for r in results:
                if r.error:
                    raise r.error
                c, m = r.config, r.metrics
                rows.append((c["kd"], c["lam"], c["gamma"], m["rms"], m["wrench_rms"]))
    finally:
        ray.shutdown()
    return sorted(rows, key=lambda row: row[3])


def table(rows, title):
    lines = [title, f"  {'kd':>7} {'lam':>5} {'gamma':>7} {'rms [mm]':>10} {'wrench rms [N]':>15}"]
    lines += [f"  {kd:7g} {lam:5g} {gamma:7g} {1000 * rms:10.4f} {w:15.3f}" for kd, lam, gamma, rms, w in rows]
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", default=os.environ.get("OMR_SWEEP_SMALL") == "1",
                   help=f"a two-point grid of {SMALL_DURATION:g} s runs")
    p.add_argument("--duration", type=float, default=None, help="seconds per run (default: the scenario's)")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    grid = SMALL_GRID if a.small else GRID
    duration = a.duration if a.duration is not None else (SMALL_DURATION if a.small else None)
    rows = sweep(grid, a.seed, duration)
    seconds = duration if duration is not None else omr.Scenario("paper-fig4").duration
    print(table(rows, f"paper-fig4, seed {a.seed}, {seconds:g} s runs: Ray Tune grid, best first"))
    return rows


if __name__ == "__main__":
    main()
