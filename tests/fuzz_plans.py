"""Seeded hostile plan files for `prepush check` and `prepush simulate` (see tests/fuzz_inputs.py).

The base plans are made by drake_prepush.plan.make_plan from pushes inside the exact motion cone,
so the untouched files pass `check`; every case changes them.
"""

from __future__ import annotations

import json
import random
from functools import lru_cache

import numpy as np

from drake_prepush import mechanics
from drake_prepush.plan import make_plan
from drake_prepush.scenario import load_scenario, scenario_from_dict
from tests.fuzz_inputs import RAW, SEED, Case, bomb_text, set_path, del_path


def _push(scenario, pusher: int, state, weights, speed=0.001):
    return speed * mechanics.exact_cone_twists(scenario, pusher, np.asarray(state)[:2], np.asarray(weights))[0]


@lru_cache(maxsize=None)
def base_plan_text(reached: bool = True) -> str:
    """A two-push square plan (floor, then left wall) that passes check; goal at its end if reached."""
    square = load_scenario("square")
    start = np.array([0.01, 0.0, 0.0])
    first = _push(square, 0, start, [0.2, 0.3, 0.3, 0.2])
    middle = start + 0.5 * first
    second = _push(square, 2, middle, [0.25, 0.25, 0.25, 0.25])
    end = middle + 0.5 * second
    goal = end if reached else end + np.array([-0.01, 0.0, 0.0])
    plan = make_plan(square, start, goal, method="nlp", solver="snopt", status="fuzz", solve_time_s=0.0,
                     pushers=[0, 2], twists=[first, second], durations=[0.5, 0.5])
    assert plan["reached"] is reached
    return json.dumps(plan, indent=1)


def base_plan(reached: bool = True) -> dict:
    return json.loads(base_plan_text(reached))


def plan_bytes(plan: dict, raw: str | None = None) -> bytes:
    """The plan as a JSON file, on one line: json.dumps without indent runs its C encoder, which is ten
    times quicker than the indenting one on these plans (a fifth of the fuzz cases' time went there)."""
    text = json.dumps(plan)
    if raw is not None:
        text = text.replace(f'"{RAW}"', raw)
    return text.encode("utf-8")


def plan_case(category: str, index: int, make_bytes, expect: str = "error", command: str = "check",
              xfail: str | None = None, slow: bool = False, extra: tuple = ()) -> Case:
    return Case(id=f"{category}-{command}-{index}", category=category,
                argv=(command, "{dir}/plan.json", *extra), expect=expect,
                make=lambda: {"plan.json": make_bytes()}, xfail=xfail, slow=slow)


PLAN_NUMBERS = ["epsilon", "goal_distance", "solve_time_s", "start.0", "goal.2", "segments.0.duration_s",
                "segments.1.twist.2", "states.1.0", "scenario.gravity_mps2", "scenario.grasp.pad_radius_m",
                "scenario.object.vertices.0.1", "scenario.pushers.0.friction", "weights.lambda_s"]
PLAN_REQUIRED = ["schema", "scenario", "start", "goal", "weights", "epsilon", "method", "solver", "status",
                 "solve_time_s", "segments", "states", "goal_distance", "reached", "segments.0.pusher",
                 "segments.1.twist", "segments.0.duration_s", "segments.1.end_state", "scenario.object",
                 "scenario.pushers", "scenario.grasp.pad_radius_m"]
PLAN_FIELDS = PLAN_NUMBERS + ["schema", "method", "segments", "segments.0", "segments.0.pusher",
                              "segments.0.pusher_name", "scenario", "scenario.name", "reached", "states"]


def _edited(path: str, value, reached: bool = True) -> dict:
    plan = base_plan(reached)
    set_path(plan, path, value)
    return plan


