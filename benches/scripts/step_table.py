#!/usr/bin/env python3
"""Summarize the `step` bench from criterion's raw samples (target/criterion/*/new/sample.json).

Prints, per benchmark, the median of the per-iteration times of criterion's samples and the
fastest sample. On a shared machine the fastest sample is the best estimate of the cost
without interference; the median shows how much interference there was.

Usage: python3 benches/scripts/step_table.py [target/criterion]
"""
import json
import statistics
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion")
names = [
    "exp_floor_f64_25", "exp_floor_f32_25",
    "step_f64_K=25", "step_f64_K=100", "step_f64_K=400",
    "step_f32_K=25", "step_f32_K=100", "step_f32_K=400",
    "hidden_f64_K=25", "hidden_f64_K=100", "hidden_f64_K=400",
    "hidden_f32_K=25", "hidden_f32_K=100", "hidden_f32_K=400",
]
rows = {}
for name in names:
    f = root / name / "new" / "sample.json"
    if not f.exists():
        continue
    s = json.loads(f.read_text())
    per = [t / n for t, n in zip(s["times"], s["iters"])]
    rows[name] = (statistics.median(per), min(per))
print(f"{'benchmark':20} {'median ns':>10} {'fastest ns':>11}")
for name, (med, fast) in rows.items():
    print(f"{name:20} {med:10.1f} {fast:11.1f}")
for t in ("median", "fastest"):
    i = 0 if t == "median" else 1
    if "step_f64_K=25" in rows and "exp_floor_f64_25" in rows:
        r = rows["step_f64_K=25"][i] / rows["exp_floor_f64_25"][i]
        print(f"{t}: step f64 K=25 / exp floor f64 = {r:.2f}")
