"""The reset-free trainer from Python, and run directories as pandas-ready records."""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Union

from . import _native

PathLike = Union[str, "os.PathLike[str]"]


def _sets(sets: Union[Sequence[str], Dict[str, Any], None]) -> List[str]:
    if sets is None:
        return []
    if isinstance(sets, dict):
        out = []
        for k, v in sets.items():
            if isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, str):
                v = json.dumps(v)
            out.append(f"{k}={v}")
        return out
    if isinstance(sets, str):
        raise TypeError("sets: expected a list of 'key=value' strings or a dict, not a string")
    return [str(s) for s in sets]


def train(
    env: Optional[str] = None,
    method: Optional[str] = None,
    seed: Optional[int] = None,
    steps: Optional[int] = None,
    out: Optional[PathLike] = None,
    config: Optional[PathLike] = None,
    preset: str = "paper",
    sets: Union[Sequence[str], Dict[str, Any], None] = None,
    resume: Optional[PathLike] = None,
    threads: int = 1,
) -> Dict[str, Any]:
    """Runs what ``risc train`` runs and returns ``summary.json`` as a dict.

    The arguments are ``risc train``'s: ``env``, ``method``, ``seed``, ``steps``, ``out`` (the run
    directory, default ``runs/<env>-<method>-s<seed>``), ``config`` (a TOML file), ``preset``,
    ``sets`` (``["sac.batch_size=64"]`` or ``{"sac.batch_size": 64}``), ``resume`` (a run
    directory to continue; nothing else may be given with it) and ``threads`` (1 or 2 per
    gradient step; results never depend on it). The run directory gets the same bytes as the
    CLI's (``config.toml``, ``eval.csv``, ``phases.csv``, ``fig3.jsonl``, ``checkpoint.bin``,
    ``summary.json``; ``risc report`` draws the figures). Training runs on its own thread without
    the GIL; Ctrl-C writes a checkpoint and raises ``KeyboardInterrupt``. Bad arguments raise
    ``ValueError`` naming the argument or config key.
    """
    text = _native.train(
        env=env,
        method=method,
        seed=seed,
        steps=steps,
        out=None if out is None else os.fspath(out),
        config=None if config is None else os.fspath(config),
        preset=preset,
        sets=_sets(sets),
        resume=None if resume is None else os.fspath(resume),
        threads=threads,
    )
    return json.loads(text)


def sweep(plan: PathLike, workers: Optional[int] = None) -> Dict[str, str]:
    """Runs a sweep plan (``assets/sweeps/*.toml``) as ``risc sweep`` does and returns
    ``sweep_status.json``'s runs (name → ``done (N s)``, ``failed: …``, ``interrupted``).

    Each run is a thread of this process (one per core unless ``workers`` says otherwise), each
    writing the run directory ``risc train`` writes under the plan's ``out`` (default
    ``runs/sweeps/<name>``). Finished runs are skipped and interrupted ones resumed, so calling it
    again continues a sweep; a failing run is recorded without stopping the others. Ctrl-C
    checkpoints the running runs and raises ``KeyboardInterrupt``. ``risc.report(<sweep dir>)``
    tabulates the result.
    """
    text = _native.sweep(os.fspath(plan), workers=workers)
    return json.loads(text)["runs"]


def register_method(
    name: str, colour: Sequence[int] = (23, 190, 120), base: str = "risc", **parts: str
) -> str:
    """Adds a method made of existing parts, for this process: ``base``'s parts with ``parts`` in
    place of its own. It then runs (``risc.train(method=name)``, ``risc.sweep``), reports and draws
    (``risc.report``, ``risc.plot``, in ``colour``) like a built-in method; tasks refuse it by its
    parts, as they refuse the built-in ones.

    The parts and their values (snake case): ``directions`` (``forward_only``,
    ``forward_backward``), ``goals`` (``task_goals``, ``curriculum``), ``switch`` (``never``,
    ``risc``, ``reverse_curriculum``), ``bootstrap`` (``nonterminal``, ``terminal``), ``resets``
    (``reset_free``, ``every_phase``), ``backward_reward`` (``task``, ``discriminator``,
    ``novelty``), ``relabel`` (``none``, ``hindsight``), ``sharing`` (``from_config``, ``shared``,
    ``separate``). A name that is taken, or an unknown part or value, raises ``ValueError``.

    >>> risc.register_method("risc_one_agent", base="risc", sharing="shared")  # doctest: +SKIP
    'risc_one_agent'
    """
    return _native.register_method(name, tuple(colour), base, json.dumps(parts))