def file_cases(rng: random.Random, command: str) -> list[Case]:
    """Encoding, size, nesting, number-range and structure errors: exit 2 for check and simulate."""
    text = base_plan_text()
    base = text.encode()
    cases = [plan_case("non-utf8", i, make, command=command) for i, make in enumerate([
        lambda: text.encode("utf-16"), lambda: text.encode("utf-16-be"),
        lambda: text.replace('"fuzz"', '"f\u00fcr"').encode("latin-1"),
        lambda: base[:100] + b"\xff" + base[100:], lambda: base[:7] + b"\x00" + base[7:],
        lambda: bytes(random.Random(1).randrange(256) for _ in range(2048))])]
    cases.append(plan_case("huge", 0, lambda: b'{"pad": "' + b"x" * (4 * 1024 * 1024 + 10) + b'"}', command=command,
                           slow=True))
    for i in range(8 if command == "check" else 3):
        depth = rng.choice([65, 500, 5000, 100000])
        path = rng.choice(PLAN_FIELDS)
        raw = "[" * depth + "]" * depth if rng.random() < 0.5 else '{"a":' * depth + "1" + "}" * depth
        cases.append(plan_case("deep-nesting", i, lambda p=path, r=raw: plan_bytes(_edited(p, RAW), r),
                               command=command))
    for i in range(10 if command == "check" else 3):
        path = rng.choice(PLAN_NUMBERS)
        raw = rng.choice(["", "-"]) + "9" * rng.choice([309, 400, 4300, 5000])
        cases.append(plan_case("huge-int", i, lambda p=path, r=raw: plan_bytes(_edited(p, RAW), r), command=command))
    for i in range(10 if command == "check" else 3):
        path = rng.choice(PLAN_NUMBERS)
        raw = rng.choice(["NaN", "Infinity", "-Infinity", "1e999", "-1e400"])
        cases.append(plan_case("nan-inf", i, lambda p=path, r=raw: plan_bytes(_edited(p, RAW), r), command=command))
    for i, path in enumerate(PLAN_REQUIRED if command == "check" else PLAN_REQUIRED[::4]):
        plan = base_plan()
        del_path(plan, path)
        # check reports a broken stored scenario as a failed check (exit 1); the rest are exit 2.
        expect = "reject" if path.startswith("scenario.") and command == "check" else "error"
        cases.append(plan_case("missing", i, lambda p=plan: plan_bytes(p), expect=expect, command=command))
    wrong = ["abc", 42, 1.5, True, None, [], {}, [1, 2], {"a": [1]}]
    for i in range(20 if command == "check" else 5):
        path, value = rng.choice(PLAN_FIELDS), rng.choice(wrong)
        cases.append(plan_case("wrong-type", i, lambda p=path, v=value: plan_bytes(_edited(p, v)), expect="clean",
                               command=command))
    for i, raw in enumerate([b"", b"[]", b"null", b"42", b'"plan"', b"{", b'{"schema": ', b"{'a': 1}"]):
        cases.append(plan_case("missing", 100 + i, lambda r=raw: r, command=command))
    for i, (path, raw) in enumerate([("method", '"\\ud800"'), ("scenario.name", '"x\\udfff"'),
                                     ("segments.0.pusher_name", '"\\udc80\\udc80"')]):
        cases.append(plan_case("non-utf8", 10 + i, lambda p=path, r=raw: plan_bytes(_edited(p, RAW), r),
                               command=command))
    cases.append(plan_case("non-utf8", 20, lambda: plan_bytes(base_plan()).replace(b'"schema"', b'"\\udc00": 1, "schema"'),
                           command=command))
    many = base_plan()
    segment = many["segments"][0]
    many["segments"] = [segment] * 10000            # one dict 10000 times: the same JSON as 10000 copies
    many["states"] = [many["start"]] * 10001
    cases.append(plan_case("huge", 1, lambda: plan_bytes(many), command=command))
    bomb = bomb_text(9, 9, rng)     # JSON has no aliases: the YAML bomb is a syntax error there
    cases.append(plan_case("alias-bomb", 0, lambda: plan_bytes(_edited("scenario.name", RAW), bomb), command=command))
    return cases


def _scenario_of(plan: dict):
    return scenario_from_dict(plan["scenario"], "fuzz")


def tampered_cases(rng: random.Random) -> list[Case]:
    """Edits that `check` detects today (exit 1): rollout, distance, reached, weights, cone."""
    cases = []

    def add(plan, expect="reject"):
        cases.append(plan_case("plan-tampered", len(cases), lambda p=plan: plan_bytes(p), expect=expect))

    for _ in range(6):
        plan = base_plan()
        n, k = rng.randrange(1, 3), rng.randrange(3)
        plan["states"][n][k] += rng.choice([-1, 1]) * 10 ** rng.uniform(-8, -3)
        add(plan)
    for _ in range(3):
        plan = base_plan()
        plan["goal_distance"] = plan["goal_distance"] + 10 ** rng.uniform(-6, -2)
        add(plan)
    for reached in (True, False):
        plan = base_plan(reached)
        plan["reached"] = not reached
        add(plan)
    for key in ("lambda_s", "lambda_theta", "lambda_kl"):
        plan = base_plan()
        plan["weights"][key] = plan["weights"][key] * rng.uniform(1.5, 3)
        add(plan)
    for _ in range(4):
        plan, n = base_plan(), rng.randrange(2)
        factor = rng.choice([-1.0, 50.0, 1000.0])
        plan["segments"][n]["twist"] = [factor * v for v in plan["segments"][n]["twist"]]
        _rollout_again(plan)
        add(plan)
    for pusher in (1, 3):
        plan = base_plan()
        plan["segments"][0]["pusher"] = pusher
        plan["segments"][0]["pusher_name"] = plan["scenario"]["pushers"][pusher]["name"]
        add(plan)
    for path, value in (("epsilon", -1e-4), ("epsilon", 0.0), ("scenario.weights.lambda_s", 0.0),
                        ("scenario.object.pieces.0", [[1.4, 0.0], [1.5, 0.0], [1.5, 0.1]])):
        add(_edited(path, value))
    return cases


