"""The horizon, found: plans through the pad region's convex cover when the goal lies pieces away.

A plan of the scenario's N segments reaches goals within a piece or two of the start; a goal at the
far arm of a U needs more corners than three segments can turn. `plan_auto` (the nlp planner's default
when no step count is given) plans directly at N when the start and goal share a cover piece (a direct
plan that misses goes on from where it ended by short plans, `nlp.chain`), and otherwise, or when that
still misses, by route:

1. the graph of the cover's pieces (`nlp.graph.cover_graph`: an edge where two pieces overlap, by the area of
   their intersection, restricted to where the grasp holds);
2. the shortest route of pieces from one holding the start to one holding the goal, weighted by the
   distance through one point of each overlap (`find_route`, Dijkstra on scipy's csgraph);
3. a waypoint in each overlap along it, theta interpolated by the distance travelled;
4. legs, each of N segments from the previous leg's actual end state to the next waypoint: first the
   CONSTANT_TRIES single-pusher plans whose unsolved guesses come closest (`constant_order`,
   `relax.plan_constant`: one short polish each, no relaxed solve, every state held in the leg's piece by its
   half-planes; inside one convex piece one pusher often does), then `plan_nlp` (at that aim and N without
   single-pusher roots: they were just polished); a leg that misses is retried with more segments, then at
   another point of the overlap, and a last leg that cannot backtrack (below) goes on to LONG_FACTORS times N
   while a budget lasts, each try from its best plan so far. An intermediate leg counts when its checked plan
   ends in the route's next piece (the waypoint itself need not be hit: it is planned with an epsilon of a
   quarter of the overlap's size, `leg_scenario`); the last leg must reach the goal: its nearest
   single-pusher miss, then its first plan_nlp miss, go on by short plans from their ends (`nlp.chain`)
   before longer horizons are tried. A leg that cannot go on from where the previous one ended sends the
   route back: the previous leg is planned again to its next aim (at most BACKTRACKS times per route, the
   best route so far kept). Every leg at the same N reuses the cached
   program (`nlp.solver.cached_program`: the key omits start and goal);
5. the legs' pushers, twists and durations joined into one plan by `plan.make_plan`, rolled out from
   the start and checked as a whole: `reached` is that plan's own verdict, never a leg's.

The plan records the route in its `route` field: pieces, waypoints, one entry per leg.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_prepush import mechanics
from drake_prepush.clock import now
from drake_prepush.nlp.chain import chain, join_plans
from drake_prepush.nlp.graph import Route, find_route, inradius, shares_piece, waypoint_choices
from drake_prepush.nlp.guess import exact_cone_point, finite_difference_twists, straight_states
from drake_prepush.nlp.options import HORIZON_BOUNDS_S, Options
from drake_prepush.nlp.relax import plan_constant, plan_nlp
from drake_prepush.nlp.rounding import rounded_rollout
from drake_prepush.nlp.solver import SolveError
from drake_prepush.plan import BUDGET_STATUS, budget_status, make_plan, problem
from drake_prepush.scenario import MAX_STEPS, Scenario

STEP_FACTORS = (1, 2, 3)   # a leg's segment counts, as multiples of the scenario's N, tried in turn
LONG_FACTORS = (4, 6, 10)  # then these, on a last leg that cannot backtrack, while a budget lasts (`_plan_leg`)
LONG_STEPS = 30            # a direct plan of this many segments when the route misses (`_long_direct`), in
LONG_RESERVE_S = 15.0      # these seconds of the budget, kept from the route when at least
LONG_RESERVE_FROM_S = 45.0 # this much of it is left when the route starts (none without a budget)
BACKTRACKS = 2             # times a route plans an earlier leg again, to its next aim, when a later leg fails
CONSTANT_TRIES = 4         # single-pusher plans a leg tries before plan_nlp (`_constant_leg`),
CONSTANT_ITERATIONS = 40   # at most this many SNOPT major iterations each
DIRECT_CONSTANT_TRIES = 2  # single-pusher plans a direct plan tries first, if their guesses come closer
DIRECT_CONSTANT_RATIO = 1.0  # to the goal than this times the start's distance (`_constant_plans`)
LEG_SLACK = 0.25           # an intermediate leg may end this fraction of its overlap's inradius from its waypoint
BUDGET_SPENT = "the route's time budget was spent"   # a leg's "skipped" or "stopped" record


def plan_auto(scenario: Scenario, start=None, goal=None, *, steps: int | None = None,
              budget_s: float | None = None, **options) -> tuple[dict, dict]:
    """The nlp planner's default: `plan_nlp` at `steps` when given (forced), else at the scenario's N when
    the start and goal share a cover piece (a miss followed by short plans from its end, `chain.chain`), and
    by route (`plan_route`) when they do not or that plan misses (a direct plan that still comes closer is
    kept, the route's record as `route_tried`). options:
    plan_nlp's. budget_s: seconds for the whole call (wall clock, or CPU inside `clock.cpu_budgets`):
    checked between legs and tries, and what is left of it given to each plan_nlp call (its `budget_s`)."""
    checked = problem(scenario, start, goal, steps)
    if steps is not None:
        return plan_nlp(scenario, checked.start, checked.goal, steps=steps, **_budget(budget_s), **options)
    began = now()
    result = _plan_auto(scenario, checked, budget_s, began, options)
    plan = result[0]
    if budget_s is not None and not plan["reached"] and _remaining(budget_s, began) <= 0 \
            and not str(plan["status"]).startswith(BUDGET_STATUS):
        plan["status"] = budget_status(plan)   # whichever try it is, the budget ran out before a better one
    return result


def _plan_auto(scenario: Scenario, checked, budget_s: float | None, began: float, options: dict):
    """plan_auto's search: direct (and chained) when the start and goal share a piece, else or then by route."""
    direct = None
    if shares_piece(scenario, checked.start, checked.goal):
        quick = _constant_direct(scenario, checked, options)
        if quick is not None:
            return quick
        direct = plan_nlp(scenario, checked.start, checked.goal, steps=checked.steps, **_budget(budget_s),
                          **options)
        if direct[0]["reached"]:
            return direct
        chained = _chain_direct(scenario, checked, direct[0], _remaining(budget_s, began), options)
        if chained is not None:
            if chained[0]["reached"]:
                return chained
            direct = chained   # closer than the direct plan: the route must beat it
    remaining = _remaining(budget_s, began)
    reserve = LONG_RESERVE_S if remaining is not None and remaining >= LONG_RESERVE_FROM_S else 0.0
    routed = plan_route(scenario, checked.start, checked.goal, steps=checked.steps,
                        budget_s=None if remaining is None else remaining - reserve,
                        tried=None if direct is None else checked.steps, **options)
    if reserve and not routed[0]["reached"] and (direct is None or not direct[0]["reached"]):
        routed = _long_direct(scenario, checked, routed, _remaining(budget_s, began), options)
    if direct is not None and _rank(direct[0]) < _rank(routed[0]):
        direct[0]["route_tried"] = routed[0].get("route")   # what the route tried, though it came out worse
        if _spent(routed[0]):   # the whole call was cut short, not only the route
            direct[0]["status"] = budget_status(direct[0])
        return direct
    return routed


def _long_direct(scenario: Scenario, checked, routed: tuple, budget_s: float, options: dict) -> tuple:
    """After a route that missed with the budget's reserve left: one direct plan of LONG_STEPS segments (coarse to
    fine, `plan_nlp`) in what is left; the better of the two, the route's record kept (`route_tried`) when the
    long plan wins. On a held-out blob a route of 3-9-segment legs missed at 2.4e-2 in 60 s where 30 segments
    reach in 13 s."""
    try:
        long = plan_nlp(scenario, checked.start, checked.goal, steps=LONG_STEPS, budget_s=budget_s, **options)
    except SolveError:
        return routed
    record = {"segments": LONG_STEPS, "reached": bool(long[0]["reached"]),
              "goal_distance": float(long[0]["goal_distance"])}
    if _rank(long[0]) < _rank(routed[0]):
        long[0]["route_tried"] = routed[0].get("route")
        long[0]["long_horizon"] = {**record, "kept": True}
        return long
    routed[0]["long_horizon"] = {**record, "kept": False}
    return routed


def _chain_direct(scenario: Scenario, checked, direct: dict, budget_s, options: dict) -> tuple[dict, dict] | None:
    """A direct plan that misses, followed by short plans from its end (`chain.chain`): (plan, info), or None
    when it fails its checks or no link comes closer."""
    if "check_failures" in direct:
        return None
    plan = chain(scenario, checked.start, checked.goal, direct, steps=checked.steps, planner=plan_nlp,
                 **_budget(budget_s), **options)
    if plan is None:
        return None
    return plan, {key: plan[key] for key in ("kept", "reached", "goal_distance", "solve_time_s", "chain")}


def plan_route(scenario: Scenario, start, goal, *, steps: int, budget_s: float | None = None,
               tried: int | None = None, seed: int = 0, **options) -> tuple[dict, dict]:
    """Plans leg by leg along `find_route` and joins the legs into one checked plan; returns (plan, info).

    steps: each leg's first N (retried at STEP_FACTORS times it, up to scenario.MAX_STEPS segments).
    tried: a segment count already tried from the start to the goal directly (skipped for a one-leg route).
    budget_s: seconds on `clock.now`; once spent, no further leg or retry starts and the legs so far are
    joined (the plan then does not reach the goal and says so)."""
    began = now()
    route = find_route(scenario, start, goal)
    if route is None:   # no route: the best one can do is the direct plan
        return plan_nlp(scenario, start, goal, steps=steps, seed=seed, **_budget(budget_s), **options)
    state, legs, plans = np.asarray(start, dtype=float), [], []
    planned, first_aim, backtracks = {}, {}, []   # leg k -> (its start state, len(legs), len(plans))
    fallback = None                                 # the best joined route left behind by a backtrack
    k = 0
    while k < len(route.pieces):
        if k < len(route.waypoints) and scenario.pad_region.cover_membership(state)[route.pieces[k + 1]]:
            legs.append({"piece": route.pieces[k], "skipped": "already in the next piece", "joined": False})
            k += 1
            continue   # the start lies in the overlap: no leg needed
        last = k == len(route.waypoints)
        remaining = _remaining(budget_s, began)
        if remaining is not None and remaining <= 0:
            legs.append({"piece": route.pieces[k], "skipped": BUDGET_SPENT, "joined": False})
            break
        planned[k] = (state, len(legs), len(plans))
        long = last and budget_s is not None and _backtrack(legs, planned, k, len(backtracks)) is None
        leg, leg_plan = _plan_leg(scenario, route, k, state, goal, steps, seed, options,
                                  tried if last and not plans else None, began, budget_s, first_aim.get(k, 0), long)
        leg["joined"] = leg_plan is not None
        back = None if leg_plan is not None and leg["counts"] else _backtrack(legs, planned, k, len(backtracks))
        if back is not None:
            # Leg k cannot go on from where leg `back` ended: plan leg `back` again to its next aim, keeping
            # the route as it stands in case the budget runs out first.
            joined = _join(scenario, start, goal, route, legs + [leg], plans + ([leg_plan] if leg_plan else []),
                           options.get("solver", "snopt"), now() - began, list(backtracks))
            if fallback is None or _rank(joined[0]) < _rank(fallback[0]):
                fallback = joined
            state, kept_legs, kept_plans = planned[back]
            aim = legs[kept_legs]["aim"] + 1
            backtracks.append({"failed_leg": k, "replanned_leg": back, "aim": aim})
            first_aim = {**{j: a for j, a in first_aim.items() if j < back}, back: aim}
            planned = {j: entry for j, entry in planned.items() if j < back}
            del legs[kept_legs:], plans[kept_plans:]
            k = back
            continue
        legs.append(leg)
        if leg_plan is None:
            break
        plans.append(leg_plan)
        state = np.asarray(leg_plan["states"][-1], dtype=float)
        if not leg["counts"]:
            break
        k += 1
    joined = _join(scenario, start, goal, route, legs, plans, options.get("solver", "snopt"),
                   now() - began, backtracks)
    if fallback is not None and _rank(fallback[0]) < _rank(joined[0]):
        joined = fallback   # an earlier state of the route came closer: kept, with every backtrack made
        joined[0]["route"]["backtracks"] = backtracks   # the same record as the info's
    return joined


def _backtrack(legs: list, planned: dict, k: int, done: int) -> int | None:
    """The leg to plan again when leg k fails: the last planned leg before k if it has an aim left to try
    (and fewer than BACKTRACKS have been made on this route), else None."""
    if done >= BACKTRACKS:
        return None
    earlier = [j for j in planned if j < k]
    if not earlier:
        return None
    j = max(earlier)
    leg = legs[planned[j][1]]
    return j if leg.get("aim", 0) + 1 < leg.get("aims", 1) else None


def _plan_leg(scenario, route, k, state, goal, steps, seed, options, tried, began, budget_s, first_aim=0,
              long=False):
    """One leg, from `state` through piece route.pieces[k]: ({"tries": [...], "counts": bool, "aim": index
    of the aim it ended with, "aims": how many there are, ...}, plan).

    The last leg aims at the goal and counts only if it reaches it; an intermediate leg aims at a point of
    overlap k and counts if its checked plan ends in piece route.pieces[k + 1]. Tries: each aim from
    `first_aim` on at the STEP_FACTORS multiples of N, the route's waypoint first, then other points of the
    overlap (`waypoint_choices`); with `long` (a last leg with a budget and no backtrack left) then the
    LONG_FACTORS multiples, each from the leg's best plan so far."""
    last = k == len(route.waypoints)
    aims = [np.asarray(goal, dtype=float)] if last else waypoint_choices(
        scenario, route.overlaps[k], route.waypoints[k], state,
        goal if k + 1 == len(route.waypoints) else route.waypoints[k + 1], seed + k)
    factors = STEP_FACTORS + (LONG_FACTORS if long else ())
    counts = [n for n in (f * steps for f in factors) if n <= MAX_STEPS and n != tried]
    chain_after = counts[0] if last and counts else None   # the last leg's first miss goes on by `chain`
    leg = {"piece": route.pieces[k], "tries": [], "counts": False, "aim": first_aim, "aims": len(aims)}
    planner = scenario if last else leg_scenario(scenario, route.overlaps[k])
    # Single-pusher tries first, unless the direct plan (whose search polishes them too) already missed.
    misses = []
    plan = None if tried is not None else _constant_leg(planner, route, k, state, aims[first_aim], steps,
                                                       options, leg, misses)
    if plan is not None:
        return leg, plan
    chained = None
    if last and misses:   # the last leg goes on from its nearest single-pusher miss (`chain`) first
        chained = _chain_leg(scenario, state, aims[0], min(misses, key=lambda p: p["goal_distance"]), steps,
                             budget_s, began, options, seed, leg)
        if chained is not None and chained["reached"]:
            leg.update(goal=aims[0].tolist(), segments=chained["num_steps"], counts=True)
            return leg, chained
    # The single-pusher sequences just polished from the paper's guess all missed: at that aim and N the
    # search starts from the relaxation's other roundings instead of polishing them again.
    constants_missed = any("pusher" in t for t in leg["tries"])
    best, best_score = None, None
    for index in range(first_aim, len(aims)):
        aim = aims[index]
        for n in counts:
            remaining = _remaining(budget_s, began)
            if remaining is not None and remaining <= 0:
                leg["stopped"] = BUDGET_SPENT
                break   # keep the best try so far
            extra = {}
            if n > STEP_FACTORS[-1] * steps and best is not None:
                extra["warm_start"] = best   # a long horizon starts from the leg's best plan (`nlp.warm`)
            if n == steps and index == first_aim and constants_missed:
                extra["constant_sequences"] = 0
            try:
                plan, _ = plan_nlp(planner, state, aim, steps=n, seed=seed, **_budget(remaining), **{**options, **extra})
            except SolveError as error:   # no finite point to round: this try gives no plan
                leg["tries"].append({"goal": np.asarray(aim).tolist(), "segments": n, "error": str(error)})
                continue
            ok = leg_counts(scenario, route, k, plan)
            leg["tries"].append({"goal": np.asarray(aim).tolist(), "segments": n, "reached": bool(plan["reached"]),
                                 "goal_distance": plan["goal_distance"], "counts": bool(ok)})
            score = (bool(ok), "check_failures" not in plan, -plan["goal_distance"])
            if best is None or score > best_score:
                best, best_score, leg["counts"], leg["aim"] = plan, score, bool(ok), index
            if ok:
                leg.update(goal=np.asarray(aim).tolist(), segments=n)
                return leg, plan
            if last and n == chain_after and best is not None and "check_failures" not in best:
                more = _chain_leg(scenario, state, aim, best, steps, budget_s, began, options, seed, leg)
                if more is not None and more["reached"]:
                    leg.update(goal=np.asarray(aim).tolist(), segments=more["num_steps"], counts=True)
                    return leg, more
                chained = min((p for p in (chained, more) if p is not None), key=_rank, default=None)
    if chained is not None and (best is None or _rank(chained) < _rank(best)):
        best = chained
    if best is None or "check_failures" in best:
        return leg, None   # no leg plan passes its checks: it cannot be joined
    leg.update(goal=best["goal"], segments=best["num_steps"])
    return leg, best


def _chain_leg(scenario, state, aim, best, steps, budget_s, began, options, seed, leg) -> dict | None:
    """The last leg's best miss so far followed by links of `steps` segments (`chain.chain`), recorded in
    the leg's tries; the chained plan, or None when no link came closer."""
    chained = chain(scenario, state, aim, best, steps=steps, planner=plan_nlp, seed=seed,
                    **_budget(_remaining(budget_s, began)), **options)
    if chained is not None:
        record = chained["chain"]
        leg["tries"].append({"goal": np.asarray(aim).tolist(), "segments": chained["num_steps"],
                             "chain": [link["goal_distance"] for link in record["links"]],
                             "stopped": record["stopped"], "time_s": record["time_s"],
                             "reached": bool(chained["reached"]), "goal_distance": chained["goal_distance"],
                             "counts": bool(chained["reached"])})
    return chained


def leg_counts(scenario: Scenario, route: Route, k: int, plan: dict) -> bool:
    """Whether leg k's plan counts: the last leg's reaches the goal; another's passes its checks and ends
    in the route's next piece."""
    if k == len(route.waypoints):
        return bool(plan["reached"])
    return "check_failures" not in plan and bool(
        scenario.pad_region.cover_membership(plan["states"][-1])[route.pieces[k + 1]])


def constant_ends(scenario: Scenario, start, aim, steps: int, options: dict) -> np.ndarray:
    """(M,) how close a single-pusher plan of each pusher comes to `aim` (goal distance) from the paper's
    initial guess, with no solve: each segment of the straight path held by that pusher's exact-cone push
    best aligned with it (guess.exact_cone_point), rolled out as executed (rounding.rounded_rollout)."""
    base = options.get("options") or Options()
    horizon = float(np.clip(options.get("horizon_s") or base.horizon_s or scenario.problem.horizon_s,
                            *HORIZON_BOUNDS_S))
    start, aim = np.asarray(start, float), np.asarray(aim, float)
    states, delta = straight_states(start, aim, steps), horizon / steps
    vmax = base.tolerances.speed_limit_mps or scenario.problem.speed_limit_mps
    targets = finite_difference_twists(states, delta, mechanics.scaling(scenario), vmax)
    ends = []
    for m in range(len(scenario.pushers)):
        lam, speeds = np.zeros((steps, 4)), np.zeros(steps)
        for n in range(steps):
            lam[n], xi = exact_cone_point(scenario, m, states[n, :2], targets[n], vmax, base.force_margin)
            speeds[n] = float(np.linalg.norm(xi))
        _, rolled = rounded_rollout(scenario, start, [m] * steps, lam, speeds, np.full(steps, delta))
        ends.append(scenario.weights.goal_distance(rolled[-1], aim))
    return np.array(ends)


def constant_order(scenario: Scenario, start, aim, steps: int, options: dict) -> list[int]:
    """The pushers, the one whose single-pusher guess comes closest to `aim` first (`constant_ends`)."""
    return [int(m) for m in np.argsort(constant_ends(scenario, start, aim, steps, options), kind="stable")]


def _constants_allowed(options: dict) -> bool:
    """Whether single-pusher tries may come first: with the exact cone (they are polished on it), the search
    pipeline with its polish, and single-pusher sequences not turned off (`constant_sequences` 0)."""
    return ((options.get("options") or Options()).cone == "exact" and options.get("pipeline", "search") == "search"
            and options.get("polish", True) and options.get("constant_sequences") != 0)


def _constant_plans(scenario: Scenario, start, aim, steps: int, options: dict, exact: bool, piece=None):
    """(pusher, plan or None) of the single-pusher plans worth one short polish each (`relax.plan_constant`,
    no relaxed solve), the one whose unsolved guess ends nearest `aim` first (`constant_ends`). A leg's
    `piece` holds each state by its half-planes (`Options.region_piece`; the smooth cover's evaluator was 40 %
    of a zig-zag route's CPU). A direct plan (`exact`) tries at most DIRECT_CONSTANT_TRIES, and only those
    whose guesses end nearer the aim than the start is; a leg tries CONSTANT_TRIES (the direct rule on the
    last leg was measured: its slowest pairs faster, its median slower)."""
    if not _constants_allowed(options):
        return
    ends = constant_ends(scenario, start, aim, steps, options)
    if exact:
        limit, bound = DIRECT_CONSTANT_TRIES, DIRECT_CONSTANT_RATIO * scenario.weights.goal_distance(start, aim)
    else:
        limit, bound = CONSTANT_TRIES, np.inf
    keys = ("variables", "solver", "horizon_s", "options", "settings")
    given = {key: options[key] for key in keys if options.get(key) is not None}
    if piece is not None and not scenario.pad_region.is_convex:
        given["options"] = dataclasses.replace(given.get("options") or Options(), region_piece=int(piece))
    for m in np.argsort(ends, kind="stable")[:limit]:
        if not ends[m] < bound:
            break
        try:
            yield int(m), plan_constant(scenario, start, aim, steps=steps, pusher=int(m),
                                        major_iterations=CONSTANT_ITERATIONS, **given)
        except SolveError:
            continue


def _constant_direct(scenario: Scenario, checked, options: dict) -> tuple[dict, dict] | None:
    """A direct plan's first tries (`_constant_plans`): the first single-pusher plan that reaches, as
    (plan, info), else None; without a promising guess nothing is tried and the relaxed search decides."""
    for _, plan in _constant_plans(scenario, checked.start, checked.goal, checked.steps, options, exact=True):
        if plan is not None and plan["reached"]:
            return plan, {key: plan[key] for key in ("kept", "reached", "goal_distance", "solves", "solve_time_s")}
    return None


def _constant_leg(planner: Scenario, route: Route, k: int, state, aim, steps: int, options: dict, leg: dict,
                  misses: list):
    """A leg's first tries (`_constant_plans`): the first that counts (`leg_counts`), else None; the plans
    that pass their checks but do not count are appended to `misses`."""
    for m, plan in _constant_plans(planner, state, aim, steps, options, exact=False, piece=route.pieces[k]):
        ok = plan is not None and leg_counts(planner, route, k, plan)
        if plan is not None and not ok and "check_failures" not in plan:
            misses.append(plan)
        leg["tries"].append({"goal": np.asarray(aim).tolist(), "segments": steps, "pusher": m,
                             "reached": bool(plan and plan["reached"]), "counts": bool(ok),
                             "goal_distance": None if plan is None else plan["goal_distance"]})
        if ok:
            leg.update(goal=np.asarray(aim).tolist(), segments=steps, counts=True)
            return plan
    return None


def leg_scenario(scenario: Scenario, overlap) -> Scenario:
    """The scenario an intermediate leg is planned with: its epsilon loosened to LEG_SLACK of the overlap's
    size (in goal-distance units, lambda_s per metre): the leg only has to end inside the overlap, and its
    search stops at the first plan that comes that close instead of hunting the waypoint to 1e-4."""
    slack = LEG_SLACK * inradius(overlap) * scenario.weights.lambda_s
    if slack <= scenario.problem.epsilon:
        return scenario
    return scenario.with_changes(problem=dataclasses.replace(scenario.problem, epsilon=slack))


def _spent(plan: dict) -> bool:
    """Did the budget run out while `plan` (a route's) was planned: its status or a leg's record says so."""
    return str(plan["status"]).startswith(BUDGET_STATUS) or _legs_spent((plan.get("route") or {}).get("legs", []))


def _legs_spent(legs: list) -> bool:
    """Was a leg of a route skipped or stopped because the budget was spent (BUDGET_SPENT)?"""
    return any(BUDGET_SPENT in (leg.get("skipped"), leg.get("stopped")) for leg in legs)


def _remaining(budget_s: float | None, began: float) -> float | None:
    """Seconds left of a budget started at `began` (clock.now), None without a budget."""
    return None if budget_s is None else max(0.0, budget_s - (now() - began))


def _budget(seconds: float | None) -> dict:
    """plan_nlp's budget option for what is left of the route's (none without a budget)."""
    return {} if seconds is None else {"budget_s": seconds}


def _rank(plan: dict) -> tuple:
    return (not plan["reached"], "check_failures" in plan, plan["goal_distance"])


def _join(scenario, start, goal, route, legs, plans, solver, elapsed_s, backtracks=()) -> tuple[dict, dict]:
    """One plan from the legs' pushes (`chain.join_plans`: rolled out from the start and checked as a whole)."""
    record = {"pieces": list(route.pieces), "waypoints": route.waypoints.tolist(), "length_m": route.length_m,
              "legs": legs, "backtracks": list(backtracks)}
    if not plans:   # not one leg could be planned: no pushes
        plan = make_plan(scenario, start, goal, method="nlp", solver=solver, status="no leg",
                         solve_time_s=0.0, pushers=[], twists=np.zeros((0, 3)), durations=[],
                         extra={"route": record})
        return plan, {"route": record, "reached": False, "goal_distance": plan["goal_distance"]}
    spent = _legs_spent(legs)
    plan = join_plans(scenario, start, goal, plans, {"route": record, "route_time_s": float(elapsed_s)},
                      label="route: ", spent=spent)
    info = {"route": record, "reached": plan["reached"], "goal_distance": plan["goal_distance"],
            "solve_time_s": plan["solve_time_s"], "kept": plan["kept"]}
    return plan, info

