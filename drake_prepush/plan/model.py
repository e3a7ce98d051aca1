"""The plan's data: the plan-file schema, the rollout of pushes, its switch count and its Eq. 6a cost.

A plan is a JSON-ready dict, built by `plan.build.make_plan` and read back by `plan.file`. A plan
file (``"schema"`` is SCHEMA below, its one definition) holds:

* ``scenario``: the full resolved scenario (``Scenario.to_dict()``), so the file
  can be checked with no other input;
* ``start``, ``goal``: (x m, z m, theta rad), the pad in the object frame;
* ``weights``, ``epsilon``: the goal metric d = lambda_s ||dxz|| + lambda_theta |dtheta|
  and the threshold a plan must reach;
* ``method`` (nlp, rrt, minlp), ``solver``, ``status`` (the solver's own status
  name), ``solve_time_s``;
* ``segments``: one ``{"pusher", "pusher_name", "twist", "duration_s",
  "start_state", "end_state"}`` per push: ``pusher`` an index into the scenario's
  pushers, ``duration_s`` > 0. ``twist`` is a state rate
  (x_dot m/s, z_dot m/s, theta_dot rad/s): the pad centre's velocity relative
  to the object in frame O and the relative angular rate, counter-clockwise
  (docs/mechanics.md). ``end_state = start_state + duration_s * twist`` (Eq. 6d);
* ``states``: the N+1 states of that rollout, ``states[0] == start``;
* ``goal_distance``: d(states[N], goal) of the rollout (never a relaxed objective);
* ``reached``: ``goal_distance <= epsilon`` **and** every check of
  `check_plan` passes (containment, grasp, both motion-cone tests). A plan is
  never marked reached that is not;
* ``probabilities`` (relaxation only): N rows of M pusher probabilities;
* method-specific extras (bound, gap, nodes, ...).
"""

from __future__ import annotations

import math

import numpy as np

from drake_prepush import mechanics
from drake_prepush.errors import PrepushError
from drake_prepush.scenario import Scenario

SCHEMA = "drake_prepush.plan/1"

# Absolute tolerance (m, rad) for comparing stored states with a fresh rollout:
# JSON round-trips floats exactly, so anything above rounding noise is tampering.
ROLLOUT_TOL = 1e-9
# Relative tolerance of the exact membership NNLS residual (docs/mechanics.md), used by
# MotionCone.contains (exact since mechanics 6d3f358) and by exact_membership.
EXACT_REL_TOL = 1e-7
# The polyhedral cone{edge twists} test's tolerance (kept: drake_prepush.rrt imports it).
CONE_REL_TOL = 1e-9
# Relative rounding allowance of the speed-limit test (planners clip their twists to the limit).
SPEED_REL_TOL = 1e-12


class PlanError(PrepushError):
    """A plan file is unreadable or malformed; the message names the file and field."""


def require_grasp(scenario: Scenario, pose, what: str) -> None:
    """Raises PlanError unless the grasp holds the object against gravity at this pad pose.

    Where it does not (|x - c_x| too large, docs/mechanics.md) no stable push exists: the
    object slips out of the grasp, so no planner can start or end there.
    """
    pose = np.asarray(pose, dtype=float)
    if not mechanics.grasp_margin(scenario, pose[:2]) > 0:
        half = mechanics.grasp_holding_half_width(scenario)
        centre = scenario.object.center_of_mass[0]
        if not half > 0:   # the pinch's friction cannot even carry the weight
            weight = scenario.object.mass_kg * scenario.gravity_mps2
            raise PlanError(f"{what} = {pose.tolist()}: the grasp cannot hold the object against gravity there "
                            f"nor anywhere (expected grasp.friction_budget_N above the object's weight of "
                            f"{weight:.4g} N; it is {scenario.grasp.friction_budget_N:.4g} N)")
        raise PlanError(f"{what} = {pose.tolist()}: the grasp cannot hold the object against gravity there "
                        f"(expected |x - c_x| < {half:.4g} m with the centre of mass at c_x = {centre:.4g} m, "
                        f"i.e. x in ({centre - half:.4g}, {centre + half:.4g}) m)")


def peak_speeds(scenario: Scenario, twists) -> np.ndarray:
    """(N,) the largest of |x_dot|, |z_dot| and |r e theta_dot| (m/s) of each twist (N, 3): what the
    scenario's problem.speed_limit_mps bounds."""
    twists = np.asarray(twists, dtype=float).reshape(-1, 3)
    return np.max(np.abs(twists * mechanics.scaling(scenario)), axis=1, initial=0.0)


def switch_count(pushers) -> int:
    """Pusher changes along a sequence of segment pushers (what Eq. 6a charges lambda_kl each)."""
    pushers = list(pushers)
    return int(sum(1 for a, b in zip(pushers[:-1], pushers[1:]) if a != b))


def plan_cost(plan: dict) -> float:
    """Eq. 6a on a plan's rollout, unsmoothed: d(P_N, P_g) + lambda_p * sum ||dxz|| + lambda_kl * switches.

    The one ruler for every method's plan (the solvers' objectives are smoothed and,
    for the relaxation, include entropy and KL terms).
    """
    weights = plan["weights"]
    states = np.asarray(plan["states"], dtype=float)
    goal = np.asarray(plan["goal"], dtype=float)
    delta = states[-1] - goal
    distance = weights["lambda_s"] * math.hypot(delta[0], delta[1]) + weights["lambda_theta"] * abs(delta[2])
    path = float(np.sum(np.hypot(*(states[1:, :2] - states[:-1, :2]).T))) if len(states) > 1 else 0.0
    pushers = [segment["pusher"] for segment in plan["segments"]]
    return float(distance + weights["lambda_p"] * path + weights["lambda_kl"] * switch_count(pushers))


# rad. The planners' programs bound |theta| by the limit less theta_margin (a margin above their solves'
# feasibility tolerance), and a rebuilt twist that still overshoots the limit by at most THETA_CLIP_RAD is
# scaled back onto it (`within_theta_limit`): a written plan meets the bound exactly as the check tests it.
THETA_MARGIN_RAD = 1e-6
THETA_CLIP_RAD = 1e-5


def theta_bound(scenario: Scenario) -> float:
    """The |theta| bound the planners' programs impose: the limit less THETA_MARGIN_RAD (or less a
    thousandth of it, when the limit is tiny)."""
    full = scenario.problem.theta_limit_rad
    return full - min(THETA_MARGIN_RAD, 1e-3 * full)


def within_theta_limit(scenario: Scenario, state, twist, duration: float) -> np.ndarray:
    """`twist`, scaled down where it would carry |theta| past the limit by at most THETA_CLIP_RAD (what a
    solver's tolerance leaves), so that the plan meets the bound exactly as `prepush check` tests it.
    A scaled stable push is one (the cone is a cone); a larger overshoot is left for the check to report."""
    limit = scenario.problem.theta_limit_rad
    end = state[2] + duration * twist[2]
    if not limit < abs(end) <= limit + THETA_CLIP_RAD or duration * twist[2] == 0.0:
        return twist  # inside the limit, past the clip, or a step that does not turn (nothing to scale)
    return twist * max(0.0, (math.copysign(limit, end) - state[2]) / (duration * twist[2]))


def rollout(start, twists, durations) -> np.ndarray:
    """(N+1, 3) states of P_{n+1} = P_n + duration_n * twist_n (Eq. 6d with one pusher per segment)."""
    states = [np.asarray(start, dtype=float)]
    for twist, duration in zip(np.asarray(twists, dtype=float), np.asarray(durations, dtype=float)):
        states.append(states[-1] + duration * twist)
    return np.array(states)