def _rollout_again(plan: dict) -> None:
    """Makes the stored states, end states and goal distance consistent with edited twists."""
    state = np.array(plan["start"], dtype=float)
    states = [state.tolist()]
    for segment in plan["segments"]:
        segment["start_state"] = state.tolist()
        state = state + segment["duration_s"] * np.array(segment["twist"])
        segment["end_state"] = state.tolist()
        states.append(state.tolist())
    plan["states"] = states
    plan["goal_distance"] = _scenario_of(plan).weights.goal_distance(state, plan["goal"])
    plan["reached"] = False


def checker_cases(rng: random.Random) -> list[Case]:
    """Edits the checker detects by re-deriving the scenario (bundled file, pusher names, simulate's check)."""
    cases = []

    def add(plan, command="check", extra=()):
        cases.append(plan_case("plan-tampered", 100 + len(cases), lambda p=plan: plan_bytes(p), expect="reject",
                               command=command, extra=extra))

    for epsilon in (1.0, 0.01):            # the goal misses by ~5 mm: a loosened epsilon "reaches"
        plan = base_plan()
        plan["goal"][0] += 0.005
        plan["epsilon"] = plan["scenario"]["problem"]["epsilon"] = epsilon
        plan["goal_distance"] = _scenario_of(plan).weights.goal_distance(plan["states"][-1], plan["goal"])
        add(plan)
    add(_friction_plan(10.0))               # pusher frictions raised: a twist outside the real cone
    for name in ("t_shape", "sim_square"):  # a square that claims another bundled name
        add(_edited("scenario.name", name))
    plan = base_plan()
    plan["segments"][0]["pusher_name"] = "left_wall"    # contradicts pusher index 0 (floor)
    add(plan)
    for edit in ("reached", "states"):      # simulate must run check first and refuse
        plan = base_plan(edit != "reached")
        if edit == "reached":
            plan["reached"] = True
        else:
            plan["states"][2][0] += 0.2
        add(plan, command="simulate")
    return cases


def _friction_plan(friction: float) -> dict:
    square = load_scenario("square")
    data = square.to_dict()
    for pusher in data["pushers"]:
        pusher["friction"] = friction
        pusher.pop("contacts")
    tampered = scenario_from_dict(data, "tampered")
    start = np.array([0.01, 0.0, 0.0])
    for weights in ([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]):
        twist = _push(tampered, 0, start, weights)
        if not mechanics.exact_membership(square, 0, start[:2], twist).inside:
            break
    else:
        raise AssertionError("no edge of the friction-10 cone lies outside the real floor cone")
    end = start + 0.5 * twist
    return make_plan(tampered, start, end, method="nlp", solver="snopt", status="fuzz", solve_time_s=0.0,
                     pushers=[0], twists=[twist], durations=[0.5])


# Numbers of the embedded scenario copy: any change beyond rounding is a difference from the bundled file.
SCENARIO_NUMBERS = ["gravity_mps2", "object.mass_kg", "object.thickness_m", "object.center_of_mass.0",
                    "object.vertices.1.0", "object.pieces.0.2.1", "grasp.friction_budget_N", "grasp.finger_friction",
                    "grasp.pad_radius_m", "grasp.pressure_constant", "pushers.0.friction", "pushers.2.friction",
                    "pushers.1.normal.0", "pushers.3.contacts.0.1", "problem.start.1", "problem.goal.2",
                    "problem.epsilon", "problem.theta_limit_rad", "problem.speed_limit_mps", "problem.horizon_s",
                    "weights.lambda_s", "weights.lambda_theta", "weights.lambda_p", "weights.lambda_e",
                    "weights.lambda_kl", "weights.sigmoid_alpha"]


def _get(data, path: str):
    for part in path.split("."):
        data = data[int(part)] if part.isdigit() else data[part]
    return data


def _nudged(value: float, rng: random.Random) -> float:
    """value changed by a random relative 1e-6 .. 1 (an absolute 1e-6 .. 1e-2 for a zero)."""
    if value == 0:
        return rng.choice([-1, 1]) * 10 ** rng.uniform(-6, -2)
    return value * (1 + rng.choice([-1, 1]) * 10 ** rng.uniform(-6, -0.5))


