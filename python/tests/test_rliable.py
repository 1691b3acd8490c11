"""rliable (Agarwal et al., NeurIPS 2021, from PyPI) as the referee of ``risc report``'s
aggregates: IQM and mean with 95 % stratified-bootstrap CIs over the paper's tasks × seeds
matrices of min–max normalised scores (Figure 4 left, Figure 6), as ``risc report --paper``
wrote them to ``assets/results/paper/paper_numbers.csv``.

Point estimates must agree to 1e-9. The CIs come from different generators (ours: a seeded
``ChaCha8Rng``, ``src/report/paper/mod.rs``; rliable: NumPy's global generator, seeded 0
here), both 2 000 resamples, so they agree within bootstrap noise: each endpoint within
max(0.01, 10 % of the CI's width).

``python python/tests/test_rliable.py`` prints the comparison table
(``assets/results/paper/rliable.md``).
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rliable import library as rly
from rliable import metrics

NUMBERS = Path(__file__).resolve().parents[2] / "assets/results/paper/paper_numbers.csv"


def score_matrices(figure: str) -> dict:
    """Method → (seeds × tasks) normalised scores, as ``risc report`` aggregated them."""
    df = pd.read_csv(NUMBERS)
    rows = df[(df.table == f"{figure}_seed_scores") & (df.metric == "normalised")]
    return {
        m: g.pivot(index="seed", columns="task", values="value").to_numpy()
        for m, g in rows.groupby("method")
    }


def comparison(figure: str) -> list:
    """(method, metric, ours (value, low, high), rliable (value, low, high)) rows."""
    scores = score_matrices(figure)
    np.random.seed(0)
    points, cis = rly.get_interval_estimates(
        scores,
        lambda x: np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)]),
        reps=2000,
    )
    df = pd.read_csv(NUMBERS)
    ours = df[df.table == f"{figure}_aggregate"]
    out = []
    for m in sorted(scores):
        for k, metric in enumerate(["iqm", "mean"]):
            r = ours[(ours.method == m) & (ours.metric == metric)].iloc[0]
            out.append(
                (m, metric, (r.value, r.ci_low, r.ci_high),
                 (points[m][k], cis[m][0, k], cis[m][1, k]))
            )
    return out


@pytest.mark.parametrize("figure", ["fig4", "fig6"])
def test_rliable_agrees_with_risc_report(figure):
    rows = comparison(figure)
    assert len(rows) == 2 * 9, "nine methods, IQM and mean each"
    for m, metric, (v, lo, hi), (rv, rlo, rhi) in rows:
        assert abs(v - rv) <= 1e-9, (m, metric, v, rv)
        tol = max(0.01, 0.1 * (hi - lo))
        assert abs(lo - rlo) <= tol and abs(hi - rhi) <= tol, (m, metric, (lo, hi), (rlo, rhi))


def test_score_matrices_are_what_rliable_takes_from_run_directories():
    import risc

    viewer = NUMBERS.parents[1] / "interactive-search" / "viewer"
    runs = risc.load_runs(viewer)
    assert len(runs) == 4
    matrices = risc.score_matrices(viewer)
    assert sorted(matrices) == ["fbrl", "risc"]
    for method, m in matrices.items():
        assert m.shape == (1, 2), method  # one seed; door, tabletop
        for j, task in enumerate(["door", "tabletop"]):
            (run,) = [r for r in runs if r.config["method"] == method and r.config["env"] == task]
            evals = pd.read_csv(Path(run.path) / "eval.csv")
            assert m[0, j] == pytest.approx(evals["success"].tail(5).mean(), abs=1e-12)
    points, cis = rly.get_interval_estimates(
        matrices, lambda x: np.array([metrics.aggregate_mean(x)]), reps=50
    )
    assert set(points) == {"fbrl", "risc"} and cis["risc"].shape == (2, 1)
    with pytest.raises(ValueError, match="different numbers of runs"):
        risc.score_matrices(runs + runs[:1])


if __name__ == "__main__":
    for figure, title in [("fig4", "Figure 4 (left)"), ("fig6", "Figure 6")]:
        print(f"### {title}: IQM and mean of normalised scores, 95 % stratified-bootstrap CIs\n")
        print("| method | metric | risc report | rliable |")
        print("|---|---|---|---|")
        for m, metric, (v, lo, hi), (rv, rlo, rhi) in comparison(figure):
            print(f"| {m} | {metric} | {v:.4f} [{lo:.4f}, {hi:.4f}] | {rv:.4f} [{rlo:.4f}, {rhi:.4f}] |")
        print()
