#!/usr/bin/env python3
"""Summarises look-and-revise runs (issue 15; docs/phase1.md "Look and revise, measured").

usage: look-summary.py OUT_PNG OBJECT=LOOK_RUN:NOLOOK_RUN ... [--judge-dirs DIR]

Each LOOK_RUN is a `bloxnet design` run folder made with look and revise on, NOLOOK_RUN the same
command with `--look-rounds 0` against the same answer cache (so it is the same run up to the first
rating, and costs no request). Prints, per object and per candidate, the blind first guesses before
and after, the rounds, the requests; per condition, for how many final designs the model's blind
first guess names the target. Writes OUT_PNG: one row per object, the final design without (left)
and with (right) look and revise, iso and front views. With --judge-dirs DIR, also writes
DIR/look and DIR/nolook as batch-like folders (objects.json, objects/<slug>/best/...) for
../shared/tools/blind-judge/prepare.py. Needs Pillow (pip install pillow)."""
import argparse, json, os, shutil
from PIL import Image, ImageDraw

ap = argparse.ArgumentParser()
ap.add_argument("out_png")
ap.add_argument("runs", nargs="+", help="OBJECT=LOOK_RUN:NOLOOK_RUN")
ap.add_argument("--judge-dirs")
ap.add_argument("--json-out", help="also write the figures as JSON")
ap.add_argument("--objects", default=os.path.join(os.path.dirname(__file__), "..", "data", "objects.json"))
a = ap.parse_args()

def report(run):
    return json.load(open(os.path.join(run, "report.json")))

def first_hit(rating):
    return bool(rating) and rating.get("target_rank") == 1

rows, counts = [], {"nolook": 0, "look": 0}
record = {"objects": [], "candidates": []}
print("| object | candidate | blind first guesses before | rounds | after | kept | requests |")
print("|---|---|---|---|---|---|---|")
for spec in a.runs:
    obj, paths = spec.split("=", 1)
    look_run, nolook_run = paths.split(":", 1)
    rl, rn = report(look_run), report(nolook_run)
    for c in rl["candidates"]:
        look = c.get("look", [])
        before = look[0]["guesses_before"] if look else (c.get("rating") or {}).get("guesses", [])
        after = (c.get("rating") or {}).get("guesses", [])
        kept = sum(1 for l in look if l["revision_kept"])
        record["candidates"].append({"object": obj, "candidate": c["index"], "guesses_before": before[:3],
                                     "look_rounds": len(look), "revisions_kept": kept,
                                     "guesses_after": after[:3], "requests": c["stats"]["calls"],
                                     "why": [l["why"] for l in look]})
        print(f"| {obj} | {c['index']} | {', '.join(before[:3])} | {len(look)} | "
              f"{', '.join(after[:3]) if look else '(no round)'} | {kept} | {c['stats']['calls']} |")
    best = {}
    for cond, r, run in (("nolook", rn, nolook_run), ("look", rl, look_run)):
        b = r["best"]["candidate"]
        c = next(c for c in r["candidates"] if c["index"] == b)
        counts[cond] += first_hit(c.get("rating"))
        best[cond] = (os.path.join(run, "candidates", str(b)), c.get("rating") or {})
    rows.append((obj, best, rl["totals"]["calls"], rn["totals"]["calls"]))
    record["objects"].append({"object": obj, "look_run": look_run,
                              "first_guess_hit_without": first_hit(best["nolook"][1]),
                              "first_guess_hit_with": first_hit(best["look"][1]),
                              "requests_without": rn["totals"]["calls"], "requests_with": rl["totals"]["calls"]})
print()
n = len(rows)
print(f"final designs whose blind first guess names the target: without look and revise {counts['nolook']}/{n}, "
      f"with {counts['look']}/{n}")
for obj, best, calls_look, calls_nolook in rows:
    print(f"- {obj}: without: {', '.join(best['nolook'][1].get('guesses', [])[:3])} ({calls_nolook} requests); "
          f"with: {', '.join(best['look'][1].get('guesses', [])[:3])} ({calls_look} requests)")

# The pictures: per object, without | with, each iso + front.
tile = 256
img = Image.new("RGB", (4 * tile, n * (tile + 20) + 24), "white")
d = ImageDraw.Draw(img)
d.text((8, 4), "without look and revise (iso, front)", fill="black")
d.text((2 * tile + 8, 4), "with look and revise (iso, front)", fill="black")
for i, (obj, best, _, _) in enumerate(rows):
    y = 24 + i * (tile + 20)
    for j, cond in enumerate(("nolook", "look")):
        folder, rating = best[cond]
        for k, view in enumerate(("iso.png", "y.png")):
            p = os.path.join(folder, view)
            if os.path.exists(p):
                img.paste(Image.open(p).convert("RGB").resize((tile, tile)), ((2 * j + k) * tile, y))
        guess = ", ".join(rating.get("guesses", [])[:2])
        d.text((2 * j * tile + 8, y + tile + 4), f"{obj}: blind guesses {guess}", fill="black")
img.save(a.out_png)
if a.json_out:
    record["final_first_guess_hits"] = {"without": counts["nolook"], "with": counts["look"], "of": n}
    json.dump(record, open(a.json_out, "w"), indent=1)
print(f"wrote {a.out_png}")

if a.judge_dirs:
    objects = json.load(open(a.objects))
    for cond in ("nolook", "look"):
        root = os.path.join(a.judge_dirs, cond)
        shutil.rmtree(root, ignore_errors=True)
        os.makedirs(os.path.join(root, "objects"))
        json.dump(objects, open(os.path.join(root, "objects.json"), "w"))
        for i, (obj, best, _, _) in enumerate(rows):
            # Slugs carry no name: the judge never sees a path anyway, but keep it blind.
            dst = os.path.join(root, "objects", f"o{i:02d}", "best")
            os.makedirs(dst)
            for f in ("design.json", "iso.png", "y.png"):
                shutil.copy(os.path.join(best[cond][0], f), dst)
            open(os.path.join(root, "objects", f"o{i:02d}", "DONE"), "w").close()
    print(f"wrote {a.judge_dirs}/look and {a.judge_dirs}/nolook")
