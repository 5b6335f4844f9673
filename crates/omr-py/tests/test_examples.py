"""The examples run headless (matplotlib's Agg backend) as a user runs them, with short
durations; what they print is checked against the same quantities recomputed here in NumPy
from the library's own arrays, and against what the control should do (errors shrink, a
higher gain tracks tighter); a process-pool sweep gives exactly the numbers of the same
sweep run serially."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import omr

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name, *args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


def numbers(pattern, text):
    m = re.search(pattern, text)
    assert m, f"no {pattern!r} in:\n{text}"
    return [float(g) for g in m.groups()]


def test_paper_fig4_prints_the_runs_numbers_and_draws_the_figures(tmp_path):
    out = run_example("paper_fig4.py", "--duration", "12", "--out", str(tmp_path / "fig"), cwd=tmp_path)
    assert "paper-fig4 with rbf" in out
    rms, mx = numbers(r"position RMS after the transient: ([\d.]+) mm, max ([\d.]+) mm", out)
    # The same run, every physics step recorded: the position error after the transient
    # (the first tenth of a shortened run, 1.2 s here), recomputed here from the poses.
    run = omr.simulate("paper-fig4", controller="rbf", seed=1, duration=12.0, sample_rate=1000.0)
    assert run.metrics["transient"] == pytest.approx(1.2)
    after = run.t >= run.metrics["transient"]
    e = np.hypot(*(run.q_d - run.q)[after, :2].T) * 1000
    assert after.sum() >= 10_799
    assert rms == pytest.approx(np.sqrt(np.mean(e**2)), abs=0.0015)
    assert mx == pytest.approx(e.max(), abs=0.0015)
    for png in ("fig4_tracking.png", "fig4_adaptation.png"):
        data = (tmp_path / "fig" / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_custom_loop_converges_from_its_offset(tmp_path):
    out = run_example("custom_loop.py", "--duration", "2", cwd=tmp_path)
    first, second = numbers(r"first half RMS ([\d.]+) mm, second half RMS ([\d.]+) mm", out)
    # It starts 28 mm off a circle whose reference sets off at full speed from rest: the
    # error peaks in the first second and shrinks in the next (a diverging or mis-signed
    # loop grows instead).
    assert 0 < second < 0.8 * first, (first, second)


def test_sweep_runs_and_a_higher_gain_tracks_tighter(tmp_path):
    out = run_example("sweep.py", "--duration", "0.5", "--seeds", "1", "2", "--scales", "1", "2",
                      "--workers", "2", cwd=tmp_path)
    (e1,) = numbers(r"Kd x 1\s+([\d.]+) mm", out)
    (e2,) = numbers(r"Kd x 2\s+([\d.]+) mm", out)
    assert e2 < e1, (e1, e2)


@pytest.fixture
def sweep_module(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    import sweep

    return sweep


def test_process_pool_sweep_equals_the_serial_one(sweep_module):
    kw = dict(scenario="paper-fig4", scales=(0.5, 2.0), seeds=(1, 2), duration=0.5)
    parallel = sweep_module.sweep(workers=2, **kw)
    serial = sweep_module.sweep(serial=True, **kw)
    assert parallel.keys() == serial.keys() and len(parallel) == 4
    assert parallel == serial  # bit-identical floats
    assert parallel[(0.5, 1)] != parallel[(2.0, 1)]  # the gain matters
