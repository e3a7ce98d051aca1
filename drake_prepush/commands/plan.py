"""Plan a re-grasp by pushing: from a start pad pose to a goal pad pose, as a checked plan file.

States are (x m, z m, theta rad): the pad centre in the object frame and the
relative angle. The default method is the entropy-relaxed NLP of the paper
(SNOPT; argmax rounding; a polish with the chosen pushers fixed; a rollout of
the rounded plan that is checked independently), followed by a best-first
search over the pusher sequences the relaxation proposes while no plan reaches
the goal (`--pipeline paper`: the paper's single rounding and polish). Every
method stops at `--budget` seconds with the best plan found so far; past about
2 s the NLP prints a progress line on stderr every 2 s. `--method rrt` runs RRT-MC.
`--method minlp` solves the exact mixed-integer program (Eq. 6-8) by
branch-and-bound (`--exact-solver bnb`, local bounds) or SCIP (`scip`, global
bound and gap); an instance with no feasible pusher sequence gives status
infeasible, a plan without segments and exit code 1.

With no options it plans the scenario's default problem:
  prepush plan --scenario square --out plan.json --plot plan.png

A pair no planner can join is not planned: when the start and the goal lie in
different parts of the pad region (a neck of the object narrower than the pad
splits it) or of the strip where the grasp holds the object against gravity,
every method writes at once a plan without segments whose status says why.

Exit codes: 0 the rounded plan reaches the goal (goal distance <= epsilon and
every check passes); 1 a plan was made but does not reach it (the file says
so, with the solver status; an NLP that stops at an iteration limit or an
infeasible point still yields a rounded, checked plan); 2 bad input or a
failed solve (no finite point to round: the message gives the solver status).
"""

from __future__ import annotations

from drake_prepush.commands import options
from drake_prepush.commands.cones import parse_numbers
from drake_prepush.errors import InputError

VARIABLE_SETS = ("xi-p", "xi-p-T", "xi-p-P", "xi-p-P-T")


def progress_line(line: str) -> None:
    """A planner's progress line, on stderr (the plan summary stays on stdout)."""
    import sys
    print(line, file=sys.stderr, flush=True)


def _nlp_options(args) -> dict:
    from drake_prepush.nlp import Options, SolverSettings
    settings = SolverSettings(solver=args.solver, optimality_tol=args.tolerance,
                              major_iterations=args.iterations)
    return dict(variables=args.variables, solver=args.solver, polish=not args.no_polish, settings=settings,
                restarts=args.restarts, seed=args.seed, switch_polishes=args.switch_polishes,
                pipeline=args.pipeline, budget_s=args.budget, progress=progress_line,
                **({} if args.constant_sequences is None else {"constant_sequences": args.constant_sequences}),
                options=Options(region=args.region, force_margin=args.force_margin))


def _rrt_options(args) -> dict:
    return dict(budget_s=args.budget, step=args.step, goal_bias=args.goal_bias, seed=args.seed,
                max_nodes=args.max_nodes)


def _minlp_options(args) -> dict:
    return dict(solver=args.solver, exact_solver=args.exact_solver, budget_s=args.budget, seed=args.seed,
                variables=args.variables, progress=progress_line)


