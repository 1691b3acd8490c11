"""Gymnasium's vector API over ``risc``'s continuous tasks: ``risc.vector.ContinuousVectorEnv``.

``ContinuousVectorEnv("tabletop", num_envs=16)`` is ``num_envs`` copies of
``gymnasium.make("risc/Tabletop-v0")`` stepped in one call into the compiled core, on one
thread. It follows Gymnasium's rules: ``reset(seed=s)`` seeds copy ``i`` with ``s + i``
(a list gives one seed per copy), and a copy whose episode ended is reset by the next
``step`` (``AutoresetMode.NEXT_STEP``: that step returns its first observation, reward 0
and neither terminated nor truncated). Copy ``i`` is exactly the single env reset with the
same seed and given the same actions; ``gymnasium.vector.SyncVectorEnv`` over the single envs
gives the same observations, rewards and flags (``python/tests/test_risc.py``).

``infos`` holds ``is_success`` per copy (with Gymnasium's ``_is_success`` mask).
"""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Union

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .envs import episode_horizon, goal_spaces


class ContinuousVectorEnv(VectorEnv):
    """``num_envs`` copies of a continuous task (see the module docs)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task: str,
        num_envs: int,
        reward_type: Optional[str] = None,
        max_episode_steps: Optional[int] = None,
        terminate_on_success: bool = True,
    ) -> None:
        if reward_type is None:
            reward_type = "dense" if task == "minitaur" else "sparse"
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs: {num_envs!r}: expected a whole number of at least 1")
        self._vec = _native.VectorTask(task, reward_type, num_envs)
        self.task_name = task
        self.num_envs = num_envs
        obs_dim, goal_dim, act_dim = self._vec.dims
        self._obs_dim, self._goal_dim, self._act_dim = obs_dim, goal_dim, act_dim
        self.single_observation_space, self.single_action_space = goal_spaces(
            obs_dim, goal_dim, act_dim
        )
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.max_episode_steps = episode_horizon(task, max_episode_steps)
        self.terminate_on_success = terminate_on_success
        self._goal_table = np.asarray(self._vec.goal_states(), dtype=np.float32)
        self._rngs: List[Optional[np.random.Generator]] = [None] * num_envs
        self._states = np.zeros((num_envs, obs_dim), dtype=np.float32)
        self._goals = np.zeros((num_envs, goal_dim), dtype=np.float32)
        self._t = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _reset_copy(self, i: int, seed: Optional[int]) -> None:
        # What the single env's reset does: its generator draws the task's reset seed, then
        # the goal's index.
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        rng = self._rngs[i]
        self._states[i] = self._vec.reset_one(i, int(rng.integers(2**63)))
        self._goals[i] = self._goal_table[int(rng.integers(len(self._goal_table)))]
        self._t[i] = 0

    def _obs(self) -> np.ndarray:
        return np.concatenate([self._states, self._goals], axis=1)

    def _infos(self, success: np.ndarray) -> dict:
        return {"is_success": success.copy(), "_is_success": np.ones(self.num_envs, dtype=bool)}

    def reset(
        self,
        *,
        seed: Union[int, Sequence[Optional[int]], None] = None,
        options: Optional[dict] = None,
    ):
        """Resets every copy; ``seed`` as ``SyncVectorEnv`` takes it. No options."""
        if options:
            raise ValueError(f"options: {sorted(options)}: ContinuousVectorEnv takes none")
        if seed is None:
            seeds: List[Optional[int]] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} envs")
        for i, s in enumerate(seeds):
            self._reset_copy(i, s)
        self._autoreset[:] = False
        return self._obs(), self._infos(self._judge())

    def _judge(self) -> np.ndarray:
        # Each copy's success where it stands: a step with no copy active.
        idle = np.zeros((self.num_envs, self._act_dim), dtype=np.float32)
        _, _, success = self._vec.step(
            idle.tobytes(), self._goals.tobytes(), bytes(self.num_envs)
        )
        return np.frombuffer(success, dtype=np.uint8).astype(bool)

    def step(self, actions: Any):
        """Steps every copy; copies that ended on the last step are reset instead."""
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, self._act_dim):
            raise ValueError(
                f"actions: shape {a.shape}: expected ({self.num_envs}, {self._act_dim})"
            )
        a = np.clip(a, -1.0, 1.0)
        restart = self._autoreset.copy()
        for i in np.flatnonzero(restart):
            self._reset_copy(int(i), None)
        active = (~restart).astype(np.uint8)
        states, rewards, success = self._vec.step(
            np.ascontiguousarray(a).tobytes(), self._goals.tobytes(), active.tobytes()
        )
        self._states = np.frombuffer(states, dtype=np.float32).reshape(
            self.num_envs, self._obs_dim
        ).copy()
        rewards = np.frombuffer(rewards, dtype=np.float32).astype(np.float64)
        success = np.frombuffer(success, dtype=np.uint8).astype(bool)
        self._t[~restart] += 1
        terminated = ~restart & (self.terminate_on_success & success)
        truncated = ~restart & ~terminated & (self._t >= self.max_episode_steps)
        rewards[restart] = 0.0
        self._autoreset = terminated | truncated
        return self._obs(), rewards, terminated, truncated, self._infos(success)
