"""A busy object answers with omr.BusyError (a RuntimeError), never a PanicException.

What broke: `pickle.dumps(ctrl)` while `simulate(controller=ctrl)` ran in another thread,
or from an argument's `__float__` during `ctrl.step`, panicked in a `borrow()` and pyo3
raised `PanicException` (a BaseException that `except Exception` does not catch); other
methods said "Already mutably borrowed". Now every method and property of `Controller` and
`Simulator` borrows through one place that raises `BusyError` naming the class and what to
do, and methods convert their arguments before borrowing, so callbacks may use the object.
"""

import copy
import pickle
import threading
import time

import numpy as np
import pytest

import omr

GOOD = dict(q=(0.0, 0.0, 0.1), v=(0.1, 0.0, 0.0), q_d=(0.2, 0.1, 0.0), dq_d=(0.1, 0.0, 0.0),
            ddq_d=(0.0, 0.0, 0.0), dt=0.001)
Z3 = np.zeros(3)


def is_panic(e):
    return type(e).__name__ == "PanicException"


def public(cls):
    return {n for n in dir(cls) if not n.startswith("_")} | {"__reduce__", "__copy__", "__deepcopy__", "__repr__"}


# Every public method and property of Controller, as a call on `c`.
CONTROLLER_CALLS = {
    "step": lambda c: c.step(**GOOD),
    "diagnostics": lambda c: c.diagnostics,
    "config": lambda c: c.config,
    "centers": lambda c: c.centers,
    "widths": lambda c: c.widths,
    "weights": lambda c: c.weights,
    "set centers": lambda c: setattr(c, "centers", np.zeros((c_neurons, 12))),
    "set widths": lambda c: setattr(c, "widths", np.ones(c_neurons)),
    "set weights": lambda c: setattr(c, "weights", np.zeros((c_neurons, 3))),
    "neurons": lambda c: c.neurons,
    "dtype": lambda c: c.dtype,
    "awake": lambda c: c.awake,
    "elapsed": lambda c: c.elapsed,
    "reset": lambda c: c.reset(),
    "to_bytes": lambda c: c.to_bytes(),
    "from_bytes": lambda c: type(c).from_bytes(c.to_bytes()),
    "from_network": None,  # a classmethod: makes a new controller, never uses `c`
    "__reduce__": lambda c: pickle.dumps(c),
    "__copy__": lambda c: copy.copy(c),
    "__deepcopy__": lambda c: copy.deepcopy(c),
    "__repr__": lambda c: repr(c),
    "simulate": lambda c: omr.simulate("paper-fig4", controller=c, duration=0.01),
}
if hasattr(omr._omr, "_bench_step"):  # a build with the `bench` feature (src/bench.rs)
    CONTROLLER_CALLS["_bench_step"] = lambda c: omr._omr._bench_step(c, Z3, Z3, Z3, Z3, Z3, 0.001, 1)
c_neurons = 25


def test_the_call_table_covers_every_public_controller_member():
    names = {n.split(" ")[-1] for n in CONTROLLER_CALLS}
    missing = public(omr.Controller) - names
    assert not missing, f"add these to CONTROLLER_CALLS: {missing}"


def running_simulate(ctrl, duration=120.0):
    """Starts simulate(controller=ctrl) in a thread and returns it once ctrl is held."""
    t = threading.Thread(target=lambda: omr.simulate("paper-fig4", controller=ctrl, duration=duration,
                                                      sample_rate=0.0))
    t.start()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            ctrl.elapsed
        except omr.BusyError:
            return t
        time.sleep(0.001)
    t.join()
    raise AssertionError("simulate never held the controller")


def test_every_controller_member_is_busy_while_simulate_runs_in_another_thread():
    ctrl = omr.Controller(neurons=c_neurons)
    t = running_simulate(ctrl)
    try:
        for name, call in CONTROLLER_CALLS.items():
            if call is None:
                continue
            if name == "__repr__":
                assert call(ctrl) == "<omr.Controller, in use by another call>"
                continue
            try:
                call(ctrl)
            except omr.BusyError as e:
                assert isinstance(e, RuntimeError)
                assert str(e).startswith("omr.Controller is in use by another call"), str(e)
                assert "wait for that call to return" in str(e)
            except BaseException as e:  # noqa: BLE001
                pytest.fail(f"{name}: {type(e).__name__}: {e}")
            else:
                pytest.fail(f"{name}: accepted while simulate held the controller")
        assert t.is_alive(), "simulate ended during the sweep: make the run longer"
    finally:
        t.join()
    # Nothing the refused calls did reached the controller: the run's result is the same
    # as an undisturbed run's (bit for bit).
    quiet = omr.Controller(neurons=c_neurons)
    omr.simulate("paper-fig4", controller=quiet, duration=120.0, sample_rate=0.0)
    assert ctrl.to_bytes() == quiet.to_bytes()


