"""The benchmark helpers ship in no default build: they live in src/bench.rs, compiled only
with the `bench` cargo feature that benchmarks/step_overhead.py's build enables
(`maturin develop --release --features bench`), and the stubs do not list them.

Run against a build with the feature, set OMR_BENCH_BUILD=1: then every helper must be
there instead (the feature is all or nothing)."""

import os
import pathlib
import re

import omr

BENCH_FUNCTIONS = ["_bench_step", "_bench_step_each", "_bench_timer", "_bench_run"]
BENCH_METHODS = ["_noop", "_noop_sig", "_step_pyo3", "_noop_fast", "_read_fast", "_read_dt_fast", "_timed_step"]
BENCH_BUILD = os.environ.get("OMR_BENCH_BUILD") == "1"

SRC = pathlib.Path(__file__).resolve().parent.parent / "src"
STUB = pathlib.Path(__file__).resolve().parent.parent / "python" / "omr" / "_omr.pyi"


def present():
    return [f for f in BENCH_FUNCTIONS if hasattr(omr._omr, f)] + [
        m for m in BENCH_METHODS if hasattr(omr.Controller, m)
    ]


def test_the_build_has_the_benchmark_helpers_only_with_the_feature():
    if BENCH_BUILD:
        assert present() == BENCH_FUNCTIONS + BENCH_METHODS
    else:
        assert present() == [], "a default build must not carry the benchmark helpers"


def test_the_names_checked_are_the_ones_bench_rs_defines():
    """The lists above are not stale: each name is defined in src/bench.rs, and no other
    source file defines one (an independent read of the sources, not of the build)."""
    bench = (SRC / "bench.rs").read_text()
    for name in BENCH_FUNCTIONS + BENCH_METHODS:
        assert re.search(r'fn ' + name + r'\b|"' + name + '"', bench), name
    defined_in_bench = set(re.findall(r'fn (_bench_\w+|_noop\w*|_step_pyo3)\b', bench))
    defined_in_bench |= set(re.findall(r'"(_\w+_fast|_timed_step)"', bench))
    assert defined_in_bench == set(BENCH_FUNCTIONS + BENCH_METHODS)
    for path in sorted(SRC.rglob("*.rs")):
        if path.name in ("bench.rs",):
            continue
        text = path.read_text()
        for name in BENCH_FUNCTIONS + BENCH_METHODS:
            assert not re.search(r'fn ' + name + r'\b|"' + name + '"', text), f"{path.name}: {name}"


def test_the_stubs_list_none_of_them():
    stub = STUB.read_text()
    all_names = re.search(r"__all__ = \[(.*?)\]", stub, re.S).group(1)
    for name in BENCH_FUNCTIONS + BENCH_METHODS:
        assert f'"{name}"' not in all_names, name
        assert not re.search(r"def " + name + r"\b", stub), name