def _peak(plan: dict) -> float:
    from drake_prepush.plan import peak_speeds
    return float(np.max(peak_speeds(_scenario_of(plan), [s["twist"] for s in plan["segments"]])))


def _speed_scaled(plan: dict, factor: float) -> dict:
    """The same rollout at `factor` times the speed (twists times factor, durations divided by it)."""
    for segment in plan["segments"]:
        segment["twist"] = [factor * v for v in segment["twist"]]
        segment["duration_s"] = segment["duration_s"] / factor
    return plan


def mutation_cases(rng: random.Random, count: int = 40) -> list[Case]:
    """Random tampering that every checked quantity must catch (reject), and random edits that keep the
    plan valid (pass: exit 0), so that a checker refusing everything fails too."""
    cases = []

    def add(plan, expect="reject"):
        cases.append(plan_case(f"plan-mutated-{expect}", len(cases), lambda p=plan: plan_bytes(p), expect=expect))

    limit = load_scenario("square").problem.speed_limit_mps
    bundled = [name for name in ("t_shape", "l_shape", "sim_square", "sim_t_shape", "c_shape")]
    for _ in range(count):
        plan, kind = base_plan(), rng.randrange(8)
        if kind == 0:                                   # the embedded copy differs from the bundled file
            path = rng.choice(SCENARIO_NUMBERS)
            set_path(plan["scenario"], path, _nudged(_get(plan["scenario"], path), rng))
        elif kind == 1:                                 # a stored state off the rollout
            plan["states"][rng.randrange(1, 3)][rng.randrange(3)] += rng.choice([-1, 1]) * 10 ** rng.uniform(-8, -3)
        elif kind == 2:                                 # a pusher name contradicting its index
            segment = plan["segments"][rng.randrange(2)]
            names = [p["name"] for p in plan["scenario"]["pushers"] if p["name"] != segment["pusher_name"]]
            segment["pusher_name"] = rng.choice(names)
        elif kind == 3:                                 # faster than the speed limit, the same rollout
            _speed_scaled(plan, limit / _peak(plan) * rng.uniform(1.001, 5))
        elif kind == 4:                                 # a goal missed, with a plan epsilon that "reaches" it
            plan["goal"][rng.randrange(2)] += rng.choice([-1, 1]) * rng.uniform(2e-4, 5e-3)
            plan["epsilon"] = rng.uniform(1.0, 100.0) * _scenario_of(plan).weights.goal_distance(
                plan["states"][-1], plan["goal"])
            plan["goal_distance"] = _scenario_of(plan).weights.goal_distance(plan["states"][-1], plan["goal"])
        elif kind == 5:                                 # a weight of the plan's own
            key = rng.choice(sorted(plan["weights"]))
            plan["weights"][key] = _nudged(plan["weights"][key], rng)
        elif kind == 6:                                 # another bundled scenario's name on the square
            plan["scenario"]["name"] = rng.choice(bundled)
        else:                                           # reached or goal_distance that the rollout denies
            if rng.random() < 0.5:
                plan = base_plan(False)
                plan["reached"] = True
            else:
                plan["goal_distance"] += 10 ** rng.uniform(-7, -2)
        add(plan)
    for _ in range(count // 4):
        plan, kind = base_plan(), rng.randrange(3)
        if kind == 0:                                   # slower: the same pushes, still stable, still within limits
            _speed_scaled(plan, rng.uniform(0.05, 1.0))
        elif kind == 1:                                 # not bundled: the copy is trusted
            plan["scenario"]["name"] = f"my_square_{rng.randrange(1000)}"
        else:                                           # text only, or rounding-sized noise
            if rng.random() < 0.5:
                plan["scenario"]["description"] = "".join(rng.choice("abc xyz") for _ in range(rng.randrange(300)))
            else:
                path = rng.choice(SCENARIO_NUMBERS[:4] + SCENARIO_NUMBERS[6:12])
                set_path(plan["scenario"], path, _get(plan["scenario"], path) * (1 + rng.uniform(-1e-12, 1e-12)))
        add(plan, expect="pass")
    return cases


def plan_cases(seed: int = SEED, family: str = "") -> list[Case]:
    """Every plan case; a second `family` (another seed) draws only the random groups afresh."""
    rng = random.Random(seed + 1)
    if family:
        return file_cases(rng, "check") + tampered_cases(rng) + mutation_cases(rng)
    return (file_cases(rng, "check") + file_cases(rng, "simulate") + tampered_cases(rng) + checker_cases(rng)
            + mutation_cases(rng))
