"""Benchmark (not a test): the cost of Controller.step called from Python beside the Rust
step alone (omr._omr._bench_step: the same trait call in a Rust loop) and the NumPy
implementation of control-law.md (tests/law_numpy.py), all in one run on the same inputs;
then the wall time of omr.simulate("paper-fig4") (100 s at 1 kHz, rbf).

    python crates/omr-py/benchmarks/step_overhead.py [--neurons 25] [--repeats 15]

Rows: `step` called every way (positional, `out`, keywords, tuples); the same body behind a
pyo3-generated method (`_step_pyo3`: how `step` was called before src/fastcall.rs); the
floors of both calling conventions (`_noop`, `_noop_sig`, `_noop_fast`) and the fastcall
`step` cut short after reading the vectors (`_read_fast`) and `dt`/`out` (`_read_dt_fast`),
which decompose the call; the core's step timed alone inside a call from Python
(`_timed_step`) and in a Rust loop (`_bench_step_each`). All these helpers are
benchmark-only, not API, and exist only in a build with the `bench` cargo feature
(src/bench.rs); build the package for this script with

    cd crates/omr-py && maturin develop --release --features bench

Each figure is the best of `--repeats` batches of 20 000 calls (NumPy: 500), the variants'
batches taken in turn so that all see the same load (the machine is shared)."""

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
    if not hasattr(omr._omr, "_bench_step"):
        sys.exit("omr was built without the benchmark helpers: build it with "
                 "`cd crates/omr-py && maturin develop --release --features bench`")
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

    names = ("py", "out", "kwout", "kwall", "tup", "rust", "each", "timed", "floor",
             "pyo3", "pyo3_out", "sig", "read", "read_dt", "fast_floor")
    ctrls = {name: omr.Controller(neurons=k, pd=None, dormancy=None, **GAINS) for name in names}
    ref = NumpyLaw(ctrls["py"].centers, ctrls["py"].widths, np.zeros((k, 3)), w_max=np.inf, **GAINS)

    def loop6(method):
        """A batch of n calls of `method` (a bound method) with the six step arguments."""
        def batch(n):
            for _ in range(n):
                method(q, v, q_d, dq_d, ddq_d, dt)
        return batch

    def loop7(method):
        def batch(n):
            for _ in range(n):
                method(q, v, q_d, dq_d, ddq_d, dt, out)
        return batch

    c = ctrls
    kwout_step, kwall_step, tstep = c["kwout"].step, c["kwall"].step, c["tup"].step

    def python_kwout(n):
        for _ in range(n):
            kwout_step(q, v, q_d, dq_d, ddq_d, dt, out=out)

    def python_kwall(n):
        for _ in range(n):
            kwall_step(q=q, v=v, q_d=q_d, dq_d=dq_d, ddq_d=ddq_d, dt=dt, out=out)

    def python_tuples(n):
        for _ in range(n):
            tstep(tq, tv, tqd, tdq, tddq, dt)

    def empty_loop(n):
        for _ in range(n):
            pass

    def rust(n):
        omr._omr._bench_step(c["rust"], q, v, q_d, dq_d, ddq_d, dt, n)

    rust_each_ns = []

    def rust_each(n):
        rust_each_ns.append(omr._omr._bench_step_each(c["each"], q, v, q_d, dq_d, ddq_d, dt, n) / n)

    timed_ns = []
    timed = loop7(c["timed"]._timed_step)

    def python_timed(n):
        omr._omr._bench_timer()
        timed(n)
        timed_ns.append(omr._omr._bench_timer() / n)

    def numpy_law(n):
        for _ in range(n):
            ref.step(q, v, q_d, dq_d, ddq_d, dt)

    fns = {"rust": rust, "py": loop6(c["py"].step), "out": loop7(c["out"].step), "kwout": python_kwout,
           "kwall": python_kwall, "tup": python_tuples,
           "pyo3": loop6(c["pyo3"]._step_pyo3), "pyo3_out": loop7(c["pyo3_out"]._step_pyo3),
           "floor": loop7(c["floor"]._noop), "sig": loop7(c["sig"]._noop_sig),
           "fast_floor": loop7(c["fast_floor"]._noop_fast), "read": loop7(c["read"]._read_fast),
           "read_dt": loop7(c["read_dt"]._read_dt_fast),
           "each": rust_each, "timed": python_timed, "loop": empty_loop, "numpy": numpy_law}
    n = {name: 20_000 for name in fns}
    n["numpy"] = 500  # every other batch 20 000 calls (the Rust loops too: equal exposure to interruptions)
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

    def row(label, x, over=True):
        extra = f"   (+{x - r:.1f} ns over Rust)" if over else ""
        print(f"{label:<58}{x:9.1f} ns{extra}")

    print("-- Controller.step (fastcall method)")
    row("Rust step alone (Rust loop, _bench_step)", r, over=False)
    row("ctrl.step, numpy arrays, new array out", t["py"])
    row("ctrl.step, numpy arrays, out (7th positional)", t["out"])
    row("ctrl.step, numpy arrays, out= keyword", t["kwout"])
    row("ctrl.step, every argument by keyword", t["kwall"])
    row("ctrl.step, tuples in, new array out", t["tup"])
    print("-- the same body through a pyo3-generated method (abi3-py39: a tuple + dict per call)")
    row("_step_pyo3, numpy arrays, new array out", t["pyo3"])
    row("_step_pyo3, numpy arrays, out (7th positional)", t["pyo3_out"])
    print("-- decomposition (7 arguments, out given; the fastcall rows cumulative)")
    row("bare Python for-loop iteration", t["loop"], over=False)
    row("pyo3 _noop(*args, **kwargs)", t["floor"], over=False)
    row("pyo3 _noop_sig: step's signature, nothing done", t["sig"], over=False)
    row("fastcall _noop_fast: the same, bound here, controller borrowed", t["fast_floor"], over=False)
    row("fastcall _read_fast: + the five vectors read and checked", t["read"], over=False)
    row("fastcall _read_dt_fast: + dt and out checked, out returned", t["read_dt"], over=False)
    row("ctrl.step (out): + the step", t["out"], over=False)
    print("-- the step inside the call (Instant around the core's step)")
    row("core step timed, Rust loop (_bench_step_each)", min(rust_each_ns), over=False)
    row("core step timed, inside ctrl._timed_step from Python", min(timed_ns), over=False)
    row("ctrl._timed_step call, out (7th positional)", t["timed"])
    print(f"NumPy implementation of the law:                          {t['numpy']:9.1f} ns   "
          f"({t['numpy'] / t['py']:.0f}x the Python call, {t['numpy'] / t['out']:.0f}x with out)")
    print(f"simulate('paper-fig4'), 100 s at 1 kHz:   {min(sim):8.3f} s    (best of {len(sim)}: "
          + ", ".join(f"{x:.3f}" for x in sim) + ")")
    print(f"the same run in Rust alone:               {min(rs):8.3f} s    (best of {len(rs)}: "
          + ", ".join(f"{x:.3f}" for x in rs) + ")")


if __name__ == "__main__":
    main()
