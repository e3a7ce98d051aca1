"""The planners by name, behind one call, on a problem validated once.

`problem(scenario, start, goal, steps)` is the only place start, goal and step count are checked: both
poses on the object with |theta| within the limit and the grasp holding there, N an integer >= 1; the
defaults are the scenario's problem. `plan(method, problem, **options)` runs a planner on it and returns
(plan dict, info dict). Every planner in PLANNERS has the same call,

    planner(scenario, start, goal, *, steps, **method_options) -> (plan, info)

and checks only its own options (budgets, tolerances, ...). `steps` is None when the problem's step count
was not given (`Problem.steps_given`): the planner then chooses it (the nlp planner plans by route
through the cover when the goal lies pieces away, `drake_prepush.nlp.route.plan_auto`; the exact MINLP
takes the scenario's N). RRT-MC grows its path edge by edge and
takes no step count; it is given one like the others and ignores it. Solver modules are imported only
when their method runs.

  nlp    the entropy-relaxed NLP of the paper (drake_prepush.nlp.plan_nlp), by route without a given N
  rrt    RRT-MC, the sampling baseline (drake_prepush.rrt.plan_rrt)
  minlp  the exact MINLP by branch-and-bound or SCIP (drake_prepush.minlp.plan_minlp)
"""

from __future__ import annotations

from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.plan.build import make_plan
from drake_prepush.plan.problem import Problem, problem, unreachable

__all__ = ["METHODS", "PLANNERS", "Problem", "plan", "problem"]


def _nlp(scenario, start, goal, *, steps, **options):
    from drake_prepush.nlp import plan_auto
    return plan_auto(scenario, start, goal, steps=steps, **options)


def _rrt(scenario, start, goal, *, steps, **options):
    from drake_prepush.rrt import plan_rrt
    return plan_rrt(scenario, start, goal, **options)


def _minlp(scenario, start, goal, *, steps, **options):
    from drake_prepush.minlp.exact import plan_minlp
    return plan_minlp(scenario, start, goal, steps=steps, **options), {}


# method name -> planner(scenario, start, goal, *, steps, **options) -> (plan, info). Add a row for a new one.
PLANNERS = {"nlp": _nlp, "rrt": _rrt, "minlp": _minlp}
METHODS = tuple(PLANNERS)


def plan(method: str, checked: Problem, **options) -> tuple[dict, dict]:
    """Runs planner `method` on a checked problem (`problem(...)`) with its own options; returns (plan, info).

    A pair no planner can join (`plan.problem.unreachable`: its ends lie in different parts of the region
    where the grasp holds) is not planned: the plan has no segments, does not reach, and its status and
    `unreachable` field say why."""
    if method not in PLANNERS:
        raise InputError(f"method {quote(method)}: expected one of {', '.join(METHODS)}")
    reason = unreachable(checked)
    if reason is not None:
        plan = make_plan(checked.scenario, checked.start, checked.goal, method=method, solver="none",
                         status=f"unreachable: {reason}", solve_time_s=0.0, pushers=[], twists=[], durations=[],
                         extra={"unreachable": reason})
        return plan, {"reached": False, "goal_distance": plan["goal_distance"], "unreachable": reason}
    steps = checked.steps if checked.steps_given else None
    return PLANNERS[method](checked.scenario, checked.start, checked.goal, steps=steps, **options)