# --method -> its options for drake_prepush.planners.plan, from the parsed arguments. A new planner is
# a row in planners.PLANNERS and one here.
METHODS = {"nlp": _nlp_options, "rrt": _rrt_options, "minlp": _minlp_options}


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", default="square", help="bundled scenario name or YAML path (default: square)")
    parser.add_argument("--start", help="start state X,Z,THETA (m, m, rad; default: the scenario's)")
    parser.add_argument("--goal", help="goal state X,Z,THETA (m, m, rad; default: the scenario's)")
    parser.add_argument("--steps", help="number of push segments N >= 1, one plan of exactly N (default: the "
                        "scenario's N; nlp: legs of N joined along a route through the cover, with more segments "
                        "where one leg misses, when the goal lies pieces away or the direct plan misses)")
    parser.add_argument("--method", choices=sorted(METHODS), default="nlp", help="planner (default: nlp)")
    parser.add_argument("--variables", choices=VARIABLE_SETS,
                        help="NLP decision variables (Table I; P = direct transcription, T = free time)")
    parser.add_argument("--solver", choices=("snopt", "ipopt"), help="NLP solver (default: snopt)")
    parser.add_argument("--tolerance", type=float,
                        help="optimality tolerance of the relaxed NLP solve (default: 1e-3; the polish uses 1e-4)")
    parser.add_argument("--iterations", type=int,
                        help="major iteration limit of the relaxed NLP solve (default: 40, the stage-1 blend 30; "
                        "the polish 80, and 80 more once if it stopped short of the goal)")
    parser.add_argument("--force-margin", type=float, metavar="F",
                        help="nlp: every friction-cone edge force of the executed pusher carries at least "
                        "this fraction of their sum, in [0, 0.25): pushes strictly inside the motion cone, "
                        "a margin for execution (default 0: the paper's cone)")
    parser.add_argument("--no-polish", action="store_true", default=None, help="skip the re-solve with the chosen pushers fixed")
    parser.add_argument("--switch-polishes", type=int, metavar="K",
                        help="nlp: once a plan reaches the goal, also polish up to K pusher sequences next to it "
                        "with fewer switches and keep the lowest Eq. 6a cost (default 0: the paper's rounding)")
    parser.add_argument("--constant-sequences", type=int, default=None, metavar="K",
                        help="nlp search: up to K single-pusher sequences among the candidates of the first relaxed "
                        "solve (default 4; 0: only the roundings and the sequences next to them)")
    parser.add_argument("--restarts", type=int,
                        help="NLP restarts through waypoints while the plan does not reach the goal (default 3)")
    parser.add_argument("--region", choices=("cover", "sigmoid"),
                        help="nlp containment of a non-convex object: whole segments in one piece of the smooth "
                        "convex cover (cover, default), or also the states by the paper's sigmoid blend, Eq. 11-12 "
                        "made conservative (sigmoid: it leaves a band 6/alpha wide beside each junction where no "
                        "goal can be reached); convex objects use their exact half-planes either way")
    parser.add_argument("--seed", type=int, default=0, help="random seed (nlp restart waypoints, rrt, minlp; default 0)")
    parser.add_argument("--budget", type=float, metavar="SECONDS",
                        help="wall-clock time budget of the planner in s, every method: when it runs out the best "
                        "plan found so far is written and its status says so (default: nlp 60, rrt and minlp 10; "
                        "minlp's includes building its program and the relaxation that seeds it). It is checked "
                        "between solver runs, so a call can end one run past it")
    parser.add_argument("--pipeline", choices=("search", "paper"),
                        help="nlp: best-first search over pusher sequences proposed by the relaxation, each polish "
                        "warm-started from its parent (search, default), or the paper's relaxed solve, Eq. 10 "
                        "rounding and one polish (paper)")
    parser.add_argument("--exact-solver", choices=("bnb", "scip"),
                        help="minlp: branch-and-bound with local SNOPT node solves (bnb, default) or SCIP's global "
                        "spatial branch-and-bound started from the bnb incumbent (scip; needs drake_prepush[exact])")
    parser.add_argument("--step", type=float, help="rrt extension step (default 0.005)")
    parser.add_argument("--goal-bias", type=float, help="rrt goal-sampling probability (default 0.1)")
    parser.add_argument("--max-nodes", type=int, help="rrt: also stop at this many tree nodes; with --seed the "
                        "tree is then the same on every run (a time budget alone stops it at a varying point)")
    parser.add_argument("--out", metavar="PLAN.json", help="write the plan file here")
    parser.add_argument("--plot", metavar="PLAN.png", help="draw the plan over the object")


# Options that apply to some methods only: given for another, they are refused (the same way for
# every method); not given, they take these defaults (argparse's default is None).
METHOD_OPTIONS = tuple(options.MethodOption(*row) for row in (
    ("steps", "--steps", ("nlp", "minlp"), None), ("variables", "--variables", ("nlp", "minlp"), "xi-p-P-T"),
    ("solver", "--solver", ("nlp", "minlp"), "snopt"), ("tolerance", "--tolerance", ("nlp",), 1e-3),
    ("iterations", "--iterations", ("nlp",), 40), ("force_margin", "--force-margin", ("nlp",), 0.0),
    ("no_polish", "--no-polish", ("nlp",), False), ("switch_polishes", "--switch-polishes", ("nlp",), 0),
    ("constant_sequences", "--constant-sequences", ("nlp",), None), ("restarts", "--restarts", ("nlp",), 3),
    ("region", "--region", ("nlp",), "cover"),
    ("budget", "--budget", ("nlp", "rrt", "minlp"), {"nlp": 60.0, "rrt": 10.0, "minlp": 10.0}),
    ("pipeline", "--pipeline", ("nlp",), "search"),
    ("exact_solver", "--exact-solver", ("minlp",), "bnb"), ("step", "--step", ("rrt",), 0.005),
    ("goal_bias", "--goal-bias", ("rrt",), 0.1), ("max_nodes", "--max-nodes", ("rrt",), None)))


