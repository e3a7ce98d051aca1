"""The simulation station: a Drake diagram of a Panda pinching the scenario's object next to its fixtures.

    pose source (X_WS trajectory) -> DifferentialInverseKinematicsIntegrator -> q_cmd
        -> StateInterpolatorWithDiscreteDerivative -> [q, v] -> plant desired state (joint PD)

Settings chosen by measurements on a 2-core machine (the project's own, before the first release):
* discrete MultibodyPlant, SAP (`lagged`), 1 ms step, `hydroelastic_with_fallback`;
* pads: by default a ring of 24 point contacts (small spheres) per pad at radius e r, whose torsional
  limit is exactly the planner's mu F e r (a single point contact per pad has no torsional friction and
  fails); `pad_contact="hydroelastic"` makes them compliant-hydroelastic discs instead (torsion from the
  pressure patch). The object is rigid-hydroelastic and the fixture slabs compliant (E = 1e8 Pa), so
  object-fixture contact is hydroelastic (a line contact with its pressure patch), never rigid-rigid;
* the arm's own PD actuators (implicit in SAP, so stiff gains are stable) track DiffIK's positions;
  gravity is disabled on the robot in place of the Panda's gravity compensation;
* the pinch: both fingers are driven towards closed by a PD whose effort limit is the per-finger
  normal force, so each pad presses with F = friction_budget / (2 mu_s) and the grasp's friction
  budget 2 mu_s F equals the planner's mu_s F_N (Eq. 3).

Creep in the grasp: SAP regularises friction (its sigma, fixed inside Drake), so a sticking contact
slips at a speed proportional to the tangential force it carries. A held object under its gravity torque
therefore turns slowly in the grasp, at a rate inversely proportional to the number of contact points the
pads' force is spread over: measured at rest on sim_square, 6.4 / 3.2 / 1.6 / 0.8 mrad/s with 6 / 12 / 24 /
48 spheres per pad, and 1.2 / 2.5 / 6.1 mrad/s for hydroelastic pads with pad_resolution_ratio 0.5 / 1.0 /
2.0 (coarser mesh, fewer contact polygons). The contact stiffness, stiction tolerance and near-rigid
threshold do not change it. 24 spheres creep less than the hydroelastic pads' default mesh on sim_square
(1.6 against 2.5 mrad/s), more on sim_l_shape (0.81 against 0.46), and simulate about 1.5x faster than
them (sim_eval side by side: 1.33-1.41x against 0.84-1.04x real time, both 15/15 at 5e-4).

Pad size: for a uniform-pressure disc of radius a the largest torque is mu F (2/3) a per pad, while the
planner's limit surface allows budget * e * r (docs/mechanics.md). The simulated pad radius is therefore
1.5 e r, so the simulated torsional limit matches the planner's. Only the product e r enters the
mechanics; r alone only insets the pad region, which the executor checks against the plan.

Friction: Drake combines two geometries' coefficients as 2 mu_a mu_b / (mu_a + mu_b). The object gets a
large coefficient and every other geometry the value that makes the *pair* coefficient what the
scenario says: mu_s for pad-object, mu_p * fixture_friction_margin for fixture-object (docs/mechanics.md
asks for mu_sim >= mu_p so the pusher sticks; twists on a motion-cone edge are exactly at the limit).

Robot contact: the only robot collision geometry is the pads, and pads are filtered against the slabs
(the fingers straddle the slabs, which are thinner than the object). The arm is visual only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties, AddContactMaterial, AddRigidHydroelasticProperties,
    CollisionFilterDeclaration, Cylinder, GeometrySet, Meshcat, MeshcatVisualizer,
    MeshcatVisualizerParams, ProximityProperties, Sphere)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsIntegrator, DifferentialInverseKinematicsParameters,
    InverseKinematics)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant, CoulombFriction, MultibodyPlant, MultibodyPlantConfig)
from pydrake.multibody.tree import FixedOffsetFrame, PdControllerGains
from pydrake.solvers import Solve
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain, StateInterpolatorWithDiscreteDerivative

from drake_prepush import geometry
from drake_prepush.errors import PrepushError
from drake_prepush.files import quote
from drake_prepush.scenario import Scenario
from drake_prepush.systems import models, panda

# The pad frame S at in-grasp angle 0: hand x = world x, hand z = -world z, pinch axis = world y.
R_WS_NOMINAL = RotationMatrix.MakeXRotation(math.pi)
_OBJECT_FRICTION = 10.0   # see the module docstring: pair coefficients are set by the partner


def pad_rotation(angle_rad: float) -> RotationMatrix:
    """World orientation of S for a CCW in-plane angle (docs/mechanics.md: MakeYRotation(-angle))."""
    return RotationMatrix.MakeYRotation(-angle_rad) @ R_WS_NOMINAL


def in_plane_angle(rotation: RotationMatrix) -> float:
    """The CCW in-plane angle of a frame whose orientation is pad_rotation(angle) (inverse of it)."""
    m = (rotation @ R_WS_NOMINAL.inverse()).matrix()
    return -math.atan2(m[0, 2], m[0, 0])


def partner_friction(pair: float, own: float = _OBJECT_FRICTION) -> float:
    """The coefficient that, combined with `own`, gives `pair` under Drake's harmonic-mean rule."""
    return pair * own / (2.0 * own - pair)


