"""A gain sweep over seeds on a process pool: every (Kd scale, seed) pair runs
omr.simulate in a worker process with its own omr.Controller,
and the table of tracking errors is printed. `--serial` runs the same sweep in this
process, with the same numbers.

    python examples/sweep.py [--scenario paper-fig4] [--duration 20] [--seeds 1 2 3 4] \
        [--scales 0.5 1 2] [--workers 2] [--serial]"""

import argparse
import itertools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import omr

PAPER_KD = np.array([200.0, 200.0, 100.0])


def one_run(job):
    """One (scale, seed) point: runs in a worker, which builds its own Controller from the
    keyword arguments (a fresh controller; since omr-core's persistence format version 2 an
    unpickled one would run identically too)."""
    scenario, ctrl_kwargs, seed, duration = job
    ctrl = omr.Controller(**ctrl_kwargs)
    run = omr.simulate(scenario, controller=ctrl, seed=seed, duration=duration, sample_rate=0.0)
    return run.metrics["position_rms_after"], run.metrics["wrench_rms"]


def jobs(scenario, scales, seeds, duration):
    for scale, seed in itertools.product(scales, seeds):
        yield (scale, seed), (scenario, dict(kd=tuple(PAPER_KD * scale)), seed, duration)


def sweep(scenario="paper-fig4", scales=(0.5, 1.0, 2.0), seeds=(1, 2, 3, 4), duration=20.0, workers=None,
          serial=False):
    """{(scale, seed): (position RMS after the transient [m], wrench RMS [N])}."""
    keys, work = zip(*jobs(scenario, scales, seeds, duration))
    if serial:
        results = list(map(one_run, work))
    else:
        # "spawn": fresh interpreters, the same on Linux, macOS and Windows (and no fork of a
        # process that may hold threads); everything a worker gets arrives pickled.
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(one_run, work))
    return dict(zip(keys, results))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-fig4")
    p.add_argument("--duration", type=float, default=20.0, help="seconds per run (default 20)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--scales", type=float, nargs="+", default=[0.5, 1.0, 2.0], help="multiples of Kd = [200, 200, 100]")
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    p.add_argument("--serial", action="store_true", help="run in this process instead")
    a = p.parse_args(argv)
    res = sweep(a.scenario, a.scales, a.seeds, a.duration, a.workers, a.serial)
    print(f"{a.scenario}, {a.duration} s, position RMS after the transient [mm] (mean over seeds {a.seeds})")
    for scale in a.scales:
        e = [res[(scale, s)][0] for s in a.seeds]
        w = [res[(scale, s)][1] for s in a.seeds]
        print(f"  Kd x {scale:<5g} {1000 * np.mean(e):8.3f} mm  (min {1000 * min(e):.3f}, max {1000 * max(e):.3f}),"
              f"  wrench RMS {np.mean(w):.1f} N")
    return res


if __name__ == "__main__":
    main()
