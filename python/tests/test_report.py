"""``risc.report`` and ``risc.plot`` write the bytes ``risc report`` and ``risc plot`` write (the
same library code behind both), and refuse what is not a run directory by name."""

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


def test_report_refuses_a_directory_that_is_not_a_run(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="empty: not a run directory"):
        risc.report([tmp_path / "empty"], tmp_path / "out")
