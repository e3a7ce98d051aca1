"""`prepush experiment` as a campaign on a local Ray runtime: interrupted (Ctrl-C after the first rows),
then resumed with --resume, it gives the table of an uninterrupted run."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_prepush.experiments import common

TIMING = {"task", "solve_time_s"}      # the columns that differ between two runs of the same tasks
COMMAND = ["experiment", "switching", "--quick", "--backend", "ray", "--workers", "2"]


def prepush(*args, **popen) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "drake_prepush.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **popen)


def data_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def interrupt_after_first_rows(out: Path) -> tuple[int, str, list[dict]]:
    """Runs COMMAND into `out` and sends it Ctrl-C (SIGINT) once its CSV has a row: (exit code, stderr,
    the rows it had kept)."""
    process = prepush(*COMMAND, "--out", str(out), start_new_session=True)
    deadline = time.monotonic() + 240
    while not data_rows(out / "switching.csv") and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    return process.returncode, err, data_rows(out / "switching.csv")


def table_and_summary(out: Path) -> tuple:
    header, rows = common.parse_markdown_table((out / "switching.md").read_text())
    summary = [line for line in (out / "switching.md").read_text().splitlines() if line.startswith("N = ")]
    return header, rows, summary


def without_timing(rows: list[dict]) -> list[dict]:
    return [{name: text for name, text in row.items() if name not in TIMING} for row in rows]


@pytest.mark.slow
def test_switching_on_ray_interrupted_and_resumed_gives_the_uninterrupted_table(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (CI installs it: pip install '.[cluster]')")
    from drake_prepush.experiments.switching import run_switching

    # Uninterrupted, in this process: the table every backend must give.
    run_switching(tmp_path / "whole", quick=True, workers=1, backend="serial")
    whole = data_rows(tmp_path / "whole" / "switching.csv")

    code, err, kept = interrupt_after_first_rows(tmp_path / "parts")
    assert code == 130, err
    assert "--resume" in err.splitlines()[-1]
    assert 1 <= len(kept) < len(whole), "the run was not interrupted part-way; more tasks are needed"
    assert not (tmp_path / "parts" / "switching.md").exists()
    assert (tmp_path / "parts" / "switching.started.json").is_file()      # reported as PARTIAL meanwhile

    process = prepush(*COMMAND, "--out", str(tmp_path / "parts"), "--resume", env=dict(os.environ))
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err
    resumed = data_rows(tmp_path / "parts" / "switching.csv")
    assert without_timing(resumed) == without_timing(whole)
    # The rows kept from the interrupted run were not run again (their measured times are unchanged).
    times = {row["task"]: row["solve_time_s"] for row in resumed}
    assert all(times[row["task"]] == row["solve_time_s"] for row in kept)
    assert table_and_summary(tmp_path / "parts") == table_and_summary(tmp_path / "whole")
    assert not (tmp_path / "parts" / "switching.started.json").exists()
    meta = json.loads((tmp_path / "parts" / "switching.json").read_text())
    assert meta["backend"] == "ray" and meta["resume"] is True and "--backend ray --resume" in meta["command"]
