"""Hand-made plans for the simulation tests, built from the motion cones.

A hand-made segment moves the pad towards its pusher (the twist -normal, plus an optional tangential
part and rotation), which keeps the object pressed on the fixture; the twist is checked to be strictly
inside the exact motion cone (docs/mechanics.md) at the segment's start state, so the plan is one the
mechanics says is stable. The plan file is made by drake_prepush.plan.make_plan, like the planners'.
"""

from __future__ import annotations

import numpy as np
from drake_prepush import mechanics
from drake_prepush.plan import make_plan


def handmade_plan(scenario, start, pieces) -> dict:
    """A plan dict from [(pusher name, pad travel m, duration s, tangent ratio, rotation rad), ...]."""
    state = np.asarray(start, float)
    pushers, twists, durations = [], [], []
    for name, travel_m, duration_s, tangent_ratio, rotation_rad in pieces:
        index = scenario.pusher_index(name)
        pusher = scenario.pushers[index]
        direction = -pusher.normal + tangent_ratio * pusher.tangent
        velocity = direction / np.linalg.norm(direction) * travel_m / duration_s
        twist = np.array([velocity[0], velocity[1], rotation_rad / duration_s])
        membership = mechanics.exact_membership(scenario, pusher, state[:2], twist)
        assert membership.strictly_inside, f"hand-made twist {twist} not inside the {name} cone at {state}"
        pushers.append(index)
        twists.append(twist)
        durations.append(duration_s)
        state = state + twist * duration_s
    return make_plan(scenario, start, state, method="handmade", solver="none", status="handmade",
                     solve_time_s=0.0, pushers=pushers, twists=twists, durations=durations)
