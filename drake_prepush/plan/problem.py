"""The planning problem, checked once: the one place start, goal and step count are validated.

Every planner's entry point (`nlp.plan_nlp`, `minlp.plan_minlp`, `rrt.plan_rrt`) and the command line
(through `planners`) call `problem`; nothing below re-checks them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.plan.model import require_grasp
from drake_prepush.scenario import Scenario, check_pose


@dataclass(frozen=True)
class Problem:
    """A checked planning problem: states are (x m, z m, theta rad), the pad centre in the object frame."""

    scenario: Scenario
    start: np.ndarray  # (3,)
    goal: np.ndarray   # (3,)
    steps: int         # N push segments
    steps_given: bool = True   # False: N is the scenario's default, and a planner may choose more (nlp route)


def problem(scenario, start=None, goal=None, steps=None, *, names=("start", "goal", "steps")) -> Problem:
    """The Problem, or a PrepushError naming the field (`names`: how the caller calls start, goal, steps)."""
    start_name, goal_name, steps_name = names
    region, limit = scenario.pad_region, scenario.problem.theta_limit_rad
    start = np.array(scenario.problem.start if start is None else start, dtype=float)
    goal = np.array(scenario.problem.goal if goal is None else goal, dtype=float)
    check_pose(region, start, limit, start_name)
    check_pose(region, goal, limit, goal_name)
    require_grasp(scenario, start, start_name)
    require_grasp(scenario, goal, goal_name)
    given = steps is not None
    steps = scenario.problem.num_steps if steps is None else steps
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"{steps_name} = {quote(steps)}: expected an integer N >= 1")
    return Problem(scenario, start, goal, int(steps), given)
