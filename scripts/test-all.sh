#!/usr/bin/env bash
# Every check of the omr workspace, in the order a reviewer cares about.
# Usage: bash scripts/test-all.sh   (from anywhere; stops at the first failure)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

section() { printf '\n==== %s ====\n' "$*"; }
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
run cargo clippy --manifest-path tests/firmware/Cargo.toml --release --target-dir target/firmware -- -D warnings
# The cargo-fuzz crate (its own workspace) type-checks and lints on stable; fuzzing itself
# needs nightly and cargo-fuzz and is not part of CI (see fuzz/README.md).
run cargo clippy --manifest-path fuzz/Cargo.toml --all-targets --target-dir target/fuzz-check -- -D warnings

section "tests (unit, integration, doc tests, the counting-allocator test and the firmware link check)"
run cargo test --workspace

section "omr-core builds without std and with std"
run cargo build -p omr-core --no-default-features
run cargo build -p omr-core --features std

section "docs (rustdoc, warnings denied)"
run env RUSTDOCFLAGS="-D warnings" cargo doc -p omr-core --no-deps
run env RUSTDOCFLAGS="-D warnings" cargo doc -p omr-sim --no-deps

section "all checks passed"
