"""A Meshcat scene of a plan itself, in the object frame, animated with Meshcat's controls.

The object frame O's x and z are the world's x and z (y = 0 is the object's face, the camera
looks along +y). Scene tree, every path under /plan:

  object/fill, object/outline       the object (filled, and its outline)
  pad_region                        where the pad centre may be (the object inset by the pad radius)
  centre_of_mass
  contacts/NAME                     each pusher's real contact with the object, faint (the object's
                                    edges on the pusher's supporting line; views.contact_edges)
  active_contact/NAME               the same, bright, visible while a segment of that pusher runs
  path/segment_NN_NAME              segment NN's pad-centre path, in its pusher's colour
  short/segment_NN_NAME             a marker on a segment of under 1 mm of pad travel
  footprints/state_NN               the pad's footprint (a circle of the pad radius) and orientation
                                    tick (the object's +z turned by theta, CCW) at each state
  start, goal                       the start and the goal pose (goal: a gold footprint)
  pad/disc, pad/tick                the moving pad, animated along the path
  cones/state_NN                    (cones=True) the motion cone of segment NN's pusher at its start
                                    state: its four edge twists (v_x, v_z, r e omega) drawn as
                                    (x, z, y) rays, visible while that segment runs

The animation runs in plan time, except that a segment shorter than MIN_SEGMENT_S is stretched to
it so it can be seen; it holds HOLD_S at both ends and loops.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatAnimation, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from drake_prepush.views import SHORT_SEGMENT_M, contact_edges, pad_tick, pusher_rgb

MIN_SEGMENT_S = 0.3
HOLD_S = 0.5
FRONT = -0.002       # m: lines sit this far in front of the object's fill (the camera is at -y)
CONE_LENGTH_M = 0.02
PATH_WIDTH_M = 0.0012


def _xyz(points_xz, y: float = FRONT) -> np.ndarray:
    """(3, n) Fortran-ordered world points from (n, 2) object-frame points."""
    points = np.atleast_2d(np.asarray(points_xz, dtype=float))
    return np.asfortranarray(np.vstack([points[:, 0], np.full(len(points), y), points[:, 1]]))


def _rgba(rgb, alpha: float = 1.0) -> Rgba:
    return Rgba(*rgb, alpha)


def _closed(polygon) -> np.ndarray:
    polygon = np.asarray(polygon, dtype=float)
    return np.vstack([polygon, polygon[:1]])


def pad_pose(state) -> RigidTransform:
    """The pad frame at a state: at (x, 0, z), turned by theta CCW in the x-z plane (about -y)."""
    x, z, theta = (float(value) for value in state)
    return RigidTransform(RotationMatrix.MakeYRotation(-theta), [x, 0.0, z])


def footprint_line(state, radius: float) -> np.ndarray:
    """(n, 2): centre -> orientation tick -> once around the pad's circle (one polyline)."""
    tick = pad_tick(state, radius)
    start = np.arctan2(tick[1, 1] - tick[0, 1], tick[1, 0] - tick[0, 0])
    angles = start + np.linspace(0.0, 2 * np.pi, 49)
    circle = tick[0] + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return np.vstack([tick[:1], circle])


def _bar(ends, width: float = PATH_WIDTH_M, y: float = 2 * FRONT):
    """(Box size, pose) of a flat bar from ends[0] to ends[1] (object frame): WebGL draws lines 1 px wide."""
    ends = np.asarray(ends, dtype=float)
    along = ends[1] - ends[0]
    angle = float(np.arctan2(along[1], along[0]))
    middle = ends.mean(axis=0)
    size = (max(float(np.hypot(*along)), 1e-5), 0.0005, width)
    return size, RigidTransform(RotationMatrix.MakeYRotation(-angle), [middle[0], y, middle[1]])


