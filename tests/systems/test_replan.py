"""World perturbations and re-planning execution (drake_prepush.systems.perturbation, .replan)."""

import numpy as np
import pytest

from tests.systems.sim_plans import handmade_plan
from drake_prepush.cli import main
from drake_prepush.errors import InputError
from drake_prepush.plan import executable_plan
from drake_prepush.scenario import load_scenario
from drake_prepush.systems import (ExecutionConfig, Executor, Replanning, WorldPerturbation, build_station,
                                   parse_perturbation, sample_perturbation)
from drake_prepush.systems import perturbation, replan


def test_the_command_line_form_parses_with_com_taking_two_numbers():
    parsed = parse_perturbation("friction=0.7,mass=1.2,com=0.003,0")
    assert parsed == WorldPerturbation(friction=0.7, mass=1.2, com=(0.003, 0.0))
    assert parse_perturbation("com=0.001:-0.002,pad=0.9") == WorldPerturbation(com=(0.001, -0.002), pad=0.9)
    assert parse_perturbation("com=0.002") == WorldPerturbation(com=(0.002, 0.0))
    assert parse_perturbation("") == WorldPerturbation() and parse_perturbation(None).is_nominal
    # label() is parse_perturbation's form
    assert parse_perturbation(parsed.label()) == parsed


@pytest.mark.parametrize("text, words", [
    ("friction=abc", "friction='abc': expected a number"),
    ("grip=0.9", "unknown key 'grip'"),
    ("friction=0.7,friction=0.8", "friction given twice"),
    ("mass", "is not KEY=VALUE"),
    ("friction=0", "friction = 0.0: expected a factor in"),
    ("com=0.03,0", "com = (0.03, 0.0): expected an (x, z) offset"),
    ("com=1:2:3", "expected x,z or x:z"),
    ("mass=nan", "expected a finite number"),
])
def test_bad_perturbations_name_the_field(text, words):
    with pytest.raises(InputError, match=None) as caught:
        parse_perturbation(text)
    assert words in str(caught.value) and "\n" not in str(caught.value)


def test_bad_perturb_option_is_one_line_and_exit_code_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as caught:
        main(["simulate", str(tmp_path / "plan.json"), "--perturb", "mass=-1"])
    assert caught.value.code == 2
    assert "argument --perturb: perturbation mass = -1.0: expected a factor" in capsys.readouterr().err


def test_a_perturbed_copy_changes_only_the_world():
    nominal = load_scenario("sim_square")
    world = WorldPerturbation(friction=0.7, finger=1.2, force=0.9, mass=1.1, com=(0.002, -0.001),
                              pad=0.8).perturbed(nominal)
    assert [p.friction for p in world.pushers] == pytest.approx([0.7 * p.friction for p in nominal.pushers])
    assert world.grasp.finger_friction == pytest.approx(1.2 * nominal.grasp.finger_friction)
    # A finger factor keeps the pinch force, a force factor scales it.
    assert world.grasp.normal_force_per_finger_N == pytest.approx(0.9 * nominal.grasp.normal_force_per_finger_N)
    assert world.object.mass_kg == pytest.approx(1.1 * nominal.object.mass_kg)
    assert world.object.center_of_mass == pytest.approx(nominal.object.center_of_mass + [0.002, -0.001])
    assert world.grasp.torsion_radius_m == pytest.approx(0.8 * nominal.grasp.torsion_radius_m)
    assert world.name == nominal.name and np.array_equal(world.problem.goal, nominal.problem.goal)
    assert nominal.pushers[0].friction == 0.8            # the nominal scenario is untouched
    assert WorldPerturbation().perturbed(nominal) is nominal


def test_sampled_perturbations_are_seeded_and_within_their_ranges():
    for kind in perturbation.KINDS:
        draws = [sample_perturbation(kind, seed) for seed in range(20)]
        assert draws == [sample_perturbation(kind, seed) for seed in range(20)]
        for draw in draws:
            for name, width in perturbation.RANGES.items():
                assert abs(getattr(draw, name) - 1.0) <= width
            assert np.hypot(*draw.com) <= perturbation.COM_MAX_M
        changed = {name for draw in draws for name in ("friction", "finger", "force", "mass", "pad", "com")
                   if getattr(draw, name) != getattr(WorldPerturbation(), name)}
        assert changed == ({"friction", "finger", "force", "mass", "pad", "com"} if kind == "all" else {kind})
    with pytest.raises(InputError, match="kind 'wind'"):
        sample_perturbation("wind", 0)


