"""EARL's interface (Sharma et al., "Autonomous Reinforcement Learning: Formalism and
Benchmarking", ICLR 2022; ``earl_benchmark.EARLEnvs``), over our tasks, so code written for EARL
runs with an import changed::

    from risc.earl import EARLEnvs            # was: from earl_benchmark import EARLEnvs
    loader = EARLEnvs("tabletop_manipulation", reward_type="sparse")
    train_env, eval_env = loader.get_envs()
    initial_states = loader.get_initial_states()
    goal_states = loader.get_goal_states()
    forward_demos, backward_demos = loader.get_demonstrations()

EARL's names map to ours: ``tabletop_manipulation`` → ``tabletop`` (exact), ``sawyer_door`` →
``door`` and ``sawyer_peg`` → ``peg`` (their rapier2d slices), ``minitaur`` → ``minitaur`` (the
planar analog); our own names are accepted too. The train env is reset-free: it never ends at
success and is truncated only at the intervention horizon (``train_horizon``; ``reset()`` is the
intervention); the eval env runs ``eval_horizon`` steps. Both observe ``state ⊕ goal`` and have
``is_successful(obs)`` and ``compute_reward(obs)``. Horizons are the task's paper preset's.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from . import _native
from .envs import ContinuousGoalEnv

#: EARL's environment names → ours.
EARL_NAMES = {
    "tabletop_manipulation": "tabletop",
    "sawyer_door": "door",
    "sawyer_peg": "peg",
    "minitaur": "minitaur",
}


class EARLEnvs:
    """``earl_benchmark.EARLEnvs`` over a ``risc`` task."""

    def __init__(
        self,
        env: str,
        reward_type: Optional[str] = None,
        train_horizon: Optional[int] = None,
        eval_horizon: Optional[int] = None,
    ) -> None:
        task = EARL_NAMES.get(env, env)
        tasks, _ = _native.names()
        if task not in tasks or task == "four-rooms":
            known = ", ".join(sorted(set(EARL_NAMES) | set(t for t in tasks if t != "four-rooms")))
            raise ValueError(f"env: {env!r}: expected one of {known}")
        preset_train, preset_eval = _native.horizons(task)
        self.task = task
        self.reward_type = reward_type
        self.train_horizon = int(train_horizon or preset_train or 10**9)
        self.eval_horizon = int(eval_horizon or preset_eval)
        self._probe = ContinuousGoalEnv(task, reward_type=reward_type)

    def get_envs(self):
        """``(train_env, eval_env)``."""
        train = ContinuousGoalEnv(
            self.task,
            reward_type=self.reward_type,
            max_episode_steps=self.train_horizon,
            terminate_on_success=False,
        )
        evaluation = ContinuousGoalEnv(
            self.task,
            reward_type=self.reward_type,
            max_episode_steps=self.eval_horizon,
            terminate_on_success=False,
        )
        return train, evaluation

    def get_initial_states(self) -> np.ndarray:
        """The initial states ``[n, state]``."""
        return self._probe.initial_states()

    #: The name the EARL paper's text uses.
    get_init_states = get_initial_states

    def get_goal_states(self) -> np.ndarray:
        """The goal states ``[n, goal]``."""
        return self._probe.goal_states()

    def get_demonstrations(self):
        """``(forward, backward)`` demos as dicts of arrays (``observations``, ``actions``,
        ``rewards``, ``terminals``, ``next_observations``), or ``None`` (the walker, the point
        mass: no demos, as in EARL)."""
        return self._probe.demonstrations()
