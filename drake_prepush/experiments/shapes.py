"""Held-out shapes (issue 17): the default planner on seeded random polygons that no bundled file holds.

`random_shapes(seed)` draws, per family, one polygon of about the bundled objects' size (0.1 m across):
a star (4 to 6 points, inner radius 0.55-0.7 of the outer), a lobed blob (40 vertices, three lobes of
+-25 % of the radius and 10 % noise), a regular 200-gon (a circle), an orthogonal comb (an E with 2 or
3 teeth of random depth, given clockwise), a triangle, a convex polygon (5 to 8 vertices), a random
star-shaped polygon (8 to 13 vertices), a bar tilted by up to 0.3 rad (every pusher touches one of
its corners: point contacts, as on the circle and the triangle) and a bean (an ellipse with a dent, 160 to
320 vertices: a finely sampled concave outline, as a CAD export gives) and a plate with one or two sharp V
notches (30-75 degrees open). Each gets the U's grasp, pushers, weights and problem settings
(`scenario_from_dict`: it is validated as a file would be). `run_shapes` plans
`pairs` seeded start/goal pairs drawn over each pad region where the grasp holds
(`common.holding_starts`) with `planners.plan("nlp", ...)` (the default: route when the goal lies
pieces away) within `budget_s` CPU seconds each, then re-verifies every plan independently
(`plan.check_plan`, from the plan's own copy of the scenario, as `prepush check` does) and records its
CPU seconds; with `methods`, RRT-MC and the MINLP plan the same pairs with the same budget. A missed pair
can be handed to `witness` (RRT-MC and a long horizon): a miss that another planner reaches is the default
planner's failure, one that none reaches may be unreachable. The protocol of scripts/bench_shapes.py.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import shapely
import shapely.ops

from drake_prepush import planners
from drake_prepush.clock import cpu_budgets
from drake_prepush.errors import InputError, PrepushError
from drake_prepush.files import quote
from drake_prepush.experiments.common import holding_starts, task_seed
from drake_prepush.plan import check_plan
from drake_prepush.polygons import inset_parts
from drake_prepush.scenario import load_scenario, scenario_from_dict

FAMILIES = ("star", "blob", "circle", "comb", "triangle", "convex", "polygon", "bar", "bean", "notch")


def _star(rng) -> np.ndarray:
    k = int(rng.integers(4, 7))
    angles = np.linspace(0, 2 * np.pi, 2 * k, endpoint=False) + rng.uniform(-0.1, 0.1, 2 * k)
    radii = np.where(np.arange(2 * k) % 2 == 0, 0.065, 0.065 * rng.uniform(0.55, 0.7)) * rng.uniform(0.95, 1.05, 2 * k)
    return np.c_[radii * np.cos(angles), radii * np.sin(angles)]


def _blob(rng) -> np.ndarray:
    angles = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    radii = 0.05 * (1 + 0.25 * np.sin(3 * angles + rng.uniform(0, 2 * np.pi)) + 0.1 * rng.uniform(-1, 1, 40))
    return np.c_[radii * np.cos(angles), radii * np.sin(angles)]


def _circle(rng) -> np.ndarray:
    angles = np.linspace(0, 2 * np.pi, 200, endpoint=False) + rng.uniform(0, 2 * np.pi)
    return 0.05 * np.c_[np.cos(angles), np.sin(angles)]


def _comb(rng) -> np.ndarray:
    """A spine on the left and teeth to the right, clockwise (the loader reverses it)."""
    teeth = int(rng.integers(2, 4))
    notch = 0.006
    tooth = (0.1 - (teeth - 1) * notch) / teeth
    spine = rng.uniform(0.03, 0.05)
    ccw, z = [[-0.05, -0.05], [0.05, -0.05]], -0.05
    for t in range(teeth - 1):
        z += tooth
        ccw += [[0.05, z], [-0.05 + spine, z], [-0.05 + spine, z + notch], [0.05, z + notch]]
        z += notch
    ccw += [[0.05, 0.05], [-0.05, 0.05]]
    return np.array(ccw)[::-1]


def _triangle(rng) -> np.ndarray:
    """A triangle with every angle at least about 40 degrees: each corner touches a pusher at a point."""
    angles = np.arange(3) * 2 * np.pi / 3 + rng.uniform(-0.35, 0.35, 3) + rng.uniform(0, 2 * np.pi)
    return 0.06 * np.c_[np.cos(angles), np.sin(angles)]


def _convex(rng) -> np.ndarray:
    """5 to 8 vertices on a circle of radius 0.055 m, at random angles at least 0.4 rad apart."""
    k = int(rng.integers(5, 9))
    gaps = 0.4 + rng.dirichlet(np.ones(k)) * (2 * np.pi - 0.4 * k)
    angles = np.cumsum(gaps) + rng.uniform(0, 2 * np.pi)
    return 0.055 * np.c_[np.cos(angles), np.sin(angles)]


def _polygon(rng) -> np.ndarray:
    """A random star-shaped simple polygon: 8 to 13 vertices at sorted random angles, radii 45-100 % of 0.06 m."""
    k = int(rng.integers(8, 14))
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    radii = 0.06 * rng.uniform(0.45, 1.0, k)
    return np.c_[radii * np.cos(angles), radii * np.sin(angles)]


def _bar(rng) -> np.ndarray:
    """A 0.11 m bar, 25-40 mm wide, tilted by up to 0.3 rad: every pusher touches one of its corners."""
    width, tilt = rng.uniform(0.025, 0.04), rng.uniform(-0.3, 0.3)
    corners = np.array([[-0.055, -width / 2], [0.055, -width / 2], [0.055, width / 2], [-0.055, width / 2]])
    c, s = np.cos(tilt), np.sin(tilt)
    return corners @ np.array([[c, s], [-s, c]])


def _bean(rng) -> np.ndarray:
    """A finely sampled concave outline, as a CAD export gives: an ellipse of 0.05-0.065 by 0.03-0.045 m
    semi-axes with a smooth dent of 15-30 % of its radius at a random angle, 160 to 320 vertices."""
    count = int(rng.integers(160, 321))
    a, b = rng.uniform(0.05, 0.065), rng.uniform(0.03, 0.045)
    dent, depth, width = rng.uniform(0, 2 * np.pi), rng.uniform(0.15, 0.3), rng.uniform(0.4, 0.7)
    angles = 2 * np.pi * np.arange(count) / count
    gap = np.angle(np.exp(1j * (angles - dent)))                 # -pi..pi from the dent
    radii = 1 - depth * np.exp(-(gap / width) ** 2)
    return np.c_[a * radii * np.cos(angles), b * radii * np.sin(angles)]


def _notch(rng) -> np.ndarray:
    """A 0.1 m wide plate, 0.06-0.08 m tall, with a V notch 15-25 mm deep and 30-75 degrees open cut up
    into its bottom edge and, on half the plates, another down from its top: sharp inner corners, whose
    exact mitre would cut off the pad region near their tips (`polygons.inset_polygon`)."""
    height = rng.uniform(0.06, 0.08)

    def notch(sign: float) -> list:
        """The notch's three vertices from left to right, into the edge at z = sign * height / 2."""
        x, depth, opening = rng.uniform(-0.025, 0.025), rng.uniform(0.015, 0.025), np.radians(rng.uniform(30, 75))
        half, edge = depth * np.tan(opening / 2), sign * height / 2
        return [[x - half, edge], [x, edge - sign * depth], [x + half, edge]]

    bottom, top = notch(-1.0), (notch(1.0)[::-1] if rng.uniform() < 0.5 else [])   # CCW: top runs right to left
    return np.array([[-0.05, -height / 2], *bottom, [0.05, -height / 2], [0.05, height / 2], *top,
                     [-0.05, height / 2]])


