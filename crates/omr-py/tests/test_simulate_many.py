"""`omr.simulate_many`: many runs in parallel in Rust, each bit-identical to `omr.simulate`
of the same job (the overridden scenario rebuilt here independently, as a dict edited in
Python); every job checked before any runs, a refusal naming the job and its field; a job
failing while running reported after the others have finished; Ctrl-C stops them all."""

import copy
import os
import threading
import time

import numpy as np
import pytest

import omr
from test_interrupt import interrupted_after

try:
    import tomllib  # Python 3.11+: the scenarios edited as dicts, for the overrides' expected runs
except ImportError:
    tomllib = None

SERIES = ("t", "q", "q_d", "tau", "w_norm", "s_norm", "disturbance")
SHORT = 1.5  # s of paper-fig4 per run


def assert_same_run(a, b):
    for k in SERIES:
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), k  # bit for bit
    assert a.metrics == b.metrics
    for k in ("scenario", "controller", "seed", "dt", "control_dt", "duration"):
        assert getattr(a, k) == getattr(b, k), k


def fig4_dict():
    if tomllib is None:
        pytest.skip("tomllib (Python 3.11+) reads the scenario's TOML into a dict")
    return tomllib.loads(omr.Scenario("paper-fig4").to_toml())


def test_every_kind_of_job_equals_simulate_of_it():
    text = omr.Scenario("circle").to_toml()
    edited = fig4_dict()
    edited["controller"]["kd"] = [300.0, 300.0, 150.0]
    robot = edited["robot"]  # a preset's name: the override makes it a table over the preset
    edited["robot"] = {"preset": robot, "ground": {"rolling_coulomb": 0.0}} if isinstance(robot, str) else robot
    if not isinstance(robot, str):
        robot.setdefault("ground", {})["rolling_coulomb"] = 0.0
    ctrl = omr.Controller(neurons=25)
    twin = copy.copy(ctrl)
    jobs = [
        ("paper-fig4",),
        ("paper-fig4", "pd", 3),
        (text, "ct", 2),
        {"scenario": omr.Scenario("figure-eight"), "controller": "rbf-paper", "seed": 7},
        {"scenario": fig4_dict(), "seed": 5},
        ("paper-fig4", ctrl, 4),
        ["paper-fig4", "rbf", 1, ["controller.kd=[300, 300, 150]", "robot.ground.rolling_coulomb=0.0"]],
        {"scenario": "paper-fig4", "seed": 1, "overrides": {"controller.kd": [300.0, 300.0, 150.0],
                                                           "robot.ground.rolling_coulomb": 0.0}},
        ("paper-fig4", None, None, None),
    ]
    runs = omr.simulate_many(jobs, duration=SHORT)
    assert len(runs) == len(jobs)
    expected = [
        omr.simulate("paper-fig4", duration=SHORT),
        omr.simulate("paper-fig4", "pd", 3, duration=SHORT),
        omr.simulate(text, "ct", 2, duration=SHORT),
        omr.simulate(omr.Scenario("figure-eight"), "rbf-paper", 7, duration=SHORT),
        omr.simulate(fig4_dict(), seed=5, duration=SHORT),
        omr.simulate("paper-fig4", twin, 4, duration=SHORT),
        omr.simulate(edited, "rbf", 1, duration=SHORT),
        omr.simulate(edited, "rbf", 1, duration=SHORT),
        omr.simulate("paper-fig4", duration=SHORT),
    ]
    for i, (a, b) in enumerate(zip(runs, expected)):
        assert_same_run(a, b)
    # The controller object adapted in place, exactly as simulate's twin did.
    assert ctrl.to_bytes() == twin.to_bytes()
    assert not np.array_equal(ctrl.weights, omr.Controller(neurons=25).weights)
    # The overrides changed the run (a no-op override would pass the comparison above too).
    plain = omr.simulate("paper-fig4", "rbf", 1, duration=SHORT)
    assert not np.array_equal(runs[6].tau, plain.tau)


def test_overrides_apply_to_every_kind_of_scenario():
    """The same overrides on the built-in name, its TOML text, its dict and an
    omr.Scenario give one run, and it is simulate's of the scenario edited in Python."""
    sets = ["controller.lam=[1.0, 1.0, 1.0]", "duration=3.0", "robot=youbot"]
    edited = fig4_dict()
    edited["controller"]["lam"] = [1.0, 1.0, 1.0]
    edited["duration"] = 3.0
    edited["robot"] = "youbot"
    want = omr.simulate(edited, "rbf", 2, duration=1.0)
    sc = omr.Scenario("paper-fig4")
    sources = ["paper-fig4", sc.to_toml(), fig4_dict(), sc]
    runs = omr.simulate_many([(s, "rbf", 2, sets) for s in sources], duration=1.0)
    for r in runs:
        assert_same_run(r, want)
    assert not np.array_equal(want.tau, omr.simulate("paper-fig4", "rbf", 2, duration=1.0).tau)