def test_tube_deviation_is_the_distance_to_the_straight_path():
    scenario = load_scenario("sim_square")
    start, end = np.zeros(3), np.array([0.01, 0.0, 0.0])
    assert replan.tube_deviation(scenario, [0.004, 0.0, 0.0], start, end) == pytest.approx(0.0)
    assert replan.tube_deviation(scenario, [0.004, 0.002, 0.0], start, end) == pytest.approx(0.9 * 0.002)
    assert replan.tube_deviation(scenario, [0.013, 0.0, 0.0], start, end) == pytest.approx(0.9 * 0.003)


def test_a_pose_just_off_the_pad_region_is_replanned_from_its_nearest_point():
    scenario = load_scenario("sim_square")
    inside = np.array([0.01, 0.0, 0.1])
    assert np.array_equal(replan.planning_start(scenario, inside), inside)
    edge = 0.05 - scenario.grasp.pad_radius_m
    start = replan.planning_start(scenario, [edge + 3e-4, 0.0, 0.9])
    assert scenario.pad_region.contains(start[None, :2])[0]
    assert start[0] == pytest.approx(edge, abs=2e-5) and start[2] == scenario.problem.theta_limit_rad


def test_a_remainder_is_replanned_to_the_goal_or_refused_over_budget():
    scenario = load_scenario("sim_square")
    segments, spent, distance, outcome = replan.plan_remainder(
        scenario, [0.01, -0.005, 0.02], scenario.problem.goal, 2, Replanning())
    assert outcome == "accepted" and distance <= scenario.problem.epsilon and spent > 0
    assert np.allclose(segments[0].start_state, [0.01, -0.005, 0.02])
    assert scenario.weights.goal_distance(segments[-1].end_state, scenario.problem.goal) <= scenario.problem.epsilon
    refused = replan.plan_remainder(scenario, [0.01, -0.005, 0.02], scenario.problem.goal, 2,
                                    Replanning(budget_s=1e-9))
    assert refused[0] is None and refused[3].startswith("over budget")


def test_a_replan_is_warm_started_from_the_remainder_as_the_executor_runs_it():
    scenario = load_scenario("sim_square")
    plan = executable_plan(handmade_plan(scenario, [0.01, 0.0, 0.0], [("floor", 0.006, 0.5, 0.3, 0.02),
                                                                      ("left_wall", 0.004, 0.5, 0.2, 0.0)]))
    measured = plan.segments[0].start_state + [0.0005, -0.0008, 0.003]
    warm = replan.reaimed(measured, plan.goal, plan.segments)
    # Re-aimed: the first push from the measured pose to its end state, the last one to the goal.
    assert [w["pusher"] for w in warm] == [s.pusher for s in plan.segments]
    ends = measured + np.cumsum([np.array(w["twist"]) * w["duration_s"] for w in warm], axis=0)
    assert np.allclose(ends, [plan.segments[0].end_state, plan.goal])
    assert replan.reaimed(measured, plan.goal, []) is None
    # Warm-started, the re-plan keeps the remainder's sequence; from plan_nlp's own guess it takes another
    # here (right_wall first), so the warm start is what keeps it.
    segments, _, distance, outcome = replan.plan_remainder(scenario, measured, plan.goal, 2, Replanning(), warm)
    assert outcome == "accepted" and [s.pusher for s in segments] == [s.pusher for s in plan.segments]
    from dataclasses import replace
    cold = replan.plan_remainder(scenario, measured, plan.goal, 2, replace(Replanning(), warm_start=False), warm)
    assert cold[3] == "accepted" and [s.pusher for s in cold[0]] != [s.pusher for s in plan.segments]


