"""The planning problem, checked once: the one place start, goal and step count are validated.

Every planner's entry point (`nlp.plan_nlp`, `minlp.plan_minlp`, `rrt.plan_rrt`) and the command line
(through `planners`) call `problem`; nothing below re-checks them. `unreachable` says when no planner
can join a valid start and goal at all (`planners.plan` then plans nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from drake_prepush import mechanics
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


def in_holding_strip(scenario: Scenario, shape, shrink: float = 1.0):
    """A shapely `shape` cut to where the grasp holds the object against gravity: the strip |x - c_x| <
    shrink times grasp_holding_half_width (the whole shape without gravity)."""
    half = mechanics.grasp_holding_half_width(scenario)
    if not np.isfinite(half) or shape.is_empty:
        return shape
    cx, (_, z0, _, z1) = float(scenario.object.center_of_mass[0]), shape.bounds
    return shape.intersection(shapely.box(cx - shrink * half, z0 - 1.0, cx + shrink * half, z1 + 1.0))


def holding_parts(scenario: Scenario) -> list:
    """The connected parts (shapely polygons) of the pad region where the grasp holds (`in_holding_strip`)."""
    region = in_holding_strip(scenario, scenario.pad_region.shape)   # a MultiPolygon of a split region's parts
    return [part for part in getattr(region, "geoms", [region]) if part.geom_type == "Polygon" and part.area > 0]


def unreachable(checked: Problem) -> str | None:
    """Why no plan can join the problem's start and goal, or None when nothing rules it out.

    Every state of a plan lies in the pad region with the grasp holding (the planners' constraints and
    `prepush check` require both) and a push moves the pad continuously, so the start and the goal must
    lie in one connected part of the region where the grasp holds (`holding_parts`). Where the region
    leaves the strip and comes back (a spiral, a hook), a pair on both sides is unreachable, and so is one
    across the parts of a region that a neck of the object splits (`geometry.Region.others`)."""
    region = checked.scenario.pad_region
    if region.others:
        shapes = list(region.shape.geoms)   # the parts, in Region.parts' order
        if _part_of(shapes, checked.start) != _part_of(shapes, checked.goal):
            return (f"the start and the goal lie in different parts of the pad region ({len(shapes)} parts: a "
                    f"neck of the object is narrower than the pad's diameter, {2 * region.margin_m:g} m), and "
                    f"the pad cannot pass from one to another")
    parts = holding_parts(checked.scenario)
    if len(parts) < 2 or _part_of(parts, checked.start) == _part_of(parts, checked.goal):
        return None
    half = mechanics.grasp_holding_half_width(checked.scenario)
    cx = float(checked.scenario.object.center_of_mass[0])
    return (f"the start and the goal lie in different parts of the pad region where the grasp holds the "
            f"object against gravity (x in ({cx - half:.4g}, {cx + half:.4g}) m, {len(parts)} parts): every "
            f"path between them passes where the object would slip out of the grasp")


def _part_of(parts: list, pose) -> int:
    """Index of the part (shapely polygons) nearest the pose's pad centre (the one holding it)."""
    point = shapely.Point(np.asarray(pose, dtype=float)[:2])
    return int(np.argmin([part.distance(point) for part in parts]))
