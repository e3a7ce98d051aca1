"""Seeded hostile command lines and output paths (see tests/fuzz_inputs.py).

Every case is refused before any solve, comparison, experiment or simulation starts (the test
replaces those entry points by sentinels): one line, exit code 2.
"""

from __future__ import annotations

import random

from tests.fuzz_inputs import SEED, Case
from tests.fuzz_plans import base_plan_text

LONG = "x" * 300

# Each group is bad on its own; a group naming --method carries an option that method refuses, so
# any combination (argparse keeps the last --method) is still refused.
PLAN_BAD = [
    ["--seed", "-1"], ["--seed", "-100"], ["--method", "rrt", "--seed", "-3"], ["--budget", "-5"], ["--step", "0.01"],
    ["--goal-bias", "0.2"], ["--max-nodes", "10"], ["--exact-solver", "scip"],
    ["--method", "rrt", "--restarts", "2"], ["--method", "rrt", "--tolerance", "1e-4"],
    ["--method", "rrt", "--iterations", "5"], ["--method", "rrt", "--steps", "3"],
    ["--method", "rrt", "--variables", "xi-p"], ["--method", "rrt", "--no-polish"],
    ["--method", "rrt", "--region", "sigmoid"], ["--method", "rrt", "--force-margin", "0.1"],
    ["--method", "rrt", "--solver", "ipopt"], ["--method", "rrt", "--exact-solver", "bnb"],
    ["--method", "minlp", "--restarts", "1"], ["--method", "minlp", "--step", "0.01"],
    ["--method", "minlp", "--region", "cover"], ["--method", "minlp", "--goal-bias", "0.5"],
    ["--method", "minlp", "--switch-polishes", "1"], ["--method", "minlp", "--max-nodes", "3"],
    ["--method", "rrt", "--budget", "-5"], ["--method", "rrt", "--budget", "nan"], ["--method", "rrt", "--budget", "inf"],
    ["--method", "rrt", "--budget", "0"], ["--method", "minlp", "--budget", "1e9"], ["--method", "minlp", "--budget", "-1"],
    ["--method", "rrt", "--step", "-1"], ["--method", "rrt", "--step", "nan"], ["--method", "rrt", "--goal-bias", "2"],
    ["--method", "rrt", "--goal-bias", "nan"], ["--method", "rrt", "--max-nodes", "0"],
    ["--method", "rrt", "--max-nodes", "-5"],
    ["--steps", "0"], ["--steps", "61"], ["--steps", "1000"], ["--steps", "abc"], ["--steps", "1e3"], ["--steps", "-1"],
    ["--steps", "9" * 5000], ["--steps", "3.5"], ["--method", "minlp", "--steps", "100"],
    ["--start", "nan,0,0"], ["--start", "0,0"], ["--start", "0.2,0,0"], ["--goal", "0,0,1.5"], ["--goal", "a,b,c"],
    ["--start", "1e400,0,0"], ["--goal", "0,0,0,0"], ["--start", ""], ["--start", "," * 1000],
    ["--goal", "0.049,0,0"], ["--start", "inf,0,0"],
    ["--tolerance", "0"], ["--tolerance", "nan"], ["--tolerance", "-1"], ["--iterations", "0"], ["--restarts", "-1"],
    ["--force-margin", "0.3"], ["--force-margin", "nan"], ["--switch-polishes", "-1"], ["--constant-sequences", "-1"],
    ["--restarts", "1000000"], ["--iterations", "1000000000"], ["--switch-polishes", "100000"],
    ["--method", "rrt", "--max-nodes", "1000000000000"], ["--method", "rrt", "--budget", "1e7"],
    ["--seed", "abc"], ["--seed", "1.5"], ["--iterations", "1.5"], ["--method", "foo"], ["--solver", "gurobi"],
    ["--variables", "xyz"], ["--budget", "abc"], ["--unknown-option"], ["extra_positional"],
    ["--scenario", "{dir}"], ["--scenario", "nope"], ["--scenario", "{dir}/missing.yaml"], ["--scenario", "x" * 5000],
    ["--scenario", "/dev/zero"], ["--scenario", "/etc/passwd"], ["--scenario", ""], ["--scenario", "{dir}/afile"],
]
CONES_BAD = [["--pad", "nan,0"], ["--pad", "1,1"], ["--pad", "0"], ["--pad", "a,b"], ["--pad", "1e400,0"],
             ["--pusher", "nope"], ["--pusher", ""], ["--scenario", "{dir}"], ["--scenario", "zzz"],
             ["--pad", "0.045,0"], ["--json", "--pad", ",,"]]
