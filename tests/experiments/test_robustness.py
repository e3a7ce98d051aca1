"""The robustness experiment (drake_prepush.experiments.robustness): its tasks, its table, one task run."""

import csv

import numpy as np
import pytest

from drake_prepush.errors import InputError
from drake_prepush.experiments import robustness
from drake_prepush.systems import WorldPerturbation


def test_tasks_share_a_perturbation_across_modes_and_are_seeded():
    settings = robustness.settings_for(False, objects=["sim_square", "sim_l_shape"], pairs_per_object=2,
                                       kinds=["friction", "all"])
    tasks = robustness.tasks_for(settings, seed=3)
    assert len(tasks) == 2 * 2 * 2 * 3
    assert len({robustness.task_key(t) for t in tasks}) == len(tasks)
    assert tasks == robustness.tasks_for(settings, seed=3)
    assert tasks != robustness.tasks_for(settings, seed=4)
    for start in range(0, len(tasks), 3):
        group = tasks[start:start + 3]
        assert [t["mode"] for t in group] == list(robustness.MODES)
        assert all(t["perturbation"] == group[0]["perturbation"] and t["seed"] == group[0]["seed"] for t in group)
        perturbation = WorldPerturbation(**{k: tuple(v) if k == "com" else v
                                            for k, v in group[0]["perturbation"].items()})
        assert perturbation.friction != 1.0 and (group[0]["kind"] == "all") == (perturbation.mass != 1.0)
    # every object and kind draws its own perturbations
    draws = {(t["object"], t["kind"]): t["perturbation"]["friction"] for t in tasks if t["pair"] == 0}
    assert len(set(draws.values())) == len(draws)


def test_the_quick_settings_are_small_and_bad_ones_name_the_field():
    quick = robustness.settings_for(True)
    assert len(robustness.tasks_for(quick, 0)) <= 6
    with pytest.raises(InputError, match="kind 'wind'"):
        robustness.settings_for(False, kinds=["wind"])
    with pytest.raises(InputError, match="mode 'fast'"):
        robustness.settings_for(False, modes=["fast"])
    with pytest.raises(InputError, match="pairs 0: expected an integer >= 1"):
        robustness.settings_for(False, pairs_per_object=0)


def test_the_command_line_sets_kinds_modes_and_pairs_of_robustness_only():
    import argparse

    from drake_prepush.commands import experiment
    from drake_prepush.experiments.simulation import run_simulation

    parser = argparse.ArgumentParser()
    experiment.add_arguments(parser)
    args = parser.parse_args(["robustness", "--kinds", "friction", "--modes", "closed,replan", "--pairs", "5"])
    chosen = experiment.overrides(args, "robustness", robustness.run_robustness)
    assert chosen == {"kinds": ["friction"], "modes": ["closed", "replan"], "pairs_per_object": 5}
    settings = robustness.settings_for(False, **chosen)
    assert settings["kinds"] == ["friction"] and settings["pairs"] == 5 and len(settings["objects"]) == 4
    with pytest.raises(InputError, match="--kinds: experiment simulation has no such setting"):
        experiment.overrides(args, "simulation", run_simulation)


def _row(mode, distance, failure=""):
    return {"task": f"sim_square/friction/0/{mode}/{distance}", "object": "sim_square", "kind": "friction",
            "mode": mode, "sim_goal_distance": distance, "failure": failure, "plan_error": "",
            "replans": 2 if mode == "replan" else 0, "replans_accepted": 1 if mode == "replan" else 0,
            "planning_time_s": 0.5 if mode == "replan" else 0.0}


def test_the_table_counts_successes_and_failures_from_the_csv(tmp_path):
    distances = {"open": [1e-3, 7e-3], "closed": [4e-4, 1e-3], "replan": [1e-4, 3e-4]}
    rows = [_row(mode, d) for mode, ds in distances.items() for d in ds] + [_row("replan", 1e-5, "dropped")]
    # a task that raised: only its key and the error (campaign.run_campaign)
    rows.append({"task": "sim_square/friction/1/open", "error": "TypeError: boom"})
    distances["open"].append(float("inf"))
    path = tmp_path / "robustness.csv"
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=[*rows[0], "error"], restval="")
        writer.writeheader()
        writer.writerows(rows)
    header, table = robustness.table_from_csv(path)
    by_mode = {row[2]: dict(zip(header, row)) for row in table}
    for mode, ds in distances.items():
        cells = by_mode[robustness.MODE_LABELS[mode]]
        n = len(ds) + (mode == "replan")
        assert cells["runs"] == str(n)
        # a diverged run fails both thresholds, whatever its last distance
        assert cells["success @ 5e-4"] == f"{sum(d <= 5e-4 for d in ds)}/{n}"
        assert cells["success @ 6e-3"] == f"{sum(d <= 6e-3 for d in ds)}/{n}"
    assert by_mode["re-planning"]["re-plans (accepted)"] == "6 (3)"
    assert np.isinf(robustness.final_distances([_row("open", 1e-5, "dropped")])[0])


@pytest.mark.slow
def test_one_task_runs_a_short_plan_on_a_perturbed_world():
    task = {"object": "sim_square", "kind": "friction", "pair": 0, "mode": "replan", "seed": 1,
            "start": [0.0, -0.02, 0.0], "goal": [0.008, -0.02, 0.0],
            "perturbation": {"friction": 0.75, "finger": 1.0, "force": 1.0, "mass": 1.0, "com": [0.0, 0.0],
                             "pad": 1.0}}
    row = robustness.robustness_task(task)
    assert row["perturbation"] == "friction=0.75" and row["planned_reached"]
    assert row["failure"] == "" and row["sim_goal_distance"] <= 6e-3
    assert row["replans"] >= row["replans_accepted"] >= 0 and row["sim_time_s"] > 0
    assert set(robustness.COLUMNS) <= set(row)


def test_run_robustness_writes_its_csv_table_and_figure_through_the_campaign(tmp_path, monkeypatch):
    # The task itself (a simulation) is replaced by a stand-in: this checks the run's wiring (the campaign,
    # its CSV, the report and the files), which the task test above does not reach.
    def fake_task(task):
        distance = {"open": 7e-4, "closed": 3e-4, "replan": 1e-4}[task["mode"]]
        return {**_row(task["mode"], distance), "task": robustness.task_key(task), "pair": task["pair"]}

    monkeypatch.setattr(robustness, "robustness_task", fake_task)
    result = robustness.run_robustness(tmp_path, quick=True, workers=1, backend="serial")
    names = {path.name for path in tmp_path.iterdir()}
    assert {"robustness.csv", "robustness.md", "robustness.png", "robustness.json"} <= names
    assert "robustness.started.json" not in names
    table = (tmp_path / "robustness.md").read_text()
    assert "re-planning" in table and "open loop" in table
    assert result is not None
