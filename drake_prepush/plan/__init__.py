"""Plans: the rollout of pushes, the plan file (schema `drake_prepush.plan/1`) and its independent checks.

Below every planner: the NLP, the exact MINLP and RRT-MC all return plans made here, and `prepush
check` / `prepush simulate` read them back through this package.
"""

from drake_prepush.plan.model import (
    CONE_REL_TOL, EXACT_REL_TOL, ROLLOUT_TOL, SCHEMA, CheckReport, PlanError, SegmentCheck, check_plan,
    load_plan, make_plan, plan_cost, require_grasp, rollout, summary_lines, switch_count, validate_plan, write_plan)

__all__ = [
    "CONE_REL_TOL", "EXACT_REL_TOL", "ROLLOUT_TOL", "SCHEMA", "CheckReport", "PlanError", "SegmentCheck",
    "check_plan", "load_plan", "make_plan", "plan_cost", "require_grasp", "rollout", "summary_lines", "switch_count",
    "validate_plan", "write_plan"]
