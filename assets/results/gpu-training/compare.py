"""Compare two groups of run directories by their per-seed last-5 evaluation success.

The score of a run is what `risc report` calls last-5: the mean success of its last five
evaluations at steps <= --upto (its `eval.csv`, the final evaluation included). For the two
groups it prints each seed's score, each group's mean with a 95 % percentile-bootstrap
interval, the difference of the means with its bootstrap interval (seeds resampled within
each group), Welch's t-test and the two-sided Mann-Whitney U test.

    python compare.py --a tabletop-k4/gpu/* --b tabletop-k4/cpu/* [--upto 200001]

Needs numpy and scipy. Runs are taken in natural order (s2 before s10), whatever order the
shell gives them, and the bootstrap draws 100 000 resamples from a fixed seed (0), so the
output is the same on every run.
"""

import argparse
import csv
import pathlib
import re

import numpy as np
from scipy import stats

RESAMPLES = 100_000


def last5(run: pathlib.Path, upto: int) -> float:
    """Mean success of the run's last five evaluations at steps <= upto."""
    with open(run / "eval.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["step"]) <= upto]
    if len(rows) < 5:
        raise SystemExit(f"{run}/eval.csv: {len(rows)} evaluations at steps <= {upto}, expected >= 5")
    return float(np.mean([float(r["success"]) for r in rows[-5:]]))


def natural(run: pathlib.Path) -> list:
    """Sort key that puts s2 before s10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", run.name)]


def ci(samples: np.ndarray) -> str:
    lo, hi = np.percentile(samples, [2.5, 97.5])
    return f"[{lo:.2f}, {hi:.2f}]"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", nargs="+", required=True, type=pathlib.Path, help="first group's run directories")
    p.add_argument("--b", nargs="+", required=True, type=pathlib.Path, help="second group's run directories")
    p.add_argument("--upto", type=int, default=2**63, help="score evaluations at steps <= UPTO")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    groups = {}
    for name, runs in (("a", args.a), ("b", args.b)):
        runs = sorted(runs, key=natural)
        scores = np.array([last5(r, args.upto) for r in runs])
        groups[name] = scores
        boot = rng.choice(scores, (RESAMPLES, len(scores))).mean(axis=1)
        per_seed = ", ".join(f"{r.name} {s:.2f}" for r, s in zip(runs, scores))
        print(f"{name}: {per_seed}")
        print(f"{name}: mean {scores.mean():.3f} {ci(boot)}, n = {len(scores)}")
    a, b = groups["a"], groups["b"]
    diff = (rng.choice(a, (RESAMPLES, len(a))).mean(axis=1)
            - rng.choice(b, (RESAMPLES, len(b))).mean(axis=1))
    print(f"a - b: {a.mean() - b.mean():+.3f} {ci(diff)}")
    t = stats.ttest_ind(a, b, equal_var=False)
    print(f"Welch: t = {t.statistic:.2f}, p = {t.pvalue:.2f}")
    u = stats.mannwhitneyu(a, b, alternative="two-sided")
    print(f"Mann-Whitney: U = {u.statistic:g}, p = {u.pvalue:.2f}")


if __name__ == "__main__":
    main()
