"""Reading a plan file ("drake_prepush.plan/1", issue 3) into what the executor needs, with checks.

The executor needs only the scenario, start, goal and the segments; everything else in the file is
the planner's report. Errors name the file, the field, the value and what was expected.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_prepush.errors import InputError, ScenarioError
from drake_prepush.files import quote
from drake_prepush.scenario import Scenario, check_pose, load_scenario, scenario_from_dict

SCHEMA = "drake_prepush.plan/1"


@dataclass(frozen=True)
class PlanSegment:
    pusher: int                  # index into scenario.pushers
    twist: np.ndarray            # (3,) state rate (m/s, m/s, rad/s), CCW
    duration_s: float
    start_state: np.ndarray      # (3,) (x m, z m, theta rad), pad centre in O
    end_state: np.ndarray        # (3,)


@dataclass(frozen=True)
class ExecutablePlan:
    source: str
    scenario: Scenario           # the plan's own (embedded) scenario
    scenario_dict: dict
    start: np.ndarray            # (3,)
    goal: np.ndarray             # (3,)
    segments: tuple              # of PlanSegment
    planned_goal_distance: float | None
    method: str


def _vector(source, name, value, length):
    ok = isinstance(value, (list, tuple)) and len(value) == length and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise InputError(f"{source}: field '{name}' = {quote(value)}: expected a list of {length} finite numbers")
    return np.array(value, dtype=float)


def parse_plan(data: dict, source: str = "<plan>") -> ExecutablePlan:
    """Validates a plan mapping; raises InputError naming the offending field."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a JSON object, got {type(data).__name__}")
    schema = data.get("schema")
    if schema != SCHEMA:
        raise InputError(f"{source}: field 'schema' = {schema!r}: expected {SCHEMA!r}")
    if "scenario" not in data:
        raise InputError(f"{source}: field 'scenario' is missing")
    try:
        scenario = scenario_from_dict(data["scenario"], f"{source} (scenario)")
    except ScenarioError as error:
        raise InputError(str(error)) from None
    start = _vector(source, "start", data.get("start"), 3)
    goal = _vector(source, "goal", data.get("goal"), 3)
    theta_limit = scenario.problem.theta_limit_rad
    try:
        check_pose(scenario.pad_region, start, theta_limit, f"{source}: field 'start'")
        check_pose(scenario.pad_region, goal, theta_limit, f"{source}: field 'goal'")
    except ScenarioError as error:
        raise InputError(str(error)) from None
    raw_segments = data.get("segments")
    if not isinstance(raw_segments, list):
        raise InputError(f"{source}: field 'segments' = {quote(raw_segments)}: expected a list")
    segments = []
    count = len(scenario.pushers)
    for i, raw in enumerate(raw_segments):
        name = f"segments[{i}]"
        if not isinstance(raw, dict):
            raise InputError(f"{source}: field '{name}' = {quote(raw)}: expected an object")
        pusher = raw.get("pusher")
        if isinstance(pusher, str):
            names = [p.name for p in scenario.pushers]
            if pusher not in names:
                raise InputError(f"{source}: field '{name}.pusher' = {quote(pusher)}: expected one of {names}")
            pusher = names.index(pusher)
        if isinstance(pusher, bool) or not isinstance(pusher, int) or not 0 <= pusher < count:
            raise InputError(f"{source}: field '{name}.pusher' = {quote(pusher)}: expected an index in [0, {count - 1}]")
        duration = raw.get("duration_s")
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not duration > 0:
            raise InputError(f"{source}: field '{name}.duration_s' = {quote(duration)}: expected a positive number (s)")
        segments.append(PlanSegment(
            pusher=pusher, twist=_vector(source, f"{name}.twist", raw.get("twist"), 3),
            duration_s=float(duration),
            start_state=_vector(source, f"{name}.start_state", raw.get("start_state"), 3),
            end_state=_vector(source, f"{name}.end_state", raw.get("end_state"), 3)))
    goal_distance = data.get("goal_distance")
    return ExecutablePlan(
        source=source, scenario=scenario, scenario_dict=data["scenario"], start=start, goal=goal,
        segments=tuple(segments),
        planned_goal_distance=float(goal_distance) if isinstance(goal_distance, (int, float)) else None,
        method=str(data.get("method", "?")))


def load_plan(path: str | Path) -> ExecutablePlan:
    """Reads a plan file with the shared loader (drake_prepush.plan) and types it for execution."""
    from drake_prepush.plan import load_plan as load_plan_dict   # plan layer, below systems

    return parse_plan(load_plan_dict(path), str(path))


def _differences(expected, actual, path=""):
    """Yields (field path, expected, actual) where two JSON-like values differ (numbers to 1e-9)."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        for key in expected:
            if key in ("description",):
                continue
            sub = f"{path}.{key}" if path else key
            if key not in actual:
                yield sub, expected[key], "<missing>"
            else:
                yield from _differences(expected[key], actual[key], sub)
        return
    if isinstance(expected, (list, tuple)) and isinstance(actual, (list, tuple)):
        if len(expected) != len(actual):
            yield path, expected, actual
            return
        for i, (a, b) in enumerate(zip(expected, actual)):
            yield from _differences(a, b, f"{path}[{i}]")
        return
    if isinstance(expected, (int, float)) and isinstance(actual, (int, float)) \
            and not isinstance(expected, bool) and not isinstance(actual, bool):
        if not math.isclose(expected, actual, rel_tol=1e-9, abs_tol=1e-12):
            yield path, expected, actual
        return
    if expected != actual:
        yield path, expected, actual


def check_plan_matches(plan: ExecutablePlan, station_scenario: Scenario) -> None:
    """Raises InputError if the plan was made for another scenario than the station's.

    The comparison is field by field on the resolved scenario (name, object, grasp, pushers,
    gravity); the default problem and the weights may differ, as a plan has its own start and goal.
    """
    expected = station_scenario.to_dict()
    actual = plan.scenario.to_dict()
    for key in ("problem", "weights", "description"):
        expected.pop(key, None)
        actual.pop(key, None)
    for field_path, want, got in _differences(expected, actual):
        raise InputError(
            f"{plan.source}: plan is for another scenario than the station's: field 'scenario.{field_path}' "
            f"= {json.dumps(got)}, but the station's scenario '{station_scenario.name}' has {json.dumps(want)}")


def station_scenario_for(plan: ExecutablePlan, name_or_path: str | None) -> Scenario:
    """The scenario the station is built from: the given one, else the bundled one of the plan's
    name, else (a scenario that is not bundled) the plan's own."""
    if name_or_path is not None:
        try:
            return load_scenario(name_or_path)
        except ScenarioError as error:
            raise InputError(str(error)) from None
    try:
        return load_scenario(plan.scenario.name)
    except ScenarioError:
        return plan.scenario


def segments_leaving_region(plan: ExecutablePlan, samples: int = 64) -> list[int]:
    """Indices of segments whose straight (x, z) path leaves the pad region between its states.

    A segment's state path is linear in time, so on a non-convex object (T, L) it can cut across
    the notch even when both of its states are on the object; the pads then leave the object.
    """
    region = plan.scenario.pad_region
    leaving = []
    for index, segment in enumerate(plan.segments):
        t = np.linspace(0.0, 1.0, samples)[:, None]
        points = (1 - t) * segment.start_state[None, :2] + t * segment.end_state[None, :2]
        if not np.all(region.contains(points, tol=1e-9)):
            leaving.append(index)
    return leaving
