"""Plans: the pushes every planner returns, their independent check, and the plan file.

Below every planner (the NLP, the exact MINLP and RRT-MC make their plans with `make_plan`) and above
the problem data (scenario, geometry, mechanics). `prepush check` and `prepush simulate` read plan
files back through `load_plan` / `load_executable`, the one validator.

  model  the plan's data: SCHEMA, tolerances, rollout, switch_count, plan_cost
  build  make_plan: a candidate plan from pushers, twists and durations, checked in memory; budget_status
  check  check_plan / check_against, CheckReport, segments_leaving_region (exact segment test)
  file   validate_plan, load_plan, write_plan, the executor's ExecutablePlan, the station match
"""

from drake_prepush.plan.build import BUDGET_STATUS, budget_status, make_plan
from drake_prepush.plan.check import CheckReport, SegmentCheck, check_against, check_plan, segments_leaving_region
from drake_prepush.plan.file import (
    ExecutablePlan, PlanSegment, check_plan_matches, executable_plan, load_executable, load_plan,
    station_scenario_for, validate_plan, write_plan)
from drake_prepush.plan.model import (
    CONE_REL_TOL, EXACT_REL_TOL, ROLLOUT_TOL, SCHEMA, SPEED_REL_TOL, PlanError, peak_speeds, plan_cost, require_grasp,
    rollout, switch_count)
from drake_prepush.plan.problem import Problem, holding_parts, problem

__all__ = [
    "BUDGET_STATUS", "budget_status", "CONE_REL_TOL", "EXACT_REL_TOL", "ROLLOUT_TOL", "SCHEMA", "SPEED_REL_TOL", "CheckReport", "ExecutablePlan", "PlanError",
    "PlanSegment", "Problem", "holding_parts", "SegmentCheck", "check_against", "check_plan", "check_plan_matches", "executable_plan",
    "load_executable", "load_plan", "make_plan", "peak_speeds", "plan_cost", "problem", "require_grasp", "rollout", "segments_leaving_region",
    "station_scenario_for", "switch_count", "validate_plan", "write_plan"]
