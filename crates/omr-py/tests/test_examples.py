"""The examples run headless (matplotlib's Agg backend) as a user runs them, with short
durations, and a process-pool sweep gives exactly the numbers of the same sweep run
serially."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name, *args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_paper_fig4_draws_the_figures(tmp_path):
    out = run_example("paper_fig4.py", "--duration", "5", "--out", str(tmp_path / "fig"), cwd=tmp_path)
    assert "paper-fig4 with rbf" in out
    for png in ("fig4_tracking.png", "fig4_adaptation.png"):
        data = (tmp_path / "fig" / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_custom_loop_runs_and_tracks(tmp_path):
    out = run_example("custom_loop.py", "--duration", "2", cwd=tmp_path)
    assert "position error" in out


def test_sweep_runs(tmp_path):
    out = run_example("sweep.py", "--duration", "0.5", "--seeds", "1", "2", "--scales", "1", "2",
                      "--workers", "2", cwd=tmp_path)
    assert "Kd x 1" in out and "Kd x 2" in out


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
