"""Rounding (Eq. 10): the rounded rollout, the search's sequences and scores, single-pusher roots."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import mechanics, nlp
from drake_prepush.errors import InputError
from drake_prepush.plan import check_plan, switch_count
from drake_prepush.scenario import load_scenario


def test_rounded_rollout_is_what_is_reported(square_plan, square):
    # docs/mechanics.md: the executed twist of each segment is a stable push of the argmax
    # pusher at the *rounded* state, and the reported distance is the rounded rollout's.
    plan, info = square_plan
    assert plan["kept"] in ("rounded", "polished-eq10")   # the argmax sequence, not a fallback
    state = np.array(plan["start"])
    for n, segment in enumerate(plan["segments"]):
        assert segment["pusher"] == int(np.argmax(info["probabilities"][n]))   # Eq. 10
        np.testing.assert_allclose(segment["start_state"], state, atol=1e-15)
        assert mechanics.exact_membership(square, segment["pusher"], state[:2], segment["twist"]).inside
        state = state + segment["duration_s"] * np.array(segment["twist"])
    assert plan["goal_distance"] == pytest.approx(square.weights.goal_distance(state, plan["goal"]), abs=1e-15)


def test_one_segment_changes_differ_in_exactly_one_segment():
    out = nlp.one_segment_changes((0, 2), 3)
    assert [sequence for _, _, sequence in out] == [(1, 2), (2, 2), (0, 0), (0, 1)]
    for n, m, sequence in out:
        assert sequence[n] == m and sum(a != b for a, b in zip(sequence, (0, 2))) == 1
    assert nlp.one_segment_changes((0,), 1) == []


def test_sequence_score_is_minus_log_p_plus_lambda_kl_per_switch():
    p = np.array([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]])
    assert nlp.sequence_score((0, 2), p, 0.1) == pytest.approx(-np.log(0.7) - np.log(0.8) + 0.1)
    assert nlp.sequence_score((0, 0), p, 0.1) == pytest.approx(-np.log(0.7) - np.log(0.1))
    # The most probable sequence scores lowest; a probability below the floor counts as the floor.
    assert nlp.sequence_score((0, 2), p, 0.0) < min(nlp.sequence_score(s, p, 0.0) for _, _, s in
                                                    nlp.one_segment_changes((0, 2), 3))
    assert nlp.sequence_score((0,), np.array([[0.0, 1.0]]), 0.0) == pytest.approx(-np.log(1e-3))


def test_fewer_switch_sequences_change_one_segment_to_a_neighbours_pusher():
    p = np.full((3, 4), 0.25)
    p[2, 0] = 0.9
    assert nlp.fewer_switch_sequences((0, 0, 2), p, 4) == [(0, 0, 0)]
    sequences = nlp.fewer_switch_sequences((2, 1, 0), np.full((3, 4), 0.25), 4)
    assert set(sequences) == {(2, 1, 1), (1, 1, 0), (2, 2, 0), (2, 0, 0)}
    assert all(switch_count(s) < 2 and sum(a != b for a, b in zip(s, (2, 1, 0))) == 1 for s in sequences)
    assert len(nlp.fewer_switch_sequences((2, 1, 0), np.full((3, 4), 0.25), 2)) == 2
    assert nlp.fewer_switch_sequences((1, 1, 1), p, 4) == []


def test_switch_polishes_keep_a_plan_with_fewer_switches_and_lower_cost():
    from drake_prepush.minlp.exact import plan_cost

    scenario = load_scenario("square")
    # An instance whose plain plan switches twice where once suffices (sample_starts(square, 40, 0)[14]; the
    # former one, theta 0.4075, now gets a one-switch plan without switch polishes: the search polishes
    # every root before any neighbour).
    start = [0.014843358758455577, 0.012036742101425302, 0.09863828806213859]
    plain, _ = nlp.plan_nlp(scenario, start, scenario.problem.goal, steps=3)
    pruned, _ = nlp.plan_nlp(scenario, start, scenario.problem.goal, steps=3, switch_polishes=4)
    switches = [switch_count([s["pusher"] for s in plan["segments"]]) for plan in (plain, pruned)]
    assert plain["reached"] and pruned["reached"]
    assert switches[1] < switches[0], switches
    assert plan_cost(pruned) < plan_cost(plain)
    with pytest.raises(InputError, match="switch_polishes = -1: expected an integer >= 0"):
        nlp.plan_nlp(scenario, start, scenario.problem.goal, steps=3, switch_polishes=-1)


def test_single_pusher_fallback_avoids_a_needless_switch(square):
    """prepush compare --seed 1, instance 0: the relaxed solve settles on pusher 1 for every segment,
    which cannot reach the goal; pusher 2 alone can (the exact program's optimum). Without the
    single-pusher fallbacks the plan that reaches the goal switches pushers."""
    start, goal = [0.000946, 0.036037, -0.04397], [-0.028467, 0.035892, 0.189877]
    with_constants, info = nlp.plan_nlp(square, start=start, goal=goal)
    without, _ = nlp.plan_nlp(square, start=start, goal=goal, constant_sequences=0)
    assert info["chosen"] == [1, 1, 1]
    assert with_constants["reached"] and without["reached"]
    assert with_constants["kept"] == "polished-constant"
    assert [s["pusher"] for s in with_constants["segments"]] == [2, 2, 2]
    assert switch_count([s["pusher"] for s in without["segments"]]) >= 1
    assert check_plan(with_constants).ok


def test_rounded_twists_are_clipped_to_the_scenario_speed_limit(square):
    # The solver holds speed <= limit to its tolerance only; the rebuilt twist keeps its direction and
    # meets the limit exactly as check tests it; a negative speed (a relaxed bound) is no push at all.
    from drake_prepush.plan import peak_speeds

    limit = square.problem.speed_limit_mps
    lam = np.array([[0.2, 0.3, 0.3, 0.2]] * 3)
    speeds = np.array([1.5 * limit, limit * (1 + 1e-7), -1e-9])
    twists, states = nlp.rounded_rollout(square, [0.01, 0.0, 0.0], [0, 0, 0], lam, speeds, np.full(3, 0.1))
    peaks = peak_speeds(square, twists)
    assert np.all(peaks[:2] <= limit) and peaks[0] == pytest.approx(limit, rel=1e-12)
    assert np.array_equal(twists[2], np.zeros(3))
    direction = mechanics.exact_cone_twists(square, 0, np.array([0.01, 0.0]), lam[0] / lam[0].sum())[0]
    np.testing.assert_allclose(twists[0] / np.linalg.norm(twists[0]), direction / np.linalg.norm(direction),
                               rtol=1e-12)


def test_an_nlp_plan_to_a_goal_at_the_theta_limit_meets_it_as_check_tests_it(square):
    """The program bounds |theta| a margin inside the limit and the rounded rollout scales a solver-sized
    overshoot back onto it (plan.model.within_theta_limit): the plan is judged by the limit itself."""
    from drake_prepush import nlp
    from drake_prepush.plan import check_plan

    limit = square.problem.theta_limit_rad
    for goal in ([-0.02, 0.0, limit], [0.02, 0.01, -limit]):
        plan, _ = nlp.plan_nlp(square, [0.0, 0.0, 0.0], goal)
        thetas = np.abs(np.array(plan["states"])[:, 2])
        assert thetas.max() <= limit and plan["reached"] and check_plan(plan).ok


def test_a_step_that_does_not_turn_is_left_alone_at_the_theta_limit(square):
    """A state already a solver's tolerance past the limit and a step with no rotation (or no duration):
    there is nothing to scale, so the twist comes back unchanged and finite (it once came back as inf)."""
    from drake_prepush.plan.model import within_theta_limit

    limit = square.problem.theta_limit_rad
    state = np.array([0.0, 0.0, limit + 1e-7])
    for twist, duration in ((np.array([0.01, 0.0, 0.0]), 0.5), (np.array([0.01, 0.0, 0.2]), 0.0)):
        with np.errstate(all="raise"):
            assert np.array_equal(within_theta_limit(square, state, twist, duration), twist)
