"""Plans: the rounded rollout every planner produces, as a JSON file, and its independent check.

A plan file (``"schema": "drake_prepush.plan/1"``) holds:

* ``scenario``: the full resolved scenario (``Scenario.to_dict()``), so the file
  can be checked with no other input;
* ``start``, ``goal``: (x m, z m, theta rad), the pad in the object frame;
* ``weights``, ``epsilon``: the goal metric d = lambda_s ||dxz|| + lambda_theta |dtheta|
  and the threshold a plan must reach;
* ``method`` (nlp, rrt, minlp), ``solver``, ``status`` (the solver's own status
  name), ``solve_time_s``;
* ``segments``: one ``{"pusher", "pusher_name", "twist", "duration_s",
  "start_state", "end_state"}`` per push. ``twist`` is a state rate
  (x_dot m/s, z_dot m/s, theta_dot rad/s): the pad centre's velocity relative
  to the object in frame O and the relative angular rate, counter-clockwise
  (mechanics.md 1.5). ``end_state = start_state + duration_s * twist`` (Eq. 6d);
* ``states``: the N+1 states of that rollout, ``states[0] == start``;
* ``goal_distance``: d(states[N], goal) of the rollout (never a relaxed objective);
* ``reached``: ``goal_distance <= epsilon`` **and** every check of
  `check_plan` passes (containment, grasp, both motion-cone tests). A plan is
  never marked reached that is not;
* ``probabilities`` (relaxation only): N rows of M pusher probabilities;
* method-specific extras (bound, gap, nodes, ...).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_prepush import geometry, mechanics
from drake_prepush.errors import PrepushError
from drake_prepush.scenario import Scenario, scenario_from_dict

SCHEMA = "drake_prepush.plan/1"

# The most segments a plan file may hold: planners write at most scenario.MAX_STEPS (NLP, MINLP)
# or one per RRT tree level; check_plan takes ~5 ms a segment.
MAX_SEGMENTS = 1000
# Absolute tolerance (m, rad) for comparing stored states with a fresh rollout:
# JSON round-trips floats exactly, so anything above rounding noise is tampering.
ROLLOUT_TOL = 1e-9
# Relative tolerance of the exact membership NNLS residual (mechanics.md 2.6), used by
# MotionCone.contains (exact since mechanics 6d3f358) and by exact_membership.
EXACT_REL_TOL = 1e-7
# The polyhedral cone{edge twists} test's tolerance (kept: drake_prepush.rrt imports it).
CONE_REL_TOL = 1e-9


class PlanError(PrepushError):
    """A plan file is unreadable or malformed; the message names the file and field."""


def require_grasp(scenario: Scenario, pose, what: str) -> None:
    """Raises PlanError unless the grasp holds the object against gravity at this pad pose.

    Where it does not (|x - c_x| too large, mechanics.md 2.3) no stable push exists: the
    object slips out of the grasp, so no planner can start or end there.
    """
    pose = np.asarray(pose, dtype=float)
    if not mechanics.grasp_margin(scenario, pose[:2]) > 0:
        half = mechanics.grasp_holding_half_width(scenario)
        centre = scenario.object.center_of_mass[0]
        raise PlanError(f"{what} = {pose.tolist()}: the grasp cannot hold the object against gravity there "
                        f"(expected |x - c_x| < {half:.4g} m with the centre of mass at c_x = {centre:.4g} m, "
                        f"i.e. x in ({centre - half:.4g}, {centre + half:.4g}) m)")


def switch_count(pushers) -> int:
    """Pusher changes along a sequence of segment pushers (what Eq. 6a charges lambda_kl each)."""
    pushers = list(pushers)
    return int(sum(1 for a, b in zip(pushers[:-1], pushers[1:]) if a != b))


def rollout(start, twists, durations) -> np.ndarray:
    """(N+1, 3) states of P_{n+1} = P_n + duration_n * twist_n (Eq. 6d with one pusher per segment)."""
    states = [np.asarray(start, dtype=float)]
    for twist, duration in zip(np.asarray(twists, dtype=float), np.asarray(durations, dtype=float)):
        states.append(states[-1] + duration * twist)
    return np.array(states)


def make_plan(scenario: Scenario, start, goal, *, method: str, solver: str, status: str,
              solve_time_s: float, pushers, twists, durations, probabilities=None,
              extra: dict | None = None) -> dict:
    """Rolls out the executed pushes from `start` and returns the plan dictionary.

    pushers: N pusher indices; twists: (N, 3) state rates; durations: N values
    (or one, used for every segment) in s. `reached` is True only when the
    rollout ends within epsilon of the goal and `check_plan` finds no failure.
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
        "weights": scenario.to_dict()["weights"],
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
    report = check_plan(plan, check_reached=False)
    plan["reached"] = bool(distance <= plan["epsilon"] and report.ok)
    if not report.ok:
        plan["check_failures"] = report.failures
    return plan


