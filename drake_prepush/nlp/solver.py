"""Solver runs of the NLP: settings (SNOPT or IPOPT), one timed solve, the log of solves, the program cache.

`cached_program` builds one program per scenario and options (everything but the start and goal, which
`Program.set_problem` pins) and reuses it. When `SOLVE_LOG` is a list, every solve appends a record
{"stage": "blend" | "relaxed" | "polish", "variables", "wall_s", "cpu_s", "status"}
(`drake_prepush.experiments.nlp_speed`, scripts/profile_nlp.py).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, replace

from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

from drake_prepush.errors import InputError, PrepushError
from drake_prepush.files import quote
from drake_prepush.nlp.options import Options
from drake_prepush.nlp.program import Program, build_program
from drake_prepush.scenario import Scenario

SOLVERS = ("snopt", "ipopt")
SOLVE_LOG: list | None = None


class SolveError(PrepushError):
    """The solver failed to return a usable solution; the message carries its status."""


@dataclass(frozen=True)
class SolverSettings:
    """Tolerances and limits passed to the solver."""

    solver: str = "snopt"
    optimality_tol: float = 1e-3     # relaxed solve: it only has to pick the pushers, the polish refines
    feasibility_tol: float = 1e-7
    major_iterations: int = 40       # SNOPT major iterations (IPOPT: 10 x this as max_iter), relaxed solve
    minor_iterations: int = 5000     # SNOPT total minor iterations
    polish_optimality_tol: float = 1e-4
    polish_major_iterations: int = 80   # a polish stopped here short of the goal resumes (relax.POLISH_RESUMES)

    def for_polish(self) -> "SolverSettings":
        return replace(self, optimality_tol=self.polish_optimality_tol,
                       major_iterations=self.polish_major_iterations)

    def drake_options(self) -> tuple:
        options = SolverOptions()
        if self.solver == "snopt":
            solver = SnoptSolver()
            sid = solver.solver_id()
            options.SetOption(sid, "Major optimality tolerance", self.optimality_tol)
            options.SetOption(sid, "Major feasibility tolerance", self.feasibility_tol)
            options.SetOption(sid, "Major iterations limit", self.major_iterations)
            options.SetOption(sid, "Iterations limit", self.minor_iterations)
        elif self.solver == "ipopt":
            solver = IpoptSolver()
            sid = solver.solver_id()
            options.SetOption(sid, "tol", self.optimality_tol)
            options.SetOption(sid, "constr_viol_tol", self.feasibility_tol)
            # An interior-point iteration does less than an SQP major iteration: allow 10 times more.
            options.SetOption(sid, "max_iter", 10 * self.major_iterations)
            options.SetOption(sid, "print_level", 0)
            options.SetOption(sid, "sb", "yes")
        else:
            raise InputError(f"solver {quote(self.solver)}: expected one of {', '.join(SOLVERS)}")
        if not solver.available():
            raise SolveError(f"solver {self.solver} is not available in this Drake build")
        return solver, options


def run(program: Program, settings: SolverSettings, stage: str):
    """One solve from the program's initial guess: (result, wall time s, CPU time s).

    CPU time is steadier than wall time on a shared machine; each solve is logged to SOLVE_LOG."""
    solver, options = settings.drake_options()
    began, cpu = time.perf_counter(), time.process_time()
    result = solver.Solve(program.prog, program.prog.initial_guess(), options)
    cpu_s = time.process_time() - cpu
    wall = time.perf_counter() - began
    if SOLVE_LOG is not None:
        SOLVE_LOG.append({"stage": stage, "variables": program.prog.num_vars(), "wall_s": wall,
                          "cpu_s": cpu_s, "status": result.get_solution_result().name})
    return result, wall, cpu_s


_CACHE: dict = {}
_CACHE_LIMIT = 256


def cached_programs() -> list:
    """The programs in the cache, oldest first."""
    return list(_CACHE.values())


def cached_program(scenario: Scenario, options: Options) -> tuple[Program, float]:
    """The program for (scenario, options), built once and reused: (program, build time s, 0 if cached)."""
    key = program_key(scenario, options)
    program = _CACHE.get(key)
    if program is not None:
        return program, 0.0
    began = time.perf_counter()
    program = build_program(scenario, options=options)
    elapsed = time.perf_counter() - began
    program.build_time_s = elapsed
    if len(_CACHE) >= _CACHE_LIMIT:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = program
    return program, elapsed


def build_estimate(scenario: Scenario, options: Options, like: Options) -> float:
    """s that building the program for `options` will take: 0 when it is cached, else the build time of
    the cached program for `like` (the same program at another N) scaled to N: linearly with the states
    as variables (transcription), by (N / N_like)^2 without them (single shooting: each state is an
    expression of every step before it); 0 when `like` is not cached either."""
    if program_key(scenario, options) in _CACHE:
        return 0.0
    known = _CACHE.get(program_key(scenario, like))
    if known is None:
        return 0.0
    power = 1 if options.transcription else 2
    return getattr(known, "build_time_s", 0.0) * (options.num_steps / like.num_steps) ** power


def clear_cache() -> None:
    _CACHE.clear()


def program_key(scenario: Scenario, options: Options) -> str:
    """A cache key: everything but the start and goal, which Program.set_problem changes, and epsilon, which
    only judges a plan (a route's intermediate legs plan with a looser one, `nlp.route`)."""
    data = scenario.to_dict()
    data["problem"] = {key: value for key, value in data["problem"].items()
                       if key not in ("start", "goal", "epsilon")}
    return json.dumps([data, dataclasses.asdict(options)], sort_keys=True, default=list)
