"""Env steps/s of every task from Python (Gymnasium ``step`` with random actions), to set beside
``risc bench env`` (the native figure): the boundary's cost. ``python python/benchmarks/envs.py``."""

import time

import gymnasium as gym

import risc  # noqa: F401  (registers the envs)
from risc.envs import ENV_IDS


def steps_per_second(env_id: str, seconds: float = 2.0) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    actions = [env.action_space.sample() for _ in range(256)]
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, terminated, truncated, _ = env.step(actions[n % 256])
        n += 1
        if terminated or truncated:
            env.reset()
    return n / (time.perf_counter() - t0)


if __name__ == "__main__":
    print("| task | Python env steps/s |")
    print("|---|---|")
    for env_id, task in ENV_IDS.items():
        print(f"| {task} | {steps_per_second(env_id):.3g} |")