def write_plan(plan: dict, path) -> Path:
    """Writes the plan as JSON atomically: a temporary file in the same folder, then a rename."""
    from drake_prepush.files import write_atomic   # normal permissions; a failed rename is rescued
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, json.dumps(plan, indent=1, allow_nan=False) + "\n", "plan file")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _vector(where: str, name: str, value, length: int) -> list:
    from drake_prepush.scenario import MAX_COORDINATE    # states and twists: far from float overflow
    if not (isinstance(value, list) and len(value) == length and all(_is_number(v) for v in value)):
        raise PlanError(f"{where}: field '{name}' = {_short(value)}: expected a list of {length} finite numbers")
    if any(abs(v) > MAX_COORDINATE for v in value):
        raise PlanError(f"{where}: field '{name}' = {_short(value)}: expected numbers within +/-{MAX_COORDINATE:g}")
    return value


def _short(value) -> str:
    from drake_prepush.files import quote
    return quote(value, 80)


def validate_plan(plan: Any, where: str = "<plan>") -> None:
    """Raises PlanError naming the first missing or malformed field."""
    if not isinstance(plan, dict):
        raise PlanError(f"{where}: expected a JSON object at the top level, got {type(plan).__name__}")
    schema = plan.get("schema")
    if schema != SCHEMA:
        raise PlanError(f"{where}: field 'schema' = {schema!r}: expected {SCHEMA!r}")
    for key in ("scenario", "weights"):
        if not isinstance(plan.get(key), dict):
            raise PlanError(f"{where}: field '{key}' = {_short(plan.get(key))}: expected a JSON object")
    for key in ("start", "goal"):
        _vector(where, key, plan.get(key), 3)
    for key in ("epsilon", "solve_time_s", "goal_distance"):
        if not _is_number(plan.get(key)):
            raise PlanError(f"{where}: field '{key}' = {_short(plan.get(key))}: expected a finite number")
    for key in ("method", "solver", "status"):
        if not isinstance(plan.get(key), str):
            raise PlanError(f"{where}: field '{key}' = {_short(plan.get(key))}: expected a string")
    if not isinstance(plan.get("reached"), bool):
        raise PlanError(f"{where}: field 'reached' = {_short(plan.get('reached'))}: expected true or false")
    segments = plan.get("segments")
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
        if isinstance(pusher, bool) or not isinstance(pusher, int):
            raise PlanError(f"{where}: field '{name}.pusher' = {_short(pusher)}: expected an integer index")
        if not isinstance(segment.get("pusher_name", ""), str):
            raise PlanError(f"{where}: field '{name}.pusher_name' = {_short(segment['pusher_name'])}: "
                            "expected a string")
        for key in ("twist", "start_state", "end_state"):
            _vector(where, f"{name}.{key}", segment.get(key), 3)
        if not _is_number(segment.get("duration_s")) or not 0 <= segment["duration_s"] <= 1e6:
            raise PlanError(f"{where}: field '{name}.duration_s' = {_short(segment.get('duration_s'))}: "
                            "expected a non-negative number of seconds, at most 1e6")
    states = plan.get("states")
    if not isinstance(states, list) or len(states) != len(segments) + 1:
        raise PlanError(f"{where}: field 'states' = {_short(states)}: expected a list of "
                        f"{len(segments) + 1} states (one more than the {len(segments)} segments)")
    for n, state in enumerate(states):
        _vector(where, f"states[{n}]", state, 3)
    probabilities = plan.get("probabilities")
    if probabilities is not None:
        if not (isinstance(probabilities, list) and len(probabilities) == len(segments) and all(
                isinstance(row, list) and all(_is_number(v) for v in row) for row in probabilities)):
            raise PlanError(f"{where}: field 'probabilities' = {_short(probabilities)}: expected "
                            f"{len(segments)} rows of pusher probabilities")