def check_arguments(args) -> None:
    """Every value and output path, before the scenario is solved (InputError / FileError)."""
    import numpy as np

    from drake_prepush import files

    options.require_positive(args.tolerance, "--tolerance")
    options.require_positive(args.budget, "--budget", "a positive number of seconds", options.MAX_BUDGET_S)
    options.require_positive(args.step, "--step", "a positive step length in m")
    options.require_fraction(args.goal_bias, "--goal-bias")
    options.require_seed(args.seed)
    options.require_count(args.max_nodes, "--max-nodes", 1, options.MAX_NODES)
    options.require_count(args.iterations, "--iterations", 1, options.MAX_ITERATIONS)
    for name, value in (("--restarts", args.restarts), ("--switch-polishes", args.switch_polishes),
                        ("--constant-sequences", args.constant_sequences)):
        options.require_count(value, name, 0, options.MAX_REPEATS)
    if not (np.isfinite(args.force_margin) and 0.0 <= args.force_margin < 0.25):
        raise InputError(f"--force-margin {options.quote(args.force_margin)}: expected a fraction of the total edge force "
                         "in [0, 0.25)")
    files.check_distinct({"--scenario": args.scenario if str(args.scenario).endswith((".yaml", ".yml")) else None,
                          "--out": args.out, "--plot": args.plot})
    if args.out is not None:
        files.check_writable(args.out, "--out")
    if args.plot is not None:
        files.check_writable(args.plot, "--plot", files.PLOT_SUFFIXES)


def warn_if_posing_as_bundled(scenario) -> None:
    """A warning (stderr) for a scenario file that takes a bundled scenario's name but differs from it:
    `prepush check` judges its plans by the bundled file and rejects them."""
    import sys

    from drake_prepush.plan.file import trusted_scenario

    difference = trusted_scenario({"scenario": scenario.to_dict()}, scenario).difference
    if difference is not None:
        print(f"prepush plan: warning: {scenario.source}: {difference}; its plans will fail prepush check",
              file=sys.stderr)


def run(args) -> int:
    options.apply_method_options(args, METHOD_OPTIONS)
    check_arguments(args)
    import time

    import numpy as np

    from drake_prepush import files, planners
    from drake_prepush.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    warn_if_posing_as_bundled(scenario)
    start = None if args.start is None else parse_numbers(args.start, 3, "--start", "x m, z m, theta rad")
    goal = None if args.goal is None else parse_numbers(args.goal, 3, "--goal", "x m, z m, theta rad")
    names = ("--start" if start is not None else "the scenario's problem.start",
             "--goal" if goal is not None else "the scenario's problem.goal", "--steps")
    problem = planners.problem(scenario, start, goal, options.parse_steps(args.steps), names=names)
    start, goal = problem.start, problem.goal

    began, began_cpu = time.perf_counter(), time.process_time()
    plan, _ = planners.plan(args.method, problem, **METHODS[args.method](args))
    wall, cpu = time.perf_counter() - began, time.process_time() - began_cpu

    from drake_prepush.commands.outcome import plan_lines
    from drake_prepush.plan import write_plan
    print(f"scenario {scenario.name}: start {np.round(start, 5).tolist()} -> goal {np.round(goal, 5).tolist()}")
    for line in plan_lines(plan):
        print(line)
    print(f"planned in {wall:.2f} s ({cpu:.2f} CPU s), every candidate, leg and program build included")
    if plan["method"] == "minlp" and "exact_solver" in plan:   # (not when nothing was planned)
        def number(key):
            return "n/a" if plan.get(key) is None else f"{plan[key]:.6g}"
        kind = "local" if plan.get("bounds_are_local") else "global"
        print(f"exact ({plan['exact_solver']}): objective {number('objective')}, bound {number('bound')} ({kind}), "
              f"gap {number('gap')}, nodes {plan.get('nodes')}")
    if plan.get("check_failures"):
        print("check failures:")
        for failure in plan["check_failures"]:
            print(f"  {failure}")
    if args.out is not None:
        write_plan(plan, args.out)
        print(f"wrote {args.out}")
    if args.plot is not None:
        with files.atomic_output(args.plot, "--plot") as temporary:
            plot_plan(plan, scenario, temporary)
        print(f"wrote {args.plot}")
    return 0 if plan["reached"] else 1


def plot_plan(plan: dict, scenario, path: str) -> None:
    """The plan over the object (drake_prepush.views.plot_plan)."""
    from drake_prepush.views import plot_plan as draw

    draw(plan, scenario, path)
