"""``risc report`` and ``risc plot`` from Python: the same library code, the same files."""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional, Sequence, Union

from . import _native

PathLike = Union[str, "os.PathLike[str]"]


def _paths(paths: Union[PathLike, Sequence[PathLike]]) -> List[str]:
    if isinstance(paths, (str, os.PathLike)):
        return [os.fspath(paths)]
    return [os.fspath(p) for p in paths]


def report(
    runs: Union[PathLike, Sequence[PathLike]] = (),
    out: PathLike = "report",
    *,
    paper: Optional[PathLike] = None,
    gap_step: int = 50_000,
    upto: Optional[int] = None,
    base: Optional[str] = None,
    window: Optional[int] = None,
    compare_paper: Optional[PathLike] = None,
) -> str:
    """Writes what ``risc report`` writes to ``out`` and returns its markdown.

    ``runs`` are run directories or sweep directories (one holding ``sweep_status.json`` stands
    for its runs): ``runs.md`` (per task × method last-5 scores with 95 % bootstrap intervals,
    ranks, aggregates, P(X > Y) against ``base``), ``runs_long.csv``, ``iqm_progress.csv`` and
    the figures (SVG and PNG). ``paper`` (the paper's data, ``assets/paper``) adds ``paper.md``
    and ``paper_numbers.csv``; ``compare_paper`` draws the paper's curves beside ours. The
    other arguments are the CLI's flags: ``gap_step``, ``upto``, ``window``. Errors raise
    ``ValueError`` (``OSError`` for I/O) naming the directory or file.
    """
    paths = _paths(runs)
    if not paths and paper is None:
        raise ValueError("runs: no run directories and no paper= (nothing to report)")
    return _native.report(
        paths, os.fspath(out),
        paper=None if paper is None else os.fspath(paper),
        gap_step=gap_step,
        upto=2**64 - 1 if upto is None else upto,
        base=base,
        window=window,
        compare_paper=None if compare_paper is None else os.fspath(compare_paper),
    )


def plot(
    runs: Union[PathLike, Sequence[PathLike]],
    out: PathLike = "figures",
    *,
    steps: Sequence[int] = (2000, 10000, 18000, 26000, 34000),
    compare_paper: Optional[PathLike] = None,
) -> List[Path]:
    """Writes what ``risc plot`` writes (eval curves; on 4rooms the Figure 3 sheets at
    ``steps``, ``risc plot``'s default columns unless given, and the optimal-Q gap) and returns
    the files, SVG and PNG."""
    paths = _paths(runs)
    if not paths:
        raise ValueError("runs: no run directories to plot")
    files = _native.plot(
        paths, os.fspath(out), steps=list(steps),
        compare_paper=None if compare_paper is None else os.fspath(compare_paper),
    )
    return [Path(f) for f in files]
