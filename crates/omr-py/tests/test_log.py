"""simulate(log=path): omr-sim's MCAP log of the run, read back with the `mcap` package.

The log is the same run as the returned Run (the logger only watches the runner): its
/controller/state messages, one per log tick at 100 Hz like the series' default sample
rate, carry the values of the Run arrays to the 9 significant digits omr-sim writes.
"""

import json
import os
import stat
import sys

import numpy as np
import pytest

import omr

import mcap.reader as mcap_reader  # noqa: E402  (a test dependency: pyproject `test` extra)

# omr-sim writes every number to 9 significant digits (logging::DIGITS): 5e-9 relative.
REL = 5e-9
TOPICS = {
    "/tf", "/robot/pose", "/reference/pose", "/robot/path", "/reference/path", "/scene",
    "/controller/state", "/wheels", "/disturbance", "/log",
}


def read(path):
    """(channels by topic, {topic: [decoded message]}, metadata dict) of an MCAP file."""
    with open(path, "rb") as f:
        r = mcap_reader.make_reader(f)
        summary = r.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        msgs = {}
        for _schema, channel, message in r.iter_messages(log_time_order=True):
            msgs.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
        meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}
    return channels, msgs, meta


def close(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.allclose(a, b, rtol=REL, atol=1e-300)


def check_state_matches_run(run, states):
    assert len(states) == len(run.t), "one /controller/state message per sample"
    t_ns = np.array([lt for lt, _ in states])
    assert np.array_equal(t_ns, np.round(run.t * 1e9).astype(np.int64))
    get = lambda key: np.array([m[key] for _, m in states])  # noqa: E731
    assert np.array_equal(get("t"), run.t)  # times are written exactly
    for key, arr in (("q", run.q), ("q_d", run.q_d), ("tau", run.tau), ("w_norm", run.w_norm),
                     ("s_norm", run.s_norm)):
        assert close(get(key), arr), key


def test_log_of_a_named_controller(tmp_path):
    path = tmp_path / "fig4.mcap"
    run = omr.simulate("paper-fig4", controller="rbf", seed=3, duration=2.0, log=path)
    channels, msgs, meta = read(path)
    assert set(channels) == TOPICS
    assert channels["/controller/state"].message_encoding == "json"
    check_state_matches_run(run, msgs["/controller/state"])
    for topic in ("/tf",):
        assert len(msgs[topic]) == 2 * len(run.t)  # world -> base_link and world -> reference
    for topic in ("/robot/pose", "/reference/pose", "/wheels", "/disturbance"):
        assert len(msgs[topic]) == len(run.t), topic
    d = np.array([m["wrench"] for _, m in msgs["/disturbance"]])
    assert close(d, run.disturbance)
    m = meta["omr-sim"]
    assert m["scenario"] == "paper-fig4" and m["controller"] == "rbf" and m["seed"] == "3"
    logs = [x["message"] for _, x in msgs["/log"]]
    assert logs[0].startswith("run started") and logs[-1].startswith("run finished")
    # Nothing but the log itself is left in the directory (no temporary file).
    assert os.listdir(tmp_path) == ["fig4.mcap"]
    # Logging does not change the run.
    plain = omr.simulate("paper-fig4", controller="rbf", seed=3, duration=2.0)
    assert np.array_equal(plain.q, run.q) and plain.metrics == run.metrics


@pytest.mark.parametrize("dtype,neurons,dormancy", [("float64", 50, True), ("float32", 25, False)])
def test_log_of_a_python_controller(tmp_path, dtype, neurons, dormancy):
    kw = {} if dormancy else {"dormancy": None}
    ctrl = omr.Controller(neurons=neurons, dtype=dtype, seed=4, **kw)
    path = str(tmp_path / "own.mcap")
    run = omr.simulate("paper-fig4", controller=ctrl, seed=1, duration=1.5, log=path, sample_rate=100.0)
    channels, msgs, meta = read(path)
    assert set(channels) == TOPICS
    assert meta["omr-sim"]["controller"] == "python"
    states = msgs["/controller/state"]
    check_state_matches_run(run, states)
    awake = [m["awake"] for _, m in states]
    assert max(awake) <= neurons and awake[-1] == ctrl.awake
    # The same controller, rebuilt and run without a log, gives the same run.
    again = omr.Controller(neurons=neurons, dtype=dtype, seed=4, **kw)
    plain = omr.simulate("paper-fig4", controller=again, seed=1, duration=1.5)
    assert np.array_equal(plain.tau, run.tau)
    assert np.array_equal(again.weights, ctrl.weights)


def test_log_of_a_fitted_prior(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (200, 12))
    tau = np.stack([X[:, 0] * 2.0, X[:, 1] - X[:, 2], np.sin(X[:, 3])], axis=1)
    net = omr.fit(X, tau, neurons=25, max_epochs=5)
    ctrl = omr.Controller.from_network(net, pd=None, dormancy=None)
    path = tmp_path / "prior.mcap"
    run = omr.simulate("paper-fig4", controller=ctrl, duration=0.5, log=path)
    _, msgs, _ = read(path)
    check_state_matches_run(run, msgs["/controller/state"])
    # The first sample is before the first step (zero command); from the first step on the
    # network starts from the fitted weights.
    w = [m["w_norm"] for _, m in msgs["/controller/state"]]
    assert w[0] == 0.0 and w[1] > 0.0
    assert w[1] == pytest.approx(np.linalg.norm(net.weights), rel=0.05)


def test_missing_directory_raises_naming_the_path(tmp_path):
    path = tmp_path / "no-such-dir" / "run.mcap"
    with pytest.raises(OSError, match="no-such-dir"):
        omr.simulate("paper-fig4", controller="pd", duration=0.05, log=path)
    assert not (tmp_path / "no-such-dir").exists()


def test_directory_as_path_is_refused(tmp_path):
    with pytest.raises(OSError, match="directory"):
        omr.simulate("paper-fig4", controller="pd", duration=0.05, log=tmp_path)
    assert os.listdir(tmp_path) == []


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_directory_raises(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        with pytest.raises(OSError, match="ro"):
            omr.simulate("paper-fig4", controller="pd", duration=0.05, log=d / "run.mcap")
        assert os.listdir(d) == []
    finally:
        d.chmod(stat.S_IRWXU)


def test_path_below_a_file_raises(tmp_path):
    f = tmp_path / "plain-file"
    f.write_bytes(b"x")
    with pytest.raises(OSError, match="plain-file"):
        omr.simulate("paper-fig4", controller="pd", duration=0.05, log=f / "run.mcap")
    assert os.listdir(tmp_path) == ["plain-file"] and f.read_bytes() == b"x"


def test_failed_run_leaves_an_existing_file_alone(tmp_path):
    path = tmp_path / "keep.mcap"
    path.write_bytes(b"previous contents")
    with pytest.raises(ValueError, match="^controller"):
        omr.simulate("paper-fig4", controller="no-such-controller", duration=0.05, log=path)
    with pytest.raises(ValueError, match="duration"):
        omr.simulate("paper-fig4", controller="pd", duration=-1.0, log=path)
    assert path.read_bytes() == b"previous contents"
    assert os.listdir(tmp_path) == ["keep.mcap"]


def test_log_of_wrong_type_is_a_type_error(tmp_path):
    with pytest.raises(TypeError, match="^log"):
        omr.simulate("paper-fig4", controller="pd", duration=0.05, log=42)
    assert os.listdir(tmp_path) == []