MAKERS = {"star": _star, "blob": _blob, "circle": _circle, "comb": _comb, "triangle": _triangle,
          "convex": _convex, "polygon": _polygon, "bar": _bar, "bean": _bean, "notch": _notch}


def random_shapes(seed: int, families=FAMILIES) -> dict:
    """{name: (V, 2) vertices}: one seeded polygon per family of `families`. Every family is drawn, in the
    order of FAMILIES, from one generator, so a shape does not depend on which families are asked for."""
    unknown = [f for f in families if f not in MAKERS]
    if unknown:
        raise InputError(f"families = {quote(list(families))}: expected names among {', '.join(FAMILIES)}")
    rng = np.random.default_rng(task_seed(seed, "shapes"))
    shapes = {f"{family}-{seed}": MAKERS[family](rng) for family in FAMILIES}
    return {f"{family}-{seed}": shapes[f"{family}-{seed}"] for family in families}


def shape_scenario(name: str, vertices):
    """The U's scenario with these vertices (pieces and centre of mass recomputed), validated."""
    data = load_scenario("u_shape").to_dict()
    data["name"], data["description"] = name, "held-out shape (drake_prepush.experiments.shapes)"
    data["object"]["vertices"] = np.asarray(vertices, float).tolist()
    for key in ("pieces", "center_of_mass"):
        data["object"].pop(key, None)
    data["pushers"] = [{key: p[key] for key in ("name", "normal", "friction")} for p in data["pushers"]]
    # The problem's own start and goal (unused by run_shapes, which draws pairs), which a file must give and
    # the loader checks: the point nearest the polygon's centroid of its inset by 1.5 pad radii (1.1 on a
    # shape too thin for that), mitred at reflex corners as the pad region is (`polygons.inset_parts`).
    shape = shapely.Polygon(np.asarray(vertices, float))
    inner = shape
    for factor in (1.5, 1.1):
        try:   # every part where a neck splits the inset
            parts = inset_parts(vertices, factor * data["grasp"]["pad_radius_m"])
            inner = shapely.MultiPolygon([shapely.Polygon(part) for part in parts])
            break
        except ValueError:   # the pad does not fit at this inset (PolygonError among them)
            continue
    point = shapely.ops.nearest_points(inner, shape.centroid)[0]
    data["problem"]["start"] = data["problem"]["goal"] = [point.x, point.y, 0.0]
    return scenario_from_dict(copy.deepcopy(data), name)


