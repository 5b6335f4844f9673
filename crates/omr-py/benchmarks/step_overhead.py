"""Benchmark (not a test): the cost of Controller.step called from Python beside the Rust
step alone (omr._omr._bench_step: the same trait call in a Rust loop) and the NumPy
implementation of control-law.md (tests/law_numpy.py), all in one run on the same inputs;
then the wall time of omr.simulate("paper-fig4") (100 s at 1 kHz, rbf).

    python crates/omr-py/benchmarks/step_overhead.py [--neurons 25] [--repeats 7]

Each figure is the best of `--repeats` batches (the machine is shared)."""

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


def best(fn, n, repeats):
    """Best per-call time in ns over `repeats` batches of `n` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn(n)
        out.append((time.perf_counter_ns() - t0) / n)
    return min(out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--neurons", type=int, default=25)
    p.add_argument("--repeats", type=int, default=7)
    a = p.parse_args(argv)
    k = a.neurons

    q, v = np.array([0.1, -0.2, 0.3]), np.array([0.2, 0.1, -0.1])
    q_d, dq_d, ddq_d = np.array([0.15, -0.1, 0.25]), np.array([0.1, 0.2, 0.0]), np.array([0.0, 0.1, 0.0])
    dt = 0.001
    tq, tv, tqd, tdq, tddq = (tuple(x.tolist()) for x in (q, v, q_d, dq_d, ddq_d))

    py_ctrl = omr.Controller(neurons=k, pd=None, dormancy=None, **GAINS)
    rs_ctrl = omr.Controller(neurons=k, pd=None, dormancy=None, **GAINS)
    tp_ctrl = omr.Controller(neurons=k, pd=None, dormancy=None, **GAINS)
    ref = NumpyLaw(py_ctrl.centers, py_ctrl.widths, np.zeros((k, 3)), w_max=np.inf, **GAINS)
    step = py_ctrl.step
    tstep = tp_ctrl.step

    def python_arrays(n):
        for _ in range(n):
            step(q, v, q_d, dq_d, ddq_d, dt)

    def python_tuples(n):
        for _ in range(n):
            tstep(tq, tv, tqd, tdq, tddq, dt)

    def empty_loop(n):
        for _ in range(n):
            pass

    def rust(n):
        omr._omr._bench_step(rs_ctrl, q, v, q_d, dq_d, ddq_d, dt, n)

    def numpy_law(n):
        for _ in range(n):
            ref.step(q, v, q_d, dq_d, ddq_d, dt)

    t_rust = best(rust, 200_000, a.repeats)
    t_py = best(python_arrays, 50_000, a.repeats)
    t_tup = best(python_tuples, 50_000, a.repeats)
    t_loop = best(empty_loop, 50_000, a.repeats)
    t_np = best(numpy_law, 2_000, a.repeats)

    sims = []
    for _ in range(3):
        t0 = time.perf_counter()
        run = omr.simulate("paper-fig4", controller="rbf", seed=1)
        sims.append(time.perf_counter() - t0)
    assert run.metrics["steps"] == 100_000

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}, omr {omr.__version__}; K = {k}, f64, pd/dormancy off")
    print(f"Rust step alone (Rust loop):            {t_rust:8.1f} ns")
    print(f"ctrl.step from Python, numpy arrays:    {t_py:8.1f} ns   (+{t_py - t_rust:.1f} ns over Rust; "
          f"the bare Python for-loop costs {t_loop:.1f} ns)")
    print(f"ctrl.step from Python, tuples:          {t_tup:8.1f} ns   (+{t_tup - t_rust:.1f} ns over Rust)")
    print(f"NumPy implementation of the law:        {t_np:8.1f} ns   ({t_np / t_py:.0f}x the Python call)")
    print(f"simulate('paper-fig4'), 100 s at 1 kHz: {min(sims):8.3f} s    (best of 3: "
          + ", ".join(f"{s:.3f}" for s in sims) + ")")


if __name__ == "__main__":
    main()
