"""The exact mixed-integer program (Eq. 6-8): the MINLP itself (`exact`: build, solve by
branch-and-bound or SCIP, plan), a generic best-first branch-and-bound over Drake programs
(`branch_and_bound`), a translation to SCIP for a global bound (`scip`, optional:
`pip install '.[exact]'`) and the solution getter both results share (`solution`).
Its comparison with the relaxation is an experiment: `drake_prepush.experiments.compare`."""

from drake_prepush.minlp.exact import (EXACT_SOLVERS, ExactSolve, build_exact, exact_options, plan_from,
                                       plan_minlp, seed_from_plan, solve_exact)

__all__ = ["EXACT_SOLVERS", "ExactSolve", "build_exact", "exact_options", "plan_from", "plan_minlp",
           "seed_from_plan", "solve_exact"]
