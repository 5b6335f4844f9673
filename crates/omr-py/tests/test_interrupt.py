"""Ctrl-C stops long native work: `fit` and `simulate` run without the GIL, so Python's
SIGINT handler only sets a flag; they now check it about every 10 ms (taking the GIL
back briefly) and raise KeyboardInterrupt. Counts beyond a documented bound are refused
up front.

What broke: `fit(..., kmeans_iterations=10**12)` ran on after Ctrl-C (for ever)."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import omr

rng = np.random.default_rng(0)
X = rng.uniform(-1, 1, (2000, 12))
TAU = np.sin(X[:, :3]) * 10


def interrupted_after(delay, work):
    """Runs `work` on the main thread, SIGINT sent to this process after `delay` seconds;
    returns the seconds from the signal to the KeyboardInterrupt."""
    sent = {}

    def fire():
        time.sleep(delay)
        sent["t"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    # Python installs its SIGINT handler only if SIGINT was not ignored at start-up, and a
    # shell's background job (`cmd &`, some CI runners) starts with it ignored: install it.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    t = threading.Thread(target=fire)
    t.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            work()
        return time.monotonic() - sent["t"]
    finally:
        t.join()
        signal.signal(signal.SIGINT, previous)


def test_a_huge_kmeans_count_is_refused_up_front():
    for arg in ("kmeans_iterations", "max_epochs"):
        with pytest.raises(ValueError, match=f"^{arg}: .*1000000"):
            omr.fit(X, TAU, centers="kmeans", **{arg: 10**12})


@pytest.mark.skipif(not hasattr(omr._omr, "_bench_step"),
                    reason="benchmark helpers: only in a build with the `bench` cargo feature")
def test_the_benchmark_helpers_refuse_a_huge_count_naming_it():
    """`_bench_step` / `_bench_step_each` hold the GIL (Ctrl-C waits for them): a count above
    the same bound is refused before any step, and the controller is unchanged."""
    c = omr.Controller(neurons=25)
    before = c.to_bytes()
    z = np.zeros(3)
    for fn in (omr._omr._bench_step, omr._omr._bench_step_each):
        with pytest.raises(ValueError, match="^n: .*1000000"):
            fn(c, z, z, z, z, z, 0.001, 10**12)
        with pytest.raises(TypeError, match="^n: "):
            fn(c, z, z, z, z, z, 0.001, 5.0)
    assert c.to_bytes() == before


def test_ctrl_c_stops_a_long_kmeans_fit():
    took = interrupted_after(0.3, lambda: omr.fit(X, TAU, neurons=100, centers="kmeans",
                                                  kmeans_iterations=1_000_000))
    assert took < 1.0, took


def test_ctrl_c_stops_a_long_refinement():
    took = interrupted_after(0.3, lambda: omr.fit(X, TAU, neurons=100, max_epochs=1_000_000, target_error=0.0))
    assert took < 1.0, took


def test_ctrl_c_stops_a_long_simulate():
    long = {"name": "long", "robot": "walker", "duration": 1e5,
            "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}
    took = interrupted_after(0.3, lambda: omr.simulate(long, controller="pd", sample_rate=0.0))
    assert took < 1.0, took


def test_ctrl_c_stops_a_long_simulate_with_a_python_controller():
    ctrl = omr.Controller(neurons=25)
    long = {"name": "long", "robot": "walker", "duration": 1e5,
            "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}
    took = interrupted_after(0.3, lambda: omr.simulate(long, controller=ctrl, sample_rate=0.0))
    assert took < 1.0, took
    # The controller is free again (the run released it).
    ctrl.step((0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.001)


def test_ctrl_c_stops_a_logged_simulate_and_writes_nothing(tmp_path):
    long = {"name": "long", "robot": "walker", "duration": 1e5,
            "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}
    log = tmp_path / "run.mcap"
    log.write_bytes(b"before")
    took = interrupted_after(0.3, lambda: omr.simulate(long, controller="pd", sample_rate=0.0, log=log))
    assert took < 1.0, took
    assert log.read_bytes() == b"before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_without_a_signal_the_run_is_omr_sims_own(tmp_path):
    """The interrupt-checking loop (unlogged runs) changes nothing: its Run equals, bit for
    bit, the one omr-sim's own runner loop gives (`run_observed_with`, which the logged
    path uses)."""
    for controller in ("rbf", omr.Controller(neurons=25)):
        a = omr.simulate("paper-fig4", controller=controller, seed=1, duration=2.0)
        b = omr.simulate("paper-fig4", controller=controller, seed=1, duration=2.0, log=tmp_path / "run.mcap")
        for k in ("t", "q", "q_d", "tau", "w_norm", "s_norm", "disturbance"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), k
        assert a.metrics == b.metrics
