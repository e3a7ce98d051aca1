"""Where the NLP planner's time goes: solves per plan, SNOPT function evaluations, and their cost
(the protocol is drake_prepush.experiments.nlp_speed.profile).

For each object and N, plans from seeded starts (nlp_speed.sample_starts, as bench_nlp) to the object's
goal twice: a first pass builds every program the plans need (one per
scenario, N and pusher sequence; `nlp.cached_program`), then every cached
program gets a zero cost that counts the solver's function evaluations (its
value and gradient are 0, so the iterates are unchanged; it adds one Python
call to each evaluation, which the solver's share below includes), and the
second pass is measured
through `nlp.solver.SOLVE_LOG`. Per stage (blend = stage 1, relaxed = stage 2,
polish) it prints the solves per plan, the median wall time of a solve, the
median number of evaluations, the median wall time per evaluation, what evaluating
all of the program's nonlinear costs and constraints once costs (Drake's C++
Eval with AutoDiffXd, called from Python, the per-call Python overhead of a
trivial constraint subtracted), and the rest (median over solves): the share
of a solve spent in the solver itself (SNOPT's QP subproblems, factorisations, line search) and
Drake's wrapper. The T's and L's containment is a Python evaluator, which an Eval
from Python converts twice (into C++ and back into Python): for them the
evaluation cost is an upper bound and the solver's share a lower bound (shown
as 0 % when the bound is negative).

Examples:
  python scripts/profile_nlp.py                          # 10 starts, N = 3
  python scripts/profile_nlp.py --steps 30 --starts 2 --objects square
"""

from __future__ import annotations

import argparse

from drake_prepush.experiments.common import OBJECTS
from drake_prepush.experiments.nlp_speed import call_overhead, profile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--starts", type=int, default=10, help="start states per object (default 10)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, nargs="*", default=[3], help="N values (default: 3)")
    parser.add_argument("--objects", nargs="*", default=list(OBJECTS))
    args = parser.parse_args()
    overhead = call_overhead()
    print(f"Python overhead per Eval of a trivial constraint (subtracted): {overhead * 1e6:.1f} us")
    for steps in args.steps:
        for name in args.objects:
            profile(name, steps, args.starts, args.seed, overhead)


if __name__ == "__main__":
    main()
