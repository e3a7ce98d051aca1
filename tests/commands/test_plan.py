"""`prepush plan` and `prepush check`: summary, files, and the exit codes 0 / 1 / 2."""

from __future__ import annotations

import json

import pytest

from drake_prepush.cli import main
from drake_prepush.plan import check_plan, load_plan

START = "0.015,-0.012,0.05"


@pytest.mark.slow
def test_plan_reaches_writes_files_and_checks(tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    code = main(["plan", "--scenario", "square", "--start", START, "--out", str(out), "--plot", str(png)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert text.splitlines()[1].startswith("reached the goal (d = "), text   # the verdict leads
    for expected in ("<= epsilon 1e-04", "relaxed solve k", "polish k", "solve time", "pushers (3 segments)",
                     "planned in "):
        assert expected in text
    assert "did not reach" not in text
    plan = load_plan(out)
    assert plan["reached"] is True and check_plan(plan).ok
    assert png.stat().st_size > 10_000
    assert main(["check", str(out)]) == 0
    assert "every check passes; reached the goal" in capsys.readouterr().out


def test_negative_numbers_and_steps(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", "square", "--start", START, "--goal", "-0.01,-0.02,-0.05",
                 "--steps", "2", "--variables", "xi-p-P", "--out", str(out)])
    assert code in (0, 1)
    plan = load_plan(out)
    assert len(plan["segments"]) == 2 and plan["goal"] == [-0.01, -0.02, -0.05]
    assert plan["reached"] == (code == 0)
    assert check_plan(plan).ok


@pytest.mark.parametrize("args, message", [
    (["--start", "0.2,0,0"], "--start"),                 # off the object
    (["--goal", "0,0,1.5"], "theta"),                    # beyond the angle limit
    (["--start", "0.01,abc,0"], "--start"),              # malformed number
    (["--start", "0.01,0"], "3 comma-separated"),        # wrong count
    (["--steps", "0"], "--steps"),
    (["--steps", "two"], "--steps"),
    (["--scenario", "triangle"], "unknown scenario"),
    (["--force-margin", "0.25"], "--force-margin 0.25: expected a fraction of the total edge force in [0, 0.25)"),
    (["--force-margin", "-0.1"], "--force-margin -0.1"),
    (["--force-margin", "nan"], "--force-margin nan"),
    (["--method", "rrt", "--force-margin", "0.1"], "applies to --method nlp only"),
    (["--switch-polishes", "-1"], "--switch-polishes -1: expected an integer >= 0"),
    (["--method", "rrt", "--switch-polishes", "2"], "--switch-polishes 2: applies to --method nlp only"),
    (["--constant-sequences", "-2"], "--constant-sequences -2: expected an integer >= 0"),
    (["--method", "rrt", "--constant-sequences", "0"], "--constant-sequences 0: applies to --method nlp only"),
    (["--method", "rrt", "--pipeline", "paper"], "--pipeline 'paper': applies to --method nlp only"),
    (["--budget", "0"], "--budget 0"),
    (["--method", "minlp", "--budget", "-1"], "--budget -1"),
])
def test_bad_input_exits_2_with_one_line(args, message, capsys):
    assert main(["plan", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


def test_unreached_plan_exits_1_and_says_so(tmp_path, capsys):
    # One segment cannot take the pad across the square and rotate it: a plan, but not reached.
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", "square", "--start", "0.035,0.035,0.4", "--goal", "-0.035,-0.035,-0.4",
                 "--steps", "1", "--variables", "xi-p-P", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 1 and "did not reach the goal (d = " in text and "> epsilon 1e-04" in text
    plan = load_plan(out)
    assert plan["reached"] is False and plan["goal_distance"] > plan["epsilon"]
    assert check_plan(plan).ok                # the file is consistent: it says it did not reach
    capsys.readouterr()
    assert main(["check", str(out)]) == 1     # a valid plan that misses its goal: exit 1, as README says
    text = capsys.readouterr().out
    assert "FAIL" not in text and "every check passes; did not reach the goal" in text


def test_check_exit_codes(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", "--scenario", "square", "--start", START, "--out", str(out)]) == 0
    plan = json.loads(out.read_text())
    plan["segments"][0]["twist"][1] += 0.05
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(plan))
    capsys.readouterr()
    assert main(["check", str(tampered)]) == 1
    assert "FAIL:" in capsys.readouterr().out
    garbage = tmp_path / "garbage.json"
    garbage.write_text("[1, 2")
    assert main(["check", str(garbage)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["check", str(tmp_path / "missing.json")]) == 2


def test_start_where_the_grasp_slips_is_bad_input(capsys):
    # The T's centre of mass is at x = -0.0144 m: at x = 0.037 the grasp cannot hold it.
    assert main(["plan", "--scenario", "t_shape", "--start", "0.037,0.005,0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "grasp cannot hold" in err and "--start" in err


def test_a_scenario_start_where_the_grasp_slips_is_named_as_the_scenarios(tmp_path, capsys):
    import yaml
    from drake_prepush.scenario import load_scenario
    data = load_scenario("t_shape").to_dict()
    data["problem"]["start"] = [0.037, 0.005, 0.0]     # on the stem, where the grasp cannot hold the T
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["plan", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "the scenario's problem.start = [0.037, 0.005, 0.0]: the grasp cannot hold" in err[-1]


def test_force_margin_option_reaches_the_plan_file(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", "square", "--start", START, "--force-margin", "0.1", "--out", str(out)])
    assert code == 0, capsys.readouterr().out
    plan = load_plan(out)
    assert plan["force_margin"] == 0.1 and plan["reached"] is True and check_plan(plan).ok


def test_a_changed_scenario_file_under_a_bundled_name_is_warned_about(tmp_path, capsys):
    from drake_prepush.commands.plan import warn_if_posing_as_bundled
    from drake_prepush.scenario import load_scenario, models_dir

    text = (models_dir() / "scenarios" / "square.yaml").read_text()
    posing = tmp_path / "posing.yaml"
    posing.write_text(text.replace("mass_kg: 0.5", "mass_kg: 0.6"))
    assert "mass_kg: 0.6" in posing.read_text()
    warn_if_posing_as_bundled(load_scenario(posing))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field 'scenario.object.mass_kg' = 0.6" in err[0] and "fail prepush check" in err[0]
    renamed = tmp_path / "mine.yaml"
    renamed.write_text(posing.read_text().replace("name: square", "name: mine"))
    warn_if_posing_as_bundled(load_scenario(renamed))
    warn_if_posing_as_bundled(load_scenario("square"))
    assert capsys.readouterr().err == ""


def test_budget_applies_to_the_nlp_and_a_spent_one_keeps_the_best_plan(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", "square", "--budget", "0.001", "--out", str(out)])
    text = capsys.readouterr().out
    plan = load_plan(out)
    assert code == 1 and "budget exhausted: best found d = " in text
    assert plan["status"].startswith("budget exhausted") and plan["pipeline"] == "search"
    assert check_plan(plan).ok


def test_paper_pipeline_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", "square", "--start", START, "--pipeline", "paper", "--out", str(out)])
    plan = load_plan(out)
    assert plan["pipeline"] == "paper" and plan["kept"] in ("rounded", "polished-eq10")
    assert code == (0 if plan["reached"] else 1)


def test_a_reader_that_goes_away_leaves_the_plan_and_plot_written(tmp_path, monkeypatch):
    """`prepush plan ... | head -2`: once the pipe is closed every further line is dropped; the command still
    writes the plan and the plot and exits with its own code (it once stopped half-way with a traceback)."""
    import sys

    class ClosedAfterTwoLines:
        def __init__(self):
            self.lines = []

        def write(self, text):
            if len(self.lines) >= 2:
                raise BrokenPipeError(32, "Broken pipe")
            self.lines.append(text)
            return len(text)

        def flush(self):
            pass

        def fileno(self):
            raise OSError("not a real file")

    reader = ClosedAfterTwoLines()
    monkeypatch.setattr(sys, "stdout", reader)
    out, plot = tmp_path / "p.json", tmp_path / "p.png"
    code = main(["plan", "--scenario", "square", "--out", str(out), "--plot", str(plot)])
    assert code == 0 and check_plan(load_plan(out)).ok and plot.stat().st_size > 0
    assert len(reader.lines) == 2
