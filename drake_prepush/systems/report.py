"""What an execution returns: the per-segment reports, the run's result and its log's columns."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

SUCCESS_THRESHOLDS = (5e-4, 6e-3)      # strict and standard eps of [P] Sec. VI-B
TURN_NOTICE_RAD = 0.05                 # an object turn in the world during a push worth a word (prepush simulate)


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
    skipped: bool = False               # a still segment, not executed (module docstring)
    stopped: bool = False               # replan mode: stopped when the pose left the tube (systems.replan)
    target: list = field(default_factory=list)   # the state the push aimed at
    object_turn_rad: float = 0.0        # the most the object turned in the world during the push and its
                                        # corrections (it should stay still; a point contact lets it pivot)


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
    replans: list = field(default_factory=list)  # replan mode: systems.replan.ReplanRecord per re-plan
    planning_time_s: float = 0.0        # wall time of the re-plans (the simulated clock waits for them)
    log: list = field(default_factory=list)   # rows, see LOG_COLUMNS

    def to_dict(self) -> dict:
        data = asdict(self)
        data["log_columns"] = list(LOG_COLUMNS)
        return data

    def write(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    def set_final(self, state, distance: float) -> None:
        """The state the run is judged by, its goal distance and the success at each threshold."""
        self.final_state, self.goal_distance = list(state), distance
        self.success = {f"{eps:.0e}": bool(distance <= eps) for eps in SUCCESS_THRESHOLDS}


def object_turn(log: list, first_row: int) -> float:
    """rad: the largest turn of the object in the world (LOG_COLUMNS' object_angle_rad, wrapped) in the log
    rows from `first_row` on, against that row's angle."""
    column = LOG_COLUMNS.index("object_angle_rad")
    angles = np.array([row[column] for row in log[first_row:]], dtype=float)
    if angles.size == 0:
        return 0.0
    return float(np.max(np.abs(np.angle(np.exp(1j * (angles - angles[0]))))))


LOG_COLUMNS = ("t_s", "phase", "x_m", "z_m", "theta_rad", "object_x_m", "object_y_m", "object_z_m",
               "object_angle_rad", "command_x_m", "command_y_m", "command_z_m", "command_angle_rad")
