"""Pickling a Simulator whose plant has a wheel fault with a report still due
(`detected_after`) and one already reported: the restored simulator continues bit for bit,
the report falling due at the same step; without the report the run is another one."""

import pickle

import numpy as np

import omr
from test_pickle_sim import trace  # the same wrench schedule and observables

FAULT = """
name = "reported-fault"
duration = 2.0
robot = "walker"
[reference]
type = "circle"
radius = 0.5
period = 8.0
[sensors]
pose_noise = [1e-3, 1e-3, 1e-3]
encoder_counts = 2048
[[disturbances]]
kind = { type = "random-bounded", bound = [5.0, 5.0, 1.0], hold = 0.02 }
[[events]]
at = 0.2
action = { type = "wheel-fault", wheel = 1, fault = "zero-torque"DETECTED }
"""


def simulator(detected_after):
    extra = "" if detected_after is None else f", detected_after = {detected_after}"
    return omr.Scenario(FAULT.replace("DETECTED", extra)).simulator(seed=3)


def test_a_pending_report_survives_pickling():
    a = simulator(0.1)  # fault at 0.2 s, reported at 0.3 s
    trace(a, 0, 250)  # the fault has happened, the report is still due
    b = pickle.loads(pickle.dumps(a))
    ta, tb = trace(a, 250, 400), trace(b, 250, 400)
    assert np.array_equal(ta, tb)
    # The report changes the run from its step on: the same fault never reported runs the
    # same until 0.3 s and differently after, so the restored simulator did keep the report.
    never = simulator(None)
    tn = trace(never, 0, 650)[250:]
    report = 300 - 250  # index in the continued trace of the step at t = 0.3 s
    assert np.array_equal(ta[:report - 1], tn[:report - 1])
    assert not np.array_equal(ta[report + 1:], tn[report + 1:])


def test_a_reported_fault_survives_pickling():
    a = simulator(0.05)
    trace(a, 0, 400)  # fault at 0.2 s, reported at 0.25 s
    b = pickle.loads(pickle.dumps(a))
    assert np.array_equal(trace(a, 400, 300), trace(b, 400, 300))
