"""`prepush experiment` as a campaign on a local Ray runtime: interrupted (Ctrl-C after the first rows),
then resumed with --resume, it gives the table of an uninterrupted run."""

from __future__ import annotations

import csv
import json
import runpy
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_prepush.experiments import common
from tests.experiments.conftest import SWITCHING_OBJECTS

TIMING = {"task", "solve_time_s"}      # the columns that differ between two runs of the same tasks
# The switching_quick fixture's run (two of the quick run's three objects, 8 tasks: enough for an
# interrupt part-way with 2 workers), on Ray.
COMMAND = ["experiment", "switching", "--quick", "--objects", ",".join(SWITCHING_OBJECTS), "--backend", "ray",
           "--workers", "2"]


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
def test_switching_on_ray_interrupted_and_resumed_gives_the_uninterrupted_table(tmp_path, switching_quick):
    ray = pytest.importorskip("ray", reason="Ray is not installed (CI installs it: pip install '.[cluster]')")

    # Uninterrupted, in this process (serial: the shared run): the table every backend must give.
    whole_dir = switching_quick.files["csv"].parent
    whole = data_rows(whole_dir / "switching.csv")

    code, err, kept = interrupt_after_first_rows(tmp_path / "parts")
    assert code == 130, err
    assert "--resume" in err.splitlines()[-1]
    assert 1 <= len(kept) < len(whole), "the run was not interrupted part-way; more tasks are needed"
    assert not (tmp_path / "parts" / "switching.md").exists()
    assert (tmp_path / "parts" / "switching.started.json").is_file()
    # Meanwhile EXPERIMENTS.md reports the rows the campaign kept, marked PARTIAL.
    script = runpy.run_path(str(Path(__file__).resolve().parents[2] / "scripts" / "make_experiments_md.py"))
    assert script["main"](["--runs", str(tmp_path / "parts"), "--out", str(tmp_path / "E.md"),
                           "--figures", str(tmp_path / "figs")]) == 0
    section = (tmp_path / "E.md").read_text().split("## Switch reduction")[1].split("\n## ")[0]
    assert "**PARTIAL**" in section and f": {len(kept)} of {len(whole)} tasks done" in section

    # Resumed in this process (the Ctrl-C above needed a process of its own; this needs none): the
    # command starts a Ray runtime of its own and shuts it down.
    from drake_prepush.cli import main

    assert main([*COMMAND, "--out", str(tmp_path / "parts"), "--resume"]) == 0
    assert not ray.is_initialized()
    resumed = data_rows(tmp_path / "parts" / "switching.csv")
    assert without_timing(resumed) == without_timing(whole)
    # The rows kept from the interrupted run were not run again (their measured times are unchanged).
    times = {row["task"]: row["solve_time_s"] for row in resumed}
    assert all(times[row["task"]] == row["solve_time_s"] for row in kept)
    assert table_and_summary(tmp_path / "parts") == table_and_summary(whole_dir)
    assert not (tmp_path / "parts" / "switching.started.json").exists()
    meta = json.loads((tmp_path / "parts" / "switching.json").read_text())
    assert meta["backend"] == "ray" and meta["resume"] is True and "--backend ray --resume" in meta["command"]


# ----------------------------------------------------------------------------- the fast pieces

def test_tables_leave_out_failed_tasks(tmp_path):
    """A failed task's row (its key and error, nothing else) is not a run of the table."""
    from drake_prepush.experiments import switching

    good = {"task": "a", "object": "square", "N": "3", "mu": "0.4", "lambda_kl": "0.0", "instance": "0",
            "switches": "1", "pushers": "0 1", "goal_distance": "1e-05", "reached": "1", "solve_time_s": "0.1",
            "status": "ok", "error": ""}
    rows = [good, dict(good, task="b", lambda_kl="0.1", switches="0", pushers="0"),
            {**{name: "" for name in good}, "task": "c", "error": "ValueError: on purpose"}]
    common.write_csv(tmp_path / "switching.csv", rows)
    assert [row["task"] for row in common.read_results(tmp_path / "switching.csv")] == ["a", "b"]
    header, table = switching.table_from_csv(tmp_path / "switching.csv")
    assert len(table) == 1 and table[0][header.index("all: Delta")] == "1"
    assert table[0][header.index("pairs")] == "1"


