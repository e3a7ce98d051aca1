"""Plan a re-grasp by pushing: from a start pad pose to a goal pad pose, as a checked plan file.

States are (x m, z m, theta rad): the pad centre in the object frame and the
relative angle. The default method is the entropy-relaxed NLP of the paper
(SNOPT; argmax rounding; a polish with the chosen pushers fixed; a rollout of
the rounded plan that is checked independently). `--method rrt` runs RRT-MC.
`--method minlp` solves the exact mixed-integer program (Eq. 6-8) by
branch-and-bound (`--exact-solver bnb`, local bounds) or SCIP (`scip`, global
bound and gap); an instance with no feasible pusher sequence gives status
infeasible, a plan without segments and exit code 1.

With no options it plans the scenario's default problem:
  prepush plan --scenario square --out plan.json --plot plan.png

Exit codes: 0 the rounded plan reaches the goal (goal distance <= epsilon and
every check passes); 1 a plan was made but does not reach it (the file says
so, with the solver status; an NLP that stops at an iteration limit or an
infeasible point still yields a rounded, checked plan); 2 bad input or a
failed solve (no finite point to round: the message gives the solver status).
"""

from __future__ import annotations

import importlib

from drake_prepush.commands.cones import parse_numbers
from drake_prepush.errors import InputError, PrepushError

VARIABLE_SETS = ("xi-p", "xi-p-T", "xi-p-P", "xi-p-P-T")


def _nlp(scenario, start, goal, args):
    from drake_prepush.formulation import Options
    from drake_prepush.solve import SolverSettings, plan_nlp
    settings = SolverSettings(solver=args.solver, optimality_tol=args.tolerance,
                              major_iterations=args.iterations)
    plan, info = plan_nlp(scenario, start, goal, steps=args.steps, variables=args.variables,
                          solver=args.solver, polish=not args.no_polish, settings=settings,
                          restarts=args.restarts, seed=args.seed, switch_polishes=args.switch_polishes,
                          **({} if args.constant_sequences is None else {"constant_sequences": args.constant_sequences}),
                          options=Options(region=args.region, force_margin=args.force_margin))
    return plan


def _rrt(scenario, start, goal, args):
    module = _optional("drake_prepush.rrt", "plan_rrt", "rrt")
    return module.plan_rrt(scenario, start, goal, budget_s=args.budget, step=args.step,
                           goal_bias=args.goal_bias, seed=args.seed, max_nodes=args.max_nodes)


def _minlp(scenario, start, goal, args):
    module = _optional("drake_prepush.exact", "plan_minlp", "minlp")
    return module.plan_minlp(scenario, start, goal, steps=args.steps, solver=args.solver,
                             exact_solver=args.exact_solver, budget_s=args.budget, seed=args.seed,
                             variables=args.variables)


def _optional(module_name: str, function: str, method: str):
    try:
        module = importlib.import_module(module_name)
    except ImportError:
        module = None
    if module is None or not hasattr(module, function):
        raise PrepushError(f"--method {method}: not available yet ({module_name}.{function} is missing)")
    return module


# --method -> planner(scenario, start, goal, args) -> plan dict. Add a row for a new planner.
METHODS = {"nlp": _nlp, "rrt": _rrt, "minlp": _minlp}


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", default="square", help="bundled scenario name or YAML path (default: square)")
    parser.add_argument("--start", help="start state X,Z,THETA (m, m, rad; default: the scenario's)")
    parser.add_argument("--goal", help="goal state X,Z,THETA (m, m, rad; default: the scenario's)")
    parser.add_argument("--steps", help="number of push segments N >= 1 (default: the scenario's)")
    parser.add_argument("--method", choices=sorted(METHODS), default="nlp", help="planner (default: nlp)")
    parser.add_argument("--variables", choices=VARIABLE_SETS, default="xi-p-P-T",
                        help="NLP decision variables (Table I; P = direct transcription, T = free time)")
    parser.add_argument("--solver", choices=("snopt", "ipopt"), default="snopt", help="NLP solver (default: snopt)")
    parser.add_argument("--tolerance", type=float, default=1e-3,
                        help="optimality tolerance of the relaxed NLP solve (default: 1e-3; the polish uses 1e-4)")
    parser.add_argument("--iterations", type=int, default=40,
                        help="major iteration limit of the relaxed NLP solve (default: 40, the stage-1 blend 30; the polish 200)")
    parser.add_argument("--force-margin", type=float, default=0.0, metavar="F",
                        help="nlp: every friction-cone edge force of the executed pusher carries at least "
                        "this fraction of their sum, in [0, 0.25): pushes strictly inside the motion cone, "
                        "a margin for execution (default 0: the paper's cone)")
    parser.add_argument("--no-polish", action="store_true", help="skip the re-solve with the chosen pushers fixed")
    parser.add_argument("--switch-polishes", type=int, default=0, metavar="K",
                        help="nlp: once a plan reaches the goal, also polish up to K pusher sequences next to it "
                        "with fewer switches and keep the lowest Eq. 6a cost (default 0: the paper's rounding)")
    parser.add_argument("--constant-sequences", type=int, default=None, metavar="K",
                        help="nlp: when the Eq. 10 rounding misses the goal, polish up to K single-pusher "
                        "sequences before the blend's roundings (default: solve.CONSTANT_SEQUENCES, 4; 0: only the "
                        "roundings and their neighbours)")
    parser.add_argument("--restarts", type=int, default=3,
                        help="NLP restarts through waypoints while the plan does not reach the goal (default 3)")
    parser.add_argument("--region", choices=("cover", "sigmoid"), default="cover",
                        help="nlp containment of a non-convex object: whole segments in one piece of the smooth "
                        "convex cover (cover, default), or also the states by the paper's sigmoid blend, Eq. 11-12 "
                        "made conservative (sigmoid: it leaves a band 6/alpha wide beside each junction where no "
                        "goal can be reached); convex objects use their exact half-planes either way")
    parser.add_argument("--seed", type=int, default=0, help="random seed (nlp restart waypoints, rrt, minlp; default 0)")
    parser.add_argument("--budget", type=float, default=10.0, help="time budget in s (rrt, minlp; default 10)")
    parser.add_argument("--exact-solver", choices=("bnb", "scip"), default="bnb",
                        help="minlp: branch-and-bound with local SNOPT node solves (bnb, default) or SCIP's global "
                        "spatial branch-and-bound started from the bnb incumbent (scip; needs drake_prepush[exact])")
    parser.add_argument("--step", type=float, default=0.005, help="rrt extension step (default 0.005)")
    parser.add_argument("--goal-bias", type=float, default=0.1, help="rrt goal-sampling probability (default 0.1)")
    parser.add_argument("--max-nodes", type=int, help="rrt: also stop at this many tree nodes; with --seed the "
                        "tree is then the same on every run (a time budget alone stops it at a varying point)")
    parser.add_argument("--out", metavar="PLAN.json", help="write the plan file here")
    parser.add_argument("--plot", metavar="PLAN.png", help="draw the plan over the object")


