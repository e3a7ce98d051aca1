"""Every experiment in quick mode: files written, table equal to what its CSV says, figures saved.

The tables are checked two ways: against the module's own table_from_csv on the
CSV read back from disk (the Markdown file cannot drift from the CSV), and
against numbers recomputed here directly from the CSV with numpy (so a wrong
aggregation in the module is caught too).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from drake_prepush import mechanics
from drake_prepush.errors import PrepushError
from drake_prepush.experiments import common
from drake_prepush.plan import switch_count

REPO = Path(__file__).resolve().parents[2]


def run_quick(name, out_dir, workers=1, seed=0, **kwargs):
    """run_NAME in quick mode, in this process by default (no worker start-up; the backends are
    test_campaign's)."""
    import importlib
    module = importlib.import_module(f"drake_prepush.experiments.{name}")
    return getattr(module, f"run_{name}")(out_dir, quick=True, workers=workers, seed=seed, **kwargs)


def md_table(result):
    return common.parse_markdown_table(result.files["md"].read_text())


def assert_files(result):
    for key in ("csv", "md", "png", "json"):
        assert result.files[key].is_file(), key
    assert result.files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    meta = json.loads(result.files["json"].read_text())
    assert meta["quick"] is True and meta["command"].startswith(f"prepush experiment {result.name} --quick")


def assert_table_is_csv(result, module, *args):
    header, rows = md_table(result)
    again_header, again_rows = module.table_from_csv(result.files["csv"], *args)
    assert header == [str(h) for h in again_header]
    assert rows == [[str(c) for c in row] for row in again_rows]
    return header, rows


def cell_number(cell: str) -> float:
    """The leading number of a table cell ('1.2e-03 [..]', '3/5' -> 3, 'n/a' -> nan)."""
    head = cell.split()[0].split("/")[0]
    return math.nan if head in ("n/a", "failed") else float(head.rstrip("%"))


# ----------------------------------------------------------------------------- shared pieces

def test_holding_starts_are_seeded_and_hold_the_grasp(t_shape):
    first = common.holding_starts(t_shape, 3, 6)
    assert np.array_equal(first, common.holding_starts(t_shape, 3, 6))
    assert not np.array_equal(first, common.holding_starts(t_shape, 4, 6))
    assert all(mechanics.grasp_margin(t_shape, pose[:2]) > 0 for pose in first)
    assert t_shape.pad_region.contains(first[:, :2]).all()


def _square_with(friction_budget_N):
    from drake_prepush.scenario import load_scenario, scenario_from_dict
    data = load_scenario("square").to_dict()
    data["grasp"]["friction_budget_N"] = friction_budget_N
    return scenario_from_dict(data, "square-weak-grasp")


def test_holding_starts_say_at_once_when_the_grasp_holds_nowhere():
    # 4 N of friction cannot carry the square's 4.9 N weight anywhere: one batch drawn, not forever.
    with pytest.raises(PrepushError, match=r"at 0 of 24 pad positions.*friction budget of 4 N.*friction_budget_N"):
        common.holding_starts(_square_with(4.0), 0, 6)


def test_holding_starts_give_up_after_their_draws_where_the_grasp_holds_a_sliver(monkeypatch):
    scenario = _square_with(0.5 * 9.81 * 1.0001)   # holds within 0.09 mm of the centre of mass across
    assert 0 < mechanics.grasp_holding_half_width(scenario) < 1e-4
    monkeypatch.setattr(common, "HOLDING_DRAWS", 2)
    with pytest.raises(PrepushError, match=r"the grasp holds the object against gravity at \d of 400 pad positions"):
        common.holding_starts(scenario, 0, 50)


def test_task_seeds_are_stable_and_distinct():
    assert common.task_seed(0, "budget", "square", 1) == common.task_seed(0, "budget", "square", 1)
    seeds = {common.task_seed(0, "budget", obj, i) for obj in common.OBJECTS for i in range(20)}
    # Names that share their first bytes (every sim_* object) still get their own seeds.
    assert len({common.task_seed(0, "simulation", obj, 0) for obj in common.SIM_OBJECTS}) == len(common.SIM_OBJECTS)
    assert len(seeds) == 60


def test_switch_count_and_q_metric():
    from drake_prepush.experiments.switching import q_metric
    assert switch_count([0, 0, 1, 1, 2]) == 2
    assert switch_count([3]) == 0 and switch_count([]) == 0 and switch_count("1-1-2".split("-")) == 1
    assert q_metric(20, 17) == pytest.approx(15.0)
    assert math.isnan(q_metric(0, 0))


def test_growth_exponent_recovers_a_power_law():
    from drake_prepush.experiments.scaling import growth_exponent
    sizes = np.array([3, 5, 10, 20, 40])
    assert growth_exponent(sizes, 0.01 * sizes ** 1.7) == pytest.approx(1.7)
    assert math.isnan(growth_exponent([3], [1.0]))


def test_scenarios_with_more_pushers(square):
    from drake_prepush.experiments.scaling import scenario_with_pushers
    assert [p.name for p in scenario_with_pushers(square, 2).pushers] == ["floor", "left_wall"]
    eight = scenario_with_pushers(square, 8)
    assert len(eight.pushers) == 8 and len({p.name for p in eight.pushers}) == 8
    # An inclined face meets the square at one corner: a point contact.
    corner = eight.pushers[4].contacts
    assert np.allclose(corner[0], corner[1])
    with pytest.raises(common.InputError):
        scenario_with_pushers(square, 3)


def test_pusher_friction_and_weights_changes(square):
    changed = common.with_weights(common.with_pusher_friction(square, 0.3), lambda_kl=0.0)
    assert all(p.friction == 0.3 for p in changed.pushers)
    assert changed.weights.lambda_kl == 0.0 and square.weights.lambda_kl == 0.1


def test_budget_reading_of_raw_runs():
    from drake_prepush.experiments.budget import distance_at
    nlp = [{"method": "nlp", "rank": "0", "solve_time_s": "0.02", "goal_distance": "0.01"},
           {"method": "nlp", "rank": "1", "solve_time_s": "0.5", "goal_distance": "0.03"},
           {"method": "nlp", "rank": "2", "solve_time_s": "0.2", "goal_distance": "1e-6"}]
    assert distance_at(nlp, 0.01, 0.05) == 0.05          # nothing fits: still at the start
    assert distance_at(nlp, 0.1, 0.05) == 0.01
    assert distance_at(nlp, 0.3, 0.05) == 1e-6           # the strongest run that fits, not the slowest
    assert distance_at(nlp, 1.0, 0.05) == 1e-6
    rrt = [{"method": "rrt", "rank": str(k), "solve_time_s": t, "goal_distance": d, "cpu_share": "0.5",
            "status": "budget"} for k, (t, d) in enumerate((("0", "0.05"), ("1.0", "0.01"), ("2.0", "0.01")))]
    assert distance_at(rrt, 0.5, 0.05) == 0.05
    assert distance_at(rrt, 1.5, 0.05) == 0.01
    assert distance_at(rrt, 0.6, 0.05, "cpu") == 0.01     # 1.0 s wall at half a core: 0.5 CPU s
    assert math.isnan(distance_at(rrt, 1.5, 0.05, "cpu"))  # beyond the CPU time the run got
    for row in rrt:
        row["status"] = "reached"
    assert distance_at(rrt, 1.5, 0.05, "cpu") == 0.01      # a run that reached the goal keeps its answer


def test_cli_rejects_unknown_experiment_workers_and_settings(capsys):
    from drake_prepush.cli import main
    for argv, text in ((["experiment", "nosuch"], "nosuch"), (["experiment", "budget", "--workers", "0"], "--workers"),
                       (["experiment", "budget", "--pads", "spheres"], "--pads: experiment budget has no such")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert text in err and "error" in err


# ----------------------------------------------------------------------------- the experiments, quick

@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("experiments")


BUDGET_CAP_S = 0.5      # a short cap keeps the test's RRT-MC runs short; the table has d @ 0.01, 0.1 and 0.5 s


@pytest.mark.slow
def test_budget_quick(out_dir):
    from drake_prepush.experiments import budget
    result = run_quick("budget", out_dir, objects=["square", "t_shape"], cap_s=BUDGET_CAP_S, starts=1)
    assert_files(result)
    header, rows = assert_table_is_csv(result, budget, BUDGET_CAP_S, {"square": 1e-4, "t_shape": 1e-4})
    curves = common.read_csv(result.files["csv"])
    raw = budget.history_rows(common.read_csv(out_dir / "budget_runs.csv"))
    for obj in ("square", "t_shape"):
        for method in ("nlp", "rrt"):
            group = [r for r in curves if r["clock"] == "wall" and r["object"] == obj and r["method"] == method]
            # The cap column of the table is the median over the starts at the cap, recomputed here.
            at_cap = [float(r["goal_distance"]) for r in group if float(r["budget_s"]) == BUDGET_CAP_S]
            row = next(r for r in rows if r[0] == "wall" and r[1] == common.OBJECT_LABELS[obj]
                       and r[2] == ("NLP" if method == "nlp" else "RRT-MC"))
            assert cell_number(row[header.index(f"d @ {BUDGET_CAP_S:g} s")]) == pytest.approx(np.median(at_cap),
                                                                                          rel=6e-3)
            for instance in {r["instance"] for r in group}:
                series = sorted((float(r["budget_s"]), float(r["goal_distance"])) for r in group
                                if r["instance"] == instance)
                runs = [r for r in raw if r["object"] == obj and r["method"] == method and r["instance"] == instance]
                if method == "rrt":
                    # Anytime best-so-far: never worse with more budget; at the cap the best node found by
                    # then (an iteration that began before the cap may end after it: not counted).
                    values = [d for _, d in series]
                    assert all(b <= a + 1e-15 for a, b in zip(values, values[1:]))
                    assert values[-1] == pytest.approx(min(float(r["goal_distance"]) for r in runs
                                                           if float(r["solve_time_s"]) <= BUDGET_CAP_S))
                else:
                    # Before the fastest run ends the pad is at the start.
                    fastest = min(float(r["solve_time_s"]) for r in runs)
                    start_d = float(runs[0]["start_distance"])
                    assert all(d == pytest.approx(start_d) for b, d in series if b < fastest)


@pytest.mark.slow
def test_variables_quick(out_dir):
    from drake_prepush.experiments import variables
    result = run_quick("variables", out_dir, steps=2)
    assert_files(result)
    header, rows = assert_table_is_csv(result, variables)
    data = common.read_csv(result.files["csv"])
    assert {r["variables"] for r in data} == set(variables.VARIABLE_SETS)
    for row in rows:
        key = next(k for k, v in variables.LABELS.items() if v == row[0])
        group = [r for r in data if r["variables"] == key and r["object"] == "square"]
        assert cell_number(row[header.index("median time (s)")]) == pytest.approx(
            np.median([float(r["solve_time_s"]) for r in group]), rel=6e-3)
        assert row[header.index("reached")] == f"{sum(r['reached'] == '1' for r in group)}/{len(group)}"


@pytest.mark.slow
def test_switching_quick(switching_quick):
    from drake_prepush.experiments import switching
    result = switching_quick
    assert_files(result)
    header, rows = assert_table_is_csv(result, switching)
    data = common.read_csv(result.files["csv"])
    for row in rows:
        mu = float(row[1])
        plans = [r for r in data if abs(float(r["mu"]) - mu) < 1e-9 and r["switches"] != ""]
        delta = sum(int(r["switches"]) for r in plans if float(r["lambda_kl"]) == 0.0)
        delta_kl = sum(int(r["switches"]) for r in plans if float(r["lambda_kl"]) > 0.0)
        assert int(row[header.index("all: Delta")]) == delta
        assert int(row[header.index("all: Delta_kl")]) == delta_kl
        q = row[header.index("all: Q (%)")]
        assert (q == "n/a") if delta == 0 else float(q) == pytest.approx(100 * (delta - delta_kl) / delta, abs=0.05)
    # The switch counts are those of the plans' pusher sequences.
    for r in data:
        if r["pushers"]:
            assert int(r["switches"]) == switch_count([int(v) for v in r["pushers"].split()])


@pytest.mark.slow
def test_exact_quick(out_dir):
    from drake_prepush.experiments import exact
    result = run_quick("exact", out_dir, scip_time_s=1.0, bnb_time_s=2.0, steps=2)
    assert_files(result)
    header, rows = assert_table_is_csv(result, exact)
    data = common.read_csv(result.files["csv"])
    assert rows[0][header.index("relaxed within 1%")] == \
        f"{sum(r['within_tol'] == '1' for r in data)}/{len(data)}"
    for r in data:
        if r["relaxed_cost"] and r["exact_cost"]:
            within = float(r["relaxed_cost"]) <= 1.01 * float(r["exact_cost"])
            assert (r["within_tol"] == "1") == within


@pytest.mark.slow
def test_scaling_quick(out_dir):
    from drake_prepush.experiments import scaling
    result = run_quick("scaling", out_dir, steps=(2, 4))
    assert_files(result)
    assert_table_is_csv(result, scaling)
    data = common.read_csv(result.files["csv"])
    steps = sorted({int(r["N"]) for r in data if r["sweep"] == "steps"})
    medians = [np.median([float(r["solve_time_s"]) for r in data if r["sweep"] == "steps" and int(r["N"]) == n])
               for n in steps]
    slope = np.polyfit(np.log(steps), np.log(medians), 1)[0]
    line = next(s for s in result.summary if "in N:" in s)
    assert float(line.split("in N:")[1].split()[0]) == pytest.approx(slope, abs=0.006)
    assert {int(r["M"]) for r in data if r["sweep"] == "pushers"} == set(scaling.QUICK_PUSHERS)


@pytest.mark.slow
def test_make_experiments_md(switching_quick, tmp_path):
    """EXPERIMENTS.md is regenerated from the CSVs: a finished run's table is the module's table of its
    CSV, an experiment without a run is listed as not run.

    The runs folder holds the switching run alone (test_switching_quick's): the script's section of a
    finished run is one function for every experiment (its module's report, then the figure), and each
    experiment's report already ran when its quick run finished; redrawing all of them here took 4 s."""
    from drake_prepush.experiments import switching
    import runpy
    import shutil

    runs, made = tmp_path / "runs", switching_quick.files["csv"].parent
    runs.mkdir()
    for suffix in ("csv", "json", "md", "png"):
        shutil.copy(made / f"switching.{suffix}", runs)
    target = tmp_path / "EXPERIMENTS.md"
    script = runpy.run_path(str(REPO / "scripts" / "make_experiments_md.py"))   # in this process: no start-up
    assert script["main"](["--runs", str(runs), "--out", str(target), "--figures", str(tmp_path / "figs")]) == 0
    text = target.read_text()
    section = text.split("## Switch reduction")[1].split("\n## ")[0]
    header, rows = common.parse_markdown_table(section)
    expected_header, expected_rows = switching.table_from_csv(made / "switching.csv")
    assert (header, rows) == (expected_header, expected_rows)
    assert (tmp_path / "figs" / "switching.png").is_file() and (tmp_path / "figs" / "switching.csv").is_file()
    assert "prepush experiment switching --quick" in section
    # Every other experiment has its section, saying it was not run.
    assert text.count(f"Not run in {runs}.") == len(script["SECTIONS"]) - 1


@pytest.mark.slow
def test_simulation_quick(out_dir):
    from drake_prepush.experiments import simulation
    # One pair with small rotations; RRT-MC stops after its first extension (a short plan): the cost is
    # the simulated pushes (about 1 s of CPU per simulated second), not the planning. Seed 347: the
    # pair is 1.0 cm apart, the NLP's three pushes are all on the right wall (no transfer) and RRT-MC's
    # plan is one push, 7 s simulated in all (seed 352's plans, three floor pushes and two, took 11 s).
    result = run_quick("simulation", out_dir, seed=347, rrt_budget_s=0.001, theta_limit_rad=0.02)
    assert_files(result)
    header, rows = assert_table_is_csv(result, simulation)
    data = common.read_csv(result.files["csv"])
    for row in rows:
        method = "nlp" if row[1] == "NLP" else "rrt"
        group = [r for r in data if r["method"] == method]
        ok = [r["failure"] == "" and r["plan_error"] == "" and r["sim_goal_distance"] != ""
              and float(r["sim_goal_distance"]) <= 6e-3 for r in group]
        assert row[header.index("success @ 6e-3")] == f"{sum(ok)}/{len(group)}"


@pytest.mark.parametrize("outcomes, expected_margins, kept", [
    # margin -> (reached, goal distance) of the plan the NLP returns with that margin
    ({0.1: (True, 2e-6)}, [0.1], 0.1),                                        # first reached: kept
    ({0.1: (False, 5e-3), 0.05: (True, 3e-6)}, [0.1, 0.05], 0.05),             # half the margin
    ({0.1: (False, 5e-3), 0.05: (False, 4e-3), 0.0: (True, 1e-6)}, [0.1, 0.05, 0.0], 0.0),
    ({0.1: (False, 5e-3), 0.05: (False, 2e-3), 0.0: (False, 9e-3)}, [0.1, 0.05, 0.0], 0.05),  # none: nearest
])
def test_plan_pair_lowers_the_force_margin_only_when_the_goal_is_missed(monkeypatch, outcomes, expected_margins,
                                                                        kept):
    from drake_prepush import nlp as solve
    from drake_prepush.experiments import simulation

    asked = []

    def fake_plan_nlp(scenario, start, goal, *, seed, options):
        asked.append(options.force_margin)
        reached, distance = outcomes.get(options.force_margin, (True, 1e-6))
        return {"reached": reached, "goal_distance": distance, "force_margin": options.force_margin}, {}

    monkeypatch.setattr(solve, "plan_nlp", fake_plan_nlp)
    plan = simulation.plan_pair("nlp", None, None, None, seed=0, rrt_budget_s=1.0, force_margin=0.1)
    assert asked == expected_margins and plan["force_margin"] == kept
    asked.clear()
    simulation.plan_pair("nlp", None, None, None, seed=0, rrt_budget_s=1.0, force_margin=0.0)
    assert asked == [0.0]              # no margin: the paper's program, once


def test_simulation_table_has_a_row_per_pad_model_when_both_ran(tmp_path):
    """`prepush experiment simulation --pads spheres,hydroelastic`: each plan on both pad models, the
    table one row per object, method and pad model (a pads column), the summary per pad model."""
    from drake_prepush.experiments import simulation

    run = {"object": "sim_square", "method": "nlp", "pair": 0, "start": [0.0, 0.0, 0.0], "goal": [0.0, 0.0, 0.0],
           "reached": True, "planned_distance": 1e-6, "segments": 3, "plan_time_s": 0.1, "tracking_distance": 1e-4,
           "failure": "", "sim_time_s": 2.0, "wall_time_s": 1.0, "realtime_factor": 2.0, "plan_error": ""}
    rows = [dict(run, pads="spheres", sim_goal_distance=4e-4, released_goal_distance=4e-4),
            dict(run, pads="hydroelastic", sim_goal_distance=1e-3, released_goal_distance=2e-3)]
    common.write_csv(tmp_path / "simulation.csv", rows)
    header, table = simulation.table_from_csv(tmp_path / "simulation.csv")
    assert header[2] == "pads" and [row[2] for row in table] == ["spheres", "hydroelastic"]
    assert [row[header.index("success @ 5e-4")] for row in table] == ["1/1", "0/1"]
    assert [row[header.index("success @ 6e-3")] for row in table] == ["1/1", "1/1"]
    _, _, summary, _, _ = simulation.report(tmp_path, {"methods": ["nlp"], "rrt_budget_s": 1.0}, 1)
    assert len(summary) == 2 and "(hydroelastic pads)" in summary[1] and "After the retract: 0/1" in summary[1]
    common.write_csv(tmp_path / "simulation.csv", rows[:1])
    header, table = simulation.table_from_csv(tmp_path / "simulation.csv")
    assert "pads" not in header and len(table) == 1


def test_experiment_options_reach_the_experiment_that_has_them():
    import argparse

    from drake_prepush.commands import experiment
    from drake_prepush.experiments.simulation import run_simulation

    parser = argparse.ArgumentParser()
    experiment.add_arguments(parser)
    args = parser.parse_args(["simulation", "--methods", "nlp", "--pads", "spheres,hydroelastic", "--pairs", "2"])
    assert experiment.overrides(args, "simulation", run_simulation) == {
        "methods": ["nlp"], "pads": ["spheres", "hydroelastic"], "pairs_per_object": 2}
    from drake_prepush.experiments.budget import run_budget
    assert experiment.overrides(args, "budget", run_budget, strict=False) == {}
    with pytest.raises(common.InputError, match="--methods: experiment budget has no such setting"):
        experiment.overrides(args, "budget", run_budget)