def test_task_keys_change_with_any_setting_of_the_task():
    task = {"object": "square", "instance": 0, "start": [0.01, 0.0, 0.1], "mu": 0.4}
    key = common.task_key("square", 0, task=task)
    assert key.startswith("square/0/") and key == common.task_key("square", 0, task=dict(task))
    assert key != common.task_key("square", 0, task=dict(task, mu=0.5))
    assert key != common.task_key("square", 0, task=dict(task, start=[0.01, 0.0, 0.2]))


def test_campaign_options_reach_the_command_line_and_bad_ones_are_one_line(tmp_path, capsys):
    from drake_prepush.cli import main

    assert common.command_line("budget", True, Path("out"), 2, 0) == (
        "prepush experiment budget --quick --out out --workers 2")
    assert common.command_line("budget", False, Path("out"), 2, 3, "ray", "10.0.0.5:6379", True) == (
        "prepush experiment budget --out out --workers 2 --seed 3 --backend ray --address 10.0.0.5:6379 --resume")
    assert main(["experiment", "switching", "--backend", "process", "--address", "127.0.0.1:1",
                 "--out", str(tmp_path)]) == 2
    assert "--address '127.0.0.1:1': needs --backend ray or auto" in capsys.readouterr().err
    # Nobody listens on port 1: one line at once (Ray itself would retry for a minute), or Ray is missing.
    assert main(["experiment", "switching", "--quick", "--objects", "square", "--address", "127.0.0.1:1",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]      # after the progress bar's first line
    assert err.startswith("prepush experiment: error: --") and ("no Ray cluster answers" in err
                                                                or "Ray is not installed" in err)
    assert not (tmp_path / "switching.started.json").exists()      # nothing ran: not reported as partial


def test_ctrl_c_exits_130_with_the_resume_hint(monkeypatch, tmp_path, capsys):
    from drake_prepush.cli import main
    from drake_prepush.commands import experiment

    seen = {}

    def interrupted(out_dir, **kwargs):
        seen.update(kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "runner", lambda name: interrupted)
    assert main(["experiment", "variables", "--out", str(tmp_path), "--resume", "--backend", "serial"]) == 130
    assert "run the same command again with --resume" in capsys.readouterr().err
    assert seen["backend"] == "serial" and seen["resume"] is True and seen["address"] is None


@pytest.mark.slow
def test_failed_tasks_are_reported_left_out_and_run_again_on_resume(monkeypatch, tmp_path):
    """switching --quick on the square in this process, one task failing: its row has the error, the
    table is of the others, the summary says so; --resume runs only that task."""
    from drake_prepush.experiments import switching

    real, ran = switching._task, []

    def failing(task):
        ran.append((task["mu"], task["lambda_kl"]))
        if ran[-1] == (1.0, 0.0):
            raise RuntimeError("solver crashed")
        return real(task)

    monkeypatch.setattr(switching, "_task", failing)
    result = switching.run_switching(tmp_path, quick=True, workers=1, objects=["square"], steps=(2,))
    rows = common.read_csv(result.files["csv"])
    assert len(ran) == 4 and [row["error"] for row in rows if row["error"]] == ["RuntimeError: solver crashed"]
    header, table = switching.table_from_csv(result.files["csv"])
    assert table[-1][header.index("pairs")] == "0 (1 failed)"     # mu = 1.0: the plan without KL is missing
    assert any("1 of 4 tasks failed" in line and "--resume" in line for line in result.summary)
    assert "1 of 4 tasks failed" in result.files["md"].read_text()

    ran.clear()
    monkeypatch.setattr(switching, "_task", lambda task: ran.append(task["mu"]) or real(task))
    again = switching.run_switching(tmp_path, quick=True, workers=1, objects=["square"], steps=(2,), resume=True)
    rows_again = common.read_csv(again.files["csv"])
    assert ran == [1.0] and "error" not in rows_again[0] and len(rows_again) == 4
    assert again.rows[-1][header.index("pairs")] == "1"
    # The three finished tasks were kept as they were.
    kept = [r for r in rows_again if (r["mu"], r["lambda_kl"]) != ("1.0", "0.0")]
    assert kept == [{k: v for k, v in r.items() if k != "error"} for r in rows if r["error"] == ""]


def test_an_experiments_own_options_are_named_in_its_command_line(monkeypatch):
    from drake_prepush.commands.experiment import option_text

    text = option_text({"kinds": ["friction", "all"], "pairs_per_object": 10})
    assert text == " --kinds friction,all --pairs 10"
    monkeypatch.setattr(common, "COMMAND_OPTIONS", text)
    assert common.command_line("robustness", False, Path("rob"), 2, 0, resume=True) == (
        "prepush experiment robustness --kinds friction,all --pairs 10 --out rob --workers 2 --resume")
