"""From a plan to the gripper's world motion, simulated, with the in-grasp pose logged throughout.

Per segment (docs/mechanics.md, execution), on the segment pusher's station (drake_prepush.systems.models),
`Executor.run` goes through these phases, one method each:
1. transfer (only when the pusher changes): slide the held object along world y to the station's
   hover pose, `gap_m` clear of the slab;
2. approach: move the object along -normal until its face meets the slab, plus `preload_m`;
3. push: the object stays still, so the pad frame's world path is X_WS(t) = X_WO * X_OS(P(t)) with
   P(t) linear in time, i.e. the plan's constant state-rate twist rotated into the world and applied
   about the pad centre. It is slowed (|v| <= Speeds.push_mps, |omega| <= Speeds.angular_radps) to
   stay quasi-static; in closed mode corrections follow (drake_prepush.systems.correction);
4. relax, then retract along +normal back to hover, when the next segment uses another pusher or at
   the end; after the last segment (closed mode) possibly a finish on another pusher.

Three modes:
* `open`: each push executes twist * duration_s (stretched in time) from wherever the pad is. Errors
  (the preload's slip, the arm's deflection under the ~40 N friction load) accumulate.
* `closed` (default): each push aims at the plan's end_state from the measured in-grasp pose, and
  after the push up to `Corrections.count` short pushes correct the measured shortfall within the
  pusher's motion cone (drake_prepush.systems.correction). This is feedback on the in-grasp pose at
  segment ends, as a motion-capture system gives on a real robot; the motion between measurements is
  still the plan's (linear in (x, z, theta)).
* `replan`: closed mode, and the remainder of the plan is planned again from the measured pose after
  each push and whenever the pose leaves a tube around the push's path (drake_prepush.systems.replan).

The executor's `model` is the scenario the controller believes (the planner's): the corrections and
re-plans use it, while the station may be built from a perturbed copy (systems.perturbation).

In closed mode the last segment's push and corrections aim at the goal itself (`last_target`), so a
plan that stops short of it by up to its epsilon is finished by the feedback; `tracking` in
sim_eval (the distance to the plan's own final state) then includes that difference.

A segment that plans no motion (a zero twist, as the relaxation leaves on some pusher) is skipped:
executing it would only transfer the object to that pusher's station and back, off the faces, where
the held object creeps in the grasp.

The final state is measured at the end of the plan (after the last push, the arm relaxed, the object
still on the last face; [P] describes no retract); the state after the retract is reported as well.

The in-grasp pose P = (x, z, theta) is always measured from the simulated poses: the pad centre S
expressed in the object frame O, and the in-plane angle of R_OS (drake_prepush.systems.station).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from drake_prepush.files import quote
from drake_prepush.systems import correction, replan
from drake_prepush.systems.correction import Corrections
from drake_prepush.errors import PrepushError
from drake_prepush.plan import ExecutablePlan
from drake_prepush.scenario import Scenario
from drake_prepush.systems.replan import Replanning
from drake_prepush.systems.report import (
    LOG_COLUMNS, SUCCESS_THRESHOLDS, ExecutionResult, SegmentReport, object_turn)
from drake_prepush.systems.station import (
    SimulationError, Station, check_held, in_plane_angle, pad_rotation, solve_arm_configuration)

MODES = ("closed", "open", "replan")
LAST_TARGETS = ("goal", "plan")
__all__ = ["ExecutionConfig", "ExecutionConfigError", "Executor", "Speeds", "Timing", "Corrections",
           "ExecutionResult", "SegmentReport", "LOG_COLUMNS", "SUCCESS_THRESHOLDS"]


class ExecutionConfigError(PrepushError, ValueError):
    """An execution setting is invalid; the message names the field, the value and what was expected."""


@dataclass(frozen=True)
class Speeds:
    push_mps: float = 0.01              # quasi-static push speed of the pad relative to the object
    angular_radps: float = 0.1          # quasi-static rotation rate of a push
    approach_mps: float = 0.02
    retract_mps: float = 0.05
    transfer_mps: float = 0.3           # off the faces the held object creeps in the grasp (SAP), so be quick


@dataclass(frozen=True)
class Timing:
    settle_s: float = 0.3               # initial hold so the pinch reaches its force
    hold_s: float = 0.15                # pause after a motion before measuring
    relax_s: float = 0.1                # the command brought to the pad's pose before leaving a face
    final_hold_s: float = 0.05          # after the last retract, before the released state is measured
    log_period_s: float = 0.02


@dataclass(frozen=True)
class ExecutionConfig:
    mode: str = "closed"                # "closed", "open" or "replan" (module docstring)
    last_target: str = "goal"           # closed mode, last segment: "goal" or "plan" (its planned end state)
    preload_m: float = 0.0002           # how far past first contact the approach commands the face
    realtime_rate: float = 0.0          # 0: as fast as possible
    speeds: Speeds = Speeds()
    timing: Timing = Timing()
    corrections: Corrections = Corrections()
    replanning: Replanning = Replanning()   # replan mode (drake_prepush.systems.replan)

    def __post_init__(self):
        for name, value, expected in (("mode", self.mode, MODES), ("last_target", self.last_target, LAST_TARGETS),
                                      ("corrections.cone", self.corrections.cone, correction.CONES)):
            if value not in expected:
                raise ExecutionConfigError(f"{name} = {quote(value)}: expected " + " or ".join(map(repr, expected)))


def _state_pose(state, y_offset: float = 0.0) -> RigidTransform:
    """X_OS for an in-grasp state (x, z, theta)."""
    return RigidTransform(pad_rotation(state[2]), [state[0], y_offset, state[1]])


def _pose_state(X_OS: RigidTransform) -> np.ndarray:
    p = X_OS.translation()
    return np.array([p[0], p[2], in_plane_angle(X_OS.rotation())])


class Executor:
    """Runs plans on a built station. One executor runs one plan (the simulator is not reset).
    `model`: the scenario the corrections and re-plans use (default the station's)."""

    def __init__(self, station: Station, config: ExecutionConfig | None = None, model: Scenario | None = None):
        self.station = station
        self.config = config or ExecutionConfig()
        self.model = model or station.scenario
        self.replans: list = []             # replan mode: ReplanRecord per re-plan
        self.watch = None                   # a callable; advance_to stops early when it returns True
        self.simulator = Simulator(station.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = station.plant.GetMyMutableContextFromRoot(self.context)
        self.trajectory = station.pose_source.trajectory
        self.log: list = []
        self.on_phase = None                # progress hook: on_phase(phase name, sim time s) at each change
        self.phase = "init"
        self.wall_s = 0.0
        self.weights = self.model.weights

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
        check_held(self.station, X_WO, self.pad_pose(), state, self.context.get_time(), self.phase)

    def advance_to(self, end_time_s: float) -> bool:
        """Simulates to `end_time_s`, logging; True when `watch` stopped it early."""
        period = self.config.timing.log_period_s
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
                if self.watch is not None and self.watch():
                    return True
            return False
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
        end = self.trajectory.append(self.config.timing.relax_s, X_WS.translation(),
                                     in_plane_angle(X_WS.rotation()), "smooth")
        self.advance_to(end)

    def _hold(self, duration_s: float) -> None:
        self.advance_to(self.context.get_time() + duration_s)

    def _push(self, X_WO: RigidTransform, command_from, command_to, y_offset: float) -> bool:
        """Linear (constant twist) pad motion from one relative state to another, about the pad centre."""
        delta = np.asarray(command_to) - np.asarray(command_from)
        cfg = self.config
        duration = max(float(np.hypot(delta[0], delta[1])) / cfg.speeds.push_mps,
                       abs(float(delta[2])) / cfg.speeds.angular_radps, 0.1)
        X_WS = X_WO @ _state_pose(command_to, y_offset)
        self._restart_from_command()
        end = self.trajectory.append(duration, X_WS.translation(),
                                     in_plane_angle(X_WS.rotation()), "linear")
        return self.advance_to(end)


    def _command_state(self, X_WO: RigidTransform):
        position, angle = self._command_now()
        return _pose_state(X_WO.inverse() @ RigidTransform(pad_rotation(angle), position))

    # ---- corrections (the policy is drake_prepush.systems.correction) -----------------------
    def _correct(self, pusher_index: int, target_state, X_WO: RigidTransform, y_offset: float,
                 label: str, adapt: bool = False) -> tuple[int, list]:
        """Up to `Corrections.count` short pushes towards `target_state` on the pusher's face, each
        the policy's next step (correction.next_step). With `adapt`, a push is divided by the fraction
        of its command the previous one achieved (correction.achieved_fraction).
        Returns (corrections used, goal distance to the target before each)."""
        policy, scenario = self.config.corrections, self.model
        used, trace, efficiency = 0, [], 1.0
        for attempt in range(1, policy.count + 1):
            state = self.in_grasp()
            distance, step = correction.next_step(scenario, pusher_index, state, target_state, policy)
            trace.append(distance)
            if step is None:
                break
            used = attempt
            self._begin(f"{label} correction {used}")
            command = self._command_state(X_WO)
            scaled = step / efficiency
            self._push(X_WO, command, command + scaled, y_offset)
            self._hold(self.config.timing.hold_s)
            if adapt:
                efficiency = correction.achieved_fraction(scenario, self.in_grasp() - state, scaled)
        return used, trace

    # ---- the phases --------------------------------------------------------------------------
    def _begin(self, phase: str) -> None:
        """Enters a phase: its name labels the log rows from here on."""
        self.phase = phase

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

    def _settle(self, start_state, pusher_index: int) -> None:
        """Starts the simulation at `pusher_index`'s station and lets the pinch reach its force."""
        self._begin("settle")
        self.initialise(start_state, pusher_index)
        self._hold(self.config.timing.settle_s)

    def _transfer(self, pusher_index: int) -> None:
        """Slides the held object to `pusher_index`'s hover pose."""
        st = self.station
        self._begin(f"transfer to {st.scenario.pushers[pusher_index].name}")
        distance = float(np.linalg.norm(st.station_hover(pusher_index) - self.object_pose().translation()))
        self._move_object_to(st.station_hover(pusher_index), 1.5 * distance / self.config.speeds.transfer_mps)

    def _approach(self, pusher_index: int) -> None:
        """From hover onto the pusher's face, `preload_m` past first contact, and lets the contact settle."""
        st, cfg = self.station, self.config
        pusher = st.scenario.pushers[pusher_index]
        self._begin(f"approach {pusher.name}")
        normal_W = np.array([pusher.normal[0], 0.0, pusher.normal[1]])
        gap = st.config.layout.gap_m
        self._move_object_to(st.station_hover(pusher_index) - normal_W * (gap + cfg.preload_m),
                             1.5 * (gap + cfg.preload_m) / cfg.speeds.approach_mps)
        self._hold(cfg.timing.hold_s)

    def _go_to_face(self, pusher_index: int, current: int) -> None:
        """Transfer to `pusher_index`'s station (if the object is at another one) and approach its face."""
        if pusher_index != current:
            self._transfer(pusher_index)
        self._approach(pusher_index)

    def _push_segment(self, goal, segment, index: int, last: bool) -> SegmentReport:
        """The segment's push from the measured state and, in closed and replan mode, its corrections.
        In replan mode the push stops when the measured pose leaves the tube around its path
        (`stopped`: not corrected here; the caller re-plans)."""
        cfg = self.config
        pusher = self.model.pushers[segment.pusher]
        label = f"push {index} ({pusher.name})"
        self._begin(label)
        first_row = len(self.log) - 1   # the last row before the push: the angle its turn is measured from
        X_WO = self.object_pose()
        y_offset = (X_WO.inverse() @ self.pad_pose()).translation()[1]
        measured = self.in_grasp()
        command = self._command_state(X_WO)
        if cfg.mode == "open":
            target_state = measured + segment.twist * segment.duration_s
            command_to = target_state
        else:
            # Aim at the plan's end state from the measured one: the plan's own twist when nothing
            # went wrong, nearly so otherwise (errors are ~1e-3 against segments of ~1e-2). The last
            # push aims at the goal itself: a plan that stops short of it (by up to epsilon) is
            # finished by the feedback.
            target_state = np.asarray(goal, float) if last and cfg.last_target == "goal" else segment.end_state
            command_to = command + (target_state - measured)
        if cfg.mode == "replan":
            tube = cfg.replanning.tube_m
            self.watch = lambda: replan.tube_deviation(self.model, self.in_grasp(), measured, target_state) > tube
        try:
            stopped = self._push(X_WO, command, command_to, y_offset)
        finally:
            self.watch = None
        if stopped:
            self._relax()
        self._hold(cfg.timing.hold_s)
        used = 0
        if cfg.mode != "open" and not stopped:
            used, _ = self._correct(segment.pusher, target_state, X_WO, y_offset, label)
        achieved_end = self.in_grasp()
        return SegmentReport(
            index=index, pusher=pusher.name, planned_start=segment.start_state.tolist(),
            planned_end=segment.end_state.tolist(), achieved_start=measured.tolist(),
            achieved_end=achieved_end.tolist(), corrections_used=used,
            deviation=self.weights.goal_distance(achieved_end, segment.end_state), stopped=stopped,
            target=np.asarray(target_state, float).tolist(), object_turn_rad=object_turn(self.log, first_row))

    def _skipped(self, index: int, segment) -> SegmentReport:
        """The report of a still segment, not executed: the measured state, unchanged."""
        state = self.in_grasp()
        return SegmentReport(
            index=index, pusher=self.model.pushers[segment.pusher].name,
            planned_start=segment.start_state.tolist(), planned_end=segment.end_state.tolist(),
            achieved_start=state.tolist(), achieved_end=state.tolist(), corrections_used=0,
            deviation=self.weights.goal_distance(state, segment.end_state), skipped=True)

    def _relax_on(self, pusher_index: int) -> None:
        """Lets the arm's PD deflection (the command runs ahead of the pad by about budget / stiffness)
        go before leaving the face: released during the retract, it would spring the pad back while
        the face still holds the object, a slip."""
        self._begin(f"relax {self.model.pushers[pusher_index].name}")
        self._relax()

    def _retract(self, pusher_index: int) -> None:
        """Along +normal off the pusher's face, back to its hover pose."""
        st, cfg = self.station, self.config
        self._begin(f"retract {st.scenario.pushers[pusher_index].name}")
        self._move_object_to(st.station_hover(pusher_index),
                             1.5 * (st.config.layout.gap_m + cfg.preload_m) / cfg.speeds.retract_mps)

    def _finish(self, goal, pusher_index: int, result: ExecutionResult) -> int:
        """After the last segment (closed mode): when the policy chooses another pusher
        (correction.finish_choice), retract, transfer to it, approach its face and correct towards the
        goal, then relax. Returns the pusher whose face the object ends on. Recorded in result.finish."""
        pushers = self.model.pushers
        choice = correction.finish_choice(self.model, pusher_index, self.in_grasp(), goal,
                                          self.config.corrections.cone)
        if choice is None:
            return pusher_index
        self._retract(pusher_index)
        self._go_to_face(choice.pusher, pusher_index)
        X_WO = self.object_pose()
        y_offset = (X_WO.inverse() @ self.pad_pose()).translation()[1]
        arrived = self.in_grasp()
        first_row = len(self.log) - 1
        # These corrections start from a fresh approach, with no PD deflection built up by a push.
        used, trace = self._correct(choice.pusher, np.asarray(goal, float), X_WO, y_offset,
                                    f"finish ({pushers[choice.pusher].name})", adapt=True)
        self._relax_on(choice.pusher)
        result.finish = {"pusher": pushers[choice.pusher].name, "distance_before": choice.distance_before,
                         "predicted": choice.predicted,
                         "distance_on_arrival": float(self.weights.goal_distance(arrived, goal)),
                         "corrections_used": used, "distances": trace,
                         "distance_after": float(self.weights.goal_distance(self.in_grasp(), goal)),
                         "object_turn_rad": object_turn(self.log, first_row)}
        return choice.pusher

    def _leave_face(self, goal, pusher_index: int, last: bool, result: ExecutionResult) -> int:
        """Relax and retract; after the last segment, first the finish (closed and replan mode) and the
        final state ([P] measures the pose at the end of the trajectory, the arm no longer pushing, and
        describes no retract). Returns the pusher whose station the object is at."""
        cfg = self.config
        self._relax_on(pusher_index)
        at = pusher_index
        if last and cfg.mode != "open" and cfg.corrections.finish_elsewhere:
            at = self._finish(goal, pusher_index, result)
        if last:
            final = self.in_grasp()
            result.set_final(final.tolist(), self.weights.goal_distance(final, goal))
        self._retract(at)
        return at

    def _release(self, goal, result: ExecutionResult, executed: bool) -> None:
        """Held only by the pads, off every face: the released state. Measured soon, as the object
        creeps in the grasp under its gravity torque (an artefact of SAP's regularised friction: ~7
        mrad/s at a third of the torsional limit with the default pad mesh, none in real friction)."""
        self._begin("final hold")
        self._hold(self.config.timing.final_hold_s)
        released = self.in_grasp()
        result.released_state = released.tolist()
        result.released_goal_distance = self.weights.goal_distance(released, goal)
        if not executed:
            result.set_final(result.released_state, result.released_goal_distance)

    # ---- the run -----------------------------------------------------------------------------
    def _execute(self, plan: ExecutablePlan, result: ExecutionResult) -> None:
        """The segments still to run (`pending`; replan mode replaces them as it re-plans), in order.
        A still segment (the relaxation's zero step on some pusher) is skipped: it would only cost a
        transfer and an approach, off the faces, where the held object creeps."""
        pending = list(plan.segments)
        first = next((s for s in pending if not replan.still(s)), None)
        at = first.pusher if first is not None else 0      # the station the object is at
        self._settle(plan.start, at)
        result.achieved_initial = self.in_grasp().tolist()
        on_face = executed = False
        while pending:
            segment, index = pending.pop(0), len(result.segments)
            if replan.still(segment):
                result.segments.append(self._skipped(index, segment))
                continue
            if not on_face:
                self._go_to_face(segment.pusher, at)
                at = segment.pusher
            last = replan.active_count(pending) == 0
            report = self._push_segment(plan.goal, segment, index, last)
            result.segments.append(report)
            executed = True
            if self.config.mode == "replan":
                pending = replan.after_push(self, plan.goal, segment, report, pending)
            following = next((s for s in pending if not replan.still(s)), None)
            on_face = following is not None and following.pusher == segment.pusher
            if not on_face:
                at = self._leave_face(plan.goal, segment.pusher, following is None, result)
        self._release(plan.goal, result, executed)

    def run(self, plan: ExecutablePlan) -> ExecutionResult:
        """Executes the plan, phase by phase. On divergence, raises SimulationError with `.result` set
        to the partial result."""
        result = ExecutionResult(
            scenario=self.station.scenario.name, mode=self.config.mode, start=plan.start.tolist(),
            goal=plan.goal.tolist(), achieved_initial=[], final_state=[], goal_distance=float("nan"),
            success={}, segments=[], sim_time_s=0.0, wall_time_s=0.0, realtime_factor=float("nan"),
            log=self.log)
        self.replans = result.replans
        try:
            self._execute(plan, result)
        except SimulationError as error:
            result.failure = str(error)
            error.result = result
            raise
        finally:
            result.sim_time_s = self.context.get_time()
            result.wall_time_s = self.wall_s
            result.realtime_factor = result.sim_time_s / self.wall_s if self.wall_s > 0 else float("nan")
            result.planning_time_s = float(sum(r.planning_time_s for r in result.replans))
        return result