@pytest.mark.slow
def test_replan_mode_on_a_slippery_world_replaces_a_remainder_that_cannot_reach(square):
    """Two floor pushes executed where the pushers' friction is 30 % lower, towards a goal 2 mm above
    where the first ends: the second floor push cannot reach it (the floor only pushes the pad down),
    a one-push re-plan on the ceiling can, so it replaces the remainder. (No finish on another pusher:
    the re-plan is what is tested, and the finish's transfer would double the run's cost.)"""
    from drake_prepush.plan import make_plan
    from drake_prepush.systems.correction import Corrections

    hand = handmade_plan(square, [0.01, 0.0, 0.0], [("floor", 0.006, 0.5, 0.3, 0.02), ("floor", 0.004, 0.5, -0.3, 0.0)])
    goal = np.array(hand["segments"][0]["end_state"]) + [0.0, 0.002, 0.0]
    plan = executable_plan(make_plan(square, hand["start"], goal, method="handmade", solver="none", status="handmade",
                                     solve_time_s=0.0, pushers=[s["pusher"] for s in hand["segments"]],
                                     twists=[s["twist"] for s in hand["segments"]],
                                     durations=[s["duration_s"] for s in hand["segments"]]))
    world = WorldPerturbation(friction=0.7).perturbed(square)
    config = ExecutionConfig(mode="replan", corrections=Corrections(finish_elsewhere=False))
    result = Executor(build_station(world), config, model=square).run(plan)
    assert result.failure is None and result.success["6e-03"]
    record = result.replans[0]
    assert record.trigger == "segment end" and record.outcome == "accepted"
    assert record.before == ["floor"] and record.after == ["ceiling"]
    assert record.predicted_kept["distance"] > square.problem.epsilon >= record.predicted_new["distance"]
    assert [s.pusher for s in result.segments] == ["floor", "ceiling"]
    assert result.planning_time_s == pytest.approx(sum(r.planning_time_s for r in result.replans))
    # The run log has a row at each re-plan, labelled with it.
    assert sum(str(row[1]).startswith("replan") for row in result.log) == len(result.replans)
    assert result.to_dict()["replans"][0]["measured"] == pytest.approx(record.measured)


@pytest.mark.slow
def test_a_push_that_leaves_the_tube_stops_and_the_remainder_is_replanned(square):
    """A tube far narrower than the arm's tracking error: the push stops at once and is re-planned (a
    one-push plan to the same target ties with finishing the stopped push, so it is taken), up to
    max_replans; past it, a stopped push is corrected towards its target as in closed mode."""
    from dataclasses import replace

    plan = executable_plan(handmade_plan(square, [0.01, 0.0, 0.0], [("floor", 0.006, 0.5, 0.3, 0.02)]))
    config = ExecutionConfig(mode="replan", replanning=replace(Replanning(), tube_m=2e-5, max_replans=1))
    result = Executor(build_station(square), config).run(plan)
    assert result.failure is None
    assert [r.trigger for r in result.replans] == ["tube"]
    record, (first, *rest) = result.replans[0], result.segments
    assert first.stopped and first.corrections_used == 0         # stopped, then re-planned at once
    assert record.outcome == "accepted" and record.after == ["floor"]
    kept, new = (replan.Prediction(**p) for p in (record.predicted_kept, record.predicted_new))
    epsilon, margin = square.problem.epsilon, config.replanning.force_margin
    assert new.key(epsilon, margin) <= kept.key(epsilon, margin)
    # Past max_replans a stopped push falls back to the corrections towards its target.
    assert rest and rest[-1].stopped and rest[-1].corrections_used > 0
    assert result.goal_distance < 6e-3

def _segment(scenario, pusher, start, end, duration_s=0.5):
    from drake_prepush.plan.file import PlanSegment
    start, end = np.asarray(start, float), np.asarray(end, float)
    return PlanSegment(pusher=scenario.pusher_index(pusher), twist=(end - start) / duration_s, duration_s=duration_s,
                       start_state=start, end_state=end)


