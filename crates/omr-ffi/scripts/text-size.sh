#!/usr/bin/env bash
# .text (and .rodata) of one instantiation of libomr_ffi.a: tests/c/text_size.c calls one
# instantiation's every function, linked freestanding with --gc-sections, minus the same
# program with no omr call. Usage, from the workspace root:
#   bash crates/omr-ffi/scripts/text-size.sh [opt-level]   (default: the ffi profile's, 3)
# Host (x86_64) code: Thumb-2 on a Cortex-M is denser; see README.md.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../../.."
opt=${1:-}
dir=target/ffi-size${opt:+-o$opt}
if [ -n "$opt" ]; then export CARGO_PROFILE_FFI_OPT_LEVEL=$opt; fi
cargo rustc -p omr-ffi --profile ffi --lib --locked --crate-type staticlib --target-dir "$dir" >&2
lib=$dir/ffi/libomr_ffi.a
src=crates/omr-ffi/tests/c/text_size.c
flags=(-std=c99 -O2 -Wall -Wextra -Werror -pedantic -ffreestanding -fno-builtin -fno-tree-loop-distribute-patterns
    -fno-stack-protector -nostdlib -static -fno-pie -no-pie -ffunction-sections -fdata-sections -Wl,--gc-sections
    -I crates/omr-ffi/include)
cc "${flags[@]}" -DOMR_NONE "$src" -o "$dir/none"
base_text=$(size -A "$dir/none" | awk '$1 == ".text" {print $2}')
base_ro=$(size -A "$dir/none" | awk '$1 == ".rodata" {t += $2} END {print t + 0}')
printf '%-8s %10s %10s\n' instance ".text B" ".rodata B"
for inst in f32k25:f32:float f32k100:f32:float f64k25:f64:double; do
    IFS=: read -r name scalar t <<<"$inst"
    cc "${flags[@]}" -DOMR_INST="$name" -DOMR_SCALAR="$scalar" -DOMR_T="$t" "$src" "$lib" -o "$dir/$name"
    text=$(size -A "$dir/$name" | awk '$1 == ".text" {print $2}')
    ro=$(size -A "$dir/$name" | awk '$1 == ".rodata" {t += $2} END {print t + 0}')
    printf '%-8s %10d %10d\n' "$name" $((text - base_text)) $((ro - base_ro))
done
