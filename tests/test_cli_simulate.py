"""`prepush simulate`: a progress line per phase on stderr, a summary, a quiet --record, and --meshcat
serving after the run until Ctrl-C."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from drake_prepush.cli import main
from drake_prepush.commands.simulate import Progress

LINE = re.compile(r"^  sim +([\d.]+) s, wall +([\d.]+) s \((?:[\d.]+x real time|starting)\): (.+)$")


def test_progress_labels():
    progress = Progress(executor=None, segment_count=3)
    assert progress.label("push 1 (floor)") == "push 2/3 (floor)"
    assert progress.label("push 1 (floor) correction 2") is None
    assert progress.label("finish (left_wall) correction 1") == "finish on left_wall"
    assert progress.label("transfer to ceiling") == "transfer to ceiling"
    assert progress.label("relax floor") is None


@pytest.mark.slow
def test_simulate_prints_each_phase_and_a_summary_and_record_is_quiet(short_sim_run):
    html, err = short_sim_run.html, short_sim_run.err
    assert short_sim_run.code == 0
    assert "listening" not in err and "http://" not in err
    lines = [LINE.match(line) for line in err.splitlines() if line.startswith("  sim")]
    assert all(lines), err
    labels = [m.group(3) for m in lines]
    assert labels == ["settle", "approach floor", "push 1/1 (floor)", "retract floor", "final hold"]
    sim_times = [float(m.group(1)) for m in lines]
    assert sim_times == sorted(sim_times) and sim_times[-1] > 0
    assert re.search(r"prepush simulate: done: sim time [\d.]+ s, wall [\d.]+ s, real-time factor [\d.]+; "
                     r"goal distance [\d.e+-]+, success at eps = 6e-03", err)
    assert html.stat().st_size > 100_000


@pytest.mark.slow
def test_simulate_plots_the_run_against_its_plan(short_sim_run):
    from drake_prepush.scenario import load_scenario
    from drake_prepush.views import _push_spans, run_figure
    from drake_prepush.systems.report import LOG_COLUMNS

    assert short_sim_run.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    log = json.loads(short_sim_run.log.read_text())
    column = {name: k for k, name in enumerate(LOG_COLUMNS)}
    ((key, pusher, first, last),) = _push_spans(log["log"], column)
    pushes = [row[0] for row in log["log"] if row[column["phase"]].startswith("push 0 ")]
    assert (key, pusher, first, last) == (0, "floor", pushes[0], pushes[-1])
    figure = run_figure(load_scenario("sim_square"), log)
    path_ax, theta_ax, turn_ax = figure.axes
    achieved = [line for line in path_ax.lines if line.get_label() == "achieved pad centre"]
    assert len(achieved) == 1 and len(achieved[0].get_xdata()) == len(log["log"])
    planned = [line for line in path_ax.lines if line.get_label() == "planned push: floor"]
    assert len(planned) == 1 and np.allclose(planned[0].get_xydata()[-1], np.array(log["segments"][0]["planned_end"][:2]) * 1e3)
    turn = [line for line in turn_ax.lines if line.get_label() == "object's turn in the world"][0]
    assert turn.get_ydata()[0] == 0.0 and np.max(np.abs(turn.get_ydata())) < 0.05   # a line contact holds it
    assert "success at 6e-3: yes" in figure._suptitle.get_text()


@pytest.fixture
def still_plan(tmp_path):
    """A plan with no push (start = goal) on sim_square: its run is the settle alone (0.3 s simulated,
    against 2.7 s for the short plan), all the serving after it needs."""
    from drake_prepush.plan import make_plan
    from drake_prepush.scenario import load_scenario

    path = tmp_path / "still.json"
    path.write_text(json.dumps(make_plan(load_scenario("sim_square"), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                         method="handmade", solver="none", status="handmade", solve_time_s=0.0,
                                         pushers=[], twists=[], durations=[])))
    return path


@pytest.mark.slow
def test_simulate_meshcat_keeps_serving_until_interrupted(tmp_path, still_plan):
    run = subprocess.Popen([sys.executable, "-m", "drake_prepush.cli", "simulate", str(still_plan), "--meshcat",
                            "--log", str(tmp_path / "log.json")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        seen = []
        while not seen or "Ctrl-C" not in seen[-1]:
            line = run.stderr.readline()
            assert line, "simulate ended without serving: " + "".join(seen)
            seen.append(line)
        assert any("the view stays open" in line for line in seen)
        assert run.poll() is None                     # still serving after the run
        run.send_signal(signal.SIGINT)
        out, _ = run.communicate(timeout=30)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0 and "success at eps = 6e-03: yes" in out
    assert out.count("meshcat: http://") == 1


class _Built(Exception):
    """Raised in place of building the station: the run got past every check."""


def test_simulate_refuses_a_plan_that_check_rejects_unless_forced(tmp_path, short_sim_plan, capsys, monkeypatch):
    from drake_prepush.systems import station

    def built(*args, **kwargs):
        raise _Built()

    monkeypatch.setattr(station, "build_station", built)
    plan = json.loads(short_sim_plan.read_text())
    plan["segments"][0]["pusher_name"] = "ceiling"            # contradicts its index (the floor)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(plan))
    capsys.readouterr()
    assert main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("prepush simulate: error: ") and "--force" in err[0]
    assert "prepush check rejects this plan" in err[0] and "pusher_name = 'ceiling'" in err[0]
    with pytest.raises(_Built):                                 # --force: on to the simulation, reported
        main(["simulate", str(path), "--force"])
    err = capsys.readouterr().err
    assert "warning: --force: simulating a plan that prepush check rejects: segments[0].pusher_name" in err
    with pytest.raises(_Built):                                 # the untouched plan passes the check
        main(["simulate", str(short_sim_plan)])
    assert "warning" not in capsys.readouterr().err


def test_simulate_warns_before_a_run_that_pushes_on_single_points(tmp_path, capsys, monkeypatch):
    from drake_prepush import planners
    from drake_prepush.experiments.shapes import shape_scenario
    from drake_prepush.plan import write_plan
    from drake_prepush.systems import station

    def built(*args, **kwargs):
        raise _Built()

    monkeypatch.setattr(station, "build_station", built)
    triangle = shape_scenario("triangle", [[-0.045, -0.039], [0.059, 0.013], [-0.043, 0.041]])
    assert all(pusher.touches_at_a_point for pusher in triangle.pushers)   # every face meets a corner
    plan, _ = planners.plan("nlp", planners.problem(triangle, triangle.problem.start,
                                                    [triangle.problem.start[0] + 0.004, triangle.problem.start[1], 0.1]))
    assert plan["reached"]
    path = write_plan(plan, tmp_path / "triangle.json")
    capsys.readouterr()
    with pytest.raises(_Built):
        main(["simulate", str(path)])
    used = sorted({segment["pusher_name"] for segment in plan["segments"]})
    warning = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning: ")]
    assert warning == [warning[0]] and warning[0].startswith(f"warning: {', '.join(used)} touch")
    assert "at a single point" in warning[0]


def test_a_plot_path_of_an_unknown_format_is_refused_before_the_run(tmp_path, short_sim_plan, capsys):
    assert main(["simulate", str(short_sim_plan), "--plot", str(tmp_path / "run.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plot" in err[0] and ".png" in err[0]
    assert not (tmp_path / "run.txt").exists()
