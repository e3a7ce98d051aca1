"""The correction policy of closed-mode execution: how a measured error becomes the next push.

The executor (drake_prepush.systems.execute) measures the in-grasp pose P = (x, z, theta) at segment
ends, as a motion-capture system gives on a real robot, and asks this module what to do with the
error to its target:

* `next_step`: a correction is `gain` (Corrections.gain) of the measured error, projected on the
  pusher's motion cone at the measured state (`in_cone`), so a correction never asks the object to
  leave the face. Below `tolerance` (goal-distance units, m), no correction. The shortfall it
  removes is mostly the arm's PD deflection: the commanded pad runs ahead of the real one by about
  budget / stiffness when sliding stops.
* `achieved_fraction`: corrections that start from a fresh approach (the finish below) move the pad
  less than commanded (20-70 % measured) while the arm's PD deflection builds up, so each is scaled
  by the inverse of the fraction of its command the previous one achieved (at most 3x).
* `finish_choice`: when the last pusher's cone cannot close the remaining error (more than the
  plan's epsilon) but another pusher's cone at the measured state holds a displacement that removes
  at least half of it, the executor finishes there: retract, transfer, approach, corrections aimed at
  the goal (recorded in ExecutionResult.finish). Measured on 30 plans (the 15 of sim_eval and the 15
  of `prepush experiment simulation`, 24-sphere pads): success at 5e-4 26/30 without the finish, 27/30
  with it, 27/30 with the scaling on every correction too (so only the finish scales); a transfer
  itself moves the state by up to 3e-4 (the held object creeps off the faces), so a finish below the
  plan's epsilon would risk a success.

A cone is one-sided: a shortfall can be pushed on, an overshoot often not, so undershooting
corrections converge where full ones overshoot (sim_eval, 15 pairs: gain 0.6 with 4 corrections
13/15 at 5e-4, 1.0 with 3 11/15).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

from drake_prepush import mechanics
from drake_prepush.scenario import Scenario

# Non-negative weights of a pusher's four edge wrenches, on the simplex (step 1/12): 455 rays.
_WRENCH_LATTICE = mechanics.simplex_lattice(12)      # strict and standard eps of [P] Sec. VI-B
CONES = ("exact", "either")


@dataclass(frozen=True)
class Corrections:
    count: int = 4                      # at most this many corrections after a push
    gain: float = 0.6                   # fraction of the measured error a correction aims to remove
    tolerance: float = 5e-5             # goal-distance units (m); below this no correction
    cone: str = "either"                # "exact" or "either" (exact, else polyhedral), see in_cone
    finish_elsewhere: bool = True       # finish on another pusher when the last one's cone cannot
                                        # close the remaining error (finish_choice)


@dataclass(frozen=True)
class FinishChoice:
    pusher: int                         # the pusher to finish on
    distance_before: float              # goal distance of the measured state
    predicted: float                    # goal distance after that pusher's in-cone displacement


def goal_metric(scenario: Scenario) -> np.ndarray:
    """The goal distance's per-coordinate weights (lambda_s on x, z; lambda_theta on theta)."""
    weights = scenario.weights
    return np.array([weights.lambda_s, weights.lambda_s, weights.lambda_theta])


def in_cone(scenario: Scenario, pusher_index: int, state, delta, cone: str = "either") -> np.ndarray:
    """The displacement nearest `delta` that the pusher's motion cone allows at `state`: a push along
    it keeps the object at rest on the fixture, by the planner's mechanics (a correction outside the
    cone would make the object slide or pivot on the face instead).

    The exact cone (mechanics.exact_cone_twists; under gravity cone{edges} is too large) is a union of
    rays; this takes the best ray over a lattice of pusher-wrench weights and the best non-negative
    length along it (mechanics.best_exact_ray with a metric). "Best" in the goal distance's weights,
    not the cone's scaled metric, which counts 0.01 rad as only 0.03 mm (r e = 3 mm) and would leave
    the angle uncorrected. With cone="either", cone{edges} (the paper's polyhedral cone) is used
    instead when the exact cone cannot remove half of what it can: measured better on the floor,
    where under gravity the exact cone leaves little room to move the pad sideways.
    """
    pad_xz = np.asarray(state)[:2]
    if mechanics.grasp_margin(scenario, pad_xz) <= 0:
        return np.zeros(3)
    metric = goal_metric(scenario)
    ray = mechanics.best_exact_ray(scenario, pusher_index, pad_xz, np.asarray(delta, float) * metric,
                                   _WRENCH_LATTICE, metric)
    exact_step, exact_residual = ray.twist * ray.length, ray.residual
    if cone == "exact":
        return exact_step
    target = np.asarray(delta, float) * metric
    solution = mechanics.edge_solution(scenario, scenario.pushers[pusher_index], pad_xz)
    weights, poly_residual = nnls((solution.twists * metric).T, target)
    norm = float(np.linalg.norm(target))
    if norm - exact_residual >= 0.5 * (norm - poly_residual):
        return exact_step
    return weights @ solution.twists


def next_step(scenario: Scenario, pusher_index: int, state, target_state, corrections: Corrections):
    """(goal distance from `state` to `target_state`, the next correction's displacement or None when
    no correction is due: the error is within tolerance or the cone allows no useful step)."""
    zero = np.zeros(3)
    error = target_state - state
    distance = float(scenario.weights.goal_distance(error, zero))
    if distance <= corrections.tolerance:
        return distance, None
    step = in_cone(scenario, pusher_index, state, corrections.gain * error, corrections.cone)
    if scenario.weights.goal_distance(step, zero) <= corrections.tolerance:
        return distance, None          # the cone allows no useful correction from here
    return distance, step


def achieved_fraction(scenario: Scenario, moved, asked) -> float:
    """The fraction of the command `asked` that the displacement `moved` achieved along it, in the
    goal metric, clipped to [1/3, 1] (the next correction is divided by it)."""
    metric = goal_metric(scenario)
    moved, asked = moved * metric, asked * metric
    return float(np.clip(moved @ asked / (asked @ asked), 1.0 / 3.0, 1.0))


def finish_choice(scenario: Scenario, pusher_index: int, state, goal, cone: str = "either"):
    """The pusher to finish on (FinishChoice), or None: the measured `state` is within the plan's
    epsilon of `goal`, or no other pusher's cone holds a displacement removing half of the error."""
    zero = np.zeros(3)
    error = np.asarray(goal, float) - state
    before = scenario.weights.goal_distance(error, zero)
    if before <= scenario.problem.epsilon:
        return None
    options = [(scenario.weights.goal_distance(error - in_cone(scenario, m, state, error, cone), zero), m)
               for m in range(len(scenario.pushers)) if m != pusher_index]
    if not options:
        return None
    predicted, chosen = min(options)
    if predicted > 0.5 * before:
        return None
    return FinishChoice(pusher=chosen, distance_before=float(before), predicted=float(predicted))
