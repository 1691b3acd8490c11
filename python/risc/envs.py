"""Every task as a Gymnasium environment.

Continuous tasks (``risc/Tabletop-v0``, ``risc/TabletopPhysics-v0``, ``risc/PointMass-v0``,
``risc/Door-v0``, ``risc/Peg-v0``, ``risc/Minitaur-v0``): observations are EARL's concatenation
``state ⊕ goal`` (``float32``), actions ``Box(-1, 1)``; ``reset`` draws the initial state from
the task's distribution and the goal uniformly from its goal states (``options={"goal_index": i}``
picks one); ``terminated`` is success (the goal was reached: a true terminal state),
``truncated`` is the evaluation horizon of the task's paper preset (EARL's ``eval_horizon``,
``max_episode_steps`` to change it). ``info`` has ``is_success``, ``state`` and ``goal``.

4rooms (``risc/FourRooms-v0``): observations are ``(agent cell, goal cell)`` as
``MultiDiscrete([361, 361])`` (cells are ``row · 19 + column``), four actions (right, down,
left, up), the start (1, 1) and the goal (17, 17), 100 steps.

``render()`` (``render_mode="rgb_array"``) draws the scene the playground draws.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native

#: Gymnasium id → the task's name in ``risc`` (``--env``).
ENV_IDS = {
    "risc/FourRooms-v0": "four-rooms",
    "risc/Tabletop-v0": "tabletop",
    "risc/TabletopPhysics-v0": "tabletop-physics",
    "risc/PointMass-v0": "point-mass",
    "risc/Door-v0": "door",
    "risc/Peg-v0": "peg",
    "risc/Minitaur-v0": "minitaur",
}


def _rgb(data: bytes, width: int, height: int) -> np.ndarray:
    return np.frombuffer(bytes(data), dtype=np.uint8).reshape(height, width, 3).copy()


def goal_spaces(obs_dim: int, goal_dim: int, act_dim: int):
    """A continuous task's observation space (``state ⊕ goal``) and action space (``[-1, 1]``)."""
    observation = spaces.Box(-np.inf, np.inf, shape=(obs_dim + goal_dim,), dtype=np.float32)
    return observation, spaces.Box(-1.0, 1.0, shape=(act_dim,), dtype=np.float32)


def episode_horizon(task: str, max_episode_steps: Optional[int]) -> int:
    """``max_episode_steps``, by default the task's EARL eval horizon; positive."""
    if max_episode_steps is None:
        max_episode_steps = _native.horizons(task)[1]
    if max_episode_steps <= 0:
        raise ValueError(f"max_episode_steps: {max_episode_steps}: expected a positive number")
    return int(max_episode_steps)