def test_workers_do_not_change_the_runs():
    jobs = [("paper-fig4", "rbf", s) for s in range(5)] + [("circle", "pd", s) for s in range(3)]
    one = omr.simulate_many(jobs, workers=1, duration=1.0, sample_rate=50.0)
    for workers in (2, 3, None):
        for a, b in zip(omr.simulate_many(jobs, workers=workers, duration=1.0, sample_rate=50.0), one):
            assert_same_run(a, b)
    assert omr.simulate_many([]) == []
    # A generator is a list of jobs too.
    (r,) = omr.simulate_many((j for j in jobs[:1]), duration=1.0, sample_rate=50.0)
    assert_same_run(r, one[0])


def test_two_workers_run_at_once():
    """Two cores, two equal jobs: with workers=2 the wall time is clearly below workers=1's
    (the GIL released, the pool really parallel), best of three each. The machine may be
    shared (CI, other builds): when it is busier than one free core, the timing says
    nothing, and the test skips rather than guess."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core")
    jobs = [("paper-fig4", "rbf", s) for s in range(2)]

    def best(workers):
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            omr.simulate_many(jobs, workers=workers, duration=40.0, sample_rate=0.0)
            times.append(time.perf_counter() - t0)
        return min(times)

    serial, parallel = best(1), best(2)
    if parallel >= 0.8 * serial and os.getloadavg()[0] > (os.cpu_count() or 1) - 1:
        pytest.skip(f"machine busy (load {os.getloadavg()[0]:.1f}): serial {serial:.3f} s, parallel {parallel:.3f} s")
    assert parallel < 0.8 * serial, (serial, parallel)


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="reads the threads' CPU times from Linux's /proc")
def test_the_jobs_are_shared_by_the_worker_threads():
    """Load-independent: while two equal jobs run with workers=2, the pool's two threads
    (named `omr-simulate-many-i`, truncated by Linux to 15 characters) each spend a fair
    share of the CPU time (a pool that ran them one after another on one thread would not)."""
    seen = {}
    stop = threading.Event()
    # A pool ends its threads after the call returns: those of earlier calls may linger.
    earlier = set(os.listdir("/proc/self/task"))

    def watch():
        while not stop.is_set():
            for task in set(os.listdir("/proc/self/task")) - earlier:
                try:
                    with open(f"/proc/self/task/{task}/comm") as f:
                        if not f.read().startswith("omr-simulate-ma"):
                            continue
                    with open(f"/proc/self/task/{task}/stat") as f:
                        fields = f.read().rsplit(")", 1)[1].split()
                except OSError:
                    continue  # the thread has just ended
                seen[task] = int(fields[11]) + int(fields[12])  # utime + stime, clock ticks
            time.sleep(0.002)

    t = threading.Thread(target=watch)
    t.start()
    try:
        omr.simulate_many([("paper-fig4", "rbf", s) for s in range(2)], workers=2, sample_rate=0.0)
    finally:
        stop.set()
        t.join()
    assert len(seen) == 2, seen
    total = sum(seen.values())
    assert total > 0 and min(seen.values()) > 0.25 * total, seen


def test_the_gil_is_released_while_the_jobs_run():
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    try:
        t0 = time.perf_counter()
        omr.simulate_many([("paper-fig4", "rbf", 1)], workers=1, duration=3.0, sample_rate=0.0)
        t1 = time.perf_counter()
    finally:
        stop.set()
        t.join()
    during = [x for x in ticks if t0 < x < t1]
    assert len(during) > 0.2 * (t1 - t0) / 0.001, (len(during), t1 - t0)


@pytest.mark.parametrize("bad, exc, name", [
    (("nope",), ValueError, "jobs[1].scenario: unknown scenario"),
    ((5,), TypeError, "jobs[1].scenario: "),
    (("paper-fig4", "nope"), ValueError, "jobs[1].controller: "),
    (("paper-fig4", 3.0), TypeError, "jobs[1].controller: "),
    (("paper-fig4", "rbf", -1), ValueError, "jobs[1].seed: "),
    (("paper-fig4", "rbf", 1.5), TypeError, "jobs[1].seed: "),
    (("paper-fig4", "rbf", 1, ["kd"]), ValueError, "jobs[1].overrides[0]: "),
    (("paper-fig4", "rbf", 1, ["duration=1", 7]), TypeError, "jobs[1].overrides[1]: "),
    (("paper-fig4", "rbf", 1, ["controller.nope=1"]), ValueError, "jobs[1].overrides: "),
    (("paper-fig4", "rbf", 1, ["duration=-1"]), ValueError, "jobs[1].overrides: "),
    (("paper-fig4", "rbf", 1, {"bad key": 1}), ValueError, "jobs[1].overrides[\"bad key\"]: "),
    (("paper-fig4", "rbf", 1, {"duration=1": 1}), ValueError, "jobs[1].overrides[\"duration=1\"]: "),
    (("paper-fig4", "rbf", 1, {"duration": 1j}), TypeError, "jobs[1].overrides[\"duration\"]"),
    (("paper-fig4", "rbf", 1, "duration=1"), TypeError, "jobs[1].overrides: "),
    (("paper-fig4", "rbf", 1, None, "extra"), ValueError, "jobs[1]: expected 1 to 4 entries"),
    ((), ValueError, "jobs[1]: expected 1 to 4 entries"),
    ("paper-fig4", TypeError, "jobs[1]: expected a tuple"),
    ({"controller": "pd"}, ValueError, "jobs[1].scenario: missing"),
    ({"scenario": "paper-fig4", "colour": 1}, ValueError, "jobs[1].colour: unknown field"),
    ({"scenario": {"name": "x", "robot": "walker", "duration": -1.0,
                   "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}},
     ValueError, "jobs[1].scenario.duration: "),
    (("name = 'x'\nduration = [",), ValueError, "jobs[1].scenario: "),
])
def test_a_bad_job_is_refused_naming_it_before_anything_runs(bad, exc, name):
    ctrl = omr.Controller(neurons=25)
    ctrl.step((0, 0, 0), (0, 0, 0), (0.1, 0, 0), (0, 0, 0), (0, 0, 0), 0.001)
    before = ctrl.to_bytes()
    jobs = [("paper-fig4", ctrl, 1), bad, ("paper-fig4",)]
    with pytest.raises(exc) as e:
        omr.simulate_many(jobs, duration=0.5)
    assert str(e.value).startswith(name), str(e.value)
    assert ctrl.to_bytes() == before  # job 0 never ran (a run resets it first)


def test_bad_arguments_are_refused_naming_them():
    for kw, exc, name in [(dict(workers=0), ValueError, "workers: "), (dict(workers="2"), TypeError, "workers: "),
                          (dict(workers=1.0), TypeError, "workers: "), (dict(duration=0.0), ValueError, "duration: "),
                          (dict(sample_rate=-1.0), ValueError, "sample_rate: ")]:
        with pytest.raises(exc) as e:
            omr.simulate_many([("paper-fig4",)], **kw)
        assert str(e.value).startswith(name), str(e.value)
    for jobs in ("paper-fig4", 5, {"scenario": "paper-fig4"}):
        with pytest.raises(TypeError, match=r"^jobs: "):
            omr.simulate_many(jobs)
    ctrl = omr.Controller(neurons=25)
    with pytest.raises(ValueError, match=r"^jobs\[2\]\.controller: the same omr.Controller as jobs\[0\]"):
        omr.simulate_many([("paper-fig4", ctrl), ("paper-fig4",), ("circle", ctrl)])


def test_a_job_failing_while_running_is_raised_after_the_others_finished():
    """Gains so high that the wrench exceeds what the plant accepts: the plant refuses the
    step mid-run. The job is valid up front, so the others run; they run to their end (the
    controller of job 0 holds what simulate's twin learned over the whole run), then the
    first failure is raised naming its index and the other failed job."""
    hot = dict(kd=(1e9, 1e9, 1e9), lam=(1e9, 1e9, 1e9), pd=None)
    # simulate's own refusal: a ValueError naming the scenario ("scenario: wrench[0] = ...").
    with pytest.raises((omr.OmrError, ValueError)) as alone:
        omr.simulate("paper-fig4", omr.Controller(neurons=25, **hot), 1, duration=SHORT)
    ctrl = omr.Controller(neurons=25)
    twin = copy.copy(ctrl)
    jobs = [("paper-fig4", ctrl, 1), ("paper-fig4", omr.Controller(neurons=25, **hot), 1),
            ("paper-fig4",), ("paper-fig4", omr.Controller(neurons=25, **hot), 2)]
    with pytest.raises(type(alone.value)) as e:
        omr.simulate_many(jobs, duration=SHORT)
    msg = str(e.value)
    assert msg.startswith("jobs[1]"), msg
    assert str(alone.value).split(": ", 1)[1] in msg, (msg, str(alone.value))
    assert "also failed: jobs[3]" in msg, msg
    omr.simulate("paper-fig4", twin, 1, duration=SHORT)
    assert ctrl.to_bytes() == twin.to_bytes()


def test_ctrl_c_stops_every_job():
    long = {"name": "long", "robot": "walker", "duration": 1e5,
            "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}
    ctrl = omr.Controller(neurons=25)
    jobs = [(long, "pd", s) for s in range(3)] + [(long, ctrl)]
    took = interrupted_after(0.3, lambda: omr.simulate_many(jobs, workers=2, sample_rate=0.0))
    assert took < 1.0, took
    # The controller is free again.
    ctrl.step((0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.001)
    # And a call from another thread (no signals there) runs to its end.
    out = []
    t = threading.Thread(target=lambda: out.extend(omr.simulate_many([("paper-fig4",)], duration=0.2)))
    t.start()
    t.join()
    assert len(out) == 1


def test_a_controller_in_a_job_is_busy_while_the_jobs_run():
    ctrl = omr.Controller(neurons=25)
    t = threading.Thread(target=lambda: omr.simulate_many([("paper-fig4", ctrl, 1)], sample_rate=0.0))
    t.start()
    busy = False
    while t.is_alive() and not busy:
        try:
            ctrl.weights
        except omr.BusyError:
            busy = True
    t.join()
    assert busy
    ctrl.weights  # free again