class SimulationError(PrepushError):
    """The simulation diverged or failed (object dropped, solver failure)."""


@dataclass(frozen=True)
class StationConfig:
    """Simulation settings (SI units)."""

    # 2 ms would simulate about 1.9x faster but SAP's friction regularisation scales with the step: the held
    # object's creep at rest doubles (sim_square 1.6 -> 3.2 mrad/s, sim_t_shape 0.53 -> 1.07, sim_l_shape
    # 0.81 -> 1.61); 48 pad spheres at 2 ms restore it and are only 1.3x faster than this.
    time_step_s: float = 1e-3
    # SAP's HC models regularise friction with this slip speed: a sticking contact creeps at about
    # (f / mu N) * stiction_tolerance. Drake's default 1e-4 m/s let the square rotate 7 mrad/s in the
    # grasp under its own weight; 1e-6 makes the creep negligible over a run.
    stiction_tolerance_mps: float = 1e-6
    contact_approximation: str = "lagged"
    near_rigid_threshold: float = 1.0   # SAP's beta (Drake's default 1.0)
    # Hydroelastic mesh resolution hint / pad radius. Measured on a floor + wall plan: 0.25 -> 0.45x
    # real time, 0.5 -> 0.83x, 1.0 -> 1.28x, all with the same final error (2.5-2.7e-4). The held
    # object's creep in the grasp grows with it (sim_square at rest: 1.2 / 2.5 / 6.1 mrad/s at
    # 0.5 / 1.0 / 2.0), so 2.0, though 1.2-1.6x real time, fails the grasp-hold test.
    pad_resolution_ratio: float = 1.0
    pad_contact: str = "spheres"        # a ring of point contacts per pad, or "hydroelastic" discs
    pad_sphere_count: int = 24          # per pad; the creep in the grasp falls as 1 / count (docstring)
    pad_sphere_radius_m: float = 0.001
    point_stiffness_N_per_m: float = 1e6
    ik_time_step_s: float = 5e-3        # DiffIK at 200 Hz: measured 0.6 mm tracking, +25 % speed
    # The arm's joint PD (SAP's implicit PD actuators). Measured with 3e5 / 1200 (sim_eval, 15
    # pairs): the same 11/15 at 5e-4, one square plan dropped the object in a transfer; kept 2e4.
    arm_kp: float = 2e4                 # N m / rad
    arm_kd: float = 300.0               # N m s / rad
    arm_effort_limit_Nm: float = 300.0  # not the Panda's 12-87 N m: the long fingers' lever would saturate
    finger_kp: float = 2e4              # N / m; saturates at the pinch force immediately
    finger_kd: float = 20.0             # N s / m
    pad_thickness_m: float = 0.003
    pad_modulus_Pa: float = 2e6
    fixture_modulus_Pa: float = 1e8
    dissipation_s_per_m: float = 10.0   # Hunt-Crossley
    fixture_friction_margin: float = 1.25
    joint_velocity_scale: float = 0.5   # DiffIK joint speed limit as a fraction of the Panda's
    layout: models.Layout = field(default_factory=models.Layout)


