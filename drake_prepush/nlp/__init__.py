"""The entropy-relaxed NLP of the paper (Eq. 9-14) and the pipeline that turns its solution into a plan.

Inside: `options` (model choices and tolerances), `program` with `blocks` and `evaluators` (the
MathematicalProgram, shared with the exact MINLP, which adds binaries), `solver` (SNOPT or IPOPT runs,
the program cache), `guess` (initial guesses), `rounding` (Eq. 10 and the pusher sequences polished),
`relax` (`plan_nlp`: solve, round, polish, roll out; `pipeline="paper"` is the paper's Eq. 9-14 and
Eq. 10 rounding with one polish), `search` (the default pipeline: best-first over pusher sequences,
within a budget), `graph` (the cover's pieces as a graph, the shortest route through it), `route`
(`plan_auto`: the default horizon, legs planned along that route and joined when the goal lies pieces
away), `chain` (a direct plan or a route's last leg that misses goes on from its end by short plans).
Code outside this package imports from here.
"""

from drake_prepush.nlp.guess import edge_force_scale, exact_cone_point, initial_guess, restart_waypoints
from drake_prepush.nlp.options import (CONE_MODELS, COVER_EXCLUDED, HORIZON_BOUNDS_S, REGION_MODELS,
                                       VARIABLE_SETS, Options, Tolerances)
from drake_prepush.nlp.program import Program, build_program
from drake_prepush.nlp.relax import PIPELINES, plan_constant, plan_nlp
from drake_prepush.nlp.graph import Route, cover_graph, find_route
from drake_prepush.nlp.route import plan_auto, plan_route
from drake_prepush.nlp.rounding import (fewer_switch_sequences, one_segment_changes, rounded_rollout,
                                        sequence_score)
from drake_prepush.nlp import solver
from drake_prepush.nlp.solver import (SOLVERS, SolveError, SolverSettings, cached_program, cached_programs,
                                      clear_cache, program_key)

__all__ = ["CONE_MODELS", "COVER_EXCLUDED", "HORIZON_BOUNDS_S", "PIPELINES", "REGION_MODELS", "SOLVERS",
           "VARIABLE_SETS", "Options", "Program", "Route", "SolveError", "SolverSettings", "Tolerances",
           "build_program", "cached_program", "cached_programs", "clear_cache", "cover_graph",
           "edge_force_scale", "exact_cone_point", "fewer_switch_sequences", "find_route", "initial_guess",
           "one_segment_changes", "plan_auto", "plan_constant", "plan_nlp", "plan_route", "program_key", "restart_waypoints",
           "rounded_rollout", "sequence_score", "solver"]
