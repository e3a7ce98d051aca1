"""Fixtures for the simulation tests: hand-made plans built from the motion cones.

A hand-made plan is a forward-Euler rollout whose twist per segment is a strictly positive combination
of the four edge twists of the segment's pusher at the segment's start state (so inside the motion
cone: mechanics.md 7.3): the pair of edges with opposite rotation that cancels to the largest
translation, plus 1 % of every edge, scaled to move the pad a chosen distance.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import mechanics
from drake_prepush.scenario import load_scenario


def translating_twist(scenario, pusher, pad_xz) -> np.ndarray:
    """A mostly translating twist strictly inside the motion cone (state rate, arbitrary scale)."""
    scale = mechanics.scaling(scenario)
    edges = mechanics.edge_twists(scenario, pusher, pad_xz) * scale
    best = None
    for i in range(4):
        for j in range(4):
            if edges[i, 2] > 0 > edges[j, 2]:
                pair = edges[i] * -edges[j, 2] + edges[j] * edges[i, 2]
                if best is None or np.hypot(*pair[:2]) > np.hypot(*best[:2]):
                    best = pair
    best = best / np.linalg.norm(best) + 0.01 * edges.sum(axis=0)
    return best / scale


def handmade_plan(scenario, start, pieces, substeps: int = 20) -> dict:
    """A plan dict ("drake_prepush.plan/1") from [(pusher name, pad travel m, duration s), ...]."""
    state = np.asarray(start, float)
    segments, states = [], [state.tolist()]
    for name, travel_m, duration_s in pieces:
        pusher = scenario.pushers[scenario.pusher_index(name)]
        twist = translating_twist(scenario, pusher, state[:2])
        twist = twist * (travel_m / duration_s) / np.hypot(twist[0], twist[1])
        end = state + twist * duration_s
        segments.append({"pusher": scenario.pusher_index(name), "twist": twist.tolist(),
                         "duration_s": duration_s, "start_state": state.tolist(),
                         "end_state": end.tolist()})
        state = end
        states.append(state.tolist())
    return {"schema": "drake_prepush.plan/1", "scenario": scenario.to_dict(), "start": list(start),
            "goal": state.tolist(), "segments": segments, "states": states, "goal_distance": 0.0,
            "reached": True, "method": "handmade", "epsilon": 5e-4}


@pytest.fixture(scope="session")
def square():
    return load_scenario("sim_square")