def parse_steps(text) -> int | None:
    if text is None:
        return None
    try:
        value = int(str(text).strip())
    except ValueError:
        raise InputError(f"--steps {text!r}: expected an integer N >= 1") from None
    if value < 1:
        raise InputError(f"--steps {text!r}: expected an integer N >= 1")
    return value


def run(args) -> int:
    import numpy as np

    from drake_prepush.scenario import check_pose, load_scenario

    scenario = load_scenario(args.scenario)
    region, limit = scenario.pad_region, scenario.problem.theta_limit_rad
    start = scenario.problem.start if args.start is None else parse_numbers(args.start, 3, "--start", "x m, z m, theta rad")
    goal = scenario.problem.goal if args.goal is None else parse_numbers(args.goal, 3, "--goal", "x m, z m, theta rad")
    check_pose(region, start, limit, "--start")
    check_pose(region, goal, limit, "--goal")
    from drake_prepush.plan import require_grasp
    require_grasp(scenario, start, "--start")
    require_grasp(scenario, goal, "--goal")
    args.steps = parse_steps(args.steps)
    if args.tolerance <= 0 or not np.isfinite(args.tolerance):
        raise InputError(f"--tolerance {args.tolerance!r}: expected a positive number")
    if args.restarts < 0:
        raise InputError(f"--restarts {args.restarts!r}: expected an integer >= 0")
    if args.iterations < 1:
        raise InputError(f"--iterations {args.iterations!r}: expected an integer >= 1")
    if args.switch_polishes < 0:
        raise InputError(f"--switch-polishes {args.switch_polishes!r}: expected an integer >= 0")
    if args.method != "nlp" and args.switch_polishes:
        raise InputError(f"--switch-polishes {args.switch_polishes!r}: applies to --method nlp only")
    if args.constant_sequences is not None and args.constant_sequences < 0:
        raise InputError(f"--constant-sequences {args.constant_sequences!r}: expected an integer >= 0")
    if args.method != "nlp" and args.constant_sequences is not None:
        raise InputError(f"--constant-sequences {args.constant_sequences!r}: applies to --method nlp only")
    if not (np.isfinite(args.force_margin) and 0.0 <= args.force_margin < 0.25):
        raise InputError(f"--force-margin {args.force_margin!r}: expected a fraction of the total edge force "
                         "in [0, 0.25)")
    if args.method != "nlp" and args.force_margin != 0.0:
        raise InputError(f"--force-margin {args.force_margin!r}: applies to --method nlp only")
    if args.method != "nlp" and args.budget <= 0:
        raise InputError(f"--budget {args.budget!r}: expected a positive number of seconds")

    plan = METHODS[args.method](scenario, np.asarray(start, float), np.asarray(goal, float), args)

    from drake_prepush.commands.outcome import plan_lines
    from drake_prepush.plan import write_plan
    print(f"scenario {scenario.name}: start {np.round(start, 5).tolist()} -> goal {np.round(goal, 5).tolist()}")
    for line in plan_lines(plan):
        print(line)
    if plan["method"] == "minlp":
        def number(key):
            return "n/a" if plan.get(key) is None else f"{plan[key]:.6g}"
        kind = "local" if plan.get("bounds_are_local") else "global"
        print(f"exact ({plan['exact_solver']}): objective {number('objective')}, bound {number('bound')} ({kind}), "
              f"gap {number('gap')}, nodes {plan.get('nodes')}")
    if plan.get("check_failures"):
        print("check failures:")
        for failure in plan["check_failures"]:
            print(f"  {failure}")
    if args.out:
        write_plan(plan, args.out)
        print(f"wrote {args.out}")
    if args.plot:
        plot_plan(plan, scenario, args.plot)
        print(f"wrote {args.plot}")
    return 0 if plan["reached"] else 1


def plot_plan(plan: dict, scenario, path: str) -> None:
    """The plan over the object (drake_prepush.views.plot_plan)."""
    from drake_prepush.views import plot_plan as draw

    draw(plan, scenario, path)
