"""Benchmark (not a test): the cost of Controller.step called from Python beside the Rust
step alone (omr._omr._bench_step: the same trait call in a Rust loop) and the NumPy
implementation of control-law.md (tests/law_numpy.py), all in one run on the same inputs;
then the wall time of omr.simulate("paper-fig4") (100 s at 1 kHz, rbf).

    python crates/omr-py/benchmarks/step_overhead.py [--neurons 25] [--repeats 7]

Each figure is the best of `--repeats` batches, the variants' batches taken in turn so that
all see the same load (the machine is shared)."""

import argparse
import os
import platform
import sys
import time

import numpy as np

import omr

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from law_numpy import NumpyLaw  # noqa: E402

GAINS = dict(kd=(200.0, 200.0, 100.0), lam=(0.5, 0.5, 0.5), gamma=(200.0, 200.0, 100.0),
             zeta=0.01, eps_n=0.5, d_b=5.0, boundary_layer=0.05)


def interleaved(fns, n, rounds):
    """Best per-call time in ns of each of `fns` ({name: fn(n)}), batches of `n` calls taken
    in turn, `rounds` times: every variant sees the same moments of a shared machine."""
    best = {name: float("inf") for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter_ns()
            fn(n[name] if isinstance(n, dict) else n)
            best[name] = min(best[name], (time.perf_counter_ns() - t0) / (n[name] if isinstance(n, dict) else n))
    return best


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--neurons", type=int, default=25)
    p.add_argument("--repeats", type=int, default=15, help="rounds of interleaved batches")
    p.add_argument("--sim-repeats", type=int, default=5)
    a = p.parse_args(argv)
    k = a.neurons

    q, v = np.array([0.1, -0.2, 0.3]), np.array([0.2, 0.1, -0.1])
    q_d, dq_d, ddq_d = np.array([0.15, -0.1, 0.25]), np.array([0.1, 0.2, 0.0]), np.array([0.0, 0.1, 0.0])
    dt = 0.001
    tq, tv, tqd, tdq, tddq = (tuple(x.tolist()) for x in (q, v, q_d, dq_d, ddq_d))
    out = np.empty(3)

    ctrls = {name: omr.Controller(neurons=k, pd=None, dormancy=None, **GAINS)
             for name in ("py", "out", "tup", "rust", "floor")}
    ref = NumpyLaw(ctrls["py"].centers, ctrls["py"].widths, np.zeros((k, 3)), w_max=np.inf, **GAINS)
    step, ostep, tstep = ctrls["py"].step, ctrls["out"].step, ctrls["tup"].step
    floor = ctrls["floor"]._noop

    def python_arrays(n):
        for _ in range(n):
            step(q, v, q_d, dq_d, ddq_d, dt)

    def python_out(n):
        for _ in range(n):
            ostep(q, v, q_d, dq_d, ddq_d, dt, out)

    def python_tuples(n):
        for _ in range(n):
            tstep(tq, tv, tqd, tdq, tddq, dt)

    def floor_new(n):
        for _ in range(n):
            floor(q, v, q_d, dq_d, ddq_d, dt)

    def floor_out(n):
        for _ in range(n):
            floor(q, v, q_d, dq_d, ddq_d, dt, out)

    def empty_loop(n):
        for _ in range(n):
            pass

    def rust(n):
        omr._omr._bench_step(ctrls["rust"], q, v, q_d, dq_d, ddq_d, dt, n)

    def numpy_law(n):
        for _ in range(n):
            ref.step(q, v, q_d, dq_d, ddq_d, dt)

    fns = {"rust": rust, "py": python_arrays, "out": python_out, "tup": python_tuples,
           "floor": floor_new, "floor_out": floor_out, "loop": empty_loop, "numpy": numpy_law}
    n = {name: 20_000 for name in fns}
    n["rust"], n["numpy"] = 100_000, 500
    t = interleaved(fns, n, a.repeats)

    # simulate("paper-fig4") against the same run in Rust alone (omr._omr._bench_run: scenario
    # parse, controller build and omr-sim's run, no Python objects), interleaved.
    sim, rs = [], []
    for _ in range(a.sim_repeats):
        t0 = time.perf_counter()
        run = omr.simulate("paper-fig4", controller="rbf", seed=1)
        sim.append(time.perf_counter() - t0)
        rs.append(omr._omr._bench_run("paper-fig4", "rbf", 1))
    assert run.metrics["steps"] == 100_000

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}, omr {omr.__version__}; K = {k}, f64, pd/dormancy off; "
          f"load average {os.getloadavg()[0]:.1f}")
    r = t["rust"]
    print(f"Rust step alone (Rust loop):              {r:8.1f} ns")
    print(f"ctrl.step, numpy arrays, new array out:   {t['py']:8.1f} ns   (+{t['py'] - r:.1f} ns over Rust)")
    print(f"ctrl.step, numpy arrays, out (7th arg):   {t['out']:8.1f} ns   (+{t['out'] - r:.1f} ns over Rust)")
    print(f"ctrl.step, tuples:                        {t['tup']:8.1f} ns   (+{t['tup'] - r:.1f} ns over Rust)")
    print(f"floor: a no-op method, the same 6 args:   {t['floor']:8.1f} ns")
    print(f"floor: the same with out (7 args):        {t['floor_out']:8.1f} ns")
    print(f"bare Python for-loop iteration:           {t['loop']:8.1f} ns")
    print(f"NumPy implementation of the law:          {t['numpy']:8.1f} ns   ({t['numpy'] / t['py']:.0f}x the "
          f"Python call, {t['numpy'] / t['out']:.0f}x with out=)")
    print(f"simulate('paper-fig4'), 100 s at 1 kHz:   {min(sim):8.3f} s    (best of {len(sim)}: "
          + ", ".join(f"{x:.3f}" for x in sim) + ")")
    print(f"the same run in Rust alone:               {min(rs):8.3f} s    (best of {len(rs)}: "
          + ", ".join(f"{x:.3f}" for x in rs) + ")")


if __name__ == "__main__":
    main()
