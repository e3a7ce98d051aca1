"""Run an experiment of the paper's evaluation (and beyond): its CSV, figure and Markdown table.

NAME is one of:
  budget      goal distance vs computational budget, NLP and RRT-MC ([P] Fig. 5)
  variables   solve time and objective of the four variable sets ([P] Table I)
  switching   switch reduction Q vs pusher friction, with and without the KL cost ([P] Fig. 6)
  exact       branch-and-bound and SCIP against the relaxation (drake_prepush.exact.compare, issue 4)
  scaling     NLP solve time and success vs N and the number of pushers, with growth exponents
  simulation  success of NLP and RRT-MC plans executed on the simulated Panda ([P] Sec. VI-B)
  all         every experiment above, in this order

Each writes NAME.csv (raw results), NAME.md (the table), NAME.png (the figure) and
NAME.json (command, date, settings) into --out, and shows a progress bar on stderr.
--quick runs a handful of instances (about a minute each on an idle 2-core machine;
simulation longer). Wall-clock times grow with the load of a shared machine, CPU times do not.

Examples:
  prepush experiment budget --quick --out /tmp/exp
  prepush experiment all --out /tmp/experiments_full --workers 2

Exit codes: 0 done; 2 bad input, or an experiment of `all` failed (the others still run).
"""

from __future__ import annotations

import importlib
import sys

from drake_prepush.errors import InputError, PrepushError

NAMES = ("budget", "variables", "switching", "exact", "scaling", "simulation")


def runner(name: str):
    """The run_NAME function of drake_prepush.experiments.NAME."""
    if name not in NAMES:
        raise InputError(f"experiment {name!r}: expected one of {', '.join(NAMES)} or all")
    module = importlib.import_module(f"drake_prepush.experiments.{name}")
    return getattr(module, f"run_{name}")


def add_arguments(parser) -> None:
    parser.add_argument("name", metavar="NAME", help=f"one of {', '.join(NAMES)}, all")
    parser.add_argument("--quick", action="store_true", help="a handful of instances")
    parser.add_argument("--out", default="experiments", metavar="DIR",
                        help="output folder (default ./experiments)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="experiment seed (default 0)")


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    import signal

    # `kill PID` of a long run stops its worker processes too (parallel_map handles the interrupt).
    signal.signal(signal.SIGTERM, _interrupt)
    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected a positive integer")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: expected a non-negative integer")
    names = list(NAMES) if args.name == "all" else [args.name]
    functions = [(name, runner(name)) for name in names]
    failed = []
    for name, function in functions:
        try:
            result = function(args.out, quick=args.quick, workers=args.workers, seed=args.seed)
        except PrepushError as error:
            if len(functions) == 1:
                raise
            # With "all", one missing piece must not hide the other experiments' results.
            print(f"prepush experiment {name}: error: {error}", file=sys.stderr)
            failed.append(name)
            continue
        print(f"## {name}")
        print(result.text())
        print("wrote " + ", ".join(str(path) for path in result.files.values()))
        print()
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 2
    return 0
