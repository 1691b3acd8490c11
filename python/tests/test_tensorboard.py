"""A run's ``tb/`` read back by TensorBoard's own reader (``EventAccumulator``, from PyPI's
``tensorboard``): every scalar series has the values and steps of ``eval.csv`` and
``phases.csv``; the periodic summary's switch rate is the one ``phases.csv`` gives; the Figure 3
maps are images at ``fig3.jsonl``'s steps; a run killed and resumed holds each step once.

Scalars are float32 in an event file, so a CSV value is compared as ``np.float32(value)``.
"""

import os
import signal
import subprocess
import time

import numpy as np
import pandas as pd
import pytest
from tensorboard.backend.event_processing import event_accumulator as ea

import risc

RISC_BIN = os.environ.get("RISC_BIN", "risc")
ENDS = ("success", "switch", "phase_limit", "env_horizon")
SMALL_4ROOMS = ["test_frequency=500", "vis_frequency=1000", "agent.min_replay_history=200",
                "tensorboard_frequency=500"]


def _read(run_dir):
    # purge_orphaned_data=False: a step written twice stays visible instead of being purged.
    acc = ea.EventAccumulator(str(run_dir / "tb"), purge_orphaned_data=False,
                              size_guidance={ea.SCALARS: 0, ea.IMAGES: 0})
    acc.Reload()
    return acc


def _series(acc, tag):
    return [(e.step, e.value) for e in acc.Scalars(tag)]


def _f32(values):
    return [float(np.float32(v)) for v in values]


def _assert_matches_the_csvs(run_dir, acc):
    evals = pd.read_csv(run_dir / "eval.csv")
    steps = evals["step"].tolist()
    assert _series(acc, "eval/success") == list(zip(steps, _f32(evals["success"])))
    assert _series(acc, "eval/return") == list(zip(steps, _f32(evals["return"])))
    phases = pd.read_csv(run_dir / "phases.csv")
    for d in ("forward", "backward"):
        rows = phases[phases["direction"] == d]
        assert len(rows) >= 2, d
        steps = rows["step"].tolist()
        assert _series(acc, f"phases/{d}/length") == list(zip(steps, _f32(rows["length"])))
        with_p = rows[rows["success_prob"].notna()]
        if len(with_p):
            assert _series(acc, f"phases/{d}/success_prob") == list(
                zip(with_p["step"].tolist(), _f32(with_p["success_prob"])))
        for end in ENDS:
            hits = [1.0 if e == end else 0.0 for e in rows["end"]]
            assert _series(acc, f"phases/{d}/end_{end}") == list(zip(steps, hits)), end
    return phases


def test_a_4rooms_runs_event_file_is_its_csvs_and_maps(tmp_path):
    run_dir = tmp_path / "run"
    risc.train(env="four-rooms", method="risc", seed=4, steps=3000, out=run_dir, sets=SMALL_4ROOMS)
    acc = _read(run_dir)
    phases = _assert_matches_the_csvs(run_dir, acc)

    # train/switch_rate at step t: switches per phase end over the steps (t - 500, t].
    expected = []
    for t in range(500, 3001, 500):
        window = phases[(phases["step"] > t - 500) & (phases["step"] <= t)]
        if len(window):
            expected.append((t, float(np.float32((window["end"] == "switch").mean()))))
    assert _series(acc, "train/switch_rate") == expected
    assert _series(acc, "train/phases")[-1] == (3000, float(len(phases)))
    losses = _series(acc, "agent/forward/q_loss")
    assert [s for s, _ in losses] == [500, 1000, 1500, 2000, 2500, 3000]  # learning from 200
    assert all(np.isfinite(v) and v >= 0 for _, v in losses)

    fig3_steps = pd.read_json(run_dir / "fig3.jsonl", lines=True)["step"].tolist()
    for tag in ("fig3/q_forward", "fig3/success_forward", "fig3/q_backward",
                "fig3/visitation_local", "fig3/visitation_global"):
        images = acc.Images(tag)
        assert [i.step for i in images] == fig3_steps, tag
        assert (images[0].width, images[0].height) == (190, 190)
        assert images[0].encoded_image_string.startswith(b"\x89PNG")


def test_a_sac_runs_agent_scalars_and_the_switch_off(tmp_path):
    sets = ["sac.hidden_units=[32, 32]", "sac.batch_size=32", "sac.min_replay_history=200",
            "test_frequency=500", "test_episodes=2", "tensorboard_frequency=250"]
    risc.train(env="tabletop", method="risc", seed=1, steps=1000, out=tmp_path / "on", sets=sets)
    acc = _read(tmp_path / "on")
    _assert_matches_the_csvs(tmp_path / "on", acc)
    for name in ("critic_loss", "success_loss", "actor_loss", "alpha", "entropy"):
        series = _series(acc, f"agent/shared/{name}")
        assert [s for s, _ in series] == [250, 500, 750, 1000], name
        assert all(np.isfinite(v) for _, v in series), name
    assert all(v > 0 for _, v in _series(acc, "agent/shared/alpha"))

    risc.train(env="tabletop", method="risc", seed=1, steps=300, out=tmp_path / "off",
               sets=["tensorboard=false", "sac.min_replay_history=200"])
    assert not (tmp_path / "off" / "tb").exists()
    with pytest.raises(ValueError, match="tensorboard_frequency"):
        risc.train(env="tabletop", steps=300, out=tmp_path / "bad",
                   sets=["tensorboard=false", "tensorboard_frequency=10"])


def test_a_run_killed_and_resumed_holds_each_step_once(tmp_path):
    run_dir = tmp_path / "killed"
    args = [RISC_BIN, "train", "--env", "four-rooms", "--seed", "5", "--steps", "3000",
            "--out", str(run_dir), "--set", "checkpoint_frequency=500"]
    child = subprocess.Popen(args + [a for s in SMALL_4ROOMS for a in ("--set", s)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not (run_dir / "checkpoint.bin").exists():
        assert time.time() < deadline and child.poll() is None, "no checkpoint appeared"
        time.sleep(0.005)
    time.sleep(0.5)  # past the checkpoint: the killed process wrote steps it will redo
    child.send_signal(signal.SIGKILL)
    child.wait()
    risc.train(resume=run_dir)
    acc = _read(run_dir)
    _assert_matches_the_csvs(run_dir, acc)
    for tag in acc.Tags()["scalars"]:
        steps = [s for s, _ in _series(acc, tag)]
        assert steps == sorted(set(steps)), tag