class GripperPoseSource(LeafSystem):
    """Outputs X_WS(t) (abstract RigidTransform) from a replaceable PadTrajectory."""

    def __init__(self, trajectory: "PadTrajectory"):
        super().__init__()
        self.trajectory = trajectory
        self.DeclareAbstractOutputPort(
            "X_WS", lambda: AbstractValue.Make(RigidTransform()), self._calc,
            prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        output.set_value(self.trajectory.pose(context.get_time()))


class PadTrajectory:
    """A piecewise path of the pad frame: world position p (3,) and in-plane angle phi, per knot.

    Each interval is either `linear` in time (a constant world twist, used for pushes) or `smooth`
    (a 3 tau^2 - 2 tau^3 time scaling, zero velocity at both ends, for approach, retract, transfer).
    Before the first knot and after the last the pose is held.
    """

    def __init__(self, time_s: float, position, angle_rad: float):
        self.times = [float(time_s)]
        self.positions = [np.asarray(position, float).copy()]
        self.angles = [float(angle_rad)]
        self.modes: list[str] = []

    def append(self, duration_s: float, position, angle_rad: float, mode: str = "smooth") -> float:
        if duration_s <= 0:
            raise ValueError(f"duration_s = {duration_s}: expected > 0")
        self.times.append(self.times[-1] + float(duration_s))
        self.positions.append(np.asarray(position, float).copy())
        self.angles.append(float(angle_rad))
        self.modes.append(mode)
        return self.times[-1]

    def restart(self, time_s: float, position, angle_rad: float) -> None:
        """Drop the knots after time_s and continue from the given pose (as the command stood)."""
        self.times, self.positions, self.angles, self.modes = (
            [float(time_s)], [np.asarray(position, float).copy()], [float(angle_rad)], [])

    @property
    def end_time(self) -> float:
        return self.times[-1]

    def value(self, time_s: float):
        """(position (3,), angle) at time_s."""
        times = self.times
        if time_s <= times[0]:
            return self.positions[0], self.angles[0]
        if time_s >= times[-1]:
            return self.positions[-1], self.angles[-1]
        k = int(np.searchsorted(times, time_s, side="right")) - 1
        tau = (time_s - times[k]) / (times[k + 1] - times[k])
        if self.modes[k] == "smooth":
            tau = tau * tau * (3.0 - 2.0 * tau)
        position = (1 - tau) * self.positions[k] + tau * self.positions[k + 1]
        angle = (1 - tau) * self.angles[k] + tau * self.angles[k + 1]
        return position, angle

    def pose(self, time_s: float) -> RigidTransform:
        position, angle = self.value(time_s)
        return RigidTransform(pad_rotation(angle), position)


@dataclass
class Station:
    """Handles into the built diagram."""

    scenario: Scenario
    config: StationConfig
    pads: panda.PadGeometry
    diagram: object
    plant: MultibodyPlant
    scene_graph: object
    panda_instance: object
    object_body: object
    pad_frame: object                   # S on the simulation plant
    control_plant: MultibodyPlant
    control_pad_frame: object
    pose_source: GripperPoseSource
    diffik: DifferentialInverseKinematicsIntegrator
    interpolator: StateInterpolatorWithDiscreteDerivative
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None

    def station_hover(self, pusher_index: int) -> np.ndarray:
        return self.config.layout.hover_position(pusher_index, len(self.scenario.pushers))


def pad_geometry_for(scenario: Scenario, config: StationConfig) -> panda.PadGeometry:
    """Pads sized for the torsional limit (module docstring), fingers long enough to reach anywhere."""
    vertices = np.asarray(scenario.object.vertices, float)
    diameter = float(np.max(np.linalg.norm(vertices[:, None, :] - vertices[None, :, :], axis=2)))
    return panda.PadGeometry(
        radius_m=1.5 * scenario.grasp.pressure_constant * scenario.grasp.pad_radius_m,
        thickness_m=config.pad_thickness_m,
        finger_reach_m=max(0.05, diameter + 0.02))


def _contact_properties(friction: float, modulus: float | None, resolution: float,
                        dissipation: float) -> ProximityProperties:
    props = ProximityProperties()
    if modulus is None:
        AddRigidHydroelasticProperties(resolution, props)
    else:
        AddCompliantHydroelasticProperties(resolution, modulus, props)
    AddContactMaterial(dissipation=dissipation, friction=CoulombFriction(friction, friction),
                       properties=props)
    return props


def build_station(scenario: Scenario, config: StationConfig | None = None,
                  meshcat: Meshcat | None = None) -> Station:
    """Builds the diagram for `scenario` (not yet initialised: see drake_prepush.systems.execute).

    Over 80 lines: the diagram is wired in one place, plant, arm, pads, controllers and ports in the order
    they connect, so that each connection can be read next to the systems it joins.
    """
    config = config or StationConfig()
    pads = pad_geometry_for(scenario, config)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=config.time_step_s, discrete_contact_approximation=config.contact_approximation,
                             contact_model="hydroelastic_with_fallback",
                             stiction_tolerance=config.stiction_tolerance_mps,
                             sap_near_rigid_threshold=config.near_rigid_threshold), builder)

    parser = Parser(plant)
    panda_instance = parser.AddModelsFromString(panda.panda_urdf(pads), "urdf")[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", panda_instance))
    plant.set_gravity_enabled(panda_instance, False)   # stands in for the Panda's gravity compensation

    # Pads: discs with the axis along the pinch axis (finger y), face at finger y = 0.
    budget = scenario.grasp.friction_budget_N
    mu_s = scenario.grasp.finger_friction
    pad_props = _contact_properties(partner_friction(mu_s), config.pad_modulus_Pa,
                                    pads.radius_m * config.pad_resolution_ratio,
                                    config.dissipation_s_per_m)
    pad_ids = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        body = plant.GetBodyByName(f"panda_{side}finger", panda_instance)
        X_FP = RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2),
                              [0.0, sign * pads.thickness_m / 2, pads.finger_reach_m])
        shape = Cylinder(pads.radius_m, pads.thickness_m)
        plant.RegisterVisualGeometry(body, X_FP, shape, f"{side}_pad", [0.85, 0.35, 0.1, 1.0])
        if config.pad_contact == "hydroelastic":
            pad_ids.append(plant.RegisterCollisionGeometry(body, X_FP, shape, f"{side}_pad", pad_props))
        elif config.pad_contact == "spheres":
            # A ring at radius e r: its torsional limit is exactly mu F e r, the planner's (Eq. 3).
            ring = scenario.grasp.torsion_radius_m
            radius = config.pad_sphere_radius_m
            props = ProximityProperties()
            AddContactMaterial(dissipation=config.dissipation_s_per_m,
                               point_stiffness=config.point_stiffness_N_per_m,
                               friction=CoulombFriction(partner_friction(mu_s), partner_friction(mu_s)),
                               properties=props)
            for k in range(config.pad_sphere_count):
                angle = 2 * math.pi * k / config.pad_sphere_count
                # Sphere surfaces flush with the pad face (finger y = 0).
                centre = [ring * math.cos(angle), sign * radius, pads.finger_reach_m + ring * math.sin(angle)]
                pad_ids.append(plant.RegisterCollisionGeometry(
                    body, RigidTransform(centre), Sphere(radius), f"{side}_pad_sphere{k}", props))
        else:
            raise ValueError(f"pad_contact = {quote(config.pad_contact)}: expected 'hydroelastic' or 'spheres'")
    hand = plant.GetFrameByName("panda_hand", panda_instance)
    pad_frame = plant.AddFrame(FixedOffsetFrame("pad_centre", hand, RigidTransform([0, 0, pads.pad_centre_z_m])))

    # The object: a free body whose frame is the scenario's frame O.
    object_instance = plant.AddModelInstance("object")
    object_body = plant.AddRigidBody("object", object_instance, models.object_spatial_inertia(scenario))
    object_props = _contact_properties(_OBJECT_FRICTION, None, 0.005, config.dissipation_s_per_m)
    if config.pad_contact == "spheres":   # pad-object point contacts: both sides' stiffness set (combined in series)
        object_props.AddProperty("material", "point_contact_stiffness", config.point_stiffness_N_per_m)
    for index, (X_OG, shape) in enumerate(models.object_shapes(scenario)):
        plant.RegisterCollisionGeometry(object_body, X_OG, shape, f"piece{index}", object_props)
        plant.RegisterVisualGeometry(object_body, X_OG, shape, f"piece{index}", [0.2, 0.45, 0.85, 1.0])

    # One fixture slab per pusher, welded to the world at its station.
    fixture_ids = []
    count = len(scenario.pushers)
    for index, pusher in enumerate(scenario.pushers):
        X_OF, box = models.fixture_slab(scenario, pusher, config.layout)
        X_WF = RigidTransform(config.layout.hover_position(index, count)) @ X_OF
        mu_pair = pusher.friction * config.fixture_friction_margin
        props = _contact_properties(partner_friction(mu_pair), config.fixture_modulus_Pa, 0.01,
                                    config.dissipation_s_per_m)
        fixture_ids.append(plant.RegisterCollisionGeometry(
            plant.world_body(), X_WF, box, f"fixture_{pusher.name}", props))
        plant.RegisterVisualGeometry(plant.world_body(), X_WF, box, f"fixture_{pusher.name}",
                                     [0.45, 0.45, 0.45, 1.0])

    # Actuators: the arm under stiff joint PD, the fingers force-limited towards closed.
    per_finger_N = budget / (2.0 * mu_s)
    for name in panda.ARM_JOINTS:
        actuator = plant.AddJointActuator(name, plant.GetJointByName(name, panda_instance),
                                          config.arm_effort_limit_Nm)
        actuator.set_controller_gains(PdControllerGains(p=config.arm_kp, d=config.arm_kd))
    for name in panda.FINGER_JOINTS:
        actuator = plant.AddJointActuator(name, plant.GetJointByName(name, panda_instance), per_finger_N)
        actuator.set_controller_gains(PdControllerGains(p=config.finger_kp, d=config.finger_kd))
    plant.Finalize()

    manager = scene_graph.collision_filter_manager()
    manager.Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(pad_ids), GeometrySet(fixture_ids)))

    # Control plant: the arm alone (DiffIK's output size must be 7), with the same pad frame.
    control_plant = MultibodyPlant(0.0)
    control_instance = Parser(control_plant).AddModelsFromString(
        panda.panda_urdf(pads, arm_only=True), "urdf")[0]
    control_plant.WeldFrames(control_plant.world_frame(),
                             control_plant.GetFrameByName("panda_link0", control_instance))
    control_pad_frame = control_plant.AddFrame(FixedOffsetFrame(
        "pad_centre", control_plant.GetFrameByName("panda_hand", control_instance),
        RigidTransform([0, 0, pads.pad_centre_z_m])))
    control_plant.Finalize()

    params = DifferentialInverseKinematicsParameters(7, 7)
    velocity_limit = panda.ARM_VELOCITY_LIMIT * config.joint_velocity_scale
    params.set_joint_velocity_limits((-velocity_limit, velocity_limit))
    params.set_joint_position_limits((panda.ARM_POSITION_LOWER, panda.ARM_POSITION_UPPER))
    params.set_nominal_joint_position(panda.HOME_Q)
    params.set_joint_centering_gain(0.1 * np.eye(7))
    diffik = builder.AddSystem(DifferentialInverseKinematicsIntegrator(
        control_plant, control_plant.world_frame(), control_pad_frame, config.ik_time_step_s, params))
    diffik.set_name("diffik")
    pose_source = builder.AddSystem(GripperPoseSource(PadTrajectory(0.0, np.zeros(3), 0.0)))
    pose_source.set_name("pad_pose_source")
    builder.Connect(pose_source.get_output_port(), diffik.GetInputPort("X_AE_desired"))
    interpolator = builder.AddSystem(StateInterpolatorWithDiscreteDerivative(7, config.ik_time_step_s))
    builder.Connect(diffik.GetOutputPort("joint_positions"), interpolator.get_input_port())
    # [q_arm, v_arm] (14) -> desired state (18, actuator order [q_arm, q_fingers, v_arm, v_fingers]);
    # the finger targets are 0 (closed), which the effort limit turns into a constant pinch force.
    selector = np.zeros((18, 14))
    selector[0:7, 0:7] = np.eye(7)
    selector[9:16, 7:14] = np.eye(7)
    gain = builder.AddSystem(MatrixGain(selector))
    builder.Connect(interpolator.get_output_port(), gain.get_input_port())
    builder.Connect(gain.get_output_port(), plant.get_desired_state_input_port(panda_instance))

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / 30))
    diagram = builder.Build()
    return Station(scenario=scenario, config=config, pads=pads, diagram=diagram, plant=plant,
                   scene_graph=scene_graph, panda_instance=panda_instance, object_body=object_body,
                   pad_frame=pad_frame, control_plant=control_plant, control_pad_frame=control_pad_frame,
                   pose_source=pose_source, diffik=diffik, interpolator=interpolator,
                   meshcat=meshcat, visualizer=visualizer)


