"""From a plan to the gripper's world motion, simulated, with the in-grasp pose logged throughout.

Per segment (mechanics.md 6.3), on the segment pusher's station (drake_prepush.systems.models):
1. transfer (only when the pusher changes): slide the held object along world y to the station's
   hover pose, `gap_m` clear of the slab;
2. approach: move the object along -normal until its face meets the slab, plus `preload_m`;
3. push: the object stays still, so the pad frame's world path is X_WS(t) = X_WO * X_OS(P(t)) with
   P(t) linear in time, i.e. the plan's constant state-rate twist rotated into the world and applied
   about the pad centre. It is slowed (|v| <= max_pad_speed, |omega| <= max_angular_rate) to stay
   quasi-static;
4. retract along +normal back to hover, when the next segment uses another pusher or at the end.

Two modes:
* `open`: each push executes twist * duration_s (stretched in time) from wherever the pad is. Errors
  (the preload's slip, the arm's deflection under the ~40 N friction load) accumulate.
* `closed` (default): each push aims at the plan's end_state from the measured in-grasp pose, and
  after the push up to `corrections` short pushes add `correction_gain` of the measured shortfall, projected on the
  pusher's motion cone at the measured state (the exact cone, or cone{edges} when the exact one
  cannot help; see Executor._in_cone), so a correction never asks the object to leave the face.
  The shortfall is mostly the arm's PD deflection: the commanded pad runs ahead of the real one by
  about budget / stiffness when sliding stops. This is feedback on the in-grasp pose at segment
  ends, as a motion-capture system gives on a real robot; the motion between measurements is still
  the plan's (linear in (x, z, theta)).

In closed mode the last segment's push and corrections aim at the goal itself (`last_target`), so a
plan that stops short of it by up to its epsilon is finished by the feedback; `tracking` in
sim_eval (the distance to the plan's own final state) then includes that difference.

When the last pusher's cone cannot close the remaining error (more than `finish_tolerance`, by
default the plan's epsilon), but another pusher's cone at the measured state holds a displacement that
removes at least half of it, the executor finishes there: retract, transfer, approach, corrections
aimed at the goal (`finish_elsewhere`, Executor._finish_elsewhere, recorded in ExecutionResult.finish).
Those corrections start from a fresh approach, where short commands move the pad less than commanded
(20-70 % measured) while the arm's PD deflection builds up, so each is scaled by the inverse of the
fraction the previous one achieved (at most 3x; `correction_adapt`: "finish" by default, "always" for
every segment's corrections, "never"). Measured on 30 plans (the 15 of sim_eval and the 15 of `prepush
experiment simulation`, 24-sphere pads): success at 5e-4 26/30 without the finish, 27/30 with it (the
default), 27/30 with the scaling on every correction too; a transfer itself moves the state by up to
3e-4 (the held object creeps off the faces), so a finish below the plan's epsilon would risk a success.

A segment that plans no motion (a zero twist, as the relaxation leaves on some pusher) is skipped:
executing it would only transfer the object to that pusher's station and back, off the faces.

The final state is measured at the end of the plan (after the last push, the arm relaxed, the object
still on the last face; [P] describes no retract); the state after the retract is reported as well.

The in-grasp pose P = (x, z, theta) is always measured from the simulated poses: the pad centre S
expressed in the object frame O, and the in-plane angle of R_OS (drake_prepush.systems.station).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from scipy.optimize import nnls
from pydrake.systems.analysis import Simulator

from drake_prepush import geometry, mechanics
from drake_prepush.systems.planfile import ExecutablePlan
from drake_prepush.systems.station import (
    SimulationError, Station, in_plane_angle, pad_rotation, solve_arm_configuration)

SUCCESS_THRESHOLDS = (5e-4, 6e-3)
# Non-negative weights of a pusher's four edge wrenches, on the simplex (step 1/12): 455 rays.
_WRENCH_LATTICE = np.array([(i, j, k, 12 - i - j - k) for i in range(13) for j in range(13 - i)
                            for k in range(13 - i - j)], dtype=float) / 12.0      # strict and standard eps of [P] Sec. VI-B (mechanics.md 4.1)


@dataclass(frozen=True)
class ExecutionConfig:
    mode: str = "closed"                # "closed" or "open" (module docstring)
    max_pad_speed_mps: float = 0.01     # quasi-static push speed of the pad relative to the object
    max_angular_rate_radps: float = 0.1
    approach_speed_mps: float = 0.02
    retract_speed_mps: float = 0.05
    transfer_speed_mps: float = 0.3     # off the faces the held object creeps in the grasp (SAP), so be quick
    relax_s: float = 0.1
    preload_m: float = 0.0002           # how far past first contact the approach commands the face
    settle_s: float = 0.3               # initial hold so the pinch reaches its force
    hold_s: float = 0.15                # pause after a motion before measuring
    final_hold_s: float = 0.05
    corrections: int = 4
    # Fraction of the measured error a correction aims to remove. A cone is one-sided: a shortfall can
    # be pushed on, an overshoot often not, so undershooting corrections converge where full ones
    # overshoot (sim_eval, 15 pairs: 0.6 with 4 corrections 13/15 at 5e-4, 1.0 with 3 11/15).
    correction_gain: float = 0.6
    correction_adapt: str = "finish"    # scale each correction by the previous one's achieved fraction
                                        # (_correct): "never", "finish" (the finish's corrections only) or "always"
    correction_cone: str = "either"     # "exact" or "either" (exact, else polyhedral), see _in_cone
    projection_metric: str = "goal"     # "goal" (d's weights) or "cone" (mechanics.scaling), see _in_cone
    correction_tolerance: float = 5e-5  # goal-distance units (m); below this no correction
    log_period_s: float = 0.02
    realtime_rate: float = 0.0          # 0: as fast as possible
    last_target: str = "goal"           # closed mode, last segment: "goal" or "plan" (its planned end state)
    skip_still_segments: bool = True    # a segment that plans no motion (zero twist) is not executed: no
                                        # transfer to its pusher, during which the object creeps in the grasp
    finish_elsewhere: bool = True       # closed mode: finish on another pusher when the last one's cone
                                        # cannot close the remaining error (Executor._finish_elsewhere)
    finish_tolerance: float | None = None  # goal-distance units (m): at or below this the run is done as it
                                        # is; None: the plan's epsilon (its scenario's problem.epsilon)


@dataclass
class SegmentReport:
    index: int
    pusher: str
    planned_start: list
    planned_end: list
    achieved_start: list                # measured at the start of the push (after approach)
    achieved_end: list                  # measured after the push (and its corrections)
    corrections_used: int
    deviation: float                    # d(achieved_end, planned_end)
    skipped: bool = False               # a still segment, not executed (ExecutionConfig.skip_still_segments)


@dataclass
class ExecutionResult:
    scenario: str
    mode: str
    start: list
    goal: list
    achieved_initial: list              # after the grasp settled
    final_state: list                   # at the end of the plan: after the last push, arm relaxed
    goal_distance: float                # d(final_state, goal)
    success: dict                       # {"5e-04": bool, "6e-03": bool}
    segments: list
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float
    failure: str | None = None
    released_state: list = field(default_factory=list)   # after the retract, off every face
    released_goal_distance: float = float("nan")
    finish: dict = field(default_factory=dict)   # the final correction on another pusher, if one ran
    log: list = field(default_factory=list)   # rows, see LOG_COLUMNS

    def to_dict(self) -> dict:
        data = asdict(self)
        data["log_columns"] = list(LOG_COLUMNS)
        return data

    def write(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))


LOG_COLUMNS = ("t_s", "phase", "x_m", "z_m", "theta_rad", "object_x_m", "object_y_m", "object_z_m",
               "object_angle_rad", "command_x_m", "command_y_m", "command_z_m", "command_angle_rad")


def _state_pose(state, y_offset: float = 0.0) -> RigidTransform:
    """X_OS for an in-grasp state (x, z, theta)."""
    return RigidTransform(pad_rotation(state[2]), [state[0], y_offset, state[1]])


def _pose_state(X_OS: RigidTransform) -> np.ndarray:
    p = X_OS.translation()
    return np.array([p[0], p[2], in_plane_angle(X_OS.rotation())])


class Executor:
    """Runs plans on a built station. One executor runs one plan (the simulator is not reset)."""

    def __init__(self, station: Station, config: ExecutionConfig | None = None):
        self.station = station
        self.config = config or ExecutionConfig()
        if self.config.mode not in ("closed", "open"):
            raise ValueError(f"mode = {self.config.mode!r}: expected 'closed' or 'open'")
        if self.config.last_target not in ("goal", "plan"):
            raise ValueError(f"last_target = {self.config.last_target!r}: expected 'goal' or 'plan'")
        if self.config.finish_tolerance is not None and not self.config.finish_tolerance >= 0:
            raise ValueError(f"finish_tolerance = {self.config.finish_tolerance!r}: expected a goal distance >= 0 "
                             f"or None (the plan's epsilon)")
        if self.config.correction_adapt not in ("never", "finish", "always"):
            raise ValueError(f"correction_adapt = {self.config.correction_adapt!r}: expected 'never', 'finish' "
                             f"or 'always'")
        self.simulator = Simulator(station.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = station.plant.GetMyMutableContextFromRoot(self.context)
        self.trajectory = station.pose_source.trajectory
        self.log: list = []
        self.on_phase = None                # progress hook: on_phase(phase name, sim time s) at each change
        self.phase = "init"
        self.wall_s = 0.0
        self.weights = station.scenario.weights

    @property
    def phase(self) -> str:
        return self._phase

    @phase.setter
    def phase(self, name: str) -> None:
        self._phase = name
        if self.on_phase is not None:
            self.on_phase(name, self.context.get_time())

    # ---- measurement -------------------------------------------------------------------------
    def object_pose(self) -> RigidTransform:
        return self.station.plant.EvalBodyPoseInWorld(self.plant_context, self.station.object_body)

    def pad_pose(self) -> RigidTransform:
        return self.station.pad_frame.CalcPoseInWorld(self.plant_context)

    def in_grasp(self) -> np.ndarray:
        """(x, z, theta): the pad centre S in O and the relative angle, from the simulated poses."""
        return _pose_state(self.object_pose().inverse() @ self.pad_pose())

    def _record(self) -> None:
        X_WO = self.object_pose()
        state = _pose_state(X_WO.inverse() @ self.pad_pose())
        command, command_angle = self.trajectory.value(self.context.get_time())
        p = X_WO.translation()
        self.log.append([round(self.context.get_time(), 6), self.phase, *state.tolist(), *p.tolist(),
                         in_plane_angle(X_WO.rotation() @ pad_rotation(0.0)), *command.tolist(),
                         command_angle])
        self._check(X_WO, state)

    def _check(self, X_WO: RigidTransform, state: np.ndarray) -> None:
        """Raises SimulationError when the object is no longer held (the simulation diverged)."""
        scenario = self.station.scenario
        t = self.context.get_time()
        if not np.all(np.isfinite(state)):
            raise SimulationError(f"t = {t:.3f} s ({self.phase}): the simulated state is not finite")
        X_SO = self.pad_pose().inverse() @ X_WO
        offset = X_SO.translation()[1]
        if abs(offset) > scenario.object.thickness_m / 2:
            raise SimulationError(
                f"t = {t:.3f} s ({self.phase}): the object left the pinch (its mid-plane is "
                f"{offset * 1e3:.1f} mm from the pads' mid-plane; the pads hold it within "
                f"{scenario.object.thickness_m * 500:.1f} mm)")
        vertices = scenario.object.vertices
        if (not geometry.contains(vertices, state[None, :2])[0]
                and geometry.distance_to_boundary(vertices, state[None, :2])[0] > self.station.pads.radius_m):
            # Off the object by more than a pad radius: the pads no longer touch it.
            raise SimulationError(
                f"t = {t:.3f} s ({self.phase}): the object slid out of the grasp: the pad centre is at "
                f"({state[0] * 1e3:.1f}, {state[1] * 1e3:.1f}) mm in the object frame, off the object")
        tilt = math.acos(max(-1.0, min(1.0, X_WO.rotation().matrix()[1, 1])))
        if tilt > 0.3:
            raise SimulationError(
                f"t = {t:.3f} s ({self.phase}): the object tilted {math.degrees(tilt):.0f} deg out of the "
                f"task plane")

    def advance_to(self, end_time_s: float) -> None:
        period = self.config.log_period_s
        started = time.perf_counter()
        try:
            while self.context.get_time() < end_time_s - 1e-9:
                target = min(end_time_s, self.context.get_time() + period)
                try:
                    self.simulator.AdvanceTo(target)
                except RuntimeError as error:
                    raise SimulationError(
                        f"t = {self.context.get_time():.3f} s ({self.phase}): the simulator failed: "
                        f"{str(error).splitlines()[0]}") from None
                self._record()
        finally:
            self.wall_s += time.perf_counter() - started

    # ---- commands ----------------------------------------------------------------------------
    def _command_now(self):
        return self.trajectory.value(self.context.get_time())

    def _restart_from_command(self):
        position, angle = self._command_now()
        self.trajectory.restart(self.context.get_time(), position, angle)
        return position, angle

    def _move_object_to(self, position_W, duration_s: float) -> None:
        """Moves the held object (world-aligned) to `position_W`, keeping the measured in-grasp pose."""
        state = self.in_grasp()
        X_OS = self.object_pose().inverse() @ self.pad_pose()
        X_WS = RigidTransform(np.asarray(position_W, float)) @ _state_pose(state, X_OS.translation()[1])
        self._restart_from_command()
        end = self.trajectory.append(max(duration_s, 0.05), X_WS.translation(),
                                     in_plane_angle(X_WS.rotation()), "smooth")
        self.advance_to(end)

    def _relax(self) -> None:
        """Brings the command to the pad's actual pose, so the arm pushes no more."""
        X_WS = self.pad_pose()
        self._restart_from_command()
        end = self.trajectory.append(self.config.relax_s, X_WS.translation(),
                                     in_plane_angle(X_WS.rotation()), "smooth")
        self.advance_to(end)

    def _hold(self, duration_s: float) -> None:
        self.advance_to(self.context.get_time() + duration_s)

    def _push(self, X_WO: RigidTransform, command_from, command_to, y_offset: float) -> None:
        """Linear (constant twist) pad motion from one relative state to another, about the pad centre."""
        delta = np.asarray(command_to) - np.asarray(command_from)
        cfg = self.config
        duration = max(float(np.hypot(delta[0], delta[1])) / cfg.max_pad_speed_mps,
                       abs(float(delta[2])) / cfg.max_angular_rate_radps, 0.1)
        X_WS = X_WO @ _state_pose(command_to, y_offset)
        self._restart_from_command()
        end = self.trajectory.append(duration, X_WS.translation(),
                                     in_plane_angle(X_WS.rotation()), "linear")
        self.advance_to(end)

    def _in_cone(self, pusher_index: int, state, delta) -> np.ndarray:
        """The displacement nearest `delta` that the pusher's exact motion cone allows at `state`: a
        push along it keeps the object at rest on the fixture, by the planner's mechanics (a
        correction outside the cone would make the object slide or pivot on the face instead).

        The exact cone (mechanics.exact_cone_twists; under gravity cone{edges} is too large) is a
        union of rays; this takes the best ray over a lattice of pusher-wrench weights and the best
        non-negative length along it. "Best" in the goal distance's weights (lambda_s on x, z;
        lambda_theta on theta), not the cone's scaled metric, which counts 0.01 rad as only 0.03 mm
        (r e = 3 mm) and would leave the angle uncorrected.
        """
        scenario = self.station.scenario
        if mechanics.grasp_margin(scenario, np.asarray(state)[:2]) <= 0:
            return np.zeros(3)
        if self.config.projection_metric == "goal":
            metric = np.array([self.weights.lambda_s, self.weights.lambda_s, self.weights.lambda_theta])
        else:
            metric = mechanics.scaling(scenario)
        rays = mechanics.exact_cone_twists(scenario, pusher_index, np.asarray(state)[:2], _WRENCH_LATTICE)
        weighted = rays * metric
        target = np.asarray(delta, float) * metric
        lengths = np.maximum(weighted @ target, 0.0) / np.einsum("ij,ij->i", weighted, weighted)
        residual = np.linalg.norm(weighted * lengths[:, None] - target, axis=1)
        best = int(np.argmin(residual))
        exact_step, exact_residual = rays[best] * lengths[best], float(residual[best])
        if self.config.correction_cone == "exact":
            return exact_step
        # "either": cone{edges} as well (mechanics.md 2.5, the paper's polyhedral cone), when the
        # exact cone cannot remove half of what it can; measured better on the floor, where under
        # gravity the exact cone leaves little room to move the pad sideways.
        solution = mechanics.edge_solution(scenario, scenario.pushers[pusher_index], np.asarray(state)[:2])
        weights, poly_residual = nnls((solution.twists * metric).T, target)
        norm = float(np.linalg.norm(target))
        if norm - exact_residual >= 0.5 * (norm - poly_residual):
            return exact_step
        return weights @ solution.twists

    def _correct(self, pusher_index: int, target_state, X_WO: RigidTransform, y_offset: float,
                 label: str, adapt: bool = False) -> tuple[int, list]:
        """Up to `corrections` short pushes towards `target_state` on the pusher's face, each
        `correction_gain` of the measured error projected on the motion cone at the measured state
        (`_in_cone`). With `adapt`, a push is scaled by the inverse of the fraction of its command
        that the previous one achieved (along its command, clipped to [1/3, 1]): short commands move
        the pad less than commanded while the arm's PD deflection builds up.
        Returns (corrections used, goal distance to the target before each)."""
        cfg = self.config
        used, trace, efficiency = 0, [], 1.0
        zero = np.zeros(3)
        metric = np.array([self.weights.lambda_s, self.weights.lambda_s, self.weights.lambda_theta])
        for attempt in range(1, cfg.corrections + 1):
            state = self.in_grasp()
            error = target_state - state
            trace.append(float(self.weights.goal_distance(error, zero)))
            if trace[-1] <= cfg.correction_tolerance:
                break
            step = self._in_cone(pusher_index, state, cfg.correction_gain * error)
            if self.weights.goal_distance(step, zero) <= cfg.correction_tolerance:
                break                  # the cone allows no useful correction from here
            used = attempt
            self.phase = f"{label} correction {used}"
            command = self._command_state(X_WO)
            scaled = step / efficiency
            self._push(X_WO, command, command + scaled, y_offset)
            self._hold(cfg.hold_s)
            if adapt:
                moved = (self.in_grasp() - state) * metric
                asked = scaled * metric
                efficiency = float(np.clip(moved @ asked / (asked @ asked), 1.0 / 3.0, 1.0))
        return used, trace

    def _go_to_face(self, pusher_index: int, current: int) -> None:
        """Transfer to `pusher_index`'s station (if the object is at another one), approach its face
        with the preload and let the contact settle."""
        st, cfg = self.station, self.config
        pusher = st.scenario.pushers[pusher_index]
        if pusher_index != current:
            self.phase = f"transfer to {pusher.name}"
            distance = float(np.linalg.norm(st.station_hover(pusher_index) - self.object_pose().translation()))
            self._move_object_to(st.station_hover(pusher_index), 1.5 * distance / cfg.transfer_speed_mps)
        self.phase = f"approach {pusher.name}"
        normal_W = np.array([pusher.normal[0], 0.0, pusher.normal[1]])
        gap = st.config.layout.gap_m
        self._move_object_to(st.station_hover(pusher_index) - normal_W * (gap + cfg.preload_m),
                             1.5 * (gap + cfg.preload_m) / cfg.approach_speed_mps)
        self._hold(cfg.hold_s)

    def _finish_elsewhere(self, goal, pusher_index: int, result: "ExecutionResult") -> int:
        """After the last segment (closed mode): when the measured state is still more than
        `finish_tolerance` from the goal and the motion cone of another pusher, at that state, holds
        a displacement that removes at least half of the error (the last pusher's corrections stopped
        where its own cone could not), retract, transfer to that pusher, approach its face and push up
        to `corrections` corrections (each `correction_gain` of the measured error, projected on its
        cone) aimed at the goal, then relax. Returns the pusher whose face the object ends on.
        Recorded in result.finish."""
        cfg, st = self.config, self.station
        pushers = st.scenario.pushers
        state = self.in_grasp()
        error = np.asarray(goal, float) - state
        before = self.weights.goal_distance(error, np.zeros(3))
        tolerance = st.scenario.problem.epsilon if cfg.finish_tolerance is None else cfg.finish_tolerance
        if before <= tolerance:
            return pusher_index
        options = [(self.weights.goal_distance(error - self._in_cone(m, state, error), np.zeros(3)), m)
                   for m in range(len(pushers)) if m != pusher_index]
        if not options:
            return pusher_index
        predicted, chosen = min(options)
        if predicted > 0.5 * before:
            return pusher_index
        gap = st.config.layout.gap_m
        self.phase = f"retract {pushers[pusher_index].name}"
        self._move_object_to(st.station_hover(pusher_index), 1.5 * (gap + cfg.preload_m) / cfg.retract_speed_mps)
        self._go_to_face(chosen, pusher_index)
        X_WO = self.object_pose()
        y_offset = (X_WO.inverse() @ self.pad_pose()).translation()[1]
        arrived = self.in_grasp()
        # These corrections start from a fresh approach, with no PD deflection built up by a push.
        used, trace = self._correct(chosen, np.asarray(goal, float), X_WO, y_offset,
                                    f"finish ({pushers[chosen].name})", cfg.correction_adapt != "never")
        self.phase = f"relax {pushers[chosen].name}"
        self._relax()
        result.finish = {"pusher": pushers[chosen].name, "distance_before": float(before),
                         "predicted": float(predicted),
                         "distance_on_arrival": float(self.weights.goal_distance(arrived, goal)),
                         "corrections_used": used, "distances": trace,
                         "distance_after": float(self.weights.goal_distance(self.in_grasp(), goal))}
        return chosen

    @staticmethod
    def _still(segment) -> bool:
        """True when the segment plans no motion of the pad (its twist is zero)."""
        return not np.any(np.asarray(segment.twist, float) * segment.duration_s)

    def _command_state(self, X_WO: RigidTransform):
        position, angle = self._command_now()
        return _pose_state(X_WO.inverse() @ RigidTransform(pad_rotation(angle), position))

    # ---- the run -----------------------------------------------------------------------------
    def initialise(self, start_state, pusher_index: int) -> None:
        """Object at the hover pose of `pusher_index`'s station, in the grasp at `start_state`."""
        st = self.station
        X_WO = RigidTransform(st.station_hover(pusher_index))
        X_WS = X_WO @ _state_pose(start_state)
        q0 = solve_arm_configuration(st, X_WS)
        plant = st.plant
        thickness = st.scenario.object.thickness_m
        # Pads 0.1 mm into the faces so the pinch acts from the first step.
        q_fingers = [thickness / 2 - 1e-4] * 2
        plant.SetPositions(self.plant_context, st.panda_instance, np.concatenate([q0, q_fingers]))
        plant.SetFreeBodyPose(self.plant_context, st.object_body, X_WO)
        st.diffik.SetPositions(st.diffik.GetMyMutableContextFromRoot(self.context), q0)
        st.interpolator.set_initial_position(st.interpolator.GetMyMutableContextFromRoot(self.context), q0)
        self.trajectory.restart(0.0, X_WS.translation(), in_plane_angle(X_WS.rotation()))
        if self.config.realtime_rate > 0:
            self.simulator.set_target_realtime_rate(self.config.realtime_rate)
        self.simulator.Initialize()
        self._record()

    def run(self, plan: ExecutablePlan) -> ExecutionResult:
        """Executes the plan. On divergence, raises SimulationError with `.result` set to the partial result."""
        st, cfg = self.station, self.config
        scenario = st.scenario
        segments = plan.segments
        # The segments that move the pad; a still one (the relaxation's zero step on some pusher) would
        # only cost a transfer and an approach, off the faces, where the held object creeps (see below).
        moving = [not (cfg.skip_still_segments and self._still(segment)) for segment in segments]
        active = [index for index, flag in enumerate(moving) if flag]
        first = segments[active[0]].pusher if active else 0
        reports: list = []
        result = ExecutionResult(
            scenario=scenario.name, mode=cfg.mode, start=plan.start.tolist(), goal=plan.goal.tolist(),
            achieved_initial=[], final_state=[], goal_distance=float("nan"), success={},
            segments=reports, sim_time_s=0.0, wall_time_s=0.0, realtime_factor=float("nan"), log=self.log)
        try:
            self.phase = "settle"
            self.initialise(plan.start, first)
            self._hold(cfg.settle_s)
            result.achieved_initial = self.in_grasp().tolist()
            current = first
            previous = None                     # the last executed segment
            for index, segment in enumerate(segments):
                pusher = scenario.pushers[segment.pusher]
                if not moving[index]:
                    state = self.in_grasp()
                    reports.append(SegmentReport(
                        index=index, pusher=pusher.name, planned_start=segment.start_state.tolist(),
                        planned_end=segment.end_state.tolist(), achieved_start=state.tolist(),
                        achieved_end=state.tolist(), corrections_used=0,
                        deviation=self.weights.goal_distance(state, segment.end_state), skipped=True))
                    continue
                following = next((i for i in active if i > index), None)
                gap = st.config.layout.gap_m
                contact_held = previous is not None and segments[previous].pusher == segment.pusher
                previous = index
                if not contact_held:
                    self._go_to_face(segment.pusher, current)
                    current = segment.pusher
                self.phase = f"push {index} ({pusher.name})"
                X_WO = self.object_pose()
                y_offset = (X_WO.inverse() @ self.pad_pose()).translation()[1]
                measured = self.in_grasp()
                achieved_start = measured.copy()
                if cfg.mode == "closed":
                    # Aim at the plan's end state from the measured one: the plan's own twist
                    # when nothing went wrong, nearly so otherwise (errors are ~1e-3 against
                    # segments of ~1e-2); the corrections below stay strictly in the cone.
                    target_state = segment.end_state
                    if cfg.last_target == "goal" and following is None:
                        # The last push and its corrections aim at the goal itself: a plan that
                        # stops short of it (by up to epsilon) is finished by the feedback.
                        target_state = plan.goal
                    command_to = self._command_state(X_WO) + (target_state - measured)
                else:
                    target_state = measured + segment.twist * segment.duration_s
                    command_to = target_state
                command = self._command_state(X_WO)
                self._push(X_WO, command, command_to, y_offset)
                self._hold(cfg.hold_s)
                used = 0
                if cfg.mode == "closed":
                    used, _ = self._correct(segment.pusher, target_state, X_WO, y_offset,
                                            f"push {index} ({pusher.name})", cfg.correction_adapt == "always")
                achieved_end = self.in_grasp()
                reports.append(SegmentReport(
                    index=index, pusher=pusher.name, planned_start=segment.start_state.tolist(),
                    planned_end=segment.end_state.tolist(), achieved_start=achieved_start.tolist(),
                    achieved_end=achieved_end.tolist(), corrections_used=used,
                    deviation=self.weights.goal_distance(achieved_end, segment.end_state)))
                last = following is None
                if last or segments[following].pusher != segment.pusher:
                    # Let the arm's PD deflection (the command runs ahead of the pad by about
                    # budget / stiffness) go before leaving the face: released during the retract,
                    # it would spring the pad back while the face still holds the object, a slip.
                    self.phase = f"relax {pusher.name}"
                    self._relax()
                    at = segment.pusher
                    if last and cfg.mode == "closed" and cfg.finish_elsewhere:
                        at = self._finish_elsewhere(plan.goal, segment.pusher, result)
                    if last:
                        # The plan ends here, on its last face, the arm no longer pushing ([P]
                        # measures the pose at the end of the trajectory and describes no retract).
                        final = self.in_grasp()
                        result.final_state = final.tolist()
                        result.goal_distance = self.weights.goal_distance(final, plan.goal)
                        result.success = {f"{eps:.0e}": bool(result.goal_distance <= eps)
                                          for eps in SUCCESS_THRESHOLDS}
                    self.phase = f"retract {scenario.pushers[at].name}"
                    self._move_object_to(st.station_hover(at), 1.5 * (gap + cfg.preload_m) / cfg.retract_speed_mps)
            # Released: held only by the pads, off every face. Measured soon, as the object creeps in
            # the grasp under its gravity torque (an artefact of SAP's regularised friction: ~7 mrad/s
            # at a third of the torsional limit with the default pad mesh, none in real friction).
            self.phase = "final hold"
            self._hold(cfg.final_hold_s)
            released = self.in_grasp()
            result.released_state = released.tolist()
            result.released_goal_distance = self.weights.goal_distance(released, plan.goal)
            if not active:
                result.final_state, result.goal_distance = result.released_state, result.released_goal_distance
                result.success = {f"{eps:.0e}": bool(result.goal_distance <= eps) for eps in SUCCESS_THRESHOLDS}
        except SimulationError as error:
            result.failure = str(error)
            error.result = result
            raise
        finally:
            result.sim_time_s = self.context.get_time()
            result.wall_time_s = self.wall_s
            result.realtime_factor = result.sim_time_s / self.wall_s if self.wall_s > 0 else float("nan")
        return result
