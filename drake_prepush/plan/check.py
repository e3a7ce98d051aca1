"""The independent check of a plan: rollout, containment, grasp, speeds, both motion-cone tests, goal distance.

`check_plan` re-verifies a plan dict against a trusted scenario (`prepush check`: the bundled file of the
scenario it names, else its own copy validated as a scenario file); `check_against` does the
same against a Scenario already in memory (what `make_plan` uses for every candidate plan, so the
scenario is never serialised and re-parsed there). Whether a straight pad path stays on the object is
`geometry.Region.segments_inside`, the one exact test (`segments_leaving_region`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from drake_prepush import mechanics
from drake_prepush.files import quote
from drake_prepush.plan.file import is_number, trusted_scenario, validate_plan
from drake_prepush.plan.model import EXACT_REL_TOL, ROLLOUT_TOL, SPEED_REL_TOL, PlanError, peak_speeds, rollout
from drake_prepush.plan.problem import Problem, unreachable
from drake_prepush.scenario import Scenario


@dataclass
class SegmentCheck:
    """Per-segment verdicts (information for reports; failures are also in CheckReport.failures)."""

    pusher: int
    in_cone_at_start: bool          # MotionCone.contains at the segment's start state
    exact_at_start: bool            # exact_membership (docs/mechanics.md) at the start state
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
    epsilon: float = float("nan")   # the trusted scenario's goal threshold
    scenario: str = ""              # which scenario the plan was judged by (the bundled file, or trusted)

    @property
    def ok(self) -> bool:
        return not self.failures


def segments_leaving_region(scenario: Scenario, states) -> list[int]:
    """Indices n whose straight pad path states[n] -> states[n + 1] is not inside the pad region.

    The pad moves in a straight line during a segment: in a non-convex region (T, L) the line
    between two states on the object can still leave it (cut the corner at a junction).
    """
    states = np.asarray(states, dtype=float)
    if len(states) < 2:
        return []
    inside = scenario.pad_region.segments_inside(states[:-1], states[1:])   # every part of a split region
    return [int(n) for n in np.flatnonzero(~inside)]


def check_plan(plan: dict, *, check_reached: bool = True) -> CheckReport:
    """Re-verifies a plan from its contents and a trusted scenario (no solver).

    Validates the plan (`validate_plan`, a failure if malformed). A plan naming a bundled scenario is
    judged by the bundled file, and any difference of its own copy is a failure; another plan's copy is
    validated as a scenario file and trusted, which `CheckReport.scenario` says. Then `check_against`.
    """
    try:
        embedded = validate_plan(plan)
    except PlanError as error:
        return CheckReport(failures=[str(error)])
    trusted = trusted_scenario(plan, embedded)
    report = check_against(plan, trusted.scenario, check_reached=check_reached)
    name = quote(trusted.scenario.name)
    if trusted.bundled:
        report.scenario = f"judged by the bundled scenario {name}"
    else:
        report.scenario = (f"judged by the plan's own copy of scenario {name}: not a bundled scenario, so that "
                           "copy was trusted (validated as a scenario file)")
    if trusted.difference is not None:
        report.failures.insert(0, trusted.difference)
        if check_reached and plan["reached"] and not any(f.startswith("reached = true") for f in report.failures):
            report.failures.append("reached = true, but the plan's scenario is not the bundled one it names")
    return report


def check_against(plan: dict, scenario: Scenario, *, check_reached: bool = True) -> CheckReport:
    """Checks a well-formed plan dict against `scenario` (the trusted one, in memory).

    Every threshold comes from `scenario` (epsilon, weights, theta and speed limits) or this module,
    never from the plan's own fields, which must agree with them. Checks: the stored states equal
    a fresh rollout of the segments from `start`; every state lies in the pad region (exact polygon
    test) with |theta| within the limit and the grasp holding, and so does every straight segment
    between them; every pusher name matches its index and every twist is within the speed limit,
    in its pusher's motion cone at its segment's start state (MotionCone.contains) and passes the
    exact membership check of docs/mechanics.md; the stored goal distance and `reached` agree with
    the rollout; a plan that says its pair is unreachable has no segments and says so rightly.
    Membership at each segment's end state is a note.
    """
    report = CheckReport(epsilon=scenario.problem.epsilon)
    fail = report.failures.append
    for key, value in dataclasses.asdict(scenario.weights).items():
        stored = plan["weights"].get(key)
        if not is_number(stored) or abs(stored - value) > 1e-12:
            fail(f"weights.{key} = {quote(stored)} differs from the scenario's {value!r}")
    if not math.isclose(plan["epsilon"], scenario.problem.epsilon, rel_tol=1e-12, abs_tol=0.0):
        fail(f"epsilon = {plan['epsilon']!r} differs from the scenario's {scenario.problem.epsilon!r}")
    states = _check_rollout(plan, fail)
    _check_region(scenario, states, fail)
    _check_speeds(plan, scenario, fail)
    _check_cones(plan, scenario, states, report)
    _check_distance(plan, scenario, states, report, check_reached)
    _check_unreachable(plan, scenario, fail)
    return report


def _check_unreachable(plan: dict, scenario: Scenario, fail) -> None:
    """A plan that says its pair is unreachable (`planners.plan`) has no segments and says so rightly
    (`problem.unreachable` on the trusted scenario)."""
    if "unreachable" not in plan:
        return
    if plan["segments"]:
        fail(f"unreachable = {quote(plan['unreachable'])}, but the plan has {len(plan['segments'])} segment(s)")
        return
    checked = Problem(scenario, np.array(plan["start"], dtype=float), np.array(plan["goal"], dtype=float), 1)
    if unreachable(checked) is None:
        fail(f"unreachable = {quote(plan['unreachable'])}, but the start and the goal lie in one part of the pad "
             "region where the grasp holds the object: nothing rules a plan out")


def _check_speeds(plan: dict, scenario: Scenario, fail) -> None:
    """Every twist within the scenario's speed limit (each of |x_dot|, |z_dot|, |r e theta_dot|)."""
    limit = scenario.problem.speed_limit_mps
    twists = [segment["twist"] for segment in plan["segments"]]
    for n, peak in enumerate(peak_speeds(scenario, twists) if twists else []):
        if peak > limit * (1 + SPEED_REL_TOL):
            fail(f"segment {n}: twist {twists[n]} moves at {peak:.6g} m/s (the largest of |x_dot|, |z_dot|, "
                 f"|r e theta_dot|): expected at most the scenario's speed limit {limit:g} m/s")


