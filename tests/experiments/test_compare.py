"""prepush compare: relaxation vs exact program on seeded instances (rows, summary, files)."""

import csv

import pytest
from pydrake.solvers import SnoptSolver

from drake_prepush.experiments import compare
from drake_prepush.cli import main
from drake_prepush.commands.compare import COLUMNS
from drake_prepush.scenario import load_scenario

pytestmark = pytest.mark.skipif(not SnoptSolver().available(), reason="SNOPT is not in this Drake build")


@pytest.fixture(scope="module")
def rows():
    scenario = load_scenario("square")
    return compare.compare(scenario, instances=2, seed=5, steps=2, scip_solver=False)


@pytest.mark.slow
def test_rows_hold_every_method_and_a_consistent_verdict(rows):
    assert [row["instance"] for row in rows] == [0, 1]
    for row in rows:
        assert row["bnb_status"] == "locally_optimal" and row["bnb_sequence"].count("-") == 1
        assert row["relaxed_cost"] is not None and row["bnb_cost"] is not None
        assert row["exact_cost"] == row["bnb_cost"]
        assert row["within_tol"] == (row["relaxed_cost"] <= 1.01 * row["exact_cost"])
        assert row["agree"] == (row["relaxed_sequence"] == row["bnb_sequence"])
        assert row["relaxed_minus_exact"] == pytest.approx(row["relaxed_cost"] - row["exact_cost"])
        assert row["time_ratio"] == pytest.approx(row["bnb_time_s"] / row["relaxed_time_s"])
        assert row["bnb_check_ok"] and row["relaxed_check_ok"]
        assert "scip_status" not in row


@pytest.mark.slow
def test_summary_counts_the_rows(rows):
    summary = compare.summarise(rows)
    assert summary["instances"] == 2
    assert summary["within_tol_fraction"] == sum(r["within_tol"] for r in rows) / 2
    assert summary["scip_run"] == 0 and summary["scip_certified"] == 0
    assert summary["median_bnb_time_s"] > 0


def test_same_seed_same_instances():
    scenario = load_scenario("square")
    first = compare.sample_instances(scenario, 3, 9)
    second = compare.sample_instances(scenario, 3, 9)
    assert all((a == c).all() and (b == d).all() for (a, b), (c, d) in zip(first, second))


def test_command_writes_csv_and_table(tmp_path, capsys):
    code = main(["compare", "--scenario", "square", "--instances", "1", "--seed", "2", "--steps", "2",
                 "--no-scip", "--out", str(tmp_path)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "relaxation within 1% of the exact cost:" in printed and "median time ratio" in printed
    with open(tmp_path / "compare_square.csv") as stream:
        table = list(csv.DictReader(stream))
    assert len(table) == 1 and list(table[0]) == COLUMNS
    assert table[0]["bnb_status"] == "locally_optimal"
    text = (tmp_path / "compare_square.md").read_text()
    assert "| # | relaxed seq |" in text and "local" in text


def test_command_rejects_bad_input(capsys):
    assert main(["compare", "--instances", "0"]) == 2
    assert "--instances 0: expected an integer >= 1" in capsys.readouterr().err
    assert main(["compare", "--scip-time", "-1"]) == 2


def test_exact_reached_is_the_reach_of_the_lower_cost_exact_plan():
    row = {"exact_cost": 0.2, "bnb_cost": 0.3, "bnb_reached": True, "scip_cost": 0.2, "scip_reached": False}
    assert compare.exact_reached(row) is False            # SCIP's plan is the exact one, and stops short
    assert compare.exact_reached({**row, "scip_cost": 0.4, "exact_cost": 0.3}) is True
    assert compare.exact_reached({"exact_cost": None, "bnb_cost": None, "bnb_reached": False}) is False


def test_summary_separates_misses_where_the_exact_optimum_stops_short():
    base = {"relaxed_cost": 0.1, "relaxed_reached": True, "relaxed_sequence": "0-1", "bnb_sequence": "0-0",
            "agree": False, "time_ratio": 1.0, "bnb_time_s": 1.0, "bnb_cpu_s": 1.0, "cpu_ratio": 1.0,
            "relaxed_time_s": 1.0, "bnb_reached": False}
    rows = [{**base, "within_tol": False, "bnb_cost": 0.01, "exact_cost": 0.01},                     # short
            {**base, "within_tol": False, "bnb_cost": 0.05, "exact_cost": 0.05, "bnb_reached": True},
            {**base, "within_tol": True, "bnb_cost": 0.1, "exact_cost": 0.1, "bnb_reached": True}]
    summary = compare.summarise(rows)
    assert summary["misses"] == 2 and summary["misses_exact_short"] == 1
    assert summary["exact_reached"] == 2 and summary["within_tol_where_exact_reached"] == 1
