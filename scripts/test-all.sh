#!/usr/bin/env bash
# Every check of the omr workspace, in the order a reviewer cares about.
# Usage: bash scripts/test-all.sh   (from anywhere; stops at the first failure)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# Each section's wall time is printed when the next starts, and all of them at the end, so
# that a slow stage shows (BENCHMARKS.md, "Test suite").
t0=$(date +%s)
t_section=$t0
name_section=""
times=""
section() {
    local now
    now=$(date +%s)
    if [[ -n "$name_section" ]]; then
        printf '(%s: %d s)\n' "$name_section" $((now - t_section))
        times+="$(printf '%6d s  %s' $((now - t_section)) "$name_section")"$'\n'
    fi
    t_section=$now
    name_section="$*"
    printf '\n==== %s ====\n' "$*"
}
run() {
    printf '+ %s\n' "$*"
    "$@"
}

section "format (rustfmt)"
run cargo fmt --all --check
run cargo fmt --manifest-path tests/firmware/Cargo.toml --check
run cargo fmt --manifest-path fuzz/Cargo.toml --check

section "lint (clippy, warnings denied)"
run cargo clippy --workspace --all-targets -- -D warnings
# omr-py's benchmark helpers (src/bench.rs) are compiled only with its `bench` feature. The
# same package selection as above, so that only pyo3 (the feature's one dependency change)
# and omr-py are checked again, not the whole graph (`-p omr-py` alone unifies features
# differently and rebuilds every dependency).
run cargo clippy --workspace --all-targets --features omr-py/bench -- -D warnings
run cargo clippy --manifest-path tests/firmware/Cargo.toml --release --target-dir target/firmware -- -D warnings
# The cargo-fuzz crate (its own workspace) type-checks and lints on stable; fuzzing itself
# needs nightly and cargo-fuzz and is not part of CI (see fuzz/README.md).
run cargo clippy --manifest-path fuzz/Cargo.toml --all-targets --target-dir target/fuzz-check -- -D warnings

section "tests (unit, integration, doc tests, the counting-allocator test and the firmware link check)"
# omr-py is a Python extension module (pyo3): a test binary of it would need libpython to
# link, so cargo leaves it out and pytest tests it below, through the built wheel.
mkdir -p target
# Libraries, binaries and integration tests, then the doc tests: every target but the
# examples, which no test runs (clippy --all-targets above type-checks and lints them;
# linking each in the test profile cost about a minute and a half on a fresh clone).
run cargo test --workspace --exclude omr-py --lib --bins --tests 2>&1 | tee target/test-all-cargo.log
run cargo test --workspace --exclude omr-py --doc 2>&1 | tee -a target/test-all-cargo.log
# The count of tests run (unit, integration, doc), printed so that a change that drops
# tests shows: compare it with the previous run's.
awk '/^test result:/ { p += $4; f += $6; i += $8 } END { printf "cargo tests: %d passed, %d failed, %d ignored\n", p, f, i }' target/test-all-cargo.log

section "omr-core instruction counts per input class (callgrind; each class checked to be what it names)"
# The table of BENCHMARKS.md "omr-core instruction counts"; installs valgrind if missing.
run bash scripts/instr-counts.sh

section "omr-core builds without std and with std"
run cargo build -p omr-core --no-default-features
run cargo build -p omr-core --features std

section "omr-sim is the simulator, the runner and the log: no plotting or command-line crate among its dependencies (omr-lab has them); the wheel has no command-line crate"
run bash -c '! cargo tree -p omr-sim -e normal --prefix none | grep -E "^(clap|plotters|indicatif|rayon) "'
# The wheel takes omr-lab's plots without its command line (omr-lab's `cli` feature).
run bash -c '! cargo tree -p omr-py -e normal --prefix none | grep -E "^(clap|ctrlc) "'

section "docs (rustdoc, warnings denied)"
# One invocation for the five crates: one feature resolution, so the dependencies' metadata
# that clippy checked above is reused rather than checked again per crate.
run env RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p omr-core -p omr-sim -p omr-lab -p omr-py -p omr-ffi

section "Python package omr (crates/omr-py): wheel into a venv, pytest, stubtest"
# One release build of the abi3 wheel by maturin (the build backend pip fetches), then the
# tests against the installed package, as a user would have it.
venv=target/py-venv
run python3 -m venv "$venv"
# The `[gym]` extra brings gymnasium, for tests/test_envs.py (omr.envs); `[ray]` and `[dask]`
# bring Ray Tune and Dask's distributed for tests/test_sweeps.py (the sweep examples run
# small, the worker objects through cloudpickle and Ray's object store). Installing them
# takes about 35 s on a warm pip cache, the two tests about 20 s (README, "Tests").
run "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "./crates/omr-py[gym,ray,dask]" numpy pytest mypy matplotlib mcap
(
    cd crates/omr-py
    # test_paths.py runs `omr-sim recover`: the binary the cargo tests above just built.
    run env OMR_SIM_BIN="$PWD/../../target/debug/omr-sim" ../../"$venv"/bin/python -m pytest -q -p no:cacheprovider tests
    run ../../"$venv"/bin/python -m mypy.stubtest omr._omr
)

section "all checks passed"
printf 'time per section:\n%s%6d s  total\n' "$times" $(($(date +%s) - t0))
