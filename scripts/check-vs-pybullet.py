#!/usr/bin/env python3
"""The all-prefix stability check, bloxnet against the paper's simulator, in one run.

usage: scripts/check-vs-pybullet.py [--bloxnet target/release/bloxnet] [--rounds 3]
                                    [--oracle PATH] [--markdown] [FILES...]

Default files: every 9- and 10-block design of fixtures/stability, the 10-block
hand-made design and fixtures/designs/shelf_10.json. For each file and round, in
turn (so both see the same machine load): the PyBullet oracle
(../shared/tools/pybullet_oracle.py; `pip install pybullet`) and `bloxnet check
--json` with the default (hybrid) verdict and with `--method dynamic`. Times are each
program's own measurement of its check (the oracle's "seconds": drop and every
prefix simulated; bloxnet's "seconds": the verdict of every prefix), so neither
pays for its interpreter or process start; the wall time of the bloxnet process
(start, block set, design, check, JSON) is given too. Ratios are per design, the
median over rounds, then the median and the least over designs. Verdicts are
compared prefix by prefix.
"""
import argparse, glob, json, os, statistics, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser()
ap.add_argument("files", nargs="*")
ap.add_argument("--bloxnet", default=os.path.join(ROOT, "target", "release", "bloxnet"))
ap.add_argument("--oracle", default=os.path.join(ROOT, "..", "shared", "tools", "pybullet_oracle.py"))
ap.add_argument("--rounds", type=int, default=3)
ap.add_argument("--markdown", action="store_true", help="print the README table")
a = ap.parse_args()
for path, what in [(a.bloxnet, "bloxnet (cargo build --release -p bloxnet)"), (a.oracle, "oracle")]:
    if not os.path.exists(path):
        sys.exit(f"check-vs-pybullet: no {what} at {path}")


def default_files():
    out = []
    labels = json.load(open(os.path.join(ROOT, "fixtures/stability/labels.json")))
    for name, l in sorted(labels.items()):
        if len(l["prefix_stable"]) >= 9:
            out.append(os.path.join(ROOT, "fixtures/stability", name))
    labels = json.load(open(os.path.join(ROOT, "fixtures/handmade/labels.json")))
    for name, l in sorted(labels.items()):
        if len(l["prefix_stable"]) >= 9:
            out.append(os.path.join(ROOT, "fixtures/handmade", name))
    out.append(os.path.join(ROOT, "fixtures/designs/shelf_10.json"))
    return out


def oracle(path):
    out = subprocess.run([sys.executable, a.oracle, path], capture_output=True, text=True, check=True).stdout
    v = json.loads(out.strip().splitlines()[-1])
    return v["seconds"], v["prefix_stable"]


def bloxnet(path, method):
    t = time.perf_counter()
    p = subprocess.run([a.bloxnet, "check", path, "--json", "--method", method], capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode not in (0, 1):
        sys.exit(f"bloxnet check {path} failed ({p.returncode}): {p.stderr}")
    v = json.loads(p.stdout)
    stable = [q["stable"] for q in v["prefixes"]]
    simulated = sum(q["method"] == "dynamic" for q in v["prefixes"])
    return v["seconds"], wall, stable, simulated


files = a.files or default_files()
rows = []
for f in files:
    t_or, t_hy, w_hy, t_dy = [], [], [], []
    for _ in range(a.rounds):
        s, lab = oracle(f)
        t_or.append(s)
        s, w, hy, sim = bloxnet(f, "hybrid")
        t_hy.append(s)
        w_hy.append(w)
        s, _, dy, _ = bloxnet(f, "dynamic")
        t_dy.append(s)
    med = statistics.median
    rows.append({
        "file": os.path.relpath(f, ROOT), "blocks": len(lab),
        "oracle_s": med(t_or), "hybrid_s": med(t_hy), "hybrid_wall_s": med(w_hy), "dynamic_s": med(t_dy),
        "ratio_hybrid": med(o / h for o, h in zip(t_or, t_hy)),
        "ratio_hybrid_wall": med(o / w for o, w in zip(t_or, w_hy)),
        "ratio_dynamic": med(o / d for o, d in zip(t_or, t_dy)),
        "simulated": sim,
        "agree_hybrid": sum(x == y for x, y in zip(lab, hy)), "agree_dynamic": sum(x == y for x, y in zip(lab, dy)),
    })
    r = rows[-1]
    print(f"{r['file']}: {r['blocks']} blocks, oracle {r['oracle_s'] * 1e3:.0f} ms, hybrid {r['hybrid_s'] * 1e3:.2f} ms "
          f"({r['ratio_hybrid']:.0f}x; process {r['ratio_hybrid_wall']:.0f}x; {sim} prefixes simulated), "
          f"dynamic {r['dynamic_s'] * 1e3:.0f} ms ({r['ratio_dynamic']:.1f}x); verdicts agree with the oracle on "
          f"{r['agree_hybrid']}/{r['blocks']} (hybrid), {r['agree_dynamic']}/{r['blocks']} (dynamic)", file=sys.stderr)

if a.markdown:
    print("| design | blocks | PyBullet oracle | `check` (hybrid) | ratio | `check --method dynamic` | ratio | prefixes simulated | same verdicts (hybrid / dynamic) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['file']} | {r['blocks']} | {r['oracle_s'] * 1e3:.0f} ms | {r['hybrid_s'] * 1e3:.2f} ms | "
              f"{r['ratio_hybrid']:.0f}x | {r['dynamic_s'] * 1e3:.0f} ms | {r['ratio_dynamic']:.1f}x | {r['simulated']} | "
              f"{r['agree_hybrid']}/{r['blocks']} / {r['agree_dynamic']}/{r['blocks']} |")
for key, name in [("ratio_hybrid", "hybrid"), ("ratio_hybrid_wall", "hybrid, whole process"), ("ratio_dynamic", "dynamic")]:
    v = [r[key] for r in rows]
    print(f"{name}: median {statistics.median(v):.0f}x, least {min(v):.1f}x faster than the oracle over {len(v)} designs")
print(json.dumps(rows))
