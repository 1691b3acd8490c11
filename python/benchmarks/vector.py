"""Env steps/s of ``risc.vector.ContinuousVectorEnv`` at N = 1, 16, 256 beside Gymnasium's
``SyncVectorEnv`` over N single envs (random actions, autoreset on, one thread).
``python python/benchmarks/vector.py [task ...]``; the output is a Markdown table."""

import sys
import time

import gymnasium as gym
import numpy as np

import risc
from risc.envs import ContinuousGoalEnv


def rate(env, seconds: float = 2.0) -> float:
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, size=env.action_space.shape).astype(np.float32) for _ in range(64)]
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(actions[steps % 64])
        steps += 1
    return steps * env.num_envs / (time.perf_counter() - t0)


if __name__ == "__main__":
    tasks = sys.argv[1:] or ["tabletop", "door"]
    print("| task | N | risc.vector env steps/s | SyncVectorEnv of N single envs | ratio |")
    print("|---|---|---|---|---|")
    for task in tasks:
        for n in [1, 16, 256]:
            ours = rate(risc.vector.ContinuousVectorEnv(task, n))
            sync = rate(gym.vector.SyncVectorEnv([lambda: ContinuousGoalEnv(task) for _ in range(n)]))
            print(f"| {task} | {n} | {ours:.3g} | {sync:.3g} | {ours / sync:.1f} |")