def _draw_object(meshcat: Meshcat, scenario) -> None:
    obj = scenario.object
    for k, piece in enumerate(obj.pieces):          # convex pieces: fan triangulation
        faces = np.array([[0, i, i + 1] for i in range(1, len(piece) - 1)], dtype=np.int32).T
        meshcat.SetTriangleMesh(f"/plan/object/fill/piece_{k}", _xyz(piece, 0.0), np.asfortranarray(faces),
                                Rgba(0.45, 0.6, 0.95, 0.8))
    meshcat.SetLine("/plan/object/outline", _xyz(_closed(obj.vertices)), 3.0, Rgba(0, 0, 0, 1))
    for k, part in enumerate(scenario.pad_region.parts):
        path = "/plan/pad_region" + (f"/part_{k}" if k else "")
        meshcat.SetLine(path, _xyz(_closed(part)), 1.5, Rgba(0.3, 0.3, 0.3, 1))
    meshcat.SetObject("/plan/centre_of_mass", Sphere(0.0015), Rgba(0, 0, 0, 1))
    meshcat.SetTransform("/plan/centre_of_mass", RigidTransform([obj.center_of_mass[0], FRONT, obj.center_of_mass[1]]))


def _draw_contacts(meshcat: Meshcat, scenario) -> None:
    """Each pusher's contact edges as thin bars just outside the object: faint, and bright (animated)."""
    for index, pusher in enumerate(scenario.pushers):
        for k, edge in enumerate(contact_edges(scenario.object.vertices, pusher)):
            for group, alpha, offset, width in (("contacts", 0.25, 0.001, 0.002), ("active_contact", 1.0, 0.003, 0.003)):
                shifted = edge - offset * np.asarray(pusher.normal)
                if np.allclose(shifted[0], shifted[1]):      # a point contact: a short bar across the normal
                    shifted = shifted + 0.0015 * np.array([[1.0], [-1.0]]) * pusher.tangent
                path = f"/plan/{group}/{pusher.name}/edge_{k}"
                size, pose = _bar(shifted, width, FRONT)
                meshcat.SetObject(path, Box(*size), _rgba(pusher_rgb(index), alpha))
                meshcat.SetTransform(path, pose)
        meshcat.SetProperty(f"/plan/active_contact/{pusher.name}", "visible", False)


def _draw_path(meshcat: Meshcat, plan: dict, scenario) -> list[str]:
    names = []
    radius = scenario.grasp.pad_radius_m
    for n, segment in enumerate(plan["segments"]):
        name = f"segment_{n:02d}_{scenario.pushers[segment['pusher']].name}"
        ends = np.array([segment["start_state"][:2], segment["end_state"][:2]])
        colour = _rgba(pusher_rgb(segment["pusher"]))
        meshcat.SetObject(f"/plan/path/{name}", Box(*_bar(ends)[0]), colour)
        meshcat.SetTransform(f"/plan/path/{name}", _bar(ends)[1])
        if np.hypot(*(ends[1] - ends[0])) < SHORT_SEGMENT_M:
            meshcat.SetObject(f"/plan/short/{name}", Sphere(0.0018), colour)
            meshcat.SetTransform(f"/plan/short/{name}", RigidTransform(_xyz(ends.mean(axis=0)[None], 2 * FRONT)[:, 0]))
        names.append(name)
    for n, state in enumerate(plan["states"]):
        meshcat.SetLine(f"/plan/footprints/state_{n:02d}", _xyz(footprint_line(state, radius)), 1.0,
                        Rgba(0.35, 0.35, 0.35, 1))
    meshcat.SetObject("/plan/start", Sphere(0.0015), Rgba(0, 0, 0, 1))
    meshcat.SetTransform("/plan/start", RigidTransform(_xyz([plan["start"][:2]], 3 * FRONT)[:, 0]))
    meshcat.SetLine("/plan/goal", _xyz(footprint_line(plan["goal"], radius), 3 * FRONT), 3.0, Rgba(0.9, 0.7, 0.0, 1))
    return names


def _draw_pad(meshcat: Meshcat, scenario) -> None:
    radius = scenario.grasp.pad_radius_m
    meshcat.SetObject("/plan/pad/disc", Cylinder(radius, 0.001), Rgba(0.2, 0.2, 0.2, 0.35))
    meshcat.SetTransform("/plan/pad/disc", RigidTransform(RotationMatrix.MakeXRotation(np.pi / 2), [0, 0.0, 0]))
    meshcat.SetObject("/plan/pad/tick", Box(0.0008, 0.0012, radius), Rgba(0.05, 0.05, 0.05, 1))
    meshcat.SetTransform("/plan/pad/tick", RigidTransform([0, 4 * FRONT, radius / 2]))


