"""Run an experiment of the paper's evaluation (and beyond): its CSV, figure and Markdown table.

NAME is one of:
  budget      goal distance vs computational budget, NLP and RRT-MC ([P] Fig. 5)
  variables   solve time and objective of the four variable sets ([P] Table I)
  switching   switch reduction Q vs pusher friction, with and without the KL cost ([P] Fig. 6)
  exact       branch-and-bound and SCIP against the relaxation (drake_prepush.experiments.compare, issue 4)
  scaling     NLP solve time and success vs N and the number of pushers, with growth exponents
  simulation  success of NLP and RRT-MC plans executed on the simulated Panda ([P] Sec. VI-B)
  all         every experiment above, in this order

Each writes NAME.csv (raw results), NAME.md (the table), NAME.png (the figure) and
NAME.json (command, date, settings) into --out, and shows a progress bar on stderr (tasks
done, failures, ETA). --quick runs a handful of instances (about a minute each on an idle
2-core machine; simulation longer). Wall-clock times grow with the load of a shared machine,
CPU times do not.

Campaigns: an experiment's independent tasks run on Ray when it is installed
(pip install '.[cluster]'; a local Ray runtime with --workers CPUs, or the cluster at
--address, e.g. the address `ray start --head` printed), else on --workers spawned
processes (--backend picks one; serial runs in this process). Every finished task is
appended to NAME.csv at once (budget: budget_runs.csv), so an interrupted run (Ctrl-C,
kill, a lost node) keeps what it finished, and the same command with --resume runs only
the tasks without a row. A task that fails is recorded in the CSV's error column and
left out of the table; --resume runs it again.

The options after --seed override an experiment's settings where it has them (--objects: every
experiment; --pairs: simulation and robustness; --methods, --pads, --rrt-budget, --force-margin, --mode,
--theta-limit, --min-separation: simulation; --kinds, --modes: robustness); naming one the experiment
does not take is an error (with all, each takes those it has).

Examples:
  prepush experiment budget --quick --out /tmp/exp
  prepush experiment simulation --methods nlp --pads spheres,hydroelastic --workers 1
  prepush experiment all --out /tmp/experiments_full --workers 2
  prepush experiment budget --out /tmp/exp --address 10.0.0.5:6379 --resume
  prepush experiment robustness --kinds friction --pairs 5 --out /tmp/rob --workers 2

Exit codes: 0 done; 2 bad input, or an experiment of `all` failed (the others still run);
130 interrupted (rerun with --resume to keep the finished tasks).
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys

from drake_prepush.errors import InputError, PrepushError

NAMES = (
    "budget",
    "variables",
    "switching",
    "exact",
    "scaling",
    "simulation",
    "robustness",
)
BACKENDS = ("auto", "ray", "process", "serial")     # experiments.campaign.BACKENDS (not imported: --help stays fast)


def runner(name: str):
    """The run_NAME function of drake_prepush.experiments.NAME."""
    from drake_prepush import files
    if name not in NAMES:
        raise InputError(f"experiment {files.quote(name)}: expected one of {', '.join(NAMES)} or all")
    module = importlib.import_module(f"drake_prepush.experiments.{name}")
    return getattr(module, f"run_{name}")


def add_arguments(parser) -> None:
    parser.add_argument("name", metavar="NAME", help=f"one of {', '.join(NAMES)}, all")
    parser.add_argument("--quick", action="store_true", help="a handful of instances")
    parser.add_argument("--out", default="experiments", metavar="DIR",
                        help="output folder (default ./experiments)")
    parser.add_argument("--workers", type=int, default=2,
                        help="tasks at once: worker processes, or the local Ray runtime's CPUs (default 2)")
    parser.add_argument("--backend", choices=BACKENDS, default="auto",
                        help="where tasks run: ray, process (a local pool), serial (this process); "
                             "default auto: ray when installed, else process")
    parser.add_argument("--address", metavar="ADDR",
                        help="join the running Ray cluster at ADDR (HOST:PORT, or auto) instead of a local runtime")
    parser.add_argument("--resume", action="store_true",
                        help="skip the tasks that already have a row without error in DIR/NAME.csv")
    parser.add_argument("--seed", type=int, default=0, help="experiment seed (default 0)")
    parser.add_argument("--objects", type=_names, help="comma-separated scenario names (default: the experiment's)")
    parser.add_argument("--methods", type=_names, help="simulation: nlp and/or rrt, comma-separated")
    parser.add_argument("--pads", type=_names,
                        help="simulation: pad contact models, spheres and/or hydroelastic (each plan runs on each)")
    parser.add_argument("--pairs", type=int, help="simulation, robustness: start/goal pairs per object")
    parser.add_argument("--rrt-budget", type=float, help="simulation: RRT-MC budget per plan, s")
    parser.add_argument("--force-margin", type=float, help="simulation: NLP force margin, in [0, 0.25)")
    parser.add_argument("--mode", choices=("closed", "open"), help="simulation: executor mode")
    parser.add_argument("--theta-limit", type=float, help="simulation: |theta| bound of the samples, rad")
    parser.add_argument("--min-separation", type=float, help="simulation: start-goal pad distance, m")
    parser.add_argument("--kinds", type=_names,
                        help="robustness: perturbation kinds, comma-separated (friction, finger, force, mass, com, "
                             "pad, all)")
    parser.add_argument("--modes", type=_names,
                        help="robustness: execution modes open, closed, replan, comma-separated")


# --option -> the keyword of run_NAME it sets
SETTINGS = {"objects": "objects", "methods": "methods", "pads": "pads", "pairs": "pairs_per_object",
            "rrt_budget": "rrt_budget_s", "force_margin": "force_margin", "mode": "mode",
            "theta_limit": "theta_limit_rad", "min_separation": "min_separation_m", "kinds": "kinds",
            "modes": "modes"}


def _names(text: str) -> list[str]:
    return [name for name in text.split(",") if name]


def overrides(args, name: str, function, strict: bool = True) -> dict:
    """The keywords of run_NAME that the given options set. An option the experiment lacks is an
    error when `strict` (one experiment named), else left out (all: each takes what it has)."""
    accepted = inspect.signature(function).parameters
    chosen = {}
    for option, keyword in SETTINGS.items():
        value = getattr(args, option, None)
        if value is None:
            continue
        if keyword not in accepted:
            if not strict:
                continue
            raise InputError(f"--{option.replace('_', '-')}: experiment {name} has no such setting")
        chosen[keyword] = value
    return chosen


def option_text(settings: dict) -> str:
    """The command-line options behind one experiment's overrides (`overrides`), as typed: " --kinds friction"."""
    options = {keyword: option for option, keyword in SETTINGS.items()}
    parts = []
    for keyword, value in settings.items():
        text = ",".join(str(v) for v in value) if isinstance(value, (list, tuple)) else str(value)
        parts.append(f" --{options[keyword].replace('_', '-')} {text}")
    return "".join(parts)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    from drake_prepush import files
    from drake_prepush.experiments import common
    import signal

    # `kill PID` of a long run stops its worker processes too (run_campaign handles the interrupt).
    signal.signal(signal.SIGTERM, _interrupt)
    most = max(64, 4 * (os.cpu_count() or 1))
    if not 1 <= args.workers <= most:
        raise InputError(f"--workers {args.workers}: expected an integer in [1, {most}]")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: expected a non-negative integer")
    names = list(NAMES) if args.name == "all" else [args.name]
    functions = [(name, runner(name)) for name in names]
    settings = {name: overrides(args, name, function, strict=args.name != "all") for name, function in functions}
    if args.address and args.backend not in ("auto", "ray"):
        raise InputError(f"--address {args.address!r}: needs --backend ray or auto, not {args.backend}")
    files.check_folder(args.out, "--out")   # before hours of work, not after
    failed = []
    campaign = {"backend": "ray" if args.address else args.backend, "address": args.address, "resume": args.resume}
    for name, function in functions:
        try:
            common.COMMAND_OPTIONS = option_text(settings[name])    # named in the report's command line
            result = function(args.out, quick=args.quick, workers=args.workers, seed=args.seed, **campaign,
                              **settings[name])
        except KeyboardInterrupt:
            print(f"prepush experiment {name}: interrupted; the finished tasks are kept in {args.out}: run the same "
                  "command again with --resume to run only the others", file=sys.stderr)
            return 130
        except PrepushError as error:
            if len(functions) == 1:
                raise
            # With "all", one missing piece must not hide the other experiments' results.
            print(f"prepush experiment {name}: error: {error}", file=sys.stderr)
            failed.append(name)
            continue
        finally:
            common.COMMAND_OPTIONS = ""
        print(f"## {name}")
        print(result.text())
        print("wrote " + ", ".join(str(path) for path in result.files.values()))
        print()
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 2
    return 0