class ContinuousGoalEnv(gym.Env):
    """A continuous task of ``risc`` as a goal-conditioned Gymnasium env (see the module docs)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str,
        reward_type: Optional[str] = None,
        max_episode_steps: Optional[int] = None,
        terminate_on_success: bool = True,
        render_mode: Optional[str] = None,
    ) -> None:
        if reward_type is None:
            reward_type = "dense" if task == "minitaur" else "sparse"
        self._task = _native.ContinuousTask(task, reward_type)
        self.task_name = task
        obs_dim, goal_dim, act_dim = self._task.dims
        self._obs_dim, self._goal_dim = obs_dim, goal_dim
        self.observation_space, self.action_space = goal_spaces(obs_dim, goal_dim, act_dim)
        self._goals = np.asarray(self._task.goal_states(), dtype=np.float32)
        self.max_episode_steps = episode_horizon(task, max_episode_steps)
        self.terminate_on_success = terminate_on_success
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r}: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self._state = np.asarray(self._task.state(), dtype=np.float32)
        self._goal = self._goals[0]
        self._t = 0

    def _obs(self) -> np.ndarray:
        return np.concatenate([self._state, self._goal]).astype(np.float32)

    def _info(self, success: bool) -> dict:
        return {"is_success": success, "state": self._state.copy(), "goal": self._goal.copy()}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        options = options or {}
        self._state = np.asarray(
            self._task.reset(int(self.np_random.integers(2**63))), dtype=np.float32
        )
        if "goal" in options:
            goal = np.asarray(options["goal"], dtype=np.float32)
            if goal.shape != (self._goal_dim,):
                raise ValueError(f"options['goal']: expected {self._goal_dim} numbers")
            self._goal = goal
        else:
            i = options.get("goal_index")
            if i is None:
                i = int(self.np_random.integers(len(self._goals)))
            if not 0 <= i < len(self._goals):
                raise ValueError(f"options['goal_index']: {i}: expected 0..{len(self._goals) - 1}")
            self._goal = self._goals[i]
        self._t = 0
        return self._obs(), self._info(self.is_successful())

    def step(self, action: Any):
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(-1), -1.0, 1.0)
        self._state = np.asarray(self._task.step(a.tolist()), dtype=np.float32)
        s, g = self._state.tolist(), self._goal.tolist()
        reward = float(self._task.reward(s, g))
        success = bool(self._task.success(s, g))
        self._t += 1
        terminated = self.terminate_on_success and success
        truncated = not terminated and self._t >= self.max_episode_steps
        return self._obs(), reward, terminated, truncated, self._info(success)

    def is_successful(self, obs: Optional[np.ndarray] = None) -> bool:
        """Whether ``obs`` (``state ⊕ goal``; default: now) is at its goal (EARL's name)."""
        s, g = self._split(obs)
        return bool(self._task.success(s, g))

    def compute_reward(self, obs: Optional[np.ndarray] = None) -> float:
        """The reward of ``obs`` (``state ⊕ goal``; default: now)."""
        s, g = self._split(obs)
        return float(self._task.reward(s, g))

    def _split(self, obs: Optional[np.ndarray]):
        if obs is None:
            return self._state.tolist(), self._goal.tolist()
        o = np.asarray(obs, dtype=np.float32).reshape(-1)
        if o.shape[0] != self._obs_dim + self._goal_dim:
            raise ValueError(f"obs: expected {self._obs_dim + self._goal_dim} numbers")
        return o[: self._obs_dim].tolist(), o[self._obs_dim :].tolist()

    def set_state(self, state: Any) -> None:
        """Places the task at ``state`` (the goal stays)."""
        self._task.set_state(np.asarray(state, dtype=np.float32).reshape(-1).tolist())
        self._state = np.asarray(self._task.state(), dtype=np.float32)

    def set_goal(self, goal: Any) -> None:
        """Changes the goal in place (the state stays), as a reset-free controller does."""
        g = np.asarray(goal, dtype=np.float32).reshape(-1)
        if g.shape != (self._goal_dim,):
            raise ValueError(f"goal: expected {self._goal_dim} numbers")
        self._goal = g

    def goal_states(self) -> np.ndarray:
        """The forward goals ``[n, goal]``."""
        return self._goals.copy()

    def initial_states(self) -> np.ndarray:
        """The initial states ``[n, state]`` (backward goals)."""
        return np.asarray(self._task.initial_states(), dtype=np.float32)

    def demonstrations(self):
        """``(forward, backward)`` demos as EARL's dicts of arrays, or ``None``."""
        d = self._task.demonstrations()
        if d is None:
            return None

        def table(rows):
            obs, act, rew, term, nxt = zip(*rows)
            return {
                "observations": np.asarray(obs, dtype=np.float32),
                "actions": np.asarray(act, dtype=np.float32),
                "rewards": np.asarray(rew, dtype=np.float32),
                "terminals": np.asarray(term, dtype=bool),
                "next_observations": np.asarray(nxt, dtype=np.float32),
            }

        return table(d[0]), table(d[1])

    def render(self, width: int = 480, height: int = 360):
        if self.render_mode != "rgb_array":
            return None
        return _rgb(self._task.render(self._goal.tolist(), width, height), width, height)


class FourRoomsEnv(gym.Env):
    """4rooms as a goal-conditioned Gymnasium env (see the module docs)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, max_episode_steps: Optional[int] = None, render_mode: Optional[str] = None):
        self._task = _native.FourRoomsTask()
        n = self._task.cell_count
        self.observation_space = spaces.MultiDiscrete([n, n])
        self.action_space = spaces.Discrete(4)
        if max_episode_steps is None:
            max_episode_steps = _native.horizons("four-rooms")[1]
        self.max_episode_steps = int(max_episode_steps)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r}: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self._goal = self._task.goal_states()[0]
        self._t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self._task.agent(), self._goal], dtype=np.int64)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self._task.reset()
        options = options or {}
        if "goal" in options:
            self._goal = int(options["goal"])
            self._task.success(self._task.agent(), self._goal)  # validates the cell
        self._t = 0
        return self._obs(), {"is_success": False}

    def step(self, action: Any):
        cell = self._task.step(int(action))
        success = bool(self._task.success(cell, self._goal))
        self._t += 1
        truncated = not success and self._t >= self.max_episode_steps
        reward = float(self._task.reward(cell, self._goal))
        return self._obs(), reward, success, truncated, {"is_success": success}

    def render(self, width: int = 380, height: int = 380):
        if self.render_mode != "rgb_array":
            return None
        return _rgb(self._task.render(self._goal, width, height), width, height)


def register_envs() -> None:
    """Registers every task with Gymnasium (done on ``import risc``)."""
    for env_id, task in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        if task == "four-rooms":
            gym.register(id=env_id, entry_point="risc.envs:FourRoomsEnv")
        else:
            gym.register(
                id=env_id,
                entry_point="risc.envs:ContinuousGoalEnv",
                vector_entry_point="risc.vector:ContinuousVectorEnv",
                kwargs={"task": task},
            )