def test_a_replan_replaces_the_remainder_only_when_predicted_to_do_better():
    """No simulation: the rule on hand-made segments by the planner's model (floor pushes the pad
    down, -z, the ceiling up). The remainder's first push is commanded from the measured pose to its
    end state, so a measured pose past that state makes it a pull the floor cannot give."""
    from types import SimpleNamespace

    scenario = load_scenario("sim_square")
    executor = SimpleNamespace(model=scenario, config=ExecutionConfig(mode="replan"))
    goal, floor = np.array([0.01, 0.0, 0.0]), scenario.pusher_index("floor")
    remainder = [_segment(scenario, "floor", goal + [0, 0.006, 0], goal)]
    # Short of the goal along the floor's push: the remainder reaches it with no switch.
    short = goal + [0, 0.003, 0]
    kept = replan.predict(scenario, short, goal, remainder, floor)
    assert kept.distance == pytest.approx(0.0, abs=1e-12) and kept.switches == 0 and kept.margin > 0.1
    # A new plan that also reaches it but goes up on the ceiling first: two switches, kept out.
    detour = [_segment(scenario, "ceiling", short, short + [0, 0.001, 0]),
              _segment(scenario, "floor", short + [0, 0.001, 0], goal)]
    accepted, _, new = replan.judge(executor, short, goal, remainder, detour, floor)
    assert not accepted and new.switches == 2 and new.distance == pytest.approx(0.0, abs=1e-12)
    # The same push cut in two: a tie, which takes the new plan (planned from where the object is).
    middle = goal + [0, 0.0015, 0]
    halves = [_segment(scenario, "floor", short, middle), _segment(scenario, "floor", middle, goal)]
    assert replan.judge(executor, short, goal, remainder, halves, floor)[0]
    # Past the goal: the floor cannot pull the pad back up, the ceiling can.
    past = goal - [0, 0.004, 0]
    accepted, kept, new = replan.judge(executor, past, goal, remainder, [_segment(scenario, "ceiling", past, goal)],
                                       floor)
    assert kept.margin == -np.inf and kept.distance > scenario.problem.epsilon
    assert accepted and new.distance == pytest.approx(0.0, abs=1e-12) and new.switches == 1
    # Judged by the goal distance only when it misses: the smaller miss wins; within epsilon, a tie.
    assert replan.Prediction(1e-3, 0.2, 0).key(5e-4, 0.1) < replan.Prediction(2e-3, 0.2, 0).key(5e-4, 0.1)
    assert replan.Prediction(1e-4, 0.2, 0).key(5e-4, 0.1) == replan.Prediction(0.0, 0.2, 0).key(5e-4, 0.1)
    # Force margins count up to the re-plans' own margin, in steps of MARGIN_STEP.
    assert replan.Prediction(0.0, 0.2, 1).key(5e-4, 0.1) > replan.Prediction(0.0, 0.11, 0).key(5e-4, 0.1)
    assert replan.Prediction(0.0, 0.05, 0).key(5e-4, 0.1) > replan.Prediction(0.0, 0.1, 1).key(5e-4, 0.1)


def test_a_replan_falls_back_to_the_warm_start_when_its_own_guess_fails(monkeypatch):
    """The order of _best_plan's two plans, with plan_remainder replaced by a stand-in: plan_nlp's own
    guess first; warm-started from the remainder when that one is not accepted, within the budget left."""
    from types import SimpleNamespace

    scenario = load_scenario("sim_square")
    executor = SimpleNamespace(model=scenario, config=ExecutionConfig(mode="replan"))
    goal, floor = np.array([0.01, 0.0, 0.0]), scenario.pusher_index("floor")
    short = goal + [0, 0.003, 0]
    remainder = [_segment(scenario, "floor", goal + [0, 0.006, 0], goal)]
    calls = []

    def stand_in(model, start, goal_, steps, settings, warm):
        calls.append((warm, settings.budget_s))
        if warm is None:
            return None, 0.5, 2e-3, "does not reach the goal (planned d = 2.0e-03)"
        return [_segment(scenario, "floor", start, goal_)], 0.25, 1e-5, "accepted"

    monkeypatch.setattr(replan, "plan_remainder", stand_in)
    found = replan._best_plan(executor, short, short, goal, 1, remainder, floor)
    assert [warm is None for warm, _ in calls] == [True, False]
    assert calls[1][0] == replan.reaimed(short, goal, remainder)
    assert calls[1][1] == pytest.approx(Replanning().budget_s - 0.5)       # what the first left
    assert found["warm_start"] and found["outcome"] == "accepted" and found["segments"]
    assert found["planning_time_s"] == pytest.approx(0.75) and found["planned_distance"] == 1e-5
    # Accepted at once, plan_nlp's own guess is the only plan.
    calls.clear()
    monkeypatch.setattr(replan, "plan_remainder", lambda *a: (calls.append(a[-1]) or
                                                            ([_segment(scenario, "floor", short, goal)], 0.1, 0.0,
                                                             "accepted")))
    found = replan._best_plan(executor, short, short, goal, 1, remainder, floor)
    assert calls == [None] and not found["warm_start"] and found["outcome"] == "accepted"