def check_held(station: Station, X_WO: RigidTransform, X_WS: RigidTransform, state, t: float, phase: str) -> None:
    """Raises SimulationError when the object is no longer held (the simulation diverged): `state` is the
    measured in-grasp pose, X_WO and X_WS the object's and the pad frame's poses at time t."""
    scenario = station.scenario
    if not np.all(np.isfinite(state)):
        raise SimulationError(f"t = {t:.3f} s ({phase}): the simulated state is not finite")
    offset = (X_WS.inverse() @ X_WO).translation()[1]
    if abs(offset) > scenario.object.thickness_m / 2:
        raise SimulationError(
            f"t = {t:.3f} s ({phase}): the object left the pinch (its mid-plane is "
            f"{offset * 1e3:.1f} mm from the pads' mid-plane; the pads hold it within "
            f"{scenario.object.thickness_m * 500:.1f} mm)")
    vertices = scenario.object.vertices
    if (not geometry.contains(vertices, state[None, :2])[0]
            and geometry.distance_to_boundary(vertices, state[None, :2])[0] > station.pads.radius_m):
        # Off the object by more than a pad radius: the pads no longer touch it.
        raise SimulationError(
            f"t = {t:.3f} s ({phase}): the object slid out of the grasp: the pad centre is at "
            f"({state[0] * 1e3:.1f}, {state[1] * 1e3:.1f}) mm in the object frame, off the object")
    tilt = math.acos(max(-1.0, min(1.0, X_WO.rotation().matrix()[1, 1])))
    if tilt > 0.3:
        raise SimulationError(
            f"t = {t:.3f} s ({phase}): the object tilted {math.degrees(tilt):.0f} deg out of the task plane")