COMPARE_BAD = [["--instances", "0"], ["--instances", "-1"], ["--instances", "10001"], ["--scip-time", "1e9"], ["--steps", "0"], ["--steps", "100"], ["--seed", "-1"],
               ["--scip-time", "nan"], ["--bnb-time", "-1"], ["--bnb-time", "inf"], ["--scip-time", "0"],
               ["--scenario", "{dir}"], ["--instances", "abc"]]
EXPERIMENT_BAD = [["nope"], ["budget", "--workers", "0"], ["budget", "--seed", "-1"], ["all", "--workers", "-2"],
                  ["budget", "--workers", "abc"], [""], ["../budget"], ["budget", "--workers", "100000"]]
SIMULATE_BAD = [["--time-step", "0"], ["--time-step", "nan"], ["--time-step", "1"], ["--realtime", "-1"],
                ["--realtime", "nan"], ["--realtime", "1e-300"], ["--realtime", "inf"], ["--mode", "x"], ["--scenario", "nope"], ["--scenario", "t_shape"],
                ["--pads", "x"], ["--scenario", "{dir}"]]
CHECK_BAD = [["{dir}"], ["{dir}/missing.json"], ["/dev/zero"], [LONG * 20], [""], ["{dir}/afile"], ["/etc/passwd"]]

FILE_PATHS = ["", "{dir}/missing/out.json", "{dir}", "{dir}/afile/out.json", "{dir}/sub/", LONG + ".json",
              "{dir}/" + LONG + ".json"]
READ_ONLY = "/sys/prepush-fuzz.json"     # root may write anywhere else; sysfs refuses new files


def _files():
    return {"afile": b"not a folder\n", "plan.json": base_plan_text().encode()}


def _case(category, index, argv, **kwargs) -> Case:
    return Case(id=f"{category}-{argv[0] or 'empty'}-{index}", category=category, argv=tuple(argv), make=_files,
                **kwargs)


def bad_argument_cases(rng: random.Random, combinations_only: bool = False) -> list[Case]:
    cases = [] if combinations_only else [_case("bad-argument", i, ["plan", *group]) for i, group in enumerate(PLAN_BAD)]
    for i in range(60):
        groups = rng.sample(PLAN_BAD, rng.randint(2, 3))
        ok = rng.choice([[], ["--scenario", "t_shape"], ["--scenario", "l_shape"], ["--out", "{dir}/p.json"]])
        argv = ["plan", *ok]
        for group in groups:
            argv += group
        cases.append(_case("bad-argument", 100 + i, argv))
    if combinations_only:
        return cases + long_value_cases(rng)
    cases += [_case("bad-argument", 200 + i, ["cones", *group]) for i, group in enumerate(CONES_BAD)]
    cases += [_case("bad-argument", 300 + i, ["compare", *group]) for i, group in enumerate(COMPARE_BAD)]
    cases += [_case("bad-argument", 400 + i, ["experiment", *group]) for i, group in enumerate(EXPERIMENT_BAD)]
    cases += [_case("bad-argument", 500 + i, ["simulate", "{dir}/plan.json", *group])
              for i, group in enumerate(SIMULATE_BAD)]
    cases += [_case("bad-argument", 600 + i, ["check", *group]) for i, group in enumerate(CHECK_BAD)]
    cases += [_case("bad-argument", 700 + i, ["simulate", *group]) for i, group in enumerate(CHECK_BAD)]
    return cases


