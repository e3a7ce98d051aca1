"""Going on from where a plan ended: short plans chained from a near miss towards the goal.

A leg whose plans of up to 3N segments miss its goal used to be planned again at ever longer horizons
(`route.LONG_FACTORS`), each one program over all its segments, whose solves and search grow with N. A
receding horizon is cheaper and often gets there: plan N segments from the best miss's end state to the
goal, then N more from where that plan ends, and so on (`chain`). Each link is an ordinary `plan_nlp`
call at N, so it uses the cached program and the whole search; only links that bring the goal distance
down are kept. The chain stops at the first link that reaches the goal, at a link that comes no closer or
fails its checks, after CHAIN_PATIENCE links in a row that each close less than CHAIN_PROGRESS of the
distance left, at scenario.MAX_STEPS segments in all, or when the budget is spent.

Measured on held-out shapes (tilted bars, star-shaped polygons) whose 30-segment plans missed after 60 CPU s:
3-segment links from the start reached some of them in 4-12 s. On `scripts/bench_shapes.py --seeds 0 1 2` (81
pairs) the chain reached 5 of the 8 misses and cut the CPU of the 73 pairs reached before from 234 to 91 s.
Links that make no headway (a narrow pad region where the pusher only touches a corner) stop the chain after a
few cheap solves.

The links are joined into one plan by `join_plans` (plan.make_plan: rolled out from the start and checked
as a whole), so `reached` is the joined plan's own verdict; the plan records the chain in its `chain` field.
"""

from __future__ import annotations

import numpy as np

from drake_prepush.clock import now
from drake_prepush.nlp.relax import plan_nlp
from drake_prepush.nlp.solver import SolveError
from drake_prepush.plan import BUDGET_STATUS, budget_status, make_plan
from drake_prepush.scenario import MAX_STEPS, Scenario

CHAIN_PROGRESS = 0.1   # a link that closes less than this fraction of the goal distance left is slow...
CHAIN_PATIENCE = 3     # ...and this many slow links in a row stop the chain


def chain(scenario: Scenario, start, goal, first: dict, *, steps: int, budget_s: float | None = None,
          planner=plan_nlp, **options) -> dict | None:
    """The plan `first` (from `start`, checked, missing `goal`) followed by plans of `steps` segments, each
    from the previous one's end state to `goal` (module docstring); None when no link comes closer than
    `first` did. planner: plan_nlp or a stand-in with its signature. options: the planner's (a warm start
    is not passed on: each link starts from its own guess).
    budget_s: seconds on `clock.now` for the whole chain, what is left of it given to each link."""
    began = now()
    options = {key: value for key, value in options.items() if key != "warm_start"}
    plans, links = [first], []
    distance, slow, stopped = float(first["goal_distance"]), 0, "links reach the segment limit"
    while sum(p["num_steps"] for p in plans) + steps <= MAX_STEPS:
        remaining = None if budget_s is None else budget_s - (now() - began)
        if remaining is not None and remaining <= 0:
            stopped = "the budget was spent"
            break
        state = np.asarray(plans[-1]["states"][-1], dtype=float)
        try:
            link, _ = planner(scenario, state, goal, steps=steps,
                               **({} if remaining is None else {"budget_s": remaining}), **options)
        except SolveError as error:
            stopped = f"a link has no plan ({error})"
            break
        d = float(link["goal_distance"])
        links.append({"goal_distance": d, "reached": bool(link["reached"]), "kept": link.get("kept"),
                      "checks": "check_failures" not in link})
        if "check_failures" in link or not d < distance:
            stopped = "a link fails its checks" if "check_failures" in link else "a link comes no closer"
            break
        plans.append(link)
        slow = slow + 1 if d > (1.0 - CHAIN_PROGRESS) * distance else 0
        distance = d
        if link["reached"]:
            stopped = "a link reaches the goal"
            break
        if slow >= CHAIN_PATIENCE:
            stopped = f"{CHAIN_PATIENCE} links in a row closed less than {CHAIN_PROGRESS:.0%} of the distance"
            break
    if len(plans) == 1:
        return None
    record = {"from_segments": int(first["num_steps"]), "from_goal_distance": float(first["goal_distance"]),
              "links": links, "kept_links": len(plans) - 1, "segments": steps, "stopped": stopped,
              "time_s": float(now() - began)}
    return join_plans(scenario, start, goal, plans, {"chain": record}, spent=stopped == "the budget was spent")


def join_plans(scenario: Scenario, start, goal, plans: list, extra: dict, label: str = "",
               spent: bool = False) -> dict:
    """One plan from the pushes of `plans` (each starting where the previous one ended), rolled out from
    `start` and checked as a whole by plan.make_plan; `extra` is added to the plan's fields, and its `kept`
    is `label` followed by each plan's own. A joined plan that misses, where the budget ran out (`spent`,
    or a part's own status says so), gets `budget_status` with its own goal distance, not a part's."""
    pushers = [s["pusher"] for p in plans for s in p["segments"]]
    twists = [s["twist"] for p in plans for s in p["segments"]]
    durations = [s["duration_s"] for p in plans for s in p["segments"]]
    last = plans[-1]
    fields = {key: last[key] for key in ("variables", "relaxed_status", "polish_status", "force_margin")
              if key in last}
    fields.update(kept=label + " | ".join(str(p.get("kept", "?")) for p in plans),
                  horizon_s=float(np.sum(durations)),
                  attempts=int(sum(p.get("attempts", 1) for p in plans)),
                  build_time_s=float(sum(p.get("build_time_s", 0.0) for p in plans)),
                  solve_cpu_s=float(sum(p.get("solve_cpu_s", 0.0) for p in plans)), **extra)
    probabilities = None
    if all("probabilities" in p for p in plans):
        probabilities = [row for p in plans for row in p["probabilities"]]
    plan = make_plan(scenario, start, goal, method="nlp", solver=last["solver"], status=last["status"],
                     solve_time_s=float(sum(p["solve_time_s"] for p in plans)), pushers=pushers, twists=twists,
                     durations=durations, probabilities=probabilities, extra=fields)
    if not plan["reached"] and (spent or any(str(p["status"]).startswith(BUDGET_STATUS) for p in plans)):
        plan["status"] = budget_status(plan)
    return plan
