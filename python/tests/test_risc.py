"""The Python package against the CLI and the tasks' own records.

``RISC_BIN`` names the ``risc`` binary built from the same tree (``.ci/test-all`` sets it).
"""

import json
import os
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gymnasium.utils.env_checker import check_env

import risc
from risc.earl import EARLEnvs
from risc.envs import ENV_IDS, ContinuousGoalEnv

RISC_BIN = os.environ.get("RISC_BIN", "risc")
REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_gymnasium_checker_passes_for_every_task(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    frame = env.unwrapped.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 2, "the scene draws something"


def test_terminated_is_success_and_truncated_is_the_horizon():
    env = gym.make("risc/PointMass-v0", max_episode_steps=5)
    obs, info = env.reset(seed=0, options={"goal_index": 0})
    goal = info["goal"]
    env.unwrapped.set_state(goal)
    obs, r, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and not truncated and info["is_success"] and r == 1.0
    env.reset(seed=0)
    far = env.unwrapped.initial_states()[0]
    ends = []
    for _ in range(5):
        env.unwrapped.set_state(far)
        ends.append(env.step(np.zeros(2, dtype=np.float32))[2:4])
    assert ends == [(False, False)] * 4 + [(False, True)]


@pytest.mark.parametrize("task", ["tabletop", "door"])
def test_a_seeded_episode_observes_what_risc_rollout_writes(tmp_path, task):
    env = gym.make(ENV_IDS_BY_TASK[task]).unwrapped
    obs, info = env.reset(seed=3, options={"goal_index": 0})
    start = env.initial_states()[0]
    env.set_state(start)
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, size=(60, env.action_space.shape[0])).astype(np.float32)
    ours = []
    for a in actions:
        ours.append(env.step(a)[0])
    (tmp_path / "a.txt").write_text("\n".join(" ".join(repr(float(v)) for v in a) for a in actions))
    subprocess.run(
        [RISC_BIN, "rollout", "--env", task, "--actions", str(tmp_path / "a.txt"),
         "--out", str(tmp_path / "r.csv"), "--start-state", " ".join(repr(float(v)) for v in start)],
        check=True, capture_output=True,
    )
    table = pd.read_csv(tmp_path / "r.csv", dtype=str)
    cols = [c for c in table.columns if c.startswith("obs_")]
    theirs = np.array([[np.float32(v) for v in row] for row in table[cols].values])
    assert theirs.shape == (60, env.observation_space.shape[0])
    np.testing.assert_array_equal(np.array(ours), theirs)


ENV_IDS_BY_TASK = {task: env_id for env_id, task in ENV_IDS.items()}


def test_earl_tabletop_demos_replay_to_their_recorded_observations():
    loader = EARLEnvs("tabletop_manipulation")
    forward, backward = loader.get_demonstrations()
    assert forward["observations"].shape == (1278, 12) and backward["actions"].shape == (1256, 3)
    train_env, eval_env = loader.get_envs()
    assert (train_env.max_episode_steps, eval_env.max_episode_steps) == (200000, 200)
    assert loader.get_goal_states().shape == (4, 6)
    np.testing.assert_array_equal(loader.get_initial_states(), [[0.0, 0.0, 2.5, 0.0, -1.0, -1.0]])
    np.testing.assert_array_equal(loader.get_init_states(), loader.get_initial_states())

    def episodes(d):
        ends = np.flatnonzero(d["terminals"]) + 1
        return [range(a, b) for a, b in zip(np.r_[0, ends[:-1]], ends)]

    # Forward episode i from the reset state, then reverse episode i chained from its end
    # (as EARL recorded them): every next observation bit for bit, terminals = success.
    fwd, rev = episodes(forward), episodes(backward)
    assert (len(fwd), len(rev)) == (12, 12)
    replayed = 0
    for f, r in zip(fwd, rev):
        train_env.reset(seed=0, options={"goal": forward["observations"][f[0]][6:]})
        for demos, steps in ((forward, f), (backward, r)):
            train_env.set_goal(demos["observations"][steps[0]][6:])
            for i in steps:
                assert train_env.step(demos["actions"][i])[0].tobytes() == (
                    demos["next_observations"][i].tobytes()
                ), i
                assert train_env.is_successful() == bool(demos["terminals"][i])
                replayed += 1
    assert replayed == 1278 + 1256


def test_version_names_the_build_like_the_cli():
    cli = subprocess.run([RISC_BIN, "--version"], check=True, capture_output=True, text=True)
    name, version = cli.stdout.split()
    assert name == "risc" and risc.__version__ == version
    assert risc.build().startswith(f"risc {version} (") and risc.build().endswith(")")


