#!/usr/bin/env python3
"""Labels every design of a fixture folder with the paper's simulator, in five settings.

usage: scripts/label-fixtures.py DIR [--oracle PATH]

Runs the PyBullet oracle (default ../shared/tools/pybullet_oracle.py beside the
project; `pip install pybullet numpy`) on each DIR/*.json (not labels.json) in the
paper's setting, with a 4x finer step, with 200 solver iterations and with every
block shifted 0.5 mm (seeds 1 and 2), and writes DIR/labels.json: the paper
setting's output plus, per prefix, its class: "stable" or "unstable" when every
setting agrees, "marginal" when they part (the form of fixtures/stability).
"""
import argparse, json, os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser()
ap.add_argument("dir")
ap.add_argument("--oracle", default=os.path.join(ROOT, "..", "shared", "tools", "pybullet_oracle.py"))
a = ap.parse_args()
if not os.path.exists(a.oracle):
    sys.exit(f"label-fixtures: no oracle at {a.oracle} (give --oracle PATH)")
VARIANTS = [
    ("paper", {}),
    ("step 1/960 s", {"ORACLE_SUBSTEPS": "4"}),
    ("200 solver iterations", {"ORACLE_ITERS": "200"}),
    ("shift 0.5 mm (seed 1)", {"ORACLE_JITTER_MM": "0.5", "ORACLE_JITTER_SEED": "1"}),
    ("shift 0.5 mm (seed 2)", {"ORACLE_JITTER_MM": "0.5", "ORACLE_JITTER_SEED": "2"}),
]


def oracle(path, env):
    out = subprocess.run([sys.executable, a.oracle, path], env={**os.environ, **env},
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


labels = {}
for name in sorted(os.listdir(a.dir)):
    if not name.endswith(".json") or name == "labels.json":
        continue
    path = os.path.join(a.dir, name)
    runs = [oracle(path, env) for _, env in VARIANTS]
    paper = dict(runs[0])
    cls = []
    for k in range(len(paper["prefix_stable"])):
        votes = {r["prefix_stable"][k] for r in runs}
        cls.append("marginal" if len(votes) > 1 else ("stable" if votes == {True} else "unstable"))
    paper["prefix_class"] = cls
    paper["variants"] = [v for v, _ in VARIANTS]
    labels[name] = paper
    print(f"{name}: {' '.join(c[0] for c in cls)}", flush=True)
with open(os.path.join(a.dir, "labels.json"), "w") as f:
    json.dump(labels, f, indent=1)
    f.write("\n")