class Reenter:
    """An array-like (and a float) whose conversion calls `fn` first: the callback runs
    while the outer call is under way, on the same object."""

    def __init__(self, value, fn):
        self.value, self.fn, self.outcome = value, fn, None

    def _run(self):
        try:
            self.fn()
            self.outcome = "ok"
        except omr.BusyError:
            self.outcome = "busy"
        except BaseException as e:  # noqa: BLE001
            self.outcome = e

    def __array__(self, dtype=None, copy=None):
        self._run()
        return np.asarray(self.value, dtype=dtype)

    def __float__(self):
        self._run()
        return float(self.value)


@pytest.mark.parametrize("name", [n for n, f in CONTROLLER_CALLS.items() if f is not None])
@pytest.mark.parametrize("via", ["q", "dt", "weights", "reset-sim"])
def test_every_controller_member_called_from_a_callback_of_a_call(name, via):
    ctrl = omr.Controller(neurons=c_neurons)
    ctrl.step(**GOOD)
    cb = Reenter((0.0, 0.0, 0.1) if via == "q" else 0.001, lambda: CONTROLLER_CALLS[name](ctrl))
    try:
        if via == "q":
            ctrl.step(**dict(GOOD, q=cb))
        elif via == "dt":
            ctrl.step(**dict(GOOD, dt=cb))
        elif via == "weights":
            cb.value = np.zeros((c_neurons, 3))
            ctrl.weights = cb
        else:  # a callback of a Simulator call using the controller
            sim = omr.Simulator(omr.Robot.preset("walker"))
            cb.value = (0.0, 0.0, 0.0)
            sim.reset(q=cb)
    except BaseException as e:  # noqa: BLE001
        assert not is_panic(e), f"{name} via {via}: PanicException {e}"
        raise
    # Arguments are converted before the object is borrowed: the callback could use it.
    assert cb.outcome == "ok", (name, via, cb.outcome)


def test_a_step_inside_a_callback_of_a_step_is_two_steps():
    a = omr.Controller(neurons=25)
    b = copy.copy(a)
    cb = Reenter((0.0, 0.0, 0.1), lambda: a.step(**GOOD))
    tau = a.step(**dict(GOOD, q=cb))
    b.step(**GOOD)
    assert np.array_equal(tau, b.step(**GOOD)) and a.to_bytes() == b.to_bytes()


SIM_CALLS = {
    "step": lambda s: s.step((1.0, 0.0, 0.0)),
    "reset": lambda s: s.reset(),
    "q": lambda s: s.q,
    "v": lambda s: s.v,
    "t": lambda s: s.t,
    "dt": lambda s: s.dt,
    "measurement": lambda s: s.measurement,
    "kinetic_energy": lambda s: s.kinetic_energy,
    "to_bytes": lambda s: s.to_bytes(),
    "from_bytes": lambda s: type(s).from_bytes(s.to_bytes()),
    "__reduce__": lambda s: pickle.dumps(s),
    "__copy__": lambda s: copy.copy(s),
    "__deepcopy__": lambda s: copy.deepcopy(s),
    "__repr__": lambda s: repr(s),
}


def test_the_call_table_covers_every_public_simulator_member():
    assert not public(omr.Simulator) - set(SIM_CALLS)


@pytest.mark.parametrize("name", list(SIM_CALLS))
@pytest.mark.parametrize("via", ["step", "reset"])
def test_every_simulator_member_called_from_a_callback_of_a_call(name, via):
    sim = omr.Simulator(omr.Robot.preset("walker"))
    cb = Reenter((2.0, 0.0, 0.0) if via == "step" else (0.0, 0.0, 0.0), lambda: SIM_CALLS[name](sim))
    try:
        sim.step(cb) if via == "step" else sim.reset(v=cb)
    except BaseException as e:  # noqa: BLE001
        assert not is_panic(e), f"{name} via {via}: PanicException {e}"
        raise
    assert cb.outcome == "ok", (name, via, cb.outcome)


def test_a_simulator_step_inside_a_callback_of_a_step_is_two_steps():
    a = omr.Simulator(omr.Robot.preset("walker"))
    b = copy.copy(a)
    a.step(Reenter((3.0, 1.0, 0.0), lambda: a.step((1.0, 0.0, 0.5))))
    b.step((1.0, 0.0, 0.5))
    b.step((3.0, 1.0, 0.0))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v) and a.t == b.t


def test_fit_and_simulate_arguments_may_call_back_into_omr():
    rng = np.random.default_rng(0)
    X, tau = rng.uniform(-1, 1, (50, 12)), rng.normal(size=(50, 3))
    inner = {}
    cb = Reenter(X, lambda: inner.setdefault("net", omr.fit(X, tau, max_epochs=2)))
    net = omr.fit(cb, tau, max_epochs=2)
    assert cb.outcome == "ok" and np.array_equal(net.weights, inner["net"].weights)
    ctrl = omr.Controller(neurons=25)
    d = Reenter(0.02, lambda: ctrl.step(**GOOD))
    run = omr.simulate("paper-fig4", controller=ctrl, duration=d)
    assert d.outcome == "ok" and run.controller == "python"
