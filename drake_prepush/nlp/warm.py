"""Warm starts of the NLP from a plan: a re-plan's remaining plan, or a coarser horizon's plan.

`plan_nlp(warm_start=...)` takes a plan (a plan dict, or its segments: pusher, twist, duration) and
`warm_source` turns it into a solution-shaped source for the requested N: the plan's pushes
resampled onto N equal segments of the same total duration (segment n takes the push of the plan
segment that holds its midpoint: exact when N is a multiple of the plan's segments and they are of
equal duration, as a coarse plan's are) and rolled out from the requested start. The relaxed solve
starts from it (`set_relaxed_guess`, no blend) and the search polishes its sequence right after the
relaxed solve's Eq. 10 rounding, warm-started from it.

Long horizons are planned coarse to fine (`coarse_steps`): with N >= REFINE_FROM segments, the plan
is first made at the smallest divisor of N that is at least COARSE_MIN (or at COARSE_MIN when N is
prime) and, when that plan passes its checks, its polished solution subdivided is the N-segment
program's warm start: a constant twist held over a segment is the same motion held over its ten
tenths, so the subdivided plan is (up to the cone's change along the segment) a point of the finer
program that already reaches the goal, or comes as close as the coarse plan did, and the finer
relaxation converges from it instead of stopping at its iteration limit from the paper's
straight-line guess. A relaxed solve from a warm start uses the looser optimality tolerance
relax.WARM_OPTIMALITY_TOL: it only moves switches.
"""

from __future__ import annotations

import numpy as np

from drake_prepush import mechanics
from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.nlp.guess import exact_cone_point, set_guess, set_trajectory_guess
from drake_prepush.nlp.options import HORIZON_BOUNDS_S
from drake_prepush.plan import rollout

REFINE_FROM = 10     # N at and above which plan_nlp plans coarse to fine
COARSE_MIN = 3       # the coarse horizon's fewest segments


def coarse_steps(steps: int) -> int | None:
    """The coarse horizon for N segments (None: plan N directly): the smallest divisor of N that is
    at least COARSE_MIN and below N, else COARSE_MIN (N prime: the resampling is then inexact)."""
    if steps < REFINE_FROM:
        return None
    return next((d for d in range(COARSE_MIN, steps) if steps % d == 0), COARSE_MIN)


def plan_segments(warm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pushers (K,), twists (K, 3), durations (K,)) of a plan dict, a list of segment dicts or a list of
    objects with .pusher, .twist and .duration_s (plan.ExecutablePlan's segments)."""
    segments = warm.get("segments") if isinstance(warm, dict) else warm
    if not segments:
        raise InputError(f"warm_start = {quote(warm)}: expected a plan or a non-empty list of its segments")
    def get(segment, key):
        return segment[key] if isinstance(segment, dict) else getattr(segment, key)
    pushers = np.array([int(get(s, "pusher")) for s in segments])
    twists = np.array([np.asarray(get(s, "twist"), float).reshape(3) for s in segments])
    durations = np.array([float(get(s, "duration_s")) for s in segments])
    if not (np.all(np.isfinite(twists)) and np.all(durations >= 0) and durations.sum() > 0):
        raise InputError("warm_start: expected finite twists and durations >= 0 with a positive total")
    return pushers, twists, durations


def resample(durations, steps: int) -> tuple[np.ndarray, float]:
    """(index (N,), T): N equal segments over the plans' total duration T, each taking the plan segment that
    holds its midpoint."""
    durations = np.asarray(durations, float)
    total = float(durations.sum())
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    middles = (np.arange(steps) + 0.5) * total / steps
    index = np.clip(np.searchsorted(edges, middles, side="right") - 1, 0, len(durations) - 1)
    return index, total


def warm_source(scenario, options, start, warm, steps: int, lam=None, speed=None) -> dict | None:
    """A solution-shaped source for `steps` segments from `warm` (`plan_segments`'s inputs) started at
    `start`: "sequence" (N,), "xi" (N, M, 3) state rates, "lam" (N, M, 4), "p" (N, M) one-hot, "speed" (N, M)
    (0 for the pushers not chosen), "P" (N + 1, 3), "T". lam, speed: the plan's own (K, 4) edge forces and
    (K,) speeds when known (a polished solution), else each push's best exact-cone ray is taken.
    None for the polyhedral cone (its weights carry no speed)."""
    if options.cone != "exact":
        return None
    pushers, twists, durations = plan_segments(warm)
    M = len(scenario.pushers)
    if np.any((pushers < 0) | (pushers >= M)):
        raise InputError(f"warm_start: pusher indices {pushers.tolist()}: expected each in 0..{M - 1}")
    index, total = resample(durations, steps)
    if options.variables.endswith("-T"):
        T = float(np.clip(total, *HORIZON_BOUNDS_S))
    else:                                    # T fixed by the program
        T = float(options.horizon_s or scenario.problem.horizon_s)
    twists = twists[index] * (total / T)     # the same displacement over the program's T
    delta = T / steps
    states = rollout(np.asarray(start, float), twists, np.full(steps, delta))
    scale = mechanics.scaling(scenario)
    vmax = options.tolerances.speed_limit_mps or scenario.problem.speed_limit_mps
    source = {"sequence": pushers[index], "xi": np.zeros((steps, M, 3)), "lam": np.zeros((steps, M, 4)),
              "p": np.zeros((steps, M)), "speed": np.zeros((steps, M)), "P": states, "T": T}
    for n in range(steps):
        chosen = int(pushers[index[n]])
        for m in range(M):
            if m == chosen and lam is not None:
                continue                      # its own edge forces are given
            ray_lam, xi_scaled = exact_cone_point(scenario, m, states[n, :2], twists[n] * scale, vmax,
                                                  options.force_margin)
            source["lam"][n, m], source["xi"][n, m] = ray_lam, xi_scaled / scale
        source["p"][n, chosen] = 1.0
        source["xi"][n, chosen] = twists[n]
        source["speed"][n, chosen] = min(float(np.linalg.norm(twists[n] * scale)), vmax)
        if lam is not None:
            source["lam"][n, chosen] = np.asarray(lam, float)[index[n]]
        if speed is not None:
            source["speed"][n, chosen] = min(float(np.asarray(speed, float)[index[n]]) * total / T, vmax)
    return source


def set_relaxed_guess(program, source: dict, start, goal) -> None:
    """The relaxed program's initial guess from a `warm_source`: its states, T, edge forces and twists,
    p one-hot moved inside [floor, 1 - (K - 1) floor], each speed divided by its p so every segment's
    step p * speed is the source's (capped at the speed limit)."""
    prog, N = program.prog, program.num_steps
    set_trajectory_guess(program, source, start, goal)
    K = program.pusher_ids.shape[1]
    floor = program.options.tolerances.probability_floor
    vmax = program.options.tolerances.speed_limit_mps
    p = np.zeros((N, K))
    speed = np.zeros((N, K))
    for n in range(N):
        for k in range(K):
            m = int(program.pusher_ids[n, k])
            p[n, k] = min(max(source["p"][n, m], floor), 1.0 - (K - 1) * floor)
            speed[n, k] = min(source["speed"][n, m] * source["p"][n, m] / p[n, k], vmax)
            program.set_lam_guess(n, k, source["lam"][n, m])
            if program.twist_variables:
                set_guess(prog, program.xi[n, k], np.clip(source["xi"][n, m] * program.scale, -vmax, vmax))
    if not isinstance(program.p[0, 0], float):
        set_guess(prog, program.p, p)
    if program.speed is not None:
        program.set_speed_guess(speed, p)