def check_config(
    env: Optional[str] = None,
    method: Optional[str] = None,
    seed: Optional[int] = None,
    steps: Optional[int] = None,
    config: Optional[PathLike] = None,
    preset: str = "paper",
    sets: Union[Sequence[str], Dict[str, Any], None] = None,
) -> str:
    """The effective config as TOML (what ``risc train --check`` prints)."""
    return _native.check_config(
        env=env,
        method=method,
        seed=seed,
        steps=steps,
        config=None if config is None else os.fspath(config),
        preset=preset,
        sets=_sets(sets),
    )


def _number(v: str) -> Any:
    if v == "":
        return None
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def _records(path: str) -> List[Dict[str, Any]]:
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


@dataclass
class Run:
    """A run directory read back: ``pandas.DataFrame(run.eval)`` and so on."""

    path: str
    #: ``eval.csv``: ``step``, ``success``, ``return``, ``success_all_states``
    #: (None unless the run set ``eval_every_state``, a 4rooms option: the success of one
    #: episode from every free cell).
    eval: List[Dict[str, Any]] = field(default_factory=list)
    #: ``phases.csv``: ``step``, ``direction``, ``length``, ``end``, ``success_prob``.
    phases: List[Dict[str, Any]] = field(default_factory=list)
    #: ``summary.json`` (None while the run is unfinished).
    summary: Optional[Dict[str, Any]] = None
    #: ``config.toml`` as a dict.
    config: Dict[str, Any] = field(default_factory=dict)


def load_run(path: PathLike) -> Run:
    """Reads a run directory (``risc train``'s or :func:`train`'s)."""
    p = os.fspath(path)
    if not os.path.isdir(p):
        raise FileNotFoundError(f"{p}: no such run directory")
    summary_path = os.path.join(p, "summary.json")
    summary = None
    if os.path.exists(summary_path):
        with open(summary_path) as f:
            summary = json.load(f)
    return Run(
        path=p,
        eval=_records(os.path.join(p, "eval.csv")),
        phases=_records(os.path.join(p, "phases.csv")),
        summary=summary,
        config=json.loads(_native.run_config(p)),
    )


def load_runs(paths: Union[PathLike, Sequence[PathLike]]) -> List[Run]:
    """Every run directory among ``paths``, in path order. A directory that is not a run
    (a sweep's output) stands for the run directories inside it, as ``risc report`` reads it."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out: List[Run] = []
    for path in paths:
        p = os.fspath(path)
        if os.path.exists(os.path.join(p, "config.toml")):
            out.append(load_run(p))
            continue
        if not os.path.isdir(p):
            raise FileNotFoundError(f"{p}: no such run or sweep directory")
        inner = sorted(
            os.path.join(p, d)
            for d in os.listdir(p)
            if os.path.exists(os.path.join(p, d, "config.toml"))
        )
        if not inner:
            raise FileNotFoundError(f"{p}: holds no run directory (no */config.toml)")
        out.extend(load_run(d) for d in inner)
    return out


def score(run: Run, upto: Optional[int] = None, last: int = 5) -> float:
    """A run's score as ``risc report`` gives it: the mean of its last ``last`` evaluations at
    or before step ``upto`` (all by default) of eval success, or of the return on the walker
    (the paper scores Minitaur by return)."""
    key = "return" if run.config.get("env") == "minitaur" else "success"
    values = [e[key] for e in run.eval if upto is None or e["step"] <= upto]
    if not values:
        raise ValueError(f"{run.path}: no evaluation at or before step {upto}")
    tail = values[-last:]
    return float(sum(tail) / len(tail))


def score_matrices(
    runs: Union[PathLike, Sequence[Union[PathLike, Run]]],
    upto: Optional[int] = None,
    last: int = 5,
) -> Dict[str, "Any"]:
    """Method → a ``(runs per task, tasks)`` array of :func:`score` values, tasks in name
    order and runs in seed order: the dict ``rliable.library.get_interval_estimates`` takes.
    Every task of a method must have the same number of runs (a ``ValueError`` names them)."""
    import numpy as np

    if isinstance(runs, (str, os.PathLike)):
        runs = [runs]
    loaded: List[Run] = []
    for r in runs:
        loaded.extend([r] if isinstance(r, Run) else load_runs(r))
    by_method: Dict[str, Dict[str, List[tuple]]] = {}
    for r in loaded:
        method, task = r.config["method"], r.config["env"]
        by_method.setdefault(method, {}).setdefault(task, []).append(
            (r.config.get("seed", 0), score(r, upto, last))
        )
    out = {}
    for method, tasks in sorted(by_method.items()):
        counts = {t: len(v) for t, v in tasks.items()}
        if len(set(counts.values())) != 1:
            raise ValueError(f"{method}: tasks have different numbers of runs: {counts}")
        columns = [[s for _, s in sorted(tasks[t])] for t in sorted(tasks)]
        out[method] = np.array(columns, dtype=np.float64).T
    return out
