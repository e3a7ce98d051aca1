"""Rounding of a relaxed solve (Eq. 10) and the pusher sequences the search polishes.

`root_candidates` lists the roots of a relaxed solve: the Eq. 10 rounding (argmax p), then, with the
exact cone, each generator of `EXACT_ROUNDINGS` (the argmax of p * speed, the single-pusher sequences,
the two roundings of the stage-1 blend). `one_segment_changes` gives a polished sequence's children,
`sequence_score` the heuristic that orders them, `fewer_switch_sequences` the ones next to a plan that
reaches the goal with fewer switches. `rounded_rollout` rebuilds the executed twists.
"""

from __future__ import annotations

import numpy as np

from drake_prepush import mechanics
from drake_prepush.plan import peak_speeds, switch_count
from drake_prepush.plan.model import within_theta_limit
from drake_prepush.scenario import Scenario


def rounded_rollout(scenario: Scenario, start, pushers, lam, speeds, durations,
                    cone: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """Rebuilds each executed twist at the state the rounded plan actually reaches, and rolls out.

    Exact cone: twist n = speed_n * xi_hat(lam_n, P_n), the stable push whose pusher
    force has the direction of the solver's edge forces lam_n (4,), at the rounded
    state P_n, with the solver's scaled speed (mechanics.exact_cone_twists). It is a
    stable push there by construction, not to the solver's tolerance.
    Polyhedral: twist n = sum_k lam_nk E_k(P_n). Every twist is clipped to the scenario's speed
    limit (`plan.peak_speeds`), and one that overshoots the |theta| limit by at most the solver's
    tolerance is scaled onto it (`plan.model.within_theta_limit`). Returns (twists (N, 3), states (N+1, 3)).
    """
    state = np.asarray(start, dtype=float).copy()
    twists, states = [], [state.copy()]
    limit = scenario.problem.speed_limit_mps
    for n, m in enumerate(pushers):
        weights = np.maximum(np.asarray(lam[n], float), 0.0)
        if mechanics.grasp_margin(scenario, state[:2]) <= 0 or not np.any(weights):
            twist = np.zeros(3)
        elif cone == "exact":
            direction = mechanics.exact_cone_twists(scenario, int(m), state[:2], weights / weights.sum())[0]
            twist = max(float(speeds[n]), 0.0) * direction
        else:
            twist = weights @ mechanics.motion_cone(scenario, int(m), state[:2]).edges
        # Clipped to the scenario's speed limit, the one `prepush check` tests (the solver holds it to
        # its tolerance only; a stable push stays one when scaled).
        peak = float(peak_speeds(scenario, twist)[0])
        if peak > limit:
            twist = twist * (limit / peak)
        twist = within_theta_limit(scenario, state, twist, durations[n])
        twists.append(twist)
        state = state + durations[n] * twist
        states.append(state.copy())
    return np.array(twists), np.array(states)



def carried_rounding(relaxed: dict, blend: dict | None, constant_sequences: int) -> list:
    """The pushers that carried the largest share of each relaxed step (p * speed: a low-probability
    pusher may have moved the pad in the blend)."""
    return [("carried", relaxed, np.argmax(relaxed["p"] * relaxed["speed"], axis=1))]


def constant_roundings(relaxed: dict, blend: dict | None, constant_sequences: int) -> list:
    """Single-pusher sequences (no switch, which Eq. 6a charges lambda_kl each), the pushers that
    carried most of the blend's steps first: the entropy term often settles on one pusher for every
    segment, but not always on one that can reach."""
    if blend is None or not constant_sequences:
        return []
    steps = blend["p"].shape[0]
    share = (blend["p"] * blend["speed"]).sum(axis=0)
    return [("constant", blend, np.full(steps, m)) for m in np.argsort(-share, kind="stable")[:constant_sequences]]


def blend_roundings(relaxed: dict, blend: dict | None, constant_sequences: int) -> list:
    """The Eq. 10 and the carried rounding of the stage-1 blend (no entropy), which shows which
    pushers are useful before the entropy term picks one."""
    if blend is None:
        return []
    return [("blend", blend, np.argmax(blend["p"], axis=1)),
            ("blend-carried", blend, np.argmax(blend["p"] * blend["speed"], axis=1))]


# After Eq. 10, with the exact cone (the polyhedral cone has no speeds): these generators, in order.
EXACT_ROUNDINGS = (carried_rounding, constant_roundings, blend_roundings)


def root_candidates(relaxed: dict, chosen, blend: dict | None, cone: str, constant_sequences: int) -> list:
    """(label, solution to warm-start from, pusher sequence) of one relaxed solve, the roots of the
    search: Eq. 10 (`chosen`) first, then, with the exact cone, each generator of `EXACT_ROUNDINGS`;
    a sequence given twice is kept once (the first). `kept` of a plan records the label."""
    candidates = [("eq10", relaxed, chosen)]
    if cone == "exact":
        for generator in EXACT_ROUNDINGS:
            candidates += generator(relaxed, blend, constant_sequences)
    seen, out = set(), []
    for label, source, sequence in candidates:
        key = tuple(int(m) for m in sequence)
        if key not in seen:
            seen.add(key)
            out.append((label, source, key))
    return out


def sequence_score(sequence, probabilities, switch_weight: float, floor: float = 1e-3) -> float:
    """The search's heuristic of a pusher sequence: sum_n -log p[n, m_n] (p of a relaxed solve, at least
    `floor`) plus `switch_weight` per switch (nats). Lower is more promising."""
    rows = np.arange(len(sequence))
    p = np.maximum(np.asarray(probabilities, float)[rows, np.asarray(sequence, int)], floor)
    return float(-np.sum(np.log(p)) + switch_weight * switch_count(sequence))


def one_segment_changes(sequence, pushers: int) -> list:
    """(segment n, pusher m, sequence) for every sequence that differs from `sequence` in segment n
    only, where it uses pusher m (0 <= m < pushers), in segment then pusher order."""
    sequence = tuple(int(m) for m in sequence)
    return [(n, m, sequence[:n] + (m,) + sequence[n + 1:])
            for n in range(len(sequence)) for m in range(pushers) if m != sequence[n]]


def fewer_switch_sequences(sequence, probabilities, limit: int) -> list:
    """Sequences one segment from `sequence` with fewer pusher switches: a segment takes the
    pusher of the segment before or after it. Most probable first (p[n, m] of the relaxed solve);
    at most `limit`."""
    sequence = tuple(int(m) for m in sequence)
    scored = []
    for n in range(len(sequence)):
        for m in {sequence[n - 1] if n > 0 else None, sequence[n + 1] if n + 1 < len(sequence) else None}:
            if m is None or m == sequence[n]:
                continue
            changed = sequence[:n] + (m,) + sequence[n + 1:]
            if switch_count(changed) < switch_count(sequence):
                scored.append((-float(probabilities[n, m]), changed))
    out = []
    for _, changed in sorted(scored):
        if changed not in out and len(out) < limit:
            out.append(changed)
    return out
