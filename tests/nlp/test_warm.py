"""Warm starts from a plan (nlp.warm): the resampling, the coarse-to-fine horizon and plan_nlp(warm_start=...)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import nlp
from drake_prepush.errors import InputError
from drake_prepush.nlp import warm
from drake_prepush.plan import check_plan, rollout

from .conftest import SQUARE_START


@pytest.mark.parametrize("steps, expected", [(3, None), (9, None), (10, 5), (12, 3), (30, 3), (11, 3), (49, 7)])
def test_coarse_horizon_is_the_smallest_divisor_from_three(steps, expected):
    assert warm.coarse_steps(steps) == expected


def test_resampling_takes_the_segment_holding_each_midpoint():
    index, total = warm.resample([0.1, 0.3, 0.2], 6)
    assert total == pytest.approx(0.6)
    # midpoints 0.05, 0.15, ..., 0.55 against the edges 0, 0.1, 0.4, 0.6
    assert index.tolist() == [0, 1, 1, 1, 2, 2]


def test_a_subdivided_plan_is_the_same_motion(square, square_plan):
    plan, _ = square_plan
    source = warm.warm_source(square, nlp.Options(), plan["start"], plan, 30)
    states = np.asarray(plan["states"])
    np.testing.assert_allclose(source["P"][::10], states, atol=1e-12)
    assert source["T"] == pytest.approx(sum(s["duration_s"] for s in plan["segments"]))
    assert source["sequence"].tolist() == np.repeat([s["pusher"] for s in plan["segments"]], 10).tolist()
    assert np.all(source["p"].sum(axis=1) == 1.0) and set(np.unique(source["p"])) <= {0.0, 1.0}
    # Every chosen push runs at its twist's scaled speed, within the speed limit; the others carry nothing.
    chosen = source["p"] == 1.0
    assert np.all(source["speed"][~chosen] == 0.0) and np.all(source["speed"][chosen] > 0.0)
    replay = rollout(plan["start"], source["xi"][chosen], np.full(30, source["T"] / 30))
    np.testing.assert_allclose(replay[-1], states[-1], atol=1e-12)


def test_a_long_horizon_is_planned_coarse_to_fine_and_its_relaxation_converges(square):
    plan, info = nlp.plan_nlp(square, SQUARE_START, steps=30)
    assert plan["reached"] and plan["num_steps"] == 30 and check_plan(plan).ok
    assert info["coarse"]["steps"] == 3 and info["coarse"]["reached"]
    assert info["relaxed_status"] == "kSolutionFound"
    # The coarse plan's solves are charged to the plan.
    assert plan["solves"] > info["coarse"]["solves"]


def test_a_warm_start_from_a_plan_reaches_a_nearby_goal_in_fewer_solves(square, square_plan):
    plan, info = square_plan
    start = [0.01, -0.01, 0.04]
    warmed, warmed_info = nlp.plan_nlp(square, start, warm_start=plan)
    assert warmed["reached"] and check_plan(warmed).ok
    assert np.allclose(warmed["start"], start)
    assert warmed_info["solves"] < info["solves"]


def test_a_warm_start_from_segments_of_another_length_is_resampled(square, square_plan):
    plan, _ = square_plan
    segments = plan["segments"][:2]
    warmed, _ = nlp.plan_nlp(square, SQUARE_START, steps=4, warm_start=segments)
    assert warmed["reached"] and warmed["num_steps"] == 4


@pytest.mark.parametrize("bad", [[], {"segments": []},
                                 [{"pusher": 0, "twist": [np.nan, 0, 0], "duration_s": 0.1}],
                                 [{"pusher": 0, "twist": [0, 0, 0], "duration_s": 0.0}],
                                 [{"pusher": 7, "twist": [0, 0, 0], "duration_s": 0.1}]])
def test_a_bad_warm_start_is_refused(square, bad):
    with pytest.raises(InputError, match="warm_start"):
        nlp.plan_nlp(square, SQUARE_START, warm_start=bad)
