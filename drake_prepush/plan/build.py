"""Building a plan dict from the pushes a planner chose: the rollout, the check, `reached`.

Every planner (NLP, exact MINLP, RRT-MC) makes its candidate plans here. The candidate is checked
against the Scenario in memory (`check_against`); the scenario is serialised once, into the plan's
`scenario` field, and never parsed back.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_prepush.files import quote
from drake_prepush.plan.check import check_against
from drake_prepush.plan.model import SCHEMA, PlanError, rollout
from drake_prepush.scenario import Scenario


BUDGET_STATUS = "budget exhausted"   # how the status of every plan cut short by its budget begins


def budget_status(plan: dict, detail: str = "") -> str:
    """The status of a plan cut short by its budget: the best goal distance found (this plan's own)."""
    return f"{BUDGET_STATUS}: best found d = {plan['goal_distance']:.3g}{detail}"


def make_plan(scenario: Scenario, start, goal, *, method: str, solver: str, status: str,
              solve_time_s: float, pushers, twists, durations, probabilities=None,
              extra: dict | None = None) -> dict:
    """Rolls out the executed pushes from `start` and returns the plan dictionary.

    pushers: N pusher indices; twists: (N, 3) state rates; durations: N values
    (or one, used for every segment) in s, each > 0. `reached` is True only when the
    rollout ends within epsilon of the goal and the check finds no failure.
    """
    start = np.asarray(start, dtype=float).reshape(3)
    goal = np.asarray(goal, dtype=float).reshape(3)
    pushers = [int(p) for p in np.asarray(pushers, dtype=int).reshape(-1)]
    count = len(pushers)
    twists = np.asarray(twists, dtype=float).reshape(count, 3)
    durations = np.broadcast_to(np.asarray(durations, dtype=float), (count,)).copy()
    for index in pushers:
        if not 0 <= index < len(scenario.pushers):
            raise PlanError(f"make_plan: pusher index {index} is not in 0..{len(scenario.pushers) - 1}")
    for n, duration in enumerate(durations):
        if not duration > 0:
            raise PlanError(f"make_plan: durations[{n}] = {quote(duration)}: expected a positive number of seconds")
    states = rollout(start, twists, durations)
    segments = [{
        "pusher": pushers[n],
        "pusher_name": scenario.pushers[pushers[n]].name,
        "twist": twists[n].tolist(),
        "duration_s": float(durations[n]),
        "start_state": states[n].tolist(),
        "end_state": states[n + 1].tolist(),
    } for n in range(count)]
    distance = scenario.weights.goal_distance(states[-1], goal)
    plan = {
        "schema": SCHEMA,
        "scenario": scenario.to_dict(),
        "start": start.tolist(),
        "goal": goal.tolist(),
        "weights": dataclasses.asdict(scenario.weights),
        "epsilon": float(scenario.problem.epsilon),
        "method": str(method),
        "solver": str(solver),
        "status": str(status),
        "solve_time_s": float(solve_time_s),
        "num_steps": count,
        "segments": segments,
        "states": states.tolist(),
        "goal_distance": float(distance),
        "reached": False,
    }
    if probabilities is not None:
        plan["probabilities"] = np.asarray(probabilities, dtype=float).reshape(count, -1).tolist()
    if extra:
        clash = set(extra) & set(plan)
        if clash:
            raise PlanError(f"make_plan: extra keys {sorted(clash)} would overwrite plan fields")
        plan.update(extra)
    # Reached needs the distance *and* a clean independent check (rollout,
    # containment, grasp, both cone tests), never the relaxed objective.
    report = check_against(plan, scenario, check_reached=False)
    plan["reached"] = bool(distance <= plan["epsilon"] and report.ok)
    if not report.ok:
        plan["check_failures"] = report.failures
    return plan