def load_plan(path) -> dict:
    """Reads and validates a plan file; PlanError names the file and the offending field."""
    from drake_prepush.files import read_json   # the one input boundary (size, UTF-8, depth, numbers)
    try:
        plan = read_json(path, "plan file")
    except PrepushError as error:
        raise PlanError(str(error)) from None
    validate_plan(plan, str(path))
    return plan


@dataclass
class SegmentCheck:
    """Per-segment verdicts (information for reports; failures are also in CheckReport.failures)."""

    pusher: int
    in_cone_at_start: bool          # MotionCone.contains at the segment's start state
    exact_at_start: bool            # exact_membership (mechanics.md 2.6) at the start state
    strictly_inside_at_start: bool  # pusher contact forces strictly inside their friction cones
    exact_at_end: bool              # information only: membership at the end state
    in_polyhedral_cone: bool        # information only: in the paper's cone{edge twists} at the start


@dataclass
class CheckReport:
    """What `check_plan` found. `ok` is True iff there is no failure."""

    failures: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    segments: list = field(default_factory=list)
    goal_distance: float = float("nan")

    @property
    def ok(self) -> bool:
        return not self.failures


def check_plan(plan: dict, *, check_reached: bool = True) -> CheckReport:
    """Re-verifies a plan from its own contents (no solver, no scenario file).

    Checks: the stored states equal a fresh rollout of the segments from
    `start`; every state lies in the pad region (exact polygon test) with
    |theta| within the limit and the grasp holding; every executed twist is in
    its pusher's polyhedral motion cone at its segment's start state
    (MotionCone.contains) and passes the exact membership check of
    mechanics.md 2.6; the stored goal distance and `reached` agree with the
    rollout. Membership at each segment's end state is reported as a note.
    """
    report = CheckReport()
    fail = report.failures.append
    try:
        validate_plan(plan)
    except PlanError as error:
        fail(str(error))
        return report
    try:
        scenario = scenario_from_dict(plan["scenario"], source="plan field 'scenario'")
    except PrepushError as error:
        fail(f"the stored scenario is invalid: {error}")
        return report

    weights = scenario.to_dict()["weights"]
    for key, value in weights.items():
        stored = plan["weights"].get(key)
        if not _is_number(stored) or abs(stored - value) > 1e-12:
            fail(f"weights.{key} = {stored!r} differs from the scenario's {value!r}")
    if not plan["epsilon"] > 0:
        fail(f"epsilon = {plan['epsilon']!r}: expected a positive threshold")

    count = len(plan["segments"])
    start = np.array(plan["start"], dtype=float)
    goal = np.array(plan["goal"], dtype=float)
    stored_states = np.array(plan["states"], dtype=float)
    twists = np.array([s["twist"] for s in plan["segments"]], dtype=float).reshape(count, 3)
    durations = np.array([s["duration_s"] for s in plan["segments"]], dtype=float)
    states = rollout(start, twists, durations)

    if np.max(np.abs(stored_states[0] - start)) > ROLLOUT_TOL:
        fail(f"states[0] = {stored_states[0].tolist()} is not the start {start.tolist()}")
    for n in range(1, count + 1):
        error = float(np.max(np.abs(stored_states[n] - states[n])))
        if error > ROLLOUT_TOL:
            fail(f"states[{n}] = {stored_states[n].tolist()} differs from the rollout "
                 f"{states[n].tolist()} by {error:.3g}")
    for n, segment in enumerate(plan["segments"]):
        for key, expected in (("start_state", states[n]), ("end_state", states[n + 1])):
            error = float(np.max(np.abs(np.array(segment[key]) - expected)))
            if error > ROLLOUT_TOL:
                fail(f"segments[{n}].{key} = {segment[key]} differs from the rollout "
                     f"{expected.tolist()} by {error:.3g}")

    region = scenario.pad_region
    inside = region.contains(states[:, :2])
    limit = scenario.problem.theta_limit_rad
    for n, state in enumerate(states):
        if not inside[n]:
            fail(f"state {n} = {state.tolist()}: the pad centre leaves the pad region")
        if abs(state[2]) > limit + 1e-12:
            fail(f"state {n} = {state.tolist()}: |theta| exceeds the limit {limit} rad")
        margin = float(mechanics.grasp_margin(scenario, state[:2]))
        if not margin > 0:
            fail(f"state {n} = {state.tolist()}: the grasp does not hold the object against gravity "
                 f"(margin {margin:.3g})")
    # The pad moves in a straight line during a segment: in a non-convex region the line
    # between two states inside can still leave it (cut the corner at a junction).
    for n in range(len(states) - 1):
        if inside[n] and inside[n + 1] and not geometry.segment_inside(region.polygon, states[n], states[n + 1]):
            fail(f"segment {n}: the straight pad path from {states[n][:2].tolist()} to "
                 f"{states[n + 1][:2].tolist()} leaves the pad region")

    for n, segment in enumerate(plan["segments"]):
        index = segment["pusher"]
        if not 0 <= index < len(scenario.pushers):
            fail(f"segments[{n}].pusher = {index}: expected an index in 0..{len(scenario.pushers) - 1}")
            continue
        name = scenario.pushers[index].name
        twist, s0, s1 = twists[n], states[n], states[n + 1]
        cone = mechanics.motion_cone(scenario, index, s0[:2])
        in_cone = cone.contains(twist, rel_tol=EXACT_REL_TOL)   # MotionCone.contains is the exact cone
        exact = mechanics.exact_membership(scenario, index, s0[:2], twist, rel_tol=EXACT_REL_TOL)
        at_end = mechanics.exact_membership(scenario, index, s1[:2], twist, rel_tol=EXACT_REL_TOL)
        report.segments.append(SegmentCheck(index, bool(in_cone), exact.inside, exact.strictly_inside,
                                            at_end.inside, bool(cone.contains_polyhedral(twist))))
        if not in_cone:
            fail(f"segment {n} ({name}): twist {twist.tolist()} is outside the {name} motion cone at its "
                 f"start state {s0.tolist()}")
        if not exact.inside:
            fail(f"segment {n} ({name}): twist {twist.tolist()} fails the exact stable-push check at "
                 f"{s0.tolist()}: {exact.reason}")
        if not at_end.inside:
            report.notes.append(f"segment {n} ({name}): the twist is not a stable push at the segment's "
                                f"end state ({at_end.reason}); the cone is evaluated at the start (Eq. 6b)")

    distance = scenario.weights.goal_distance(states[-1], goal)
    report.goal_distance = distance
    if abs(plan["goal_distance"] - distance) > 1e-12 + 1e-9 * distance:
        fail(f"goal_distance = {plan['goal_distance']!r} differs from the rollout's {distance!r}")
    if check_reached:
        should = bool(distance <= plan["epsilon"] and not report.failures)
        if plan["reached"] and not should:
            why = (f"the rollout ends at distance {distance:.3g} > epsilon {plan['epsilon']:g}"
                   if distance > plan["epsilon"] else "other checks fail")
            fail(f"reached = true, but {why}")
        elif not plan["reached"] and should:
            fail(f"reached = false, but the rollout ends within epsilon ({distance:.3g}) and every check passes")
    return report


def summary_lines(plan: dict) -> list[str]:
    """A short human-readable summary (status, time, distance, reached, pusher sequence)."""
    names = [s.get("pusher_name") or str(s["pusher"]) for s in plan["segments"]]
    status = f"status {plan['status']}"
    if plan.get("polish_status"):
        status += f" (polish {plan['polish_status']}; executed: {plan.get('kept', '?')})"
    lines = [
        f"method {plan['method']} ({plan['solver']}), {status}, solve time {plan['solve_time_s']:.3f} s",
        f"rounded goal distance {plan['goal_distance']:.3e} (epsilon {plan['epsilon']:g}), "
        f"reached: {'yes' if plan['reached'] else 'no'}",
        f"pushers ({len(names)} segments): {' -> '.join(names) if names else '(none)'}",
    ]
    return lines
