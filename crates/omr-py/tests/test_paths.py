"""Issue 13, items 1, 2 and 11 from Python: a scenario `name` that is not a plain file name
is refused by omr.Scenario (the same parser as the CLI), simulate(log=) writes through a
symbolic link and refuses a FIFO or a directory with OSError naming `log`, and a log cut
short opens with the `mcap` package's indexed reader once `omr-sim recover` rewrote it."""

import os
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import omr

BAD_NAMES = [
    "../x", "..", ".", "a/b", "/tmp/abs", "a\x00b", "n" * 65, "a\u2215b",
    "\u2024\u2024", "\uff0e\uff0e", ".hidden", "", "a b",
]


def toml_with_name(name):
    lines = omr.Scenario("circle").to_toml().splitlines()
    assert lines[0] == 'name = "circle"', lines[0]
    escaped = name.replace("\\", "\\\\").replace('"', '\\"').replace("\x00", "\\u0000")
    return f'name = "{escaped}"\n' + "\n".join(lines[1:]) + "\n"


@pytest.mark.parametrize("name", BAD_NAMES)
def test_scenario_refuses_a_name_that_is_not_a_plain_file_name(name):
    with pytest.raises(ValueError, match=r"`name`.*A-Z a-z 0-9 \. _ -"):
        omr.Scenario(toml_with_name(name))


def test_scenario_accepts_plain_names():
    for name in ["run-1", "a.b_c", "Z" * 64]:
        assert omr.Scenario(toml_with_name(name)).name == name


def test_scenario_refuses_an_array_too_long_naming_the_field():
    text = toml_with_name("t")
    kd = 'kd = [200, 200, 100, 1, "junk"]'
    assert "kd =" not in text
    if "\n[controller]\n" in text:
        text = text.replace("\n[controller]\n", f"\n[controller]\n{kd}\n")
    else:
        text += f"\n[controller]\n{kd}\n"
    with pytest.raises(ValueError, match=r"controller\.kd.*expected exactly 3"):
        omr.Scenario(text)


@pytest.mark.skipif(sys.platform == "win32", reason="symlinks and FIFOs")
def test_log_through_a_symlink_writes_the_target_and_keeps_the_link(tmp_path):
    target = tmp_path / "real.mcap"
    link = tmp_path / "run.mcap"
    os.symlink(target, link)
    omr.simulate("circle", controller="pd", duration=0.1, log=link)
    assert link.is_symlink() and target.is_file() and target.stat().st_size > 100
    assert sorted(os.listdir(tmp_path)) == ["real.mcap", "run.mcap"]


@pytest.mark.skipif(sys.platform == "win32", reason="FIFOs")
def test_log_to_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(OSError, match=r"^log: .*a FIFO"):
        omr.simulate("circle", controller="pd", duration=0.1, log=fifo)
    assert time.monotonic() - t0 < 30
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert os.listdir(tmp_path) == ["pipe.mcap"]


def test_log_to_a_directory_is_refused(tmp_path):
    with pytest.raises(OSError, match=r"^log: .*a directory"):
        omr.simulate("circle", controller="pd", duration=0.1, log=tmp_path)
    assert os.listdir(tmp_path) == []


def test_log_replaces_a_regular_file_whole(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"old")
    omr.simulate("circle", controller="pd", duration=0.1, log=path)
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert os.listdir(tmp_path) == ["run.mcap"]


def omr_sim_binary():
    env = os.environ.get("OMR_SIM_BIN")
    if env:
        return env
    # The newest build of the workspace's binary (a stale release build must not win over
    # the debug one the test suite just built), else one on PATH.
    root = Path(__file__).resolve().parents[3]
    built = [p for p in (root / "target" / sub / "omr-sim" for sub in ["release", "debug"]) if p.is_file()]
    if built:
        return str(max(built, key=lambda p: p.stat().st_mtime))
    return shutil.which("omr-sim")


def test_a_cut_log_recovered_opens_with_the_indexed_reader(tmp_path):
    mcap_reader = pytest.importorskip("mcap.reader")
    exe = omr_sim_binary()
    if exe is None:
        pytest.skip("no omr-sim binary (set OMR_SIM_BIN or cargo build -p omr-lab)")
    path = tmp_path / "run.mcap"
    omr.simulate("paper-fig4", controller="pd", duration=4.5, log=path)

    def states(p):
        with open(p, "rb") as f:
            r = mcap_reader.make_reader(f)
            return [m.log_time for _, c, m in r.iter_messages() if c.topic == "/controller/state"]

    whole = states(path)
    assert len(whole) == 451
    data = path.read_bytes()
    for frac in [0.4, 0.7, 0.95]:
        cut = tmp_path / f"cut-{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        # The indexed reader finds nothing (or fails) on the cut file.
        try:
            before = states(cut)
        except Exception:
            before = []
        assert before == []
        fixed = tmp_path / f"fixed-{frac}.mcap"
        subprocess.run([exe, "recover", str(cut), str(fixed)], check=True, capture_output=True)
        got = states(fixed)
        # A prefix of the uncut log's samples, without a gap, at least up to the last whole
        # second before the cut (the log is flushed every simulated second).
        assert got == whole[: len(got)]
        assert len(got) > 0