def _check_rollout(plan: dict, fail) -> np.ndarray:
    """The fresh rollout of the segments; fails where the stored states differ from it."""
    count = len(plan["segments"])
    start = np.array(plan["start"], dtype=float)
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
    return states


def _check_region(scenario: Scenario, states: np.ndarray, fail) -> None:
    """Every state on the object with |theta| in the limit and the grasp holding; every segment inside."""
    inside = scenario.pad_region.contains(states[:, :2])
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
    for n in segments_leaving_region(scenario, states):
        if inside[n] and inside[n + 1]:   # else a state already fails
            fail(f"segment {n}: the straight pad path from {states[n][:2].tolist()} to "
                 f"{states[n + 1][:2].tolist()} leaves the pad region")


def _check_cones(plan: dict, scenario: Scenario, states: np.ndarray, report: CheckReport) -> None:
    """Every twist in its pusher's motion cone and exactly a stable push at its start state."""
    fail = report.failures.append
    for n, segment in enumerate(plan["segments"]):
        index = segment["pusher"]
        if not 0 <= index < len(scenario.pushers):
            fail(f"segments[{n}].pusher = {index}: expected an index in 0..{len(scenario.pushers) - 1}")
            continue
        name = scenario.pushers[index].name
        if segment.get("pusher_name", name) != name:
            fail(f"segments[{n}].pusher_name = {quote(segment['pusher_name'])} contradicts its index {index}: "
                 f"pusher {index} of the scenario is {quote(name)}")
        twist, s0, s1 = np.array(segment["twist"], dtype=float), states[n], states[n + 1]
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


def _check_distance(plan: dict, scenario: Scenario, states: np.ndarray, report: CheckReport,
                    check_reached: bool) -> None:
    """The stored goal distance is the rollout's; `reached` agrees with it and the other checks."""
    fail = report.failures.append
    epsilon = scenario.problem.epsilon
    distance = scenario.weights.goal_distance(states[-1], np.array(plan["goal"], dtype=float))
    report.goal_distance = distance
    if abs(plan["goal_distance"] - distance) > 1e-12 + 1e-9 * distance:
        fail(f"goal_distance = {plan['goal_distance']!r} differs from the rollout's {distance!r}")
    if check_reached:
        should = bool(distance <= epsilon and not report.failures)
        if plan["reached"] and not should:
            why = (f"the rollout ends at distance {distance:.3g} > epsilon {epsilon:g}"
                   if distance > epsilon else "other checks fail")
            fail(f"reached = true, but {why}")
        elif not plan["reached"] and should:
            fail(f"reached = false, but the rollout ends within epsilon ({distance:.3g}) and every check passes")
