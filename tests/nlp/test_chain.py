"""nlp.chain: short plans chained from a near miss, joined into one plan checked as a whole; its stop rules."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush.nlp import chain as chain_module
from drake_prepush.nlp.chain import CHAIN_PATIENCE, CHAIN_PROGRESS, chain
from drake_prepush.nlp.relax import plan_nlp
from drake_prepush.nlp.solver import SolveError
from drake_prepush.plan import check_plan
from drake_prepush.scenario import MAX_STEPS


@pytest.fixture(scope="module")
def one_segment_miss(square):
    """The square's default problem at N = 1: one segment cannot reach its goal (the plan misses)."""
    plan, _ = plan_nlp(square, steps=1)
    assert not plan["reached"] and "check_failures" not in plan
    return plan


@pytest.fixture(scope="module")
def template(square):
    plan, _ = plan_nlp(square, steps=3)
    return plan


def test_links_from_a_miss_reach_the_goal_and_the_joined_plan_is_checked_as_a_whole(square, one_segment_miss):
    start, goal = square.problem.start, square.problem.goal
    plan = chain(square, start, goal, one_segment_miss, steps=3)
    assert plan["reached"] and plan["goal_distance"] < square.problem.epsilon
    assert check_plan(plan).ok
    record = plan["chain"]
    assert record["stopped"] == "a link reaches the goal" and record["kept_links"] == len(record["links"]) >= 1
    assert record["from_segments"] == 1 and record["from_goal_distance"] == one_segment_miss["goal_distance"]
    # The miss's segment first, unchanged, then the links'; the rollout starts at the start, and each link
    # starts where the one before it ended.
    assert plan["num_steps"] == 1 + 3 * record["kept_links"]
    assert plan["segments"][0]["twist"] == one_segment_miss["segments"][0]["twist"]
    assert np.allclose(plan["states"][0], start)
    assert np.allclose(plan["states"][1], one_segment_miss["states"][-1], atol=1e-12)


def fake_links(template, distances, calls=None, fail_at=None, check_failures_at=None):
    """A stand-in for plan_nlp whose k-th call returns the template with goal distance distances[k]."""
    def planner(scenario, start, goal, *, steps, **options):
        k = len(calls) if calls is not None else 0
        if calls is not None:
            calls.append({"start": np.asarray(start).copy(), "steps": steps, **options})
        if k == fail_at:
            raise SolveError("no finite point (this test)")
        d = distances[k]
        plan = dict(template, goal_distance=d, reached=d < 1e-4, num_steps=steps)
        if k == check_failures_at:
            plan["check_failures"] = ["a failure (this test)"]
        return plan, {}
    return planner


def first_plan(template, d):
    return dict(template, goal_distance=d, reached=False)


@pytest.mark.parametrize("distances, stopped, kept", [
    ([0.5, 0.2, 1e-5], "a link reaches the goal", 3),
    ([0.5, 0.6], "a link comes no closer", 1),
    ([0.5, 0.5], "a link comes no closer", 1),
    # Each of these closes less than CHAIN_PROGRESS (10 %) of what is left: CHAIN_PATIENCE (3) of them stop it.
    ([0.5, 0.47, 0.45, 0.43], f"{CHAIN_PATIENCE} links in a row closed less than {CHAIN_PROGRESS:.0%} of the distance", 4),
    # A fast link in between starts the count again.
    ([0.5, 0.47, 0.45, 0.2, 0.19, 0.185, 0.18], f"{CHAIN_PATIENCE} links in a row closed less than "
                                                f"{CHAIN_PROGRESS:.0%} of the distance", 7),
])
def test_the_chain_keeps_the_links_that_come_closer_and_stops_by_its_rules(square, template, distances, stopped,
                                                                            kept):
    calls = []
    plan = chain(square, square.problem.start, square.problem.goal, first_plan(template, 1.0), steps=3,
                 planner=fake_links(template, distances, calls))
    assert CHAIN_PROGRESS == 0.1 and CHAIN_PATIENCE == 3
    assert plan["chain"]["stopped"] == stopped and plan["chain"]["kept_links"] == kept
    assert [link["goal_distance"] for link in plan["chain"]["links"]] == distances[:len(calls)]
    assert plan["num_steps"] == 3 * (1 + kept)
    # Each link starts where the last kept plan ended (the template's end: the fake's plans are all alike).
    assert all(np.allclose(call["start"], template["states"][-1]) for call in calls)


def test_no_link_closer_than_the_miss_gives_none(square, template):
    assert chain(square, square.problem.start, square.problem.goal, first_plan(template, 0.3), steps=3,
                 planner=fake_links(template, [0.4])) is None


@pytest.mark.parametrize("where", ["solve", "checks"])
def test_a_link_without_a_plan_or_failing_its_checks_ends_the_chain_and_is_not_kept(square, template, where):
    planner = fake_links(template, [0.5, 0.2, 0.1], calls=[], fail_at=1 if where == "solve" else None,
                         check_failures_at=1 if where == "checks" else None)
    plan = chain(square, square.problem.start, square.problem.goal, first_plan(template, 1.0), steps=3,
                 planner=planner)
    assert plan["chain"]["kept_links"] == 1 and plan["num_steps"] == 6
    assert plan["chain"]["stopped"].startswith("a link has no plan" if where == "solve" else "a link fails its checks")


def test_the_chain_stops_at_the_segment_limit(square, template):
    near_limit = dict(first_plan(template, 1.0), num_steps=MAX_STEPS - 4)
    calls = []
    plan = chain(square, square.problem.start, square.problem.goal, near_limit, steps=3,
                 planner=fake_links(template, [0.5, 0.2, 0.1], calls))
    assert len(calls) == 1 and plan["chain"]["stopped"] == "links reach the segment limit"


def test_each_link_gets_what_is_left_of_the_budget_and_no_warm_start(square, template, monkeypatch):
    clock = iter(np.arange(0.0, 100.0, 1.0))
    monkeypatch.setattr(chain_module, "now", lambda: float(next(clock)))
    calls = []
    plan = chain(square, square.problem.start, square.problem.goal, first_plan(template, 1.0), steps=3,
                 budget_s=3.5, planner=fake_links(template, [0.5, 0.2, 0.1, 0.05], calls), warm_start=template,
                 solver="snopt")
    # now() reads 0 (start), then 1, 2, 3, ... once before each link: 2.5, 1.5, 0.5 s are left, then none.
    assert [call["budget_s"] for call in calls] == [2.5, 1.5, 0.5]
    assert all("warm_start" not in call and call["solver"] == "snopt" for call in calls)
    assert plan["chain"]["stopped"] == "the budget was spent" and plan["chain"]["kept_links"] == 3
