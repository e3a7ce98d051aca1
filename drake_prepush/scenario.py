"""Scenarios: the problem data, loaded from YAML into frozen, validated dataclasses.

This module is the YAML format's documentation. A scenario file looks like::

    name: square
    description: 0.1 m square plate, the paper's numerical study
    gravity_mps2: 9.81                 # magnitude; gravity points along -z in the object frame
    object:
      vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]  # m, frame O, any simple polygon
      mass_kg: 0.5
      thickness_m: 0.02                # out of plane; used by the simulator only
      center_of_mass: [0, 0]           # optional; computed from the polygon when absent
      pieces: [[[x, z], ...], ...]     # optional convex decomposition; computed when absent
    grasp:
      friction_budget_N: 40.0          # mu_s * F_N, the total tangential friction budget
      finger_friction: 0.8             # mu_s (the simulator derives the pinch force from it)
      pad_radius_m: 0.01               # r, radius of the finger pad's contact patch
      pressure_constant: 0.6           # e in [0, 1]: max torque = mu_s F_N e r
    pushers:                           # fixed environment faces
      - {name: floor, normal: [0, 1], friction: 0.8}   # inward normal (into the object), mu_p
    problem:
      start: [0.0, 0.0, 0.0]           # (x m, z m, theta rad): pad centre in O, relative angle
      goal: [-0.03, -0.02, 0.1]
      num_steps: 3                     # N push segments
      horizon_s: 2.0                   # T; delta = T / N (see drake_prepush.nlp.program)
      epsilon: 1.0e-4                  # goal threshold on d(P_N, P_g)
      theta_limit_rad: 0.5             # |theta| bound of the pad's relative angle
      speed_limit_mps: 0.06            # optional, in [1e-6, 10]: bound on |x_dot|, |z_dot|, |r e theta_dot|
    weights:
      lambda_s: 0.9                    # goal distance: lambda_s ||dxz|| + lambda_theta |dtheta|
      lambda_theta: 0.1
      lambda_p: 0.1                    # path length
      lambda_e: 0.1                    # entropy of p_n
      lambda_kl: 0.1                   # KL switching cost
      sigmoid_alpha: 200.0             # 1/m, sharpness of the containment blend (Eq. 11)

A pusher's two contact points are not typed in: they are the object's support
segment in the direction opposite the normal (computed by drake_prepush.geometry).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from drake_prepush import files, geometry, polygons
from drake_prepush.errors import PrepushError, ScenarioError
from drake_prepush.validation import LEAVE_OUT, FieldReader, as_polygon, check_pieces_cover, field_error
# Re-exported: the plan file's checks bound coordinates as the scenario's do.
from drake_prepush.validation import MAGNITUDE, MAX_COORDINATE  # noqa: F401

SCENARIO_PACKAGE = "drake_prepush.models"
log = logging.getLogger(__name__)
# The most push segments a plan may have (scenario num_steps, --steps): the largest N the
# scaling experiment measures is 40; beyond 60 a solve takes many minutes with no progress shown.
MAX_STEPS = 60
LARGE_OBJECT_M = 2.0   # an object wider than this (m) loads with a warning: a file in mm reads as metres
# m/s, default problem.speed_limit_mps: the planners' bound on |x_dot|, |z_dot|, |r e theta_dot| (check tests it)
SPEED_LIMIT_MPS = 0.06
def _simple_polygon(source: str, name: str, value: Any) -> np.ndarray:
    """The normalised polygon (polygons.simple_polygon); what normalisation changed is logged."""
    points = as_polygon(source, name, value)
    try:
        polygon = polygons.simple_polygon(points)
    except polygons.PolygonError as error:
        raise field_error(source, name, value, str(error)) from None
    for note in polygon.notes:
        log.warning("%s: field '%s': %s", source, name, note)
    return polygon.vertices.copy()


def _convex_pieces(source: str, raw_pieces: Any, vertices: np.ndarray) -> list:
    """Given convex pieces: each a convex polygon, inside the object, disjoint, together the object
    (validation.check_pieces_cover, to a tolerance relative to the object's area)."""
    if not isinstance(raw_pieces, list) or not raw_pieces:
        raise field_error(source, "object.pieces", raw_pieces, "a non-empty list of convex polygons")
    pieces = [_simple_polygon(source, f"object.pieces[{i}]", p) for i, p in enumerate(raw_pieces)]
    for i, piece in enumerate(pieces):
        if not geometry.is_convex(piece):
            raise field_error(source, f"object.pieces[{i}]", raw_pieces[i], "a convex polygon")
    check_pieces_cover(source, vertices, pieces, raw_pieces)
    return pieces


def _frozen_array(value) -> np.ndarray:
    array = np.array(value, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class ObjectSpec:
    """The pushed object: a simple polygon in its own frame O (x horizontal, z up), metres."""

    vertices: np.ndarray          # (V, 2) m, counter-clockwise, frame O
    mass_kg: float                # kg
    thickness_m: float            # m, out of plane (simulation only)
    center_of_mass: np.ndarray    # (2,) m, frame O
    pieces: tuple                 # convex pieces of the polygon, each (K, 2) m, CCW

    @cached_property
    def area_m2(self) -> float:
        return geometry.polygon_area(self.vertices)

    @cached_property
    def is_convex(self) -> bool:
        return geometry.is_convex(self.vertices)


@dataclass(frozen=True)
class GraspSpec:
    """The pinch grasp: an ellipsoidal limit surface at the pad (docs/mechanics.md)."""

    friction_budget_N: float      # N, mu_s * F_N (total over both fingers)
    finger_friction: float        # mu_s, dimensionless
    pad_radius_m: float           # m, r
    pressure_constant: float      # e in (0, 1], dimensionless

    @cached_property
    def torsion_radius_m(self) -> float:
        """m, r * e: the largest transmissible torque is friction_budget_N * r * e."""
        return self.pad_radius_m * self.pressure_constant

    @cached_property
    def limit_surface_matrix(self) -> np.ndarray:
        """A = diag(1, 1, (r e)^-2) of Eq. 3, acting on normalised wrenches (f_x, f_z, tau)."""
        return np.diag([1.0, 1.0, self.torsion_radius_m ** -2])

    @cached_property
    def normal_force_per_finger_N(self) -> float:
        """N, the pinch force per finger that gives the budget with two pads: budget / (2 mu_s)."""
        return self.friction_budget_N / (2.0 * self.finger_friction)


@dataclass(frozen=True)
class Pusher:
    """A fixed environment face. `normal` points into the object (frame O)."""

    name: str
    normal: np.ndarray            # (2,) unit inward normal, frame O
    friction: float               # mu_p
    contacts: np.ndarray          # (2, 2) m: the two ends of the line contact, frame O

    @cached_property
    def tangent(self) -> np.ndarray:
        """t = (-n_z, n_x): the normal rotated by +90 degrees (docs/mechanics.md)."""
        return np.array([-self.normal[1], self.normal[0]])

    @property
    def touches_at_a_point(self) -> bool:
        """The face meets the object at a single vertex (a tip or a corner), not along an edge: flat motion
        cones, and a contact that holds no angle when executed (docs/mechanics.md, "A point contact")."""
        return bool(np.array_equal(self.contacts[0], self.contacts[1]))


@dataclass(frozen=True)
class ProblemSpec:
    """The default planning problem of a scenario."""

    start: np.ndarray             # (3,) (x m, z m, theta rad): pad centre in O, relative angle
    goal: np.ndarray              # (3,) same
    num_steps: int                # N push segments
    horizon_s: float              # s, T
    epsilon: float                # goal threshold on d (m-weighted, see Weights)
    theta_limit_rad: float        # rad, bound on |theta|
    speed_limit_mps: float = SPEED_LIMIT_MPS   # m/s, bound on |x_dot|, |z_dot| and |r e theta_dot|


@dataclass(frozen=True)
class Weights:
    """Cost weights of Eq. 14 (with the corrected signs of docs/mechanics.md)."""

    lambda_s: float = 0.9
    lambda_theta: float = 0.1
    lambda_p: float = 0.1
    lambda_e: float = 0.1
    lambda_kl: float = 0.1
    sigmoid_alpha: float = 200.0  # 1/m

    def goal_distance(self, state, goal) -> float:
        """d(P, P_g) = lambda_s ||dxz|| + lambda_theta |dtheta| (paper Sec. IV)."""
        delta = np.asarray(state, dtype=float) - np.asarray(goal, dtype=float)
        return float(self.lambda_s * np.hypot(delta[0], delta[1]) + self.lambda_theta * abs(delta[2]))


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    gravity_mps2: float           # m/s^2, magnitude; gravity is (0, -g) in frame O
    object: ObjectSpec
    grasp: GraspSpec
    pushers: tuple                # of Pusher
    problem: ProblemSpec
    weights: Weights
    source: str = field(default="<dict>", compare=False)

    @cached_property
    def gravity_vector(self) -> np.ndarray:
        """(2,) m/s^2, gravity in frame O (faces world-aligned)."""
        return np.array([0.0, -self.gravity_mps2])

    @cached_property
    def pad_region(self) -> geometry.Region:
        """Where the pad centre may be: the object inset by the pad radius."""
        return geometry.Region.inset(self.object.vertices, self.grasp.pad_radius_m)

    def pusher_index(self, name: str) -> int:
        for index, pusher in enumerate(self.pushers):
            if pusher.name == name:
                return index
        names = ", ".join(p.name for p in self.pushers)
        raise ScenarioError(f"{self.source}: no pusher named {files.quote(name)}; this scenario has: {names}")

    def goal_distance(self, state, goal=None) -> float:
        return self.weights.goal_distance(state, self.problem.goal if goal is None else goal)

    def with_changes(self, **changes) -> "Scenario":
        """A copy with top-level fields replaced (e.g. weights=..., pushers=...)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The resolved scenario (computed contacts, centre of mass, pieces) as plain JSON-able data."""
        obj, grasp, prob = self.object, self.grasp, self.problem
        return {
            "name": self.name,
            "description": self.description,
            "gravity_mps2": self.gravity_mps2,
            "object": {
                "vertices": obj.vertices.tolist(),
                "mass_kg": obj.mass_kg,
                "thickness_m": obj.thickness_m,
                "center_of_mass": obj.center_of_mass.tolist(),
                "pieces": [piece.tolist() for piece in obj.pieces],
            },
            "grasp": {
                "friction_budget_N": grasp.friction_budget_N,
                "finger_friction": grasp.finger_friction,
                "pad_radius_m": grasp.pad_radius_m,
                "pressure_constant": grasp.pressure_constant,
            },
            "pushers": [
                {"name": p.name, "normal": p.normal.tolist(), "friction": p.friction,
                 "contacts": p.contacts.tolist()} for p in self.pushers],
            "problem": {
                "start": prob.start.tolist(), "goal": prob.goal.tolist(),
                "num_steps": prob.num_steps, "horizon_s": prob.horizon_s,
                "epsilon": prob.epsilon, "theta_limit_rad": prob.theta_limit_rad,
                "speed_limit_mps": prob.speed_limit_mps,
            },
            "weights": dataclasses.asdict(self.weights),
        }


def _weights(source: str, top: FieldReader) -> Weights:
    w = top.child("weights") if top.has("weights") else FieldReader(source, {}, "weights")
    defaults = Weights()
    # Zero goal weights would make d(P, P_g) blind to position or angle: a plan "reaches" anywhere.
    positive = {"lambda_s": "1/m", "lambda_theta": "1/rad", "sigmoid_alpha": "1/m"}
    return Weights(**{
        f.name: w.number(f.name, getattr(defaults, f.name), positive=f.name in positive,
                         nonnegative=f.name not in positive, unit=positive.get(f.name, ""))
        for f in dataclasses.fields(Weights)})


def _object(source: str, top: FieldReader) -> ObjectSpec:
    o = top.child("object")
    vertices = _simple_polygon(source, "object.vertices", o.raw("vertices"))
    span = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    if span > LARGE_OBJECT_M:
        log.warning("%s: field 'object.vertices': the object is %.4g m across; vertices are in metres "
                    "(were they given in millimetres?)", source, span)
    mass = o.number("mass_kg", positive=True, unit="kg")
    thickness = o.number("thickness_m", 0.01, positive=True, unit="m")
    if o.has("center_of_mass"):
        # Not required to lie on the object: an L's centre of mass is outside it.
        com = o.vector("center_of_mass", 2, unit="m")
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        if np.any(com < lo) or np.any(com > hi):
            raise field_error(source, "object.center_of_mass", com.tolist(),
                              "a point within the object's bounding box"
                              + LEAVE_OUT.format(field="center_of_mass", it="it"))
    else:
        com = geometry.polygon_centroid(vertices)
    if o.has("pieces"):
        pieces = _convex_pieces(source, o.raw("pieces"), vertices)
    else:
        pieces = geometry.convex_decomposition(vertices)
    return ObjectSpec(vertices=_frozen_array(vertices), mass_kg=mass, thickness_m=thickness,
                      center_of_mass=_frozen_array(com), pieces=tuple(_frozen_array(p) for p in pieces))


def _grasp(top: FieldReader) -> GraspSpec:
    g = top.child("grasp")
    return GraspSpec(
        friction_budget_N=g.number("friction_budget_N", positive=True, unit="N"),
        finger_friction=g.number("finger_friction", 0.8, positive=True),
        pad_radius_m=g.number("pad_radius_m", positive=True, unit="m"),
        pressure_constant=g.number("pressure_constant", 0.6, lo=1e-6, hi=1.0),
    )


def _pushers(source: str, top: FieldReader, vertices: np.ndarray) -> tuple:
    raw_pushers = top.raw("pushers")
    if not isinstance(raw_pushers, list) or not raw_pushers:
        raise field_error(source, "pushers", raw_pushers, "a non-empty list of pushers")
    pushers = []
    for i, raw in enumerate(raw_pushers):
        p = FieldReader(source, raw, f"pushers[{i}]")
        normal = p.vector("normal", 2)
        scale = float(np.max(np.abs(normal)))         # scaled first: |(1e308, 1e308)| overflows
        length = scale * float(np.hypot(*(normal / scale))) if scale > 0 else 0.0
        if length < 1e-9:
            raise field_error(source, f"pushers[{i}].normal", normal.tolist(), "a non-zero 2-vector")
        normal = (normal / scale) / float(np.hypot(*(normal / scale)))
        pushers.append(Pusher(
            name=p.text("name"),
            normal=_frozen_array(normal),
            friction=p.number("friction", positive=True),
            contacts=_frozen_array(geometry.support_segment(vertices, -normal)),
        ))
    names = [p.name for p in pushers]
    if len(set(names)) != len(names):
        raise field_error(source, "pushers", names, "pushers with distinct names")
    return tuple(pushers)


def _problem(source: str, top: FieldReader, region: geometry.Region) -> ProblemSpec:
    pr = top.child("problem")
    theta_limit = pr.number("theta_limit_rad", 0.5, positive=True, unit="rad")
    start = pr.vector("start", 3, unit="(m, m, rad)")
    goal = pr.vector("goal", 3, unit="(m, m, rad)")
    for key, pose in (("start", start), ("goal", goal)):
        check_pose(region, pose, theta_limit, f"{source}: field 'problem.{key}'")
    return ProblemSpec(
        start=_frozen_array(start), goal=_frozen_array(goal),
        num_steps=pr.integer("num_steps", 3, maximum=MAX_STEPS),
        horizon_s=pr.number("horizon_s", 2.0, positive=True, unit="s"),
        epsilon=pr.number("epsilon", 1e-4, positive=True),
        theta_limit_rad=theta_limit,
        speed_limit_mps=pr.number("speed_limit_mps", SPEED_LIMIT_MPS, lo=1e-6, hi=10.0, unit="m/s"),
    )


def scenario_from_dict(data: Any, source: str = "<dict>") -> Scenario:
    """Validates and resolves a scenario mapping (as in YAML or a plan file's `scenario`)."""
    top = FieldReader(source, data)
    name = top.text("name")
    description = top.raw("description", "")
    if not isinstance(description, str):
        raise field_error(source, "description", description, "a string")
    gravity = top.number("gravity_mps2", nonnegative=True, unit="m/s^2")
    obj = _object(source, top)
    grasp = _grasp(top)
    pushers = _pushers(source, top, obj.vertices)
    try:
        region = geometry.Region.inset(obj.vertices, grasp.pad_radius_m)
    except ValueError as error:
        raise field_error(source, "grasp.pad_radius_m", grasp.pad_radius_m, str(error)) from None
    problem_spec = _problem(source, top, region)
    weights = _weights(source, top)
    return Scenario(name=name, description=description, gravity_mps2=gravity, object=obj, grasp=grasp,
                    pushers=pushers, problem=problem_spec, weights=weights, source=source)


def check_pose(region: "geometry.Region", pose, theta_limit: float, what: str) -> None:
    """Raises ScenarioError unless the pad pose lies in the pad region with |theta| within the limit."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ScenarioError(f"{what} = {pose.tolist()}: expected 3 finite numbers (x m, z m, theta rad)")
    if not region.contains(pose[None, :2])[0]:
        raise ScenarioError(f"{what} = {pose.tolist()}: the pad centre (x, z) must lie on the object, inset by "
                            f"the pad radius; {region.miss(pose[:2])}")
    if abs(pose[2]) > theta_limit:
        raise ScenarioError(f"{what} = {pose.tolist()}: expected |theta| <= {theta_limit} rad")


def models_dir():
    """The models/ folder: the installed data package, or the source tree's models/ when the
    package is imported from a checkout (where drake_prepush.models does not exist as a folder)."""
    try:
        return resources.files(SCENARIO_PACKAGE)
    except ModuleNotFoundError:
        return Path(__file__).resolve().parent.parent / "models"


def bundled_scenarios() -> list[str]:
    """Names of the scenarios shipped in models/scenarios."""
    folder = models_dir() / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _bundled_resource(name: str):
    """The bundled scenario file of this name, or None (names are plain words: no path tricks)."""
    if not name.replace("_", "").replace("-", "").isalnum():
        return None
    resource = models_dir() / "scenarios" / f"{name}.yaml"
    return resource if resource.is_file() else None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Loads a bundled scenario by name (e.g. 'square') or a YAML file by path.

    Files are read through drake_prepush.files (UTF-8, size, alias and nesting limits)."""
    text_name = str(name_or_path)
    path = Path(text_name)
    try:
        is_path = path.suffix in (".yaml", ".yml") or os.sep in text_name or path.is_file()
        resource = None if is_path else _bundled_resource(text_name)
        if resource is None and not is_path and not os.path.lexists(text_name):
            raise ScenarioError(
                f"unknown scenario {files.quote(text_name)}: expected a path to a .yaml file or one of "
                f"{', '.join(bundled_scenarios())}")
        if resource is None:
            source, data = text_name, files.read_yaml(text_name, "scenario file")
        else:
            source = f"{text_name}.yaml"
            data = files.parse_yaml(resource.read_text(encoding="utf-8"), source)
    except (OSError, ValueError) as error:    # a name the file system refuses (too long, NUL byte)
        reason = error.strerror if isinstance(error, OSError) and error.strerror else files.clip(str(error))
        raise ScenarioError(f"{files.quote(text_name)}: cannot read the scenario file ({reason})") from None
    except ScenarioError:
        raise
    except PrepushError as error:
        raise ScenarioError(str(error)) from None
    return scenario_from_dict(data, source)
