"""What a plan achieved, in words: the verdict first, the solver's own status as detail.

A relaxed NLP solve often stops at its iteration limit and still yields a rounded plan that
reaches the goal; printing "status kIterationLimit" first reads as a failure, so the verdict
(reached or not, against epsilon) leads and the statuses follow as detail.
"""

from __future__ import annotations

from drake_prepush.files import clip
from drake_prepush.plan.build import BUDGET_STATUS

NAME_CHARS = 60       # longest method, solver, status or pusher name printed (a plan file is user input)
LINE_CHARS = 2000     # longest pusher sequence printed (60 segments of the longest bundled name fit)


def goal_line(plan: dict, distance: float | None = None, failures: int | None = None,
              epsilon: float | None = None) -> str:
    """'reached the goal (d = ... <= epsilon ...)' or 'did not reach the goal (...)'.

    distance: the goal distance to quote (default: the plan's stored one); failures: how many
    checks fail (default: the plan's stored check failures); epsilon: the threshold (default: the
    plan's; `prepush check` passes its trusted scenario's).
    """
    d = plan["goal_distance"] if distance is None else distance
    eps = plan["epsilon"] if epsilon is None else epsilon
    failing = len(plan.get("check_failures") or []) if failures is None else failures
    if not plan["segments"] and plan.get("unreachable"):
        return (f"did not reach the goal: unreachable, so nothing was planned: {clip(plan['unreachable'], LINE_CHARS)} "
                f"(d = {d:.1e} from the start)")
    if not plan["segments"]:
        return f"did not reach the goal: no plan (no pusher sequence was found; d = {d:.1e} from the start)"
    if d <= eps and not failing:
        return f"reached the goal (d = {d:.1e} <= epsilon {eps:.0e})"
    if d <= eps:
        return (f"did not reach the goal: d = {d:.1e} <= epsilon {eps:.0e}, but {failing} check(s) "
                f"of the plan fail")
    return f"did not reach the goal (d = {d:.1e} > epsilon {eps:.0e})"


def solver_line(plan: dict) -> str:
    """The solver's statuses, as reported by the solver, and the solve time."""
    def text(key, default="?"):
        return clip(plan.get(key, default), NAME_CHARS)

    if plan.get("polish_status"):
        # A plan cut short by its budget says so in its status; the relaxed solve's own is then kept apart.
        spent = str(plan.get("status", "")).startswith(BUDGET_STATUS) and plan.get("relaxed_status")
        detail = (f"{text('status')}; " if spent else "") + (
            f"relaxed solve {text('relaxed_status' if spent else 'status')}, polish {text('polish_status')}, "
            f"executed: {text('kept')}")
    else:
        detail = f"status {text('status')}"
    return (f"solver: method {text('method')} ({text('solver')}), {detail}; solve time {plan['solve_time_s']:.3f} s "
            f"(the kept plan's own solves)")


def pushers_line(plan: dict) -> str:
    names = [clip(s.get("pusher_name") or s["pusher"], NAME_CHARS) for s in plan["segments"]]
    return f"pushers ({len(names)} segments): {clip(' -> '.join(names), LINE_CHARS) if names else '(none)'}"


def route_line(plan: dict) -> str | None:
    """How a plan planned by route went through the cover (nlp without --steps), or None."""
    route = plan.get("route")
    if not route:
        return None
    joined = [leg for leg in route["legs"] if leg.get("joined")]
    sizes = " + ".join(str(leg["segments"]) for leg in joined) or "no"
    tries = sum(len(leg.get("tries", [])) for leg in route["legs"])
    return (f"route: cover pieces {' -> '.join(str(p) for p in route['pieces'])}, {len(route['waypoints'])} "
            f"waypoint(s); {len(joined)} leg(s) of {sizes} segments ({tries} leg plan(s); --steps N forces one plan)")


def chain_line(plan: dict) -> str | None:
    """How a direct plan that missed went on by short plans from its end (nlp without --steps), or None."""
    record = plan.get("chain")
    if not record:
        return None
    return (f"chained: the direct plan of {record['from_segments']} segments missed (d = "
            f"{record['from_goal_distance']:.1e}); {len(record['links'])} plan(s) of {record['segments']} segments "
            f"from its end, {record['kept_links']} kept; stopped: {record['stopped']}")


def miss_line(plan: dict) -> str | None:
    """For a plan that misses the goal: what was tried and what may help, or None when it reaches."""
    if plan["reached"] or not plan["segments"]:
        return None
    parts = []
    route = plan.get("route") or plan.get("route_tried") or {}
    tries = [t for leg in route.get("legs", []) for t in leg.get("tries", [])]
    tried = {t["segments"] for t in tries if "segments" in t and "chain" not in t}
    if tried:
        parts.append(f"legs were planned with {', '.join(str(n) for n in sorted(tried))} segments"
                     + (", a miss went on by plans from its end" if any("chain" in t for t in tries) else ""))
    spent = str(plan.get("status", "")).startswith(BUDGET_STATUS) or any(
        "budget" in str(leg.get("skipped", "")) + str(leg.get("stopped", "")) for leg in route.get("legs", []))
    if spent:
        parts.append("the time budget ran out (a larger --budget may reach it)")
    pushers = (plan.get("scenario") or {}).get("pushers", [])
    point = _point_pushers(pushers, range(len(pushers)))
    if point and len(point) == len(pushers):
        parts.append("every pusher touches this object at a single point (flat motion cones), so some goals "
                     "cannot be reached at all")
    elif point:
        parts.append(f"{', '.join(point)} touch{'es' if len(point) == 1 else ''} this object at a single point")
    if plan.get("method") == "nlp":
        parts.append("--method rrt is an independent planner to try")
    return "not reached: " + "; ".join(parts) if parts else None


def _point_pushers(pushers: list, indices) -> list[str]:
    """The names of the pushers (a plan file's records) at `indices` whose contact is a single point (its two
    ends equal: `scenario.Pusher.touches_at_a_point`)."""
    return [clip(p.get("name", "?"), NAME_CHARS) for index, p in enumerate(pushers)
            if index in indices and len(p.get("contacts", [])) == 2 and p["contacts"][0] == p["contacts"][1]]


def point_line(plan: dict) -> str | None:
    """For a plan that reaches the goal with pushes on faces that touch the object at a single point: that
    executing those pushes is fragile (the object can turn about the point), or None."""
    if not plan["reached"]:
        return None   # miss_line names the point contacts
    used = {segment.get("pusher") for segment in plan["segments"] if any(segment.get("twist") or [])}
    point = _point_pushers((plan.get("scenario") or {}).get("pushers", []), used)
    if not point:
        return None
    return (f"note: {', '.join(point)} touch{'es' if len(point) == 1 else ''} this object at a single point: "
            "executed, the pushes there are fragile (the object can turn about its contact; prepush simulate "
            "reports it)")


def plan_lines(plan: dict) -> list[str]:
    """The verdict, the pusher sequence, the route (if any), the solver detail of a freshly made plan and,
    when it misses the goal, what was tried (`miss_line`), or when it reaches with pushes on single points,
    a note (`point_line`)."""
    route, chained, miss, point = route_line(plan), chain_line(plan), miss_line(plan), point_line(plan)
    return ([goal_line(plan), pushers_line(plan)] + [line for line in (route, chained) if line]
            + [solver_line(plan)] + [line for line in (miss, point) if line])
