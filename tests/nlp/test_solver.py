"""Solver runs: the program cache, the log of solves, IPOPT, the profile script built on them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from drake_prepush import nlp
from drake_prepush.nlp import solver
from drake_prepush.plan import check_plan

from tests.nlp.conftest import SQUARE_START


def test_program_is_built_once(square):
    options = nlp.Options(variables="xi-p-P", num_steps=2)
    first, build = nlp.cached_program(square, options)
    again, rebuilt = nlp.cached_program(square, options)
    assert again is first and rebuilt == 0.0


def test_ipopt_option(square):
    plan, info = nlp.plan_nlp(square, start=SQUARE_START, solver="ipopt")
    assert plan["solver"] == "ipopt"
    assert check_plan(plan).ok
    assert plan["reached"] is True


def test_solve_log_records_every_solve_of_a_plan(square_plan_and_log):
    """solver.SOLVE_LOG (scripts/profile_nlp.py): one record per solve, in pipeline order, whose
    times add up to the plan's solve time; off (None) by default (the fixture sets it for its plan)."""
    plan, info, log = square_plan_and_log
    assert solver.SOLVE_LOG is None                     # the fixture switched it off again
    stages = [record["stage"] for record in log]
    assert stages[:2] == ["blend", "relaxed"] and set(stages[2:]) == {"polish"}
    assert log[1]["status"] == info["relaxed_status"]
    assert sum(record["wall_s"] for record in log) == pytest.approx(plan["solve_time_s"], rel=1e-9)
    assert log[1]["variables"] > log[2]["variables"]   # the polish keeps one pusher per segment


@pytest.mark.slow
def test_profile_script_runs_and_accounts_for_every_stage():
    """scripts/profile_nlp.py on one square start: a table row per pipeline stage it ran."""
    script = Path(__file__).resolve().parents[2] / "scripts" / "profile_nlp.py"
    done = subprocess.run([sys.executable, str(script), "--starts", "1", "--objects", "square"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert any(line.startswith("square, N = 3: 1 plans, 1 reached") for line in lines), done.stdout
    rows = {line.split()[0]: line.split() for line in lines if line.strip().split(" ")[0] in ("blend", "relaxed", "polish")}
    assert set(rows) == {"blend", "relaxed", "polish"}, done.stdout
    assert all(int(row[4]) >= 1 for row in rows.values())          # evaluations were counted
