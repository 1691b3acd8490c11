"""``risc.report``, ``risc.plot`` and ``risc.sweep`` write the bytes ``risc report``, ``risc plot``
and ``risc sweep`` write (the same library code behind both), and refuse what is not a run directory
by name."""

import os
import subprocess
from pathlib import Path

import pytest

import risc

RISC_BIN = os.environ.get("RISC_BIN", "risc")
REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "assets" / "results"
PAPER = REPO / "assets" / "paper"


def _files(d):
    return {p.relative_to(d): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _cli(*args):
    subprocess.run([RISC_BIN, *map(str, args)], check=True, capture_output=True)


def test_report_writes_what_the_cli_writes(tmp_path):
    runs = sorted((RESULTS / "tabletop" / "runs").iterdir())
    md = risc.report(runs, tmp_path / "py", paper=PAPER, compare_paper=PAPER, window=1)
    _cli("report", *runs, "--out", tmp_path / "cli", "--paper", PAPER,
         "--compare-paper", PAPER, "--window", "1")
    py, cli = _files(tmp_path / "py"), _files(tmp_path / "cli")
    assert py == cli and len(py) > 8
    assert md.startswith((tmp_path / "py" / "paper.md").read_text())
    assert md.endswith((tmp_path / "py" / "runs.md").read_text())


def test_plot_writes_what_the_cli_writes(tmp_path):
    run = RESULTS / "four-rooms" / "runs" / "four-rooms-risc-paper-s0"
    files = risc.plot([run], tmp_path / "py", steps=[10000, 50000])
    assert risc.plot(run, tmp_path / "default") and _files(tmp_path / "default")
    _cli("plot", run, "--out", tmp_path / "cli", "--steps", "10000", "--steps", "50000")
    assert _files(tmp_path / "py") == _files(tmp_path / "cli")
    assert {f.suffix for f in files} == {".svg", ".png"} and all(f.exists() for f in files)


def test_report_refuses_a_directory_that_is_not_a_run_and_calls_that_do_nothing(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="empty: not a run directory"):
        risc.report([tmp_path / "empty"], tmp_path / "out")
    with pytest.raises(ValueError, match="nothing to report"):
        risc.report([], tmp_path / "out")
    with pytest.raises(ValueError, match="no run directories to plot"):
        risc.plot([], tmp_path / "out")
    with pytest.raises(ValueError, match="workers"):
        risc.sweep(REPO / "assets" / "sweeps" / "slurm-demo.toml", workers=0)


def test_sweep_on_threads_writes_what_the_cli_sweep_writes(tmp_path):
    body = """
[[group]]
methods = ["risc", "fbrl"]
seeds = [3]
steps = 800
set = ["agent.min_replay_history=200", "test_frequency=400", "vis_frequency=400",
       "agent.representation_net.channels=[4]", "agent.representation_net.mlp_layers=[8]"]

[[group]]
methods = ["risc"]
seeds = [4]
steps = 100
set = ["agent.batch_size=0"]
"""
    for name in ("py", "cli"):
        (tmp_path / f"{name}.toml").write_text(
            f'name = "{name}"\nout = "{tmp_path / name}"\n' + body)
    status = risc.sweep(tmp_path / "py.toml", workers=2)
    ok = ["four-rooms-fbrl-paper-s3", "four-rooms-risc-paper-s3"]
    assert all(status[r].startswith("done (") for r in ok), status
    bad = status["four-rooms-risc-paper-s4"]
    assert bad.startswith("failed: ") and "agent.batch_size" in bad, bad
    cli = subprocess.run([RISC_BIN, "sweep", str(tmp_path / "cli.toml"), "--workers", "2"],
                         capture_output=True, text=True)
    assert cli.returncode != 0 and "1 run(s) failed" in cli.stderr
    for r in ok:
        for f in ("eval.csv", "phases.csv", "fig3.jsonl"):
            assert (tmp_path / "py" / r / f).read_bytes() == (tmp_path / "cli" / r / f).read_bytes()
        # config.toml: the same but for its first line, which names the build that wrote it.
        py, cli_cfg = ((tmp_path / d / r / "config.toml").read_text().splitlines()[1:]
                       for d in ("py", "cli"))
        assert py == cli_cfg
    # Called again, a sweep skips what is done (and keeps recording the failure).
    again = risc.sweep(tmp_path / "py.toml")
    assert [again[r] for r in ok] == ["done", "done"] and again["four-rooms-risc-paper-s4"] == bad


def test_a_method_registered_from_python_trains_and_reports(tmp_path):
    name = risc.register_method("risc_one_agent_py", colour=(18, 158, 92), base="risc",
                                sharing="shared")
    assert name == "risc_one_agent_py"
    sets = ["agent.min_replay_history=200", "test_frequency=500", "vis_frequency=500",
            "agent.representation_net.channels=[4]", "agent.representation_net.mlp_layers=[8]"]
    run = tmp_path / "four-rooms-risc_one_agent_py-s0"
    summary = risc.train(env="four-rooms", method=name, seed=0, steps=1000, out=run, sets=sets)
    assert summary["method"] == name
    assert 'method = "risc_one_agent_py"' in (run / "config.toml").read_text()
    md = risc.report([run], tmp_path / "report")
    assert "| four-rooms | risc_one_agent_py |" in md
    svg = (tmp_path / "report" / "figures" / "curves-four-rooms.svg").read_text()
    assert "#129E5C" in svg
    with pytest.raises(ValueError, match="no other method has"):
        risc.register_method("risc")
    with pytest.raises(ValueError, match="unknown variant `both`"):
        risc.register_method("risc_bad_py", sharing="both")
    with pytest.raises(ValueError, match="unknown field `colours`"):
        risc.register_method("risc_bad_py", colours="red")