def output_path_cases(rng: random.Random) -> list[Case]:
    paths = FILE_PATHS + [READ_ONLY]
    plots = paths + ["{dir}/plan.txt", "{dir}/plan", "{dir}/plan.json", "{dir}/plan.png.bak"]
    folders = ["", "{dir}/afile", "{dir}/afile/sub", "/sys/prepush-fuzz"]
    cases = []
    for path in paths:
        cases.append(_case("output-path", len(cases), ["plan", "--out", path]))
        cases.append(_case("output-path", len(cases), ["plan", "--method", "rrt", "--out", path, "--plot", "{dir}/p.png"]))
        cases.append(_case("output-path", len(cases), ["simulate", "{dir}/plan.json", "--log", path]))
    for path in plots:
        cases.append(_case("output-path", len(cases), ["plan", "--plot", path]))
        cases.append(_case("output-path", len(cases), ["plan", "--out", "{dir}/ok.json", "--plot", path]))
        cases.append(_case("output-path", len(cases), ["cones", "--plot", path]))
    for path in paths + ["{dir}/run.txt", "{dir}/run"]:
        cases.append(_case("output-path", len(cases), ["simulate", "{dir}/plan.json", "--record", path]))
    for argv in (["cones", "--plot", "{dir}/\udcff.png"], ["cones", "--scenario", "{dir}/\udcff.yaml"],
                 ["check", "{dir}/\udcff.json"], ["plan", "--out", "{dir}/missing/\udcff.json"]):
        cases.append(_case("output-path", len(cases), argv, expect="clean" if argv[1] == "--plot" else "error"))
    for argv in (["plan", "--out", "{dir}/same.png", "--plot", "{dir}/same.png"],
                 ["simulate", "{dir}/plan.json", "--log", "{dir}/plan.json"],
                 ["simulate", "{dir}/plan.json", "--log", "{dir}/run.html", "--record", "{dir}/run.html"],
                 ["plan", "--scenario", "{dir}/s.yaml", "--out", "{dir}/s.yaml"]):
        cases.append(_case("output-path", len(cases), argv))
    for path in folders:
        cases.append(_case("output-path", len(cases), ["compare", "--out", path]))
        cases.append(_case("output-path", len(cases), ["experiment", "budget", "--out", path]))
    return cases


# Options whose value argparse converts or chooses (its own messages) and ones the commands check.
LONG_VALUE_OPTIONS = [("plan", "--seed"), ("plan", "--steps"), ("plan", "--method"), ("plan", "--solver"),
                      ("plan", "--budget"), ("plan", "--start"), ("plan", "--scenario"), ("cones", "--pad"),
                      ("cones", "--pusher"), ("compare", "--instances"), ("simulate", "--time-step"),
                      ("simulate", "--mode"), ("experiment", "--workers"), ("check", "--quiet")]


def long_value_cases(rng: random.Random, count: int = 20) -> list[Case]:
    """Values of hundreds to thousands of characters: the error line quotes at most a few hundred."""
    cases = []
    for i in range(count):
        command, option = rng.choice(LONG_VALUE_OPTIONS)
        value = rng.choice(["9", "x", "-", "1,", "\u00e9", "'", " "]) * rng.choice([300, 1000, 5000])
        argv = {"simulate": ["simulate", "{dir}/plan.json"], "experiment": ["experiment", "budget"],
                "check": ["check", "{dir}/plan.json"]}.get(command, [command])
        cases.append(_case("long-value", i, [*argv, option, value]))
    return cases


def argument_cases(seed: int = SEED, family: str = "") -> list[Case]:
    """Every argument case; a second `family` (another seed) draws only the random combinations afresh."""
    rng = random.Random(seed + 2)
    if family:
        return bad_argument_cases(rng, combinations_only=True)
    return bad_argument_cases(rng) + output_path_cases(rng) + long_value_cases(rng)