@pytest.mark.parametrize("task", ["tabletop", "door", "minitaur", "point-mass"])
def test_the_vector_env_is_gymnasiums_sync_vector_env_of_the_single_envs(task):
    n, horizon = 4, 25
    env_id = next(k for k, v in ENV_IDS.items() if v == task)
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=horizon)
    assert isinstance(vec, risc.vector.ContinuousVectorEnv)
    ref = gym.vector.SyncVectorEnv(
        [lambda: ContinuousGoalEnv(task, max_episode_steps=horizon) for _ in range(n)],
        autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
    )
    assert vec.single_observation_space == ref.single_observation_space
    assert vec.single_action_space == ref.single_action_space
    (o1, i1), (o2, i2) = vec.reset(seed=5), ref.reset(seed=5)
    assert np.array_equal(o1, o2) and np.array_equal(i1["is_success"], i2["is_success"])
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(3 * horizon):
        a = rng.uniform(-1, 1, size=vec.action_space.shape).astype(np.float32)
        got, want = vec.step(a), ref.step(a)
        for x, y, what in zip(got[:4], want[:4], ["obs", "reward", "terminated", "truncated"]):
            assert x.dtype == y.dtype and np.array_equal(x, y), what
        assert np.array_equal(got[4]["is_success"], want[4]["is_success"])
        ends += int(np.sum(got[2] | got[3]))
    assert ends >= 2 * n, "the autoreset path was taken"
    with pytest.raises(ValueError, match="actions"):
        vec.step(np.zeros((n + 1, vec.single_action_space.shape[0]), dtype=np.float32))
    with pytest.raises(ValueError, match="num_envs"):
        risc.vector.ContinuousVectorEnv(task, 0)


def _small_4rooms():
    return ["test_frequency=500", "vis_frequency=1000", "agent.min_replay_history=200"]


def test_train_writes_the_bytes_the_cli_writes(tmp_path):
    summary = risc.train(env="four-rooms", method="risc", seed=2, steps=1500,
                         out=tmp_path / "py", sets=_small_4rooms())
    subprocess.run(
        [RISC_BIN, "train", "--env", "four-rooms", "--method", "risc", "--seed", "2",
         "--steps", "1500", "--out", str(tmp_path / "cli")]
        + [a for s in _small_4rooms() for a in ("--set", s)],
        check=True, capture_output=True,
    )
    for name in ["eval.csv", "phases.csv", "fig3.jsonl"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    py_cfg = (tmp_path / "py" / "config.toml").read_text().splitlines()
    cli_cfg = (tmp_path / "cli" / "config.toml").read_text().splitlines()
    assert py_cfg[0].startswith("# Config of this run (risc ") and py_cfg[1:] == cli_cfg[1:]
    cli_summary = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for s in (summary, cli_summary):
        s.pop("timing")
    assert summary == cli_summary and summary["steps"] == 1500

    run = risc.load_run(tmp_path / "py")
    frame = pd.DataFrame(run.eval)
    assert list(frame.columns) == ["step", "success", "return", "success_all_states"]
    assert frame["step"].tolist() == [500, 1000, 1500, 1501]
    phases = pd.DataFrame(run.phases)
    assert set(phases["direction"]) <= {"forward", "backward"} and len(phases) > 5
    assert run.config["method"] == "risc" and run.summary["seed"] == 2

    # A finished run resumed is finished; a new run in the same directory is refused.
    assert risc.train(resume=tmp_path / "py")["steps"] == 1500
    with pytest.raises(ValueError, match="already holds a run"):
        risc.train(env="four-rooms", steps=1500, out=tmp_path / "py")


def test_a_diverging_run_raises_floating_point_error_naming_the_step(tmp_path):
    with pytest.raises(FloatingPointError, match=r"training diverged at step \d+: the .* Q loss"):
        risc.train(env="four-rooms", steps=1500, out=tmp_path / "nan",
                   sets=_small_4rooms() + ["agent.lr=1e20"])
    assert not (tmp_path / "nan" / "summary.json").exists()


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda: risc.train(env="nope"), "env"),
        (lambda: risc.train(env="four-rooms", method="medal"), "method"),
        (lambda: risc.train(env="tabletop", sets=["sac.batch_size=0"]), "sac.batch_size"),
        (lambda: risc.train(env="tabletop", sets=["agent.lr=0.1"]), "agent"),
        (lambda: risc.train(env="four-rooms", resume="x", sets=["seed=1"]), "resume"),
        (lambda: risc._native.ContinuousTask("tabletop").step([1.0]), "action"),
        (lambda: risc._native.ContinuousTask("tabletop").step([1.0, float("nan"), 0.0]), "action"),
        (lambda: risc._native.ContinuousTask("minitaur", "sparse"), "reward_type"),
        (lambda: risc._native.FourRoomsTask().step(4), "action"),
        (lambda: risc._native.FourRoomsTask().set_cell(0), "wall"),
        (lambda: gym.make("risc/Door-v0", max_episode_steps=0), "max_episode_steps"),
        (lambda: EARLEnvs("sawyer_kitchen"), "env"),
        (lambda: risc.check_config(env="tabletop", preset="fast"), "preset"),
    ],
)
def test_bad_arguments_raise_python_errors_naming_them(call, needle):
    with pytest.raises(ValueError, match=needle):
        call()


def test_check_config_prints_the_effective_config():
    text = risc.check_config(env="tabletop", method="fbrl")
    assert 'method = "fbrl"' in text and "trunc_as_terminal = true" in text


def test_the_originals_yaml_configs_read_as_they_are():
    text = risc.check_config(config=REPO / "assets" / "rlhive" / "risc_tm.yaml")
    assert 'env = "tabletop"' in text and "trunc_as_terminal = false" in text
    with pytest.raises(ValueError, match="kwargs.replay_ratio.*no counterpart"):
        bad = (REPO / "assets" / "rlhive" / "risc_4r.yaml").read_text().replace(
            "  seed: 0\n", "  seed: 0\n  replay_ratio: 4\n"
        )
        assert "replay_ratio" in bad
        path = REPO / "target" / "bad_config.yaml"
        path.write_text(bad)
        risc.check_config(config=path)
