#!/usr/bin/env python3
"""Copies the committed runs under assets/results/ into a dist's runs/ for the viewer.

Only the files the viewer reads are copied (config.toml, eval.csv, phases.csv or
phases.csv.gz, fig3.jsonl, snapshots/index.csv and snapshots/step-*.bin; the same list as
`RecordedRun::file_names` in `src/metrics/recorded_run.rs`), and runs/index.json lists them:
{"runs": [{"path", "env", "method", "seed", "train_steps", "files"}]}; and the paper's EARL
curves (assets/paper/risc.csv, baselines.csv) into DIST/paper/ for the viewer's charts.

Usage: web/gallery.py DIST            (trunk runs it as a post-build hook on its staging dir)
"""
import json
import os
import shutil
import sys
import tomllib

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "assets", "results")
TOP = ["config.toml", "eval.csv", "phases.csv", "phases.csv.gz", "fig3.jsonl"]


def viewer_files(run_dir):
    files = [f for f in TOP if os.path.isfile(os.path.join(run_dir, f))]
    snaps = os.path.join(run_dir, "snapshots")
    if os.path.isdir(snaps):
        names = sorted(n for n in os.listdir(snaps)
                       if n == "index.csv" or (n.startswith("step-") and n.endswith(".bin")))
        files += [f"snapshots/{n}" for n in names]
    return files


def main():
    dist = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("TRUNK_STAGING_DIR")
    if not dist:
        sys.exit("usage: web/gallery.py DIST (or TRUNK_STAGING_DIR set by trunk)")
    out = os.path.join(dist, "runs")
    shutil.rmtree(out, ignore_errors=True)
    runs = []
    for here, dirs, names in os.walk(ROOT):
        dirs.sort()
        if "config.toml" not in names:
            continue
        with open(os.path.join(here, "config.toml"), "rb") as f:
            config = tomllib.load(f)
        rel = os.path.relpath(here, ROOT).replace(os.sep, "/")
        files = viewer_files(here)
        for name in files:
            target = os.path.join(out, rel, name)
            os.makedirs(os.path.dirname(target), exist_ok=True)
            shutil.copyfile(os.path.join(here, name), target)
        runs.append({"path": rel, "env": config["env"], "method": config["method"],
                     "seed": config["seed"], "train_steps": config["train_steps"],
                     "files": files})
    runs.sort(key=lambda r: r["path"])
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "index.json"), "w") as f:
        json.dump({"runs": runs}, f, indent=1)
    # The paper's EARL curves, drawn beside a run of the same task and method.
    paper = os.path.join(dist, "paper")
    os.makedirs(paper, exist_ok=True)
    for name in ["risc.csv", "baselines.csv"]:
        shutil.copyfile(os.path.join(ROOT, "..", "paper", name), os.path.join(paper, name))
    size = sum(os.path.getsize(os.path.join(d, n)) for d, _, ns in os.walk(out) for n in ns)
    print(f"gallery: {len(runs)} runs, {size / 1e6:.1f} MB in {out}")


if __name__ == "__main__":
    main()
