"""Executing plans on the simulated Panda: the achieved in-grasp pose follows the plan.

Measured, not assumed: every state below comes from the simulated object and pad poses.
"""

import json

import numpy as np
import pytest

from tests.systems.sim_plans import handmade_plan
from drake_prepush.cli import main
from drake_prepush.plan import executable_plan, make_plan
from drake_prepush.scenario import load_scenario, scenario_from_dict
from drake_prepush.systems.execute import Corrections, ExecutionConfig, ExecutionConfigError, Executor
from drake_prepush.systems.report import TURN_NOTICE_RAD, ExecutionResult, SegmentReport, object_turn
from drake_prepush.systems.station import SimulationError, build_station


@pytest.mark.parametrize("name", ["sim_square", "sim_t_shape", "sim_l_shape"])
def test_grasp_holds_the_object_still(name, station_of):
    scenario = load_scenario(name)
    executor = Executor(station_of(name))
    start = scenario.problem.start
    executor.initialise(start, 0)
    executor.advance_to(0.6)
    drift = executor.in_grasp() - start
    assert np.hypot(drift[0], drift[1]) < 2e-4          # m
    assert abs(drift[2]) < 3e-3                          # rad: creep under the gravity torque


@pytest.fixture(scope="module")
def floor_then_still(square, station_of):
    """One closed-loop run, read by two tests: a floor push (8 mm, 0.5 s) then a still ceiling segment.

    The relaxation often leaves such a zero step on some pusher; the executor skips it, so the run
    is the floor push's alone (the same deviation, goal distance and sim time as without it)."""
    moving = handmade_plan(square, [0.01, 0.0, 0.0], [("floor", 0.008, 0.5, 0.3, 0.03)])
    segment = moving["segments"][0]
    plan = make_plan(square, moving["start"], moving["goal"], method="handmade", solver="none",
                     status="handmade", solve_time_s=0.0,
                     pushers=[segment["pusher"], square.pusher_index("ceiling")],
                     twists=[segment["twist"], [0.0, 0.0, 0.0]], durations=[segment["duration_s"], 0.5])
    return Executor(station_of("sim_square")).run(executable_plan(plan))


@pytest.mark.slow
def test_push_on_the_floor_reaches_the_planned_state(floor_then_still):
    result = floor_then_still
    assert result.failure is None
    assert result.segments[0].deviation < 2e-4
    assert result.goal_distance < 5e-4 and result.success["5e-04"]
    # The floor touches the square along its edge, which holds the object's angle in the world.
    assert result.segments[0].object_turn_rad < TURN_NOTICE_RAD / 5
    # The log holds the whole run at the logging period.
    assert result.log[-1][0] == pytest.approx(result.sim_time_s)
    assert len(result.log) > result.sim_time_s / 0.02 * 0.9


@pytest.mark.slow
def test_open_loop_moves_the_pad_the_planned_way(square, station_of):
    plan = executable_plan(handmade_plan(square, [0.0, 0.0, 0.0], [("left_wall", 0.008, 0.5, 0.0, 0.0)]))
    result = Executor(station_of("sim_square"), ExecutionConfig(mode="open")).run(plan)
    moved = np.array(result.final_state) - np.array(result.achieved_initial)
    # Open loop the arm's compliance loses some travel, but the direction is the plan's.
    assert -0.0085 < moved[0] < -0.006 and abs(moved[1]) < 5e-4
    assert result.goal_distance < 6e-3


@pytest.mark.slow
def test_two_pushers_on_the_t_shape(station_of):
    scenario = load_scenario("sim_t_shape")
    plan = executable_plan(handmade_plan(scenario, [0.008, 0.0, 0.0],
                                    [("left_wall", 0.006, 0.5, 0.0, 0.0), ("right_wall", 0.004, 0.5, 0.0, 0.0)]))
    result = Executor(station_of("sim_t_shape")).run(plan)
    assert [s.pusher for s in result.segments] == ["left_wall", "right_wall"]
    assert result.segments[0].deviation < 5e-4
    # The right wall holds the T only along its 15 mm stem end; the T turns on it a little (about
    # 0.01 rad measured), which the closed loop cannot undo: standard success only.
    assert result.success["6e-03"]


def heavy_square():
    data = load_scenario("sim_square").to_dict()
    data["name"] = "heavy_square"
    data["object"]["mass_kg"] = 8.0      # 78 N of weight against a 40 N friction budget
    # (the plan starts at the ceiling station, which has nothing below the object to catch it)
    return scenario_from_dict(data)


def test_dropped_object_is_reported_and_the_log_kept(tmp_path, capsys):
    scenario = heavy_square()
    plan = make_plan(scenario, [0.0, 0.0, 0.0], [0.0, 0.005, 0.0], method="handmade", solver="none",
                     status="handmade", solve_time_s=0.0, pushers=[1], twists=[[0.0, 0.01, 0.0]],
                     durations=[0.5])
    with pytest.raises(SimulationError, match="out of the grasp|left the pinch|tilted") as caught:
        Executor(build_station(scenario)).run(executable_plan(plan))
    partial = caught.value.result
    assert partial.failure and partial.log and partial.sim_time_s < 1.0
    # Through the command line: exit code 1, a clear line, the log file written.
    path, log = tmp_path / "heavy.json", tmp_path / "heavy.log.json"
    path.write_text(json.dumps(plan))
    capsys.readouterr()
    assert main(["simulate", str(path), "--log", str(log)]) == 2       # check rejects it: the grasp cannot hold
    assert "prepush check rejects this plan" in capsys.readouterr().err and not log.exists()
    assert main(["simulate", str(path), "--log", str(log), "--force"]) == 1
    err = capsys.readouterr().err
    assert "simulation diverged" in err and "--force: the plan fails" in err
    written = json.loads(log.read_text())
    assert written["failure"] and len(written["log"]) == len(partial.log)
    assert any("grasp does not hold" in failure for failure in written["forced_past_check"])