def solve_arm_configuration(station: Station, X_WS: RigidTransform, q_guess=None) -> np.ndarray:
    """Arm joint positions (7,) that put the pad frame at X_WS (InverseKinematics + SNOPT/IPOPT)."""
    plant = station.control_plant
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(station.control_pad_frame, np.zeros(3), plant.world_frame(),
                             X_WS.translation() - 1e-5, X_WS.translation() + 1e-5)
    ik.AddOrientationConstraint(station.control_pad_frame, RotationMatrix(), plant.world_frame(),
                                X_WS.rotation(), 1e-4)
    q_guess = panda.HOME_Q if q_guess is None else q_guess
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(7) * 0.01, panda.HOME_Q, ik.q())
    prog.SetInitialGuess(ik.q(), q_guess)
    result = Solve(prog)
    if not result.is_success():
        raise SimulationError(
            f"no arm configuration puts the pad at {np.round(X_WS.translation(), 4).tolist()} m "
            f"(IK status {result.get_solution_result()}); the station layout is out of the Panda's reach")
    return result.GetSolution(ik.q())


def frame_camera(meshcat: Meshcat, station: Station) -> None:
    """Points Meshcat's camera at the stations from the front-right, above the task plane."""
    layout = station.config.layout
    target = np.array([layout.hover_x_m - 0.05, 0.0, layout.hover_z_m])
    meshcat.SetCameraPose(target + np.array([0.75, -0.85, 0.45]), target)
