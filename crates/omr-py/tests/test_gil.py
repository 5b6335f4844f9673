"""simulate and fit release the GIL: another Python thread keeps running while they work.

The main thread stamps the time while the call runs in a worker thread. With the GIL held
for the call the main thread cannot run Python meanwhile, so its longest gap between two
stamps is about the whole call. With the GIL released it keeps stamping from the call's
start to its end: the check is that its stamps inside the call span most of it (first to
last), which the main thread being descheduled for a while in the middle (a loaded machine)
cannot fail, unlike a bound on the longest gap. A held GIL allows at most one switch
interval (5 ms) of stamps, before the call enters Rust."""

import threading
import time

import numpy as np

import omr


def longest_pause(work):
    """(longest gap between this thread's stamps during `work`'s call, call length, result,
    this thread's stamps inside the call)."""
    started, done = threading.Event(), threading.Event()
    span = {}

    def target():
        started.set()
        t0 = time.perf_counter()
        span["value"] = work()
        span["t"] = (t0, time.perf_counter())
        done.set()

    t = threading.Thread(target=target)
    t.start()
    started.wait()
    stamps = []
    while not done.is_set():
        stamps.append(time.perf_counter())
    t.join()
    t0, t1 = span["t"]
    inside = [t0] + [s for s in stamps if t0 < s < t1] + [t1]
    pause = max(b - a for a, b in zip(inside, inside[1:]))
    return pause, t1 - t0, span["value"], inside[1:-1]


def ran_alongside(length, stamps):
    """The main thread ran Python throughout the call: its stamps inside it span more than
    half of it (a held GIL: at most 5 ms)."""
    return len(stamps) > 1 and stamps[-1] - stamps[0] > max(0.5 * length, 0.02)


def test_a_call_holding_the_gil_is_detected():
    """The probe itself: a native loop that keeps the GIL shows one long pause: the benchmark
    helper (a Rust loop) in a build with the `bench` feature, else CPython's `sum` over a
    range (a C loop that runs no bytecode, so it never offers the GIL)."""
    if hasattr(omr._omr, "_bench_step"):
        c = omr.Controller(neurons=400, pd=None, dormancy=None)
        z = np.zeros(3)
        work = lambda: omr._omr._bench_step(c, z, z, np.ones(3), z, z, 0.001, 200_000)  # noqa: E731
    else:
        work = lambda: sum(range(10_000_000))  # noqa: E731
    pause, length, _, stamps = longest_pause(work)
    # Load can only lengthen the pause: this direction cannot flake.
    assert length > 0.05 and pause > 0.5 * length, (pause, length)
    assert not ran_alongside(length, stamps), (length, len(stamps))


def test_simulate_releases_the_gil():
    pause, length, run, stamps = longest_pause(
        lambda: omr.simulate("paper-fig4", controller="rbf-paper", duration=30.0, sample_rate=0.0))
    assert run.metrics["steps"] == 30_000
    assert length > 0.05 and ran_alongside(length, stamps), (pause, length, len(stamps))


def test_simulate_with_a_python_controller_releases_the_gil():
    ctrl = omr.Controller(neurons=100)
    pause, length, run, stamps = longest_pause(
        lambda: omr.simulate("paper-fig4", controller=ctrl, duration=30.0, sample_rate=0.0))
    assert run.controller == "python" and ctrl.elapsed > 29.0
    assert length > 0.05 and ran_alongside(length, stamps), (pause, length, len(stamps))


def test_fit_releases_the_gil():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (2000, 12))
    tau = np.sin(X[:, :3]) * 10
    pause, length, net, stamps = longest_pause(lambda: omr.fit(X, tau, neurons=100, max_epochs=30, target_error=0.0))
    assert net.epochs == 30
    assert length > 0.05 and ran_alongside(length, stamps), (pause, length, len(stamps))