@pytest.mark.slow
def test_a_still_segment_is_skipped_not_executed(floor_then_still):
    # The relaxation often leaves a zero step on some pusher. Executing it would transfer the object
    # to that pusher's station and back, off every face, where the held object creeps in the grasp;
    # the executor skips it and reports it as skipped, with the measured state.
    result = floor_then_still
    assert result.failure is None
    assert [s.skipped for s in result.segments] == [False, True]
    assert result.segments[1].achieved_start == result.segments[1].achieved_end
    phases = {row[1] for row in result.log}
    assert not any("ceiling" in phase for phase in phases), sorted(phases)
    assert result.success["5e-04"], result.goal_distance


def test_bad_execution_settings_name_the_field():
    with pytest.raises(ValueError, match="last_target = 'end': expected 'goal' or 'plan'"):
        ExecutionConfig(last_target="end")
    with pytest.raises(ExecutionConfigError, match="mode = 'loop': expected 'closed' or 'open'"):
        ExecutionConfig(mode="loop")


@pytest.mark.slow
def test_an_error_the_last_cone_cannot_close_is_finished_on_another_pusher(square, station_of):
    # The floor segment ends 1 mm below the goal: the floor can only push the pad down in the object
    # (towards itself), the ceiling can push it up. With last_target="plan" the floor push aims at its
    # own planned end, so the remaining 1 mm is left to the finish.
    moving = handmade_plan(square, [0.0, 0.004, 0.0], [("floor", 0.006, 0.5, 0.0, 0.0)])
    segment = moving["segments"][0]
    end = np.array(segment["end_state"])
    goal = end + np.array([0.0, 0.001, 0.0])
    plan = make_plan(square, moving["start"], goal, method="handmade", solver="none", status="handmade",
                     solve_time_s=0.0, pushers=[segment["pusher"]], twists=[segment["twist"]],
                     durations=[segment["duration_s"]])
    station = station_of("sim_square")
    result = Executor(station, ExecutionConfig(last_target="plan")).run(executable_plan(plan))
    assert result.failure is None
    assert result.finish["pusher"] == "ceiling", result.finish
    assert result.finish["distance_before"] > 5e-4
    assert result.goal_distance < 0.5 * result.finish["distance_before"], result.finish
    assert result.goal_distance == pytest.approx(result.finish["distance_after"], abs=5e-5)
    phases = [row[1] for row in result.log]
    assert any(phase.startswith("finish (ceiling) correction") for phase in phases)
    # Without the finish the error stays.
    plain = Executor(station, ExecutionConfig(last_target="plan",
                                              corrections=Corrections(finish_elsewhere=False)))
    unfinished = plain.run(executable_plan(plan))
    assert unfinished.finish == {} and unfinished.goal_distance > 5e-4


def test_bad_correction_cone_names_the_field():
    with pytest.raises(ExecutionConfigError, match="corrections.cone = 'polyhedral': expected 'exact' or 'either'"):
        ExecutionConfig(corrections=Corrections(cone="polyhedral"))


def test_the_object_turn_is_the_largest_wrapped_angle_from_the_first_row():
    column = 8   # object_angle_rad
    rows = [[0.0] * 13 for _ in range(4)]
    for row, angle in zip(rows, (3.1, -3.1, 2.9, 3.1)):   # across +-pi: turns of 0.083, 0.2 and 0 rad
        row[column] = angle
    assert object_turn(rows, 0) == pytest.approx(0.2)
    assert object_turn(rows, 3) == 0.0 and object_turn(rows, 4) == 0.0


def test_simulate_reports_a_push_that_turned_the_object(capsys):
    from drake_prepush.commands.simulate import _report
    segment = dict(planned_start=[0.0, 0.0, 0.0], planned_end=[0.01, 0.0, 0.1], achieved_start=[0.0, 0.0, 0.0],
                   achieved_end=[0.0, 0.0, 0.3], corrections_used=4, deviation=0.02)
    result = ExecutionResult(
        scenario="triangle", mode="closed", start=[0.0, 0.0, 0.0], goal=[0.01, 0.0, 0.1], achieved_initial=[],
        final_state=[0.0, 0.0, 0.3], goal_distance=0.02, success={}, sim_time_s=1.0, wall_time_s=1.0,
        realtime_factor=1.0, released_state=[0.0, 0.0, 0.3],
        segments=[SegmentReport(index=0, pusher="floor", object_turn_rad=0.01, **segment),
                  SegmentReport(index=1, pusher="ceiling", object_turn_rad=1.17, **segment)])
    result.finish = {"pusher": "left_wall", "distance_before": 0.02, "distance_after": 0.03, "corrections_used": 4,
                     "object_turn_rad": 2.23}
    assert _report(result, None) == 1
    out = capsys.readouterr().out
    assert "segment 1 (ceiling)" in out and "(the object turned 1.17 rad in the world)" in out
    assert "(the object turned 0.01" not in out
    assert "(4 corrections)  (the object turned 2.23 rad in the world)" in out
    assert "note: on ceiling, left_wall the object turned about its contact (up to 2.23 rad" in out