def _draw_cones(meshcat: Meshcat, plan: dict, scenario) -> list[str]:
    from drake_prepush import mechanics

    drawn = []
    for n, segment in enumerate(plan["segments"]):
        state = np.asarray(segment["start_state"], dtype=float)
        cone = mechanics.motion_cone(scenario, segment["pusher"], state[:2])
        if not cone.feasible:
            continue
        rays = cone.scaled_edges
        rays = rays / np.linalg.norm(rays, axis=1)[:, None] * CONE_LENGTH_M
        axis = rays.sum(axis=0)
        e1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 * np.linalg.norm(axis) else [1.0, 0, 0])
        order = np.argsort(np.arctan2(rays @ np.cross(axis, e1), rays @ e1))
        # state-rate (v_x, v_z, r e omega) -> world (x, z, y)
        tips = np.array([[r[0], r[2], r[1]] for r in rays[order]])
        vertices = np.asfortranarray(np.vstack([np.zeros(3), tips]).T)
        faces = np.asfortranarray(np.array([[0, 1 + i, 1 + (i + 1) % 4] for i in range(4)], dtype=np.int32).T)
        path = f"/plan/cones/state_{n:02d}"
        meshcat.SetTriangleMesh(path, vertices, faces, _rgba(pusher_rgb(segment["pusher"]), 0.35))
        meshcat.SetTransform(path, RigidTransform([state[0], 2 * FRONT, state[1]]))
        drawn.append(path)
    return drawn


def timeline(plan: dict) -> list[tuple[float, float]]:
    """(animation start, animation length) in s of each segment: plan time, short ones stretched."""
    spans, clock = [], HOLD_S
    for segment in plan["segments"]:
        length = max(float(segment["duration_s"]), MIN_SEGMENT_S)
        spans.append((clock, length))
        clock += length
    return spans


def _animate(meshcat: Meshcat, plan: dict, scenario, cones: list[str], fps: int) -> MeshcatAnimation:
    animation = MeshcatAnimation(frames_per_second=fps)
    animation.set_loop_mode(MeshcatAnimation.LoopMode.kLoopRepeat)
    spans = timeline(plan)
    end = (spans[-1][0] + spans[-1][1] if spans else HOLD_S) + HOLD_S
    frames = int(np.ceil(end * fps)) + 1
    names = [p.name for p in scenario.pushers]
    active = {name: None for name in names}
    cone_paths = {int(path.rsplit("_", 1)[1]): path for path in cones}
    for frame in range(frames):
        t = frame / fps
        index = next((n for n, (t0, length) in enumerate(spans) if t0 <= t < t0 + length), None)
        if index is None:
            state = plan["states"][0] if not spans or t < spans[0][0] else plan["states"][-1]
        else:
            t0, length = spans[index]
            segment = plan["segments"][index]
            share = (t - t0) / length
            state = (1 - share) * np.asarray(segment["start_state"]) + share * np.asarray(segment["end_state"])
        animation.SetTransform(frame, "/plan/pad", pad_pose(state))
        using = None if index is None else names[plan["segments"][index]["pusher"]]
        for name in names:
            if active[name] != (name == using) or frame == 0:
                animation.SetProperty(frame, f"/plan/active_contact/{name}", "visible", name == using)
                active[name] = name == using
        for n, path in cone_paths.items():
            if frame == 0 or t - 1 / fps < spans[n][0] <= t or t - 1 / fps < sum(spans[n]) <= t:
                animation.SetProperty(frame, path, "visible", index == n)
    return animation


def show_plan(meshcat: Meshcat, plan: dict, scenario, *, cones: bool = False, fps: int = 30) -> list[str]:
    """Draws the plan into `meshcat` and starts its animation; returns the segments' scene names."""
    meshcat.Delete("/plan")
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    _draw_object(meshcat, scenario)
    _draw_contacts(meshcat, scenario)
    names = _draw_path(meshcat, plan, scenario)
    _draw_pad(meshcat, scenario)
    cone_paths = _draw_cones(meshcat, plan, scenario) if cones else []
    meshcat.SetTransform("/plan/pad", pad_pose(plan["states"][0]))
    vertices = scenario.object.vertices
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    size = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    target = np.array([centre[0], 0.0, centre[1]])
    meshcat.SetCameraPose(target + np.array([0.0, -1.6 * size, 0.0]), target)
    meshcat.SetAnimation(_animate(meshcat, plan, scenario, cone_paths, fps))
    return names
