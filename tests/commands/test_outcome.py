"""commands.outcome: a plan that misses says what was tried and what may help; one that reaches does not."""

from __future__ import annotations

from drake_prepush.commands.outcome import miss_line, plan_lines

POINT = {"name": "floor", "contacts": [[0.01, -0.02], [0.01, -0.02]]}
LINE = {"name": "left_wall", "contacts": [[-0.05, 0.05], [-0.05, -0.05]]}


def missed(**extra) -> dict:
    plan = {"reached": False, "segments": [{"pusher": 0, "pusher_name": "floor"}], "goal_distance": 3e-3,
            "epsilon": 1e-4, "method": "nlp", "solver": "snopt", "status": "kSolutionFound", "solve_time_s": 1.0,
            "scenario": {"pushers": [POINT, LINE]}}
    return {**plan, **extra}


def test_a_miss_names_the_horizons_tried_the_spent_budget_and_the_point_contacts():
    plan = missed(status="budget exhausted: best found d = 0.003", route={"legs": [
        {"tries": [{"segments": 6}, {"segments": 9}, {"segments": 12}, {"pusher": 1, "segments": 3}]}],
        "pieces": [0], "waypoints": []})
    line = miss_line(plan)
    assert line.startswith("not reached: legs were planned with 3, 6, 9, 12 segments; the time budget ran out")
    assert "floor touches this object at a single point" in line and "--method rrt" in line
    assert plan_lines(plan)[-1] == line


def test_a_direct_plan_reports_the_route_it_tried_and_where_its_budget_ran_out():
    tried = {"legs": [{"tries": [{"segments": 6}, {"segments": 9}], "stopped": "the route's time budget was spent"}],
             "pieces": [0], "waypoints": []}
    line = miss_line(missed(route_tried=tried))
    assert line.startswith("not reached: legs were planned with 6, 9 segments; the time budget ran out")


def test_every_pusher_at_a_point_is_said_so_and_a_reached_plan_gets_no_line():
    plan = missed(scenario={"pushers": [POINT, {**POINT, "name": "ceiling"}]})
    assert "every pusher touches this object at a single point" in miss_line(plan)
    assert "budget" not in miss_line(plan) and "legs" not in miss_line(plan)
    assert miss_line({**plan, "reached": True}) is None
    assert all(not line.startswith("not reached") for line in plan_lines({**plan, "reached": True}))
    assert miss_line({**plan, "method": "rrt", "scenario": {"pushers": [LINE]}}) is None


def test_a_chained_plan_says_what_it_went_on_from_and_why_the_chain_stopped():
    record = {"from_segments": 3, "from_goal_distance": 2.5e-3, "links": [{"goal_distance": 1e-3}, {"goal_distance": 2e-3}],
              "kept_links": 1, "segments": 3, "stopped": "a link comes no closer"}
    lines = plan_lines(missed(chain=record))
    assert ("chained: the direct plan of 3 segments missed (d = 2.5e-03); 2 plan(s) of 3 segments from its end, "
            "1 kept; stopped: a link comes no closer") in lines
    assert not any(line.startswith("chained") for line in plan_lines(missed()))
    # A leg's chain try is not a horizon the leg was planned with.
    plan = missed(route={"legs": [{"tries": [{"segments": 6}, {"segments": 12, "chain": [1e-3]}, {"segments": 9}]}],
                         "pieces": [0], "waypoints": []})
    assert miss_line(plan).startswith("not reached: legs were planned with 6, 9 segments, a miss went on by plans "
                                      "from its end")


def test_the_solver_line_keeps_the_relaxed_solve_apart_from_a_spent_budget():
    from drake_prepush.commands.outcome import solver_line
    solved = missed(relaxed_status="kSolutionFound", polish_status="kInfeasibleConstraints", kept="rounded")
    assert "relaxed solve kSolutionFound, polish kInfeasibleConstraints" in solver_line(solved)
    spent = {**solved, "status": "budget exhausted: best found d = 0.0496", "relaxed_status": "kIterationLimit"}
    line = solver_line(spent)
    assert "(snopt), budget exhausted: best found d = 0.0496; relaxed solve kIterationLimit, polish" in line


def test_a_reached_plan_that_pushes_on_a_single_point_gets_a_note_and_others_none():
    from drake_prepush.commands.outcome import point_line
    moving, still = {"pusher": 0, "twist": [0.0, 0.01, 0.0]}, {"pusher": 0, "twist": [0.0, 0.0, 0.0]}
    reached = missed(reached=True, segments=[moving, {"pusher": 1, "twist": [0.01, 0.0, 0.0]}])
    note = point_line(reached)
    assert note.startswith("note: floor touches this object at a single point") and "fragile" in note
    assert plan_lines(reached)[-1] == note
    assert point_line({**reached, "segments": [still, {"pusher": 1, "twist": [0.01, 0.0, 0.0]}]}) is None
    assert point_line({**reached, "scenario": {"pushers": [LINE, LINE]}}) is None
    assert point_line(missed(segments=[moving])) is None      # a miss says it in its `not reached:` line
