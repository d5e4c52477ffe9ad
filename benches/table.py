#!/usr/bin/env python3
"""Print one table of every criterion benchmark of the last `cargo bench` run (`make bench`).

Reads target/criterion/<group>/<function>/new/{benchmark,estimates}.json (criterion writes them
with or without its plotting features): per benchmark the median time per iteration, the
throughput in elements (frames, points) per second where the bench declares one, and the ratio
to the group's baseline measured in the same run (a function whose name starts with
"baseline"; else the group's first function).
"""
import json
import os
import sys

root = os.path.join(os.environ.get("CARGO_TARGET_DIR", "target"), "criterion")
if not os.path.isdir(root):
    sys.exit(f"no criterion results under {root}; run `cargo bench` first")

rows = []
for dirpath, dirnames, filenames in os.walk(root):
    if os.path.basename(dirpath) != "new" or "estimates.json" not in filenames:
        continue
    with open(os.path.join(dirpath, "benchmark.json")) as f:
        b = json.load(f)
    with open(os.path.join(dirpath, "estimates.json")) as f:
        e = json.load(f)
    ns = e["median"]["point_estimate"]
    tp = b.get("throughput") or {}
    elements = tp.get("Elements") or tp.get("Bytes")
    rows.append((b["group_id"], b.get("function_id") or "", ns, elements))

def fmt_time(ns):
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"

groups = {}
for g, fn, ns, el in rows:
    groups.setdefault(g, []).append((fn, ns, el))

print(f"{'benchmark':<64} {'time/iter':>11} {'per second':>12} {'× baseline':>11}")
for g in sorted(groups):
    items = sorted(groups[g])
    base = next((ns for fn, ns, _ in items if fn.lower().startswith("baseline")), items[0][1])
    for fn, ns, el in items:
        name = f"{g} / {fn}" if fn else g
        rate = f"{el * 1e9 / ns:,.0f}" if el else ""
        print(f"{name[:64]:<64} {fmt_time(ns):>11} {rate:>12} {base / ns:>10.2f}×")