WITNESS_STEPS = 30   # the long horizon a missed pair is also planned at (`witness`)


def witness(scenario, start, goal, budget_s: float) -> dict:
    """Whether another planner reaches a pair the default planner missed: RRT-MC (`planners.plan("rrt")`,
    seed 0) and the NLP forced to WITNESS_STEPS segments, each within `budget_s` seconds. Returns
    {"reached": either did, "d": the closer one's goal distance, "by": which}. No witness is no proof that
    the pair is unreachable; a witness is proof that it is reachable."""
    found = {}
    for method, steps in (("rrt", None), ("nlp", WITNESS_STEPS)):
        plan, _ = planners.plan(method, planners.problem(scenario, start, goal, steps), budget_s=budget_s)
        found[f"{method} N={plan['num_steps']}" if steps else method] = plan
    by, best = min(found.items(), key=lambda item: (not item[1]["reached"], item[1]["goal_distance"]))
    return {"reached": bool(best["reached"]), "d": float(best["goal_distance"]), "by": by}


METHODS = ("nlp", "rrt", "minlp")   # planners.PLANNERS, each with its defaults and the same budget


def run_shapes(seeds, pairs: int, budget_s: float, progress=print, witness_s: float = 0.0,
               families=FAMILIES, methods=("nlp",)) -> list[dict]:
    """One row per (shape, pair, method) of the `families` and `methods` asked for: reached, the independent
    check's verdict, CPU s, segments, legs; with `witness_s` > 0, a pair the default planner ("nlp")
    missed gets its `witness` (RRT-MC and a long horizon, witness_s seconds each). Every budget counts CPU
    seconds (`clock.cpu_budgets`): on a loaded machine a plan gets as much work done."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InputError(f"methods = {quote(list(methods))}: expected names among {', '.join(METHODS)}")
    with cpu_budgets():
        return _run_shapes(seeds, pairs, budget_s, progress, witness_s, families, tuple(methods))


def _run_shapes(seeds, pairs: int, budget_s: float, progress, witness_s: float, families, methods) -> list[dict]:
    rows = []
    for seed in seeds:
        for name, vertices in random_shapes(seed, families).items():
            try:
                scenario = shape_scenario(name, vertices)
            except PrepushError as error:
                rows.append({"shape": name, "pair": -1, "error": str(error).splitlines()[0]})
                progress(f"{name}: does not load: {rows[-1]['error']}")
                continue
            poses = holding_starts(scenario, task_seed(seed, "shape pairs", name), 2 * pairs)
            for k in range(pairs):
                for method in methods:
                    plan = _planned(rows, scenario, name, k, pairs, poses[2 * k], poses[2 * k + 1], method,
                                    budget_s, progress, len(methods) > 1)
                    if method == "nlp" and witness_s > 0 and not plan["reached"] and "unreachable" not in plan:
                        rows[-1]["witness"] = found = witness(scenario, poses[2 * k], poses[2 * k + 1], witness_s)
                        progress(f"  witness: {'reached by ' + found['by'] if found['reached'] else 'none reached'}"
                                 f" (closest d = {found['d']:.1e}, {found['by']})")
    return rows


def _planned(rows, scenario, name, k, pairs, start, goal, method, budget_s, progress, say_method) -> dict:
    """Plans one pair with `method`, checks the plan independently and appends its row; returns the plan."""
    began = time.process_time()
    plan, _ = planners.plan(method, planners.problem(scenario, start, goal), budget_s=budget_s)
    cpu = time.process_time() - began
    verdict = check_plan(plan)
    rows.append({"shape": name, "pair": k, "method": method, "reached": bool(plan["reached"]),
                 "check_ok": verdict.ok, "cpu_s": cpu, "segments": plan["num_steps"],
                 "legs": len(plan.get("route", {}).get("legs", [])), "d": plan["goal_distance"],
                 "unreachable": "unreachable" in plan})
    verdict_word = "reached" if plan["reached"] else "UNREACHABLE" if "unreachable" in plan else "MISSED"
    progress(f"{name} pair {k + 1}/{pairs}{' ' + method if say_method else ''}: {verdict_word} "
             f"d = {plan['goal_distance']:.1e}, check {'passes' if verdict.ok else 'FAILS'}, "
             f"{plan['num_steps']} segments, CPU {cpu:.2f} s")
    return plan


def summary(rows: list[dict]) -> list[str]:
    """Per family (and per method, `family/method`, when rows of several methods are given): pairs reached
    (and of the others, how many are proved unreachable: `plan.problem.unreachable`), checks passed, median
    and worst CPU."""
    witnessed = any("witness" in r for r in rows)
    methods = [m for m in METHODS if any(r.get("method", "nlp") == m for r in rows if r["pair"] >= 0)]
    width = 14 if len(methods) > 1 else 8
    lines = [f"{'family':{width}} {'loaded':>6} {'reached':>8} {'check ok':>8} {'median CPU s':>12} {'worst CPU s':>11}"
             + (f" {'missed, another planner reached':>32}" if witnessed else "")]
    for family in (f for f in FAMILIES if any(r["shape"].startswith(f + "-") for r in rows)):
        mine = [r for r in rows if r["shape"].startswith(family + "-")]
        shapes = {r["shape"] for r in mine}
        loaded = len({r["shape"] for r in mine if r["pair"] >= 0})
        if not loaded:
            lines.append(f"{family:{width}} {loaded:>3}/{len(shapes):<2}")
            continue
        for method in methods:
            planned = [r for r in mine if r["pair"] >= 0 and r.get("method", "nlp") == method]
            label = f"{family}/{method}" if len(methods) > 1 else family
            lines.append(_summary_line(label, width, loaded, len(shapes), planned, witnessed and method == "nlp"))
    return lines


def _summary_line(label: str, width: int, loaded: int, shapes: int, planned: list, witnessed: bool) -> str:
    """One row of `summary`: `planned` are one family's rows of one method (`witnessed`: the default
    planner's, whose misses have witnesses)."""
    cpu = np.array([r["cpu_s"] for r in planned])
    missed = [r for r in planned if not r["reached"]]
    others = f" {sum(r['witness']['reached'] for r in missed if 'witness' in r):>28}/{len(missed):<3}" if witnessed else ""
    proved = sum(bool(r.get("unreachable")) for r in planned)
    return (f"{label:{width}} {loaded:>3}/{shapes:<2} {sum(r['reached'] for r in planned):>4}/{len(planned):<3} "
            f"{sum(r['check_ok'] for r in planned):>4}/{len(planned):<3} {np.median(cpu):>12.2f} {cpu.max():>11.2f}"
            + others + (f"  ({proved} of the misses unreachable)" if proved else ""))
