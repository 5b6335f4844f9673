#!/usr/bin/env bash
# Instructions per call of omr-core's step, save and load, per input class, scalar and K,
# counted by valgrind's callgrind in the scalar no_std build that firmware links
# (tests/firmware, binary omr-instr-counts: no std, so no AVX dispatch; fat LTO).
#
# Usage: bash scripts/instr-counts.sh [--no-vectorize] [OUT.md]   (from anywhere)
# Prints a markdown table (and writes it to OUT.md if given). --no-vectorize builds with
# LLVM's loop and SLP vectorizers off (`-C no-vectorize-loops -C no-vectorize-slp`, its own
# target directory): every float operation is then one scalar SSE instruction, as it is one
# FPU instruction on a Cortex-M4F, which has no float SIMD. Installs valgrind with
# apt-get when it is missing. No client requests: callgrind collects only inside the
# binary's `omr_probe` and writes one profile after each of its calls, so profile n is
# the exact instruction count of the n-th probe, which the binary names on its stdout.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

if ! command -v valgrind >/dev/null 2>&1; then
    echo "valgrind not found: installing it (apt-get)" >&2
    if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
    $sudo apt-get update -qq
    $sudo apt-get install -y -qq valgrind >/dev/null
fi

target=target/firmware
extra=()
if [ "${1:-}" = "--no-vectorize" ]; then
    target=target/firmware-novec
    extra=(-C no-vectorize-loops -C no-vectorize-slp)
    shift
fi
bin=omr-instr-counts
# The firmware build is its own: flags meant for the outer build must not leak in. The
# plain build is the one the firmware link test makes beside the check (the same command),
# so after the tests it is already built; tests/firmware/build.rs adds the link arguments.
unset_flags=(env -u RUSTFLAGS -u CARGO_ENCODED_RUSTFLAGS -u CARGO_BUILD_RUSTFLAGS -u CARGO_BUILD_TARGET -u CARGO_TARGET_DIR)
if [ ${#extra[@]} -eq 0 ]; then
    "${unset_flags[@]}" cargo build --quiet --release --manifest-path tests/firmware/Cargo.toml --bin "$bin" --target-dir "$target"
else
    "${unset_flags[@]}" cargo rustc --quiet --release --manifest-path tests/firmware/Cargo.toml --bin "$bin" --target-dir "$target" \
        -- "${extra[@]}"
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
valgrind --tool=callgrind --collect-atstart=no --toggle-collect=omr_probe --dump-after=omr_probe \
    --callgrind-out-file="$work/cg.out" "$target/release/$bin" >"$work/probes.txt" 2>"$work/valgrind.txt" || {
    cat "$work/probes.txt" "$work/valgrind.txt" >&2
    echo "omr-instr-counts failed under valgrind (a FAILED line above names the class)" >&2
    exit 1
}

python3 - "$work" "${1:-}" <<'EOF'
import glob, os, re, sys

work, out_path = sys.argv[1], sys.argv[2]
probes = [l.split() for l in open(os.path.join(work, "probes.txt")) if l.startswith("probe ")]
counts = {}
for path in glob.glob(os.path.join(work, "cg.out.*")):
    n = int(path.rsplit(".", 1)[1])
    text = open(path).read()
    if "Trigger: --dump-after=omr_probe" not in text:
        continue
    counts[n] = int(re.search(r"^totals: (\d+)", text, re.M).group(1))
if len(counts) != len(probes):
    sys.exit(f"{len(probes)} probes printed but {len(counts)} callgrind profiles written")
data = {}  # (instantiation, class) -> [Ir per call]
order_i, order_c = [], []
for n, (_, inst, cls, _awake, _faults) in enumerate(probes, start=1):
    data.setdefault((inst, cls), []).append(counts[n])
    if inst not in order_i:
        order_i.append(inst)
    if cls not in order_c:
        order_c.append(cls)

label = {
    "nominal": "nominal (eq. 35 ring, errors of cm)",
    "zero-error": "zero error",
    "large-error": "large error (robust term saturated)",
    "nan-refused": "NaN in `q` (refused)",
    "dt-clamped": "`dt` = 10 `dt_max` (clamped)",
    "projection": "weights at `w_max` (projected)",
    "dormancy-asleep": "dormancy, all asleep",
    "dormancy-awake": "dormancy, all awake",
    "every-near": "dormancy, all awake, every neuron near",
    "wake-burst": "dormancy, wake-up burst",
    "sleep-burst": "dormancy, all K fall asleep in one step",
    "save": "`save`",
    "load": "`load`",
}
lines = []
head = "| class (calls) | " + " | ".join(i.replace("-", ", ").replace("K", "K = ") for i in order_i) + " |"
lines.append(head)
lines.append("|---" * (len(order_i) + 1) + "|")
for cls in order_c:
    cells = []
    calls = None
    for inst in order_i:
        v = data.get((inst, cls), [])
        calls = len(v)
        nominal = data[(inst, "nominal")]
        ref = sum(nominal) / len(nominal)
        mx = max(v)
        if cls == "nominal":
            cells.append(f"{ref:,.0f} mean, {min(v):,}-{mx:,}")
        elif cls in ("save", "load"):
            cells.append(f"{mx:,}")
        else:
            cells.append(f"{mx:,} ({mx / ref:.3f})")
    lines.append(f"| {label.get(cls, cls)} ({calls}) | " + " | ".join(cells) + " |")
table = "\n".join(lines)
print(table)
print()
print("Cells: the largest count over the class's calls, and in brackets its ratio to the mean")
print("of the nominal class (save and load: one call each, no ratio).")
if out_path:
    with open(out_path, "w") as f:
        f.write(table + "\n")
EOF
