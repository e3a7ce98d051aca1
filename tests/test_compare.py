"""prepush compare: relaxation vs exact program on seeded instances (rows, summary, files)."""

import csv

import pytest
from pydrake.solvers import SnoptSolver

from drake_prepush import exact
from drake_prepush.cli import main
from drake_prepush.commands.compare import COLUMNS
from drake_prepush.scenario import load_scenario

pytestmark = pytest.mark.skipif(not SnoptSolver().available(), reason="SNOPT is not in this Drake build")


@pytest.fixture(scope="module")
def rows():
    scenario = load_scenario("square")
    return exact.compare(scenario, instances=2, seed=5, steps=2, scip_solver=False)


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


def test_summary_counts_the_rows(rows):
    summary = exact.summarise(rows)
    assert summary["instances"] == 2
    assert summary["within_tol_fraction"] == sum(r["within_tol"] for r in rows) / 2
    assert summary["scip_run"] == 0 and summary["scip_certified"] == 0
    assert summary["median_bnb_time_s"] > 0


def test_same_seed_same_instances():
    scenario = load_scenario("square")
    first = exact.sample_instances(scenario, 3, 9)
    second = exact.sample_instances(scenario, 3, 9)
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
    assert "--instances 0: expected an integer K >= 1" in capsys.readouterr().err
    assert main(["compare", "--scip-time", "-1"]) == 2
