"""The planners by name, behind one call, on a problem validated once.

`problem(scenario, start, goal, steps)` is the only place start, goal and step count are checked: both
poses on the object with |theta| within the limit and the grasp holding there, N an integer >= 1; the
defaults are the scenario's problem. `plan(method, problem, **options)` runs a planner on it and returns
(plan dict, info dict). Every planner in PLANNERS has the same call,

    planner(scenario, start, goal, *, steps, **method_options) -> (plan, info)

and checks only its own options (budgets, tolerances, ...). RRT-MC grows its path edge by edge and
takes no step count; it is given one like the others and ignores it. Solver modules are imported only
when their method runs.

  nlp    the entropy-relaxed NLP of the paper (drake_prepush.nlp.plan_nlp)
  rrt    RRT-MC, the sampling baseline (drake_prepush.rrt.plan_rrt)
  minlp  the exact MINLP by branch-and-bound or SCIP (drake_prepush.minlp.plan_minlp)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from drake_prepush.errors import InputError

if TYPE_CHECKING:
    from drake_prepush.scenario import Scenario


@dataclass(frozen=True)
class Problem:
    """A checked planning problem: states are (x m, z m, theta rad), the pad centre in the object frame."""

    scenario: Scenario
    start: np.ndarray  # (3,)
    goal: np.ndarray   # (3,)
    steps: int         # N push segments


def problem(scenario, start=None, goal=None, steps=None, *, names=("start", "goal", "steps")) -> Problem:
    """The Problem, or a PrepushError naming the field (`names`: how the caller calls start, goal, steps)."""
    from drake_prepush.plan import require_grasp
    from drake_prepush.scenario import check_pose

    start_name, goal_name, steps_name = names
    region, limit = scenario.pad_region, scenario.problem.theta_limit_rad
    start = np.array(scenario.problem.start if start is None else start, dtype=float)
    goal = np.array(scenario.problem.goal if goal is None else goal, dtype=float)
    check_pose(region, start, limit, start_name)
    check_pose(region, goal, limit, goal_name)
    require_grasp(scenario, start, start_name)
    require_grasp(scenario, goal, goal_name)
    steps = scenario.problem.num_steps if steps is None else steps
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"{steps_name} = {steps!r}: expected an integer N >= 1")
    return Problem(scenario, start, goal, int(steps))


def _nlp(scenario, start, goal, *, steps, **options):
    from drake_prepush.nlp.relax import plan_nlp
    return plan_nlp(scenario, start, goal, steps=steps, **options)


def _rrt(scenario, start, goal, *, steps, **options):
    from drake_prepush.rrt import plan_rrt
    return plan_rrt(scenario, start, goal, **options)


def _minlp(scenario, start, goal, *, steps, **options):
    from drake_prepush.minlp.exact import plan_minlp
    return plan_minlp(scenario, start, goal, steps=steps, **options), {}


# method name -> planner(scenario, start, goal, *, steps, **options) -> (plan, info). Add a row for a new one.
PLANNERS = {"nlp": _nlp, "rrt": _rrt, "minlp": _minlp}
METHODS = tuple(PLANNERS)


def plan(method: str, problem: Problem, **options) -> tuple[dict, dict]:
    """Runs planner `method` on a checked `problem` with its own options; returns (plan, info)."""
    if method not in PLANNERS:
        raise InputError(f"method {method!r}: expected one of {', '.join(METHODS)}")
    return PLANNERS[method](problem.scenario, problem.start, problem.goal, steps=problem.steps, **options)
