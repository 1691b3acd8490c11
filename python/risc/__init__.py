"""risc: reset-free RL with an intelligently switching controller (Patil et al., ICLR 2024).

The tasks of the Rust implementation as Gymnasium environments (``gymnasium.make("risc/Tabletop-v0")``
and so on, registered on import; ``gymnasium.make_vec`` gives :class:`risc.vector.ContinuousVectorEnv`,
N copies stepped in one call), EARL's interface (:mod:`risc.earl`), and the reset-free trainer
(:func:`train`, which runs exactly what ``risc train`` runs, and :func:`load_run`), and the report
and figures of run directories (:func:`report`, :func:`plot`: what ``risc report`` and ``risc plot``
write).
"""

from __future__ import annotations

from . import _native, vector
from .envs import ContinuousGoalEnv, FourRoomsEnv, register_envs
from .figures import plot, report
from .runs import (
    Run,
    check_config,
    load_run,
    load_runs,
    register_method,
    score,
    score_matrices,
    sweep,
    train,
)

__all__ = [
    "__version__",
    "ContinuousGoalEnv",
    "FourRoomsEnv",
    "Run",
    "TASKS",
    "METHODS",
    "build",
    "check_config",
    "load_run",
    "load_runs",
    "plot",
    "register_envs",
    "register_method",
    "report",
    "score",
    "score_matrices",
    "sweep",
    "train",
    "vector",
]

TASKS, METHODS = (tuple(v) for v in _native.names())

#: The version of the compiled core, as ``risc --version`` prints it (:func:`build` adds the
#: commit).
__version__: str = _native.build().split()[1]


def build() -> str:
    """The build of the compiled core (``risc 0.1.0 (<commit>)``), as checkpoints name it."""
    return _native.build()


register_envs()
