"""Shared plans for the plan-layer tests: one hand-built two-push plan on the square, made once."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import mechanics
from drake_prepush.plan import make_plan
from drake_prepush.scenario import load_scenario


def stable_push(scenario, pusher, state, weights, speed=0.001):
    """A twist of the exact motion cone at `state` (unit scaled norm times `speed`)."""
    direction = mechanics.exact_cone_twists(scenario, pusher, np.asarray(state)[:2], np.asarray(weights))[0]
    return speed * direction


@pytest.fixture(scope="session")
def sim_square():
    return load_scenario("sim_square")


@pytest.fixture(scope="session")
def two_push_plan(square):
    """Floor then left wall from (0.01, 0, 0), ending exactly at its goal. Tests copy it before changing it."""
    start = np.array([0.01, 0.0, 0.0])
    first = stable_push(square, 0, start, [0.2, 0.3, 0.3, 0.2])
    middle = start + 0.5 * first
    second = stable_push(square, 2, middle, [0.25, 0.25, 0.25, 0.25])
    end = middle + 0.5 * second
    return make_plan(square, start, end, method="nlp", solver="snopt", status="kSolutionFound",
                     solve_time_s=0.01, pushers=[0, 2], twists=[first, second], durations=[0.5, 0.5],
                     probabilities=[[0.97, 0.01, 0.01, 0.01], [0.01, 0.01, 0.97, 0.01]],
                     extra={"variables": "xi-p-P-T"})
