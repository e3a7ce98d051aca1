"""Execution layer: plans run on a simulated Franka Panda in a Drake systems diagram.

Modules, in the order they build on each other:
  panda      -- the primitive Panda URDF generated from the FCI kinematics (no mesh files needed);
  models     -- the object (extruded scenario polygon) and the fixture slabs (one per pusher);
  station    -- the diagram: discrete SAP MultibodyPlant + SceneGraph, point-contact pads, force-limited
                pinch, joint PD, DifferentialInverseKinematicsIntegrator, optional MeshcatVisualizer;
  correction -- the closed-loop policy: a measured error -> the next push within the motion cone, and
                the finish on another pusher;
  report     -- what a run returns (ExecutionResult, SegmentReport, the log's columns);
  replan     -- replan mode: the remainder re-planned from the measured pose (NLP), the tube, the records;
  perturbation -- WorldPerturbation: the simulated world differs from the planner's scenario;
  execute    -- plan (drake_prepush.plan.ExecutablePlan) -> gripper motion, phase by phase (settle, transfer, approach, push, relax,
                retract, finish), the in-grasp pose log;
  plan_scene -- a plan itself drawn and animated in Meshcat (no robot), for `prepush view`.

`prepush simulate` (drake_prepush.commands.simulate) and `prepush view` are the entry points.
Import the public API from here: `from drake_prepush.systems import Executor, ExecutionConfig, build_station`.
"""

from drake_prepush.systems.correction import Corrections
from drake_prepush.systems.perturbation import WorldPerturbation, parse_perturbation, sample_perturbation
from drake_prepush.systems.replan import ReplanRecord, Replanning
from drake_prepush.systems.execute import ExecutionConfig, ExecutionConfigError, Executor, Speeds, Timing
from drake_prepush.systems.report import LOG_COLUMNS, SUCCESS_THRESHOLDS, ExecutionResult, SegmentReport
from drake_prepush.systems.station import SimulationError, Station, StationConfig, build_station

__all__ = ["Corrections", "ExecutionConfig", "ExecutionConfigError", "Executor", "Speeds", "Timing",
           "LOG_COLUMNS", "SUCCESS_THRESHOLDS", "ExecutionResult", "SegmentReport",
           "SimulationError", "Station", "StationConfig", "build_station", "ReplanRecord", "Replanning",
           "WorldPerturbation", "parse_perturbation", "sample_perturbation"]
