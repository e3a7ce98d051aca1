"""Plan files: the one loader and validator, the atomic writer, and the executor's typed view.

Every reader of a plan file (`prepush check`, `prepush simulate`, the experiments) goes through
`validate_plan`, whose rules are those `make_plan` writes by: the schema string, the embedded scenario
(it must parse), start and goal on the object, integer pusher indices of that scenario, durations
> 0 s, N + 1 states for N segments. Every error is a PlanError naming the file, the field, the
value and what was expected.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_prepush.errors import PrepushError, ScenarioError
from drake_prepush.files import quote, read_json, write_atomic
from drake_prepush.plan.model import SCHEMA, PlanError
from drake_prepush.scenario import MAX_COORDINATE, Scenario, check_pose, load_scenario, scenario_from_dict

# The most segments a plan file may hold: planners write at most scenario.MAX_STEPS (NLP, MINLP)
# or one per RRT tree level; check_plan takes ~5 ms a segment.
MAX_SEGMENTS = 1000
MAX_DURATION_S = 1e6   # s, one segment


def write_plan(plan: dict, path) -> Path:
    """Writes the plan as JSON atomically (`files.write_atomic`: a temporary file in the same folder, then a
    rename, with the user's normal permissions; a failed rename leaves the plan somewhere safe and says where)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, json.dumps(plan, indent=1, allow_nan=False) + "\n", "plan file")


def is_number(value) -> bool:
    """A finite int or float that is not a bool (JSON true/false)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _short(value) -> str:
    return quote(value, 80)


def _vector(where: str, name: str, value, length: int) -> list:
    if not (isinstance(value, list) and len(value) == length and all(is_number(v) for v in value)):
        raise PlanError(f"{where}: field '{name}' = {_short(value)}: expected a list of {length} finite numbers")
    if any(abs(v) > MAX_COORDINATE for v in value):     # states and twists: far from float overflow
        raise PlanError(f"{where}: field '{name}' = {_short(value)}: expected numbers within +/-{MAX_COORDINATE:g}")
    return value


def _scenario(plan: dict, where: str) -> Scenario:
    if not isinstance(plan.get("scenario"), dict):
        raise PlanError(f"{where}: field 'scenario' = {_short(plan.get('scenario'))}: expected a JSON object")
    try:
        return scenario_from_dict(plan["scenario"], source=f"{where}: field 'scenario'")
    except ScenarioError as error:
        raise PlanError(f"{where}: the stored scenario is invalid: {error}") from None


def _validate_header(plan: dict, where: str, scenario: Scenario) -> None:
    if not isinstance(plan.get("weights"), dict):
        raise PlanError(f"{where}: field 'weights' = {_short(plan.get('weights'))}: expected a JSON object")
    limit = scenario.problem.theta_limit_rad
    for key in ("start", "goal"):
        _vector(where, key, plan.get(key), 3)
        try:
            check_pose(scenario.pad_region, plan[key], limit, f"{where}: field '{key}'")
        except ScenarioError as error:
            raise PlanError(str(error)) from None
    for key in ("epsilon", "solve_time_s", "goal_distance"):
        if not is_number(plan.get(key)):
            raise PlanError(f"{where}: field '{key}' = {_short(plan.get(key))}: expected a finite number")
    for key in ("method", "solver", "status"):
        if not isinstance(plan.get(key), str):
            raise PlanError(f"{where}: field '{key}' = {_short(plan.get(key))}: expected a string")
    if not isinstance(plan.get("reached"), bool):
        raise PlanError(f"{where}: field 'reached' = {_short(plan.get('reached'))}: expected true or false")


def _validate_segments(segments, where: str, pusher_count: int) -> None:
    if not isinstance(segments, list):
        raise PlanError(f"{where}: field 'segments' = {_short(segments)}: expected a list")
    if len(segments) > MAX_SEGMENTS:
        raise PlanError(f"{where}: field 'segments' holds {len(segments)} segments: expected at most "
                        f"{MAX_SEGMENTS} (checking takes ~5 ms a segment)")
    for n, segment in enumerate(segments):
        name = f"segments[{n}]"
        if not isinstance(segment, dict):
            raise PlanError(f"{where}: field '{name}' = {_short(segment)}: expected a JSON object")
        pusher = segment.get("pusher")
        if isinstance(pusher, bool) or not isinstance(pusher, int) or not 0 <= pusher < pusher_count:
            raise PlanError(f"{where}: field '{name}.pusher' = {_short(pusher)}: expected an integer index "
                            f"in 0..{pusher_count - 1}")
        if not isinstance(segment.get("pusher_name", ""), str):
            raise PlanError(f"{where}: field '{name}.pusher_name' = {_short(segment['pusher_name'])}: "
                            "expected a string")
        for key in ("twist", "start_state", "end_state"):
            _vector(where, f"{name}.{key}", segment.get(key), 3)
        if not is_number(segment.get("duration_s")) or not 0 < segment["duration_s"] <= MAX_DURATION_S:
            raise PlanError(f"{where}: field '{name}.duration_s' = {_short(segment.get('duration_s'))}: "
                            f"expected a positive number of seconds, at most {MAX_DURATION_S:g}")


def validate_plan(plan: Any, where: str = "<plan>") -> Scenario:
    """Raises PlanError naming the first missing or malformed field; returns the embedded scenario."""
    if not isinstance(plan, dict):
        raise PlanError(f"{where}: expected a JSON object at the top level, got {type(plan).__name__}")
    schema = plan.get("schema")
    if schema != SCHEMA:
        raise PlanError(f"{where}: field 'schema' = {_short(schema)}: expected {SCHEMA!r}")
    scenario = _scenario(plan, where)
    _validate_header(plan, where, scenario)
    segments = plan.get("segments")
    _validate_segments(segments, where, len(scenario.pushers))
    states = plan.get("states")
    if not isinstance(states, list) or len(states) != len(segments) + 1:
        raise PlanError(f"{where}: field 'states' = {_short(states)}: expected a list of "
                        f"{len(segments) + 1} states (one more than the {len(segments)} segments)")
    for n, state in enumerate(states):
        _vector(where, f"states[{n}]", state, 3)
    probabilities = plan.get("probabilities")
    if probabilities is not None:
        if not (isinstance(probabilities, list) and len(probabilities) == len(segments) and all(
                isinstance(row, list) and all(is_number(v) for v in row) for row in probabilities)):
            raise PlanError(f"{where}: field 'probabilities' = {_short(probabilities)}: expected "
                            f"{len(segments)} rows of pusher probabilities")
    return scenario


def load_plan(path) -> dict:
    """Reads and validates a plan file; PlanError names the file and the offending field."""
    try:
        plan = read_json(path, "plan file")   # the one input boundary (size, UTF-8, depth, numbers)
    except PrepushError as error:
        raise PlanError(str(error)) from None
    validate_plan(plan, str(path))
    return plan


@dataclass(frozen=True)
class PlanSegment:
    pusher: int                  # index into scenario.pushers
    twist: np.ndarray            # (3,) state rate (m/s, m/s, rad/s), CCW
    duration_s: float            # > 0
    start_state: np.ndarray      # (3,) (x m, z m, theta rad), pad centre in O
    end_state: np.ndarray        # (3,)


@dataclass(frozen=True)
class ExecutablePlan:
    """What the executor needs of a validated plan, typed; the rest of the file is the planner's report."""

    source: str
    scenario: Scenario           # the plan's own (embedded) scenario
    scenario_dict: dict
    start: np.ndarray            # (3,)
    goal: np.ndarray             # (3,)
    segments: tuple              # of PlanSegment
    states: np.ndarray           # (N + 1, 3) the stored rollout
    planned_goal_distance: float
    method: str


def executable_plan(plan: Any, source: str = "<plan>") -> ExecutablePlan:
    """Validates a plan dict (`validate_plan`) and returns the executor's view of it."""
    scenario = validate_plan(plan, source)
    segments = tuple(PlanSegment(
        pusher=raw["pusher"], twist=np.array(raw["twist"], dtype=float), duration_s=float(raw["duration_s"]),
        start_state=np.array(raw["start_state"], dtype=float), end_state=np.array(raw["end_state"], dtype=float))
        for raw in plan["segments"])
    return ExecutablePlan(
        source=source, scenario=scenario, scenario_dict=plan["scenario"], start=np.array(plan["start"], float),
        goal=np.array(plan["goal"], float), segments=segments, states=np.array(plan["states"], float),
        planned_goal_distance=float(plan["goal_distance"]), method=plan["method"])


def load_executable(path) -> ExecutablePlan:
    """Reads a plan file (`load_plan`) into the executor's view."""
    return executable_plan(load_plan(path), str(path))


def _differences(expected, actual, path="", missing_ok=False):
    """Yields (field path, expected, actual) where two JSON-like values differ (numbers to 1e-9 relative):
    keys of `expected` that `actual` lacks (unless `missing_ok`: then they take their defaults), keys of
    `actual` that `expected` lacks, and different values. `description` (text only) is not compared."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        for key in list(expected) + [key for key in actual if key not in expected]:
            sub = f"{path}.{key}" if path else key
            if key == "description" or (key not in actual and missing_ok):
                continue
            if key not in actual or key not in expected:
                yield sub, expected.get(key, "<missing>"), actual.get(key, "<missing>")
            else:
                yield from _differences(expected[key], actual[key], sub, missing_ok)
        return
    if isinstance(expected, (list, tuple)) and isinstance(actual, (list, tuple)):
        if len(expected) != len(actual):
            yield path, expected, actual
            return
        for i, (a, b) in enumerate(zip(expected, actual)):
            yield from _differences(a, b, f"{path}[{i}]", missing_ok)
        return
    if is_number(expected) and is_number(actual):
        if not math.isclose(expected, actual, rel_tol=1e-9, abs_tol=1e-12):
            yield path, expected, actual
        return
    if type(expected) is not type(actual) or expected != actual:
        yield path, expected, actual


@dataclass(frozen=True)
class TrustedScenario:
    """The scenario `prepush check` judges a plan by, and where it came from."""

    scenario: Scenario          # the bundled file's scenario, or (not bundled) the plan's own copy
    bundled: bool               # the plan names a bundled scenario: its file decides, not the plan's copy
    difference: str | None      # the first field where the plan's copy differs from the bundled file


def trusted_scenario(plan: dict, embedded: Scenario) -> TrustedScenario:
    """For a plan naming a bundled scenario, the bundled file (and the first field where the plan's copy,
    as stored and as resolved, differs from it); else the plan's own copy, validated as strictly as a
    scenario file (`scenario_from_dict`, which made `embedded`)."""
    from drake_prepush.scenario import bundled_scenarios

    if embedded.name not in bundled_scenarios():
        return TrustedScenario(embedded, False, None)
    bundled = load_scenario(embedded.name)
    expected = bundled.to_dict()
    found = itertools.chain(_differences(expected, embedded.to_dict()),
                            _differences(expected, plan["scenario"], missing_ok=True))
    for field_path, want, got in found:
        return TrustedScenario(bundled, True, (
            f"field 'scenario.{field_path}' = {quote(got, 80)} differs from the bundled scenario "
            f"{quote(embedded.name)}, which has {quote(want, 80)}: a plan naming a bundled scenario is checked "
            f"against the bundled file (a changed scenario needs a name of its own)"))
    return TrustedScenario(bundled, True, None)


def check_plan_matches(plan: ExecutablePlan, station_scenario: Scenario) -> None:
    """Raises PlanError if the plan was made for another scenario than the station's.

    The comparison is field by field on the resolved scenario (name, object, grasp, pushers,
    gravity); the default problem and the weights may differ, as a plan has its own start and goal.
    """
    expected = station_scenario.to_dict()
    actual = plan.scenario.to_dict()
    for key in ("problem", "weights", "description"):
        expected.pop(key, None)
        actual.pop(key, None)
    for field_path, want, got in _differences(expected, actual):
        raise PlanError(
            f"{plan.source}: plan is for another scenario than the station's: field 'scenario.{field_path}' "
            f"= {json.dumps(got)}, but the station's scenario '{station_scenario.name}' has {json.dumps(want)}")


def station_scenario_for(plan: ExecutablePlan, name_or_path: str | None) -> Scenario:
    """The scenario the station is built from: the given one (a ScenarioError if it does not load),
    else the bundled one of the plan's name, else (a scenario that is not bundled) the plan's own."""
    if name_or_path is not None:
        return load_scenario(name_or_path)
    try:
        return load_scenario(plan.scenario.name)
    except ScenarioError:
        return plan.scenario
