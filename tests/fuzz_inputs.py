"""Seeded generators of hostile inputs for the command line (tests/test_fuzz.py runs them).

Each generator returns Case objects: the files to write (made lazily: some are megabytes), the
argv for drake_prepush.cli.main with "{dir}" standing for the case's folder, and the outcome
expected:

* "error": exit code 2 and one clear stderr line "prepush CMD: error: ..." (argparse: last line);
* "reject": exit code 1 or 2 (a tampered plan `check` must not pass);
* "clean": no traceback and no hang, any documented exit code (inputs that later work makes valid);
* "pass": exit code 0 (a plan edited in ways that keep it valid: a checker refusing everything fails).

Scenario files go through `prepush cones` (it loads and validates, then computes four cones: no
solve). Plan files are in tests/fuzz_plans.py.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import random
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import yaml

from drake_prepush.scenario import load_scenario, models_dir

SEED = 20261217
SECOND_SEED = 20270311   # the second seed family: the same generators, new draws (tests/test_fuzz.py)
RAW = "__RAW__"          # placeholder replaced by raw text after dumping


@dataclass(frozen=True)
class Case:
    id: str
    category: str
    argv: tuple
    expect: str = "error"                       # "error", "reject", "clean" or "pass"
    make: Callable[[], dict] = field(default=dict, compare=False)   # () -> {file name: bytes}
    xfail: str | None = None                    # reason: strict xfail until the named work lands
    slow: bool = False

    @property
    def command(self) -> str:
        return self.argv[0]


@lru_cache(maxsize=None)
def raw_scenario(name: str = "square") -> dict:
    """The bundled scenario file as typed (not resolved: no contacts, no pieces)."""
    return yaml.safe_load((models_dir() / "scenarios" / f"{name}.yaml").read_text())


def scenario_yaml(data: dict, raw: str | None = None) -> bytes:
    text = yaml.safe_dump(data, default_flow_style=None, sort_keys=False, width=10 ** 6)
    if raw is not None:
        text = text.replace(f"'{RAW}'", raw).replace(RAW, raw)
    return text.encode("utf-8")


def set_path(data, path: str, value) -> None:
    *parents, last = path.split(".")
    for part in parents:
        data = data[int(part)] if part.isdigit() else data[part]
    if last.isdigit():
        data[int(last)] = value
    else:
        data[last] = value


def del_path(data, path: str) -> None:
    *parents, last = path.split(".")
    for part in parents:
        data = data[int(part)] if part.isdigit() else data[part]
    del data[int(last) if last.isdigit() else last]


def with_value(path: str, value, name: str = "square") -> dict:
    data = copy.deepcopy(raw_scenario(name))
    set_path(data, path, value)
    return data


NUMBER_FIELDS = ["gravity_mps2", "object.mass_kg", "object.thickness_m", "grasp.friction_budget_N",
                 "grasp.finger_friction", "grasp.pad_radius_m", "grasp.pressure_constant", "pushers.0.friction",
                 "pushers.3.friction", "problem.horizon_s", "problem.epsilon", "problem.theta_limit_rad",
                 "weights.lambda_s", "weights.lambda_theta", "weights.lambda_p", "weights.lambda_kl",
                 "weights.sigmoid_alpha"]
COMPONENT_FIELDS = ["object.vertices.0.0", "object.vertices.2.1", "problem.start.0", "problem.goal.2",
                    "pushers.1.normal.0", "pushers.2.normal.1"]
VECTOR_FIELDS = ["object.vertices", "problem.start", "problem.goal", "pushers.0.normal", "object.vertices.1"]
TEXT_FIELDS = ["name", "pushers.0.name"]
REQUIRED_FIELDS = ["name", "gravity_mps2", "object", "object.vertices", "object.mass_kg", "grasp",
                   "grasp.friction_budget_N", "grasp.pad_radius_m", "pushers", "pushers.0.name",
                   "pushers.1.normal", "pushers.2.friction", "problem", "problem.start", "problem.goal"]
ANY_FIELDS = NUMBER_FIELDS + COMPONENT_FIELDS + VECTOR_FIELDS + TEXT_FIELDS + ["description"]


def scenario_case(category: str, index: int, data_bytes: Callable[[], bytes], expect: str = "error",
                  xfail: str | None = None, slow: bool = False, extra: tuple = ()) -> Case:
    return Case(id=f"{category}-{index}", category=category,
                argv=("cones", "--scenario", "{dir}/scenario.yaml", *extra), expect=expect,
                make=lambda: {"scenario.yaml": data_bytes()}, xfail=xfail, slow=slow)


def bomb_text(width: int, depth: int, rng: random.Random) -> str:
    """A flow-style billion-laughs value: width**depth leaves from depth anchors."""
    levels = [f"&l0 [{', '.join(['lol'] * width)}]"]
    for level in range(1, depth):
        levels.append(f"&l{level} [{', '.join([f'*l{level - 1}'] * width)}]")
    return "[" + ", ".join(levels) + "]"


def deep_text(depth: int, rng: random.Random) -> str:
    opening, closing = rng.choice([("[", "]"), ("{a: ", "}")])
    return opening * depth + "1" + closing * depth


# ----------------------------------------------------------------------------- scenario files

def non_utf8_cases(rng: random.Random) -> list[Case]:
    base = scenario_yaml(raw_scenario())
    text = base.decode()
    makers = [
        lambda: text.encode("utf-16"), lambda: text.encode("utf-16-le"), lambda: text.encode("utf-16-be"),
        lambda: text.encode("utf-32"),
        lambda: text.replace("square plate", "carr\u00e9 plate").encode("latin-1"),
        lambda: text.replace("name: square", "name: b\u00e9b\u00e9").encode("cp1252"),
    ]
    for _ in range(8):
        offset = rng.randrange(len(base))
        bad = bytes([rng.choice([0x80, 0xC3, 0xE9, 0xFF, 0xFE, 0xC0])])
        makers.append(lambda offset=offset, bad=bad: base[:offset] + bad + base[offset:])
    for _ in range(4):
        size = rng.choice([16, 512, 4096])
        blob = bytes(rng.randrange(256) for _ in range(size))
        makers.append(lambda blob=blob: blob)
    for _ in range(3):
        offset = rng.randrange(len(base))
        makers.append(lambda offset=offset: base[:offset] + b"\x00" + base[offset:])
    return [scenario_case("non-utf8", i, make) for i, make in enumerate(makers)]


def huge_file_cases(rng: random.Random) -> list[Case]:
    base = scenario_yaml(raw_scenario())
    return [
        scenario_case("huge", 0, lambda: base + b"# " + b"x" * (1100 * 1024) + b"\n", slow=True),
        scenario_case("huge", 1, lambda: base.replace(b"description: ", b"description: " + b"y" * (1100 * 1024)),
                      slow=True),
        scenario_case("huge", 2, lambda: b"v: [" + b"1.0, " * 300_000 + b"1]\n", slow=True),
        # Just under the size limit and the value budget: parsed in full (the heavy case), then ignored.
        scenario_case("huge", 3, lambda: base + b"extra: [" + b"123456.0, " * 90_000 + b"1]\n",
                      expect="clean", slow=True),
    ]


def alias_bomb_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i in range(15):
        width, depth = rng.randint(6, 12), rng.randint(7, 10)
        path = rng.choice(ANY_FIELDS + ["extra_key"])
        text = bomb_text(width, depth, rng)
        cases.append(scenario_case("alias-bomb", i, lambda p=path, t=text: scenario_yaml(with_value(p, RAW), t)))
    recursive = scenario_yaml(raw_scenario()) + b"loop: &loop [1, *loop]\n"
    cases.append(scenario_case("alias-bomb", 15, lambda: recursive))
    return cases


def deep_nesting_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i in range(15):
        depth = rng.choice([65, 100, 1000, 5000, 20000, 100000])
        path = rng.choice(ANY_FIELDS + ["extra_key"])
        text = deep_text(depth, rng)
        cases.append(scenario_case("deep-nesting", i, lambda p=path, t=text: scenario_yaml(with_value(p, RAW), t)))
    block = "".join("  " * level + "- \n" for level in range(200)) + "  " * 200 + "- 1\n"
    cases.append(scenario_case("deep-nesting", 15, lambda: (scenario_yaml(raw_scenario()).decode()
                                                           + "extra:\n" + block).encode()))
    return cases


def huge_int_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i in range(20):
        digits = rng.choice([309, 310, 400, 1000, 4000, 4400, 10000])
        value = rng.choice(["", "-"]) + "9" * digits         # as text: int() refuses > 4300 digits
        path = rng.choice(NUMBER_FIELDS + COMPONENT_FIELDS)
        cases.append(scenario_case("huge-int", i, lambda p=path, v=value: scenario_yaml(with_value(p, RAW), v)))
    return cases


def nan_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i in range(20):
        token = rng.choice([".nan", ".NaN", ".inf", "-.inf", ".Inf", "+.inf", "1.0e+400", "-1.0e+999"])
        path = rng.choice(NUMBER_FIELDS + COMPONENT_FIELDS)
        cases.append(scenario_case("nan-inf", i, lambda p=path, t=token: scenario_yaml(with_value(p, RAW), t)))
    return cases


def missing_field_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i, path in enumerate(REQUIRED_FIELDS):
        data = copy.deepcopy(raw_scenario())
        del_path(data, path)
        cases.append(scenario_case("missing", i, lambda d=data: scenario_yaml(d)))
    for i in range(10):
        data = copy.deepcopy(raw_scenario())
        for path in sorted(rng.sample(REQUIRED_FIELDS, rng.randint(2, 4)), key=len, reverse=True):
            try:
                del_path(data, path)
            except (KeyError, IndexError, TypeError):
                pass
        cases.append(scenario_case("missing", len(REQUIRED_FIELDS) + i, lambda d=data: scenario_yaml(d)))
    for i, text in enumerate([b"", b"# nothing\n", b"[]\n", b"42\n", b"just a string\n", b"---\n...\n"]):
        cases.append(scenario_case("missing", 100 + i, lambda t=text: t))
    return cases


WRONG_VALUES = ["abc", [1, 2, 3, 4, 5], {"a": 1}, True, [], "", [[1, 2]], "1e-3", ["x", "y"]]


def wrong_type_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i in range(40):
        kind = rng.choice(["number", "vector", "text", "component", "section"])
        if kind == "number":
            path, value = rng.choice(NUMBER_FIELDS), rng.choice(WRONG_VALUES)
        elif kind == "vector":
            path, value = rng.choice(VECTOR_FIELDS), rng.choice(["abc", 3.0, {"x": 1}, [1.0], [1, "a", 3], True])
        elif kind == "text":
            path, value = rng.choice(TEXT_FIELDS), rng.choice([42, 1.5, ["a"], {"a": 1}, True, ""])
        elif kind == "component":
            path, value = rng.choice(COMPONENT_FIELDS), rng.choice(["abc", [1], {"a": 1}, True, None])
        else:
            path, value = rng.choice(["object", "grasp", "pushers", "problem", "weights", "pushers.0"]), \
                rng.choice(["abc", 42, [1, 2], True])
        cases.append(scenario_case("wrong-type", i, lambda p=path, v=value: scenario_yaml(with_value(p, v))))
    cases.append(scenario_case("wrong-type", 40, lambda: scenario_yaml(with_value("problem.num_steps", 2.5))))
    cases.append(scenario_case("wrong-type", 41, lambda: scenario_yaml(with_value("description", ["a", "b"]))))
    return cases


def polygon_data(vertices, name: str = "square", **changes) -> dict:
    data = with_value("object.vertices", [[float(x), float(z)] for x, z in vertices], name)
    data["object"].pop("pieces", None)
    data["problem"]["start"], data["problem"]["goal"] = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    for path, value in changes.items():
        set_path(data, path, value)
    return data


def star(points: int, outer: float, inner: float, rng: random.Random) -> list:
    import math
    phase = rng.uniform(0, math.pi)
    return [((outer if k % 2 == 0 else inner) * math.cos(phase + math.pi * k / points),
             (outer if k % 2 == 0 else inner) * math.sin(phase + math.pi * k / points)) for k in range(2 * points)]


def regular(count: int, radius: float) -> list:
    import math
    return [(radius * math.cos(2 * math.pi * k / count), radius * math.sin(2 * math.pi * k / count))
            for k in range(count)]


def bad_polygon_cases(rng: random.Random) -> list[Case]:
    """Polygons that are never valid (error) and ones the geometry rewrite makes valid (clean)."""
    errors = [
        [(0, 0), (0.1, 0)], [(0, 0)], [],                                              # fewer than 3
        [(-0.05, -0.05), (0.05, 0.05), (0.05, -0.05), (-0.05, 0.05)],                  # bow-tie
        [(-0.05, 0), (0, 0), (0.05, 0)],                                               # collinear
        [(-0.05, -0.05), (0.05, -0.05), (0.05, -0.05), (-0.05, -0.05)],               # zero area
        [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (0.06, -0.06), (-0.05, 0.05)],  # self-crossing
    ]
    cases = [scenario_case("bad-polygon", i, lambda v=v: scenario_yaml(polygon_data(v)))
             for i, v in enumerate(errors)]
    cases.append(scenario_case("bad-polygon", 7, lambda: scenario_yaml(
        with_value("object.vertices", [[0, 0], [1, "x"], [0, 1]]))))
    clean = [
        [(-0.05, -0.05), (0.05, -0.05), (0.05, -0.03), (-0.03, -0.03), (-0.03, 0.03), (0.05, 0.03),
         (0.05, 0.05), (-0.05, 0.05)],                                                 # a C
        [(-0.05, -0.05), (-0.05, 0.05), (0.05, 0.05), (0.05, -0.05)],                  # clockwise
        [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (0.0, 0.0), (-0.05, 0.05)],      # a notch from above
    ]
    clean += [star(rng.randint(4, 8), 0.06, rng.uniform(0.02, 0.04), rng) for _ in range(8)]
    for i, vertices in enumerate(clean):
        cases.append(scenario_case("bad-polygon", 10 + i, lambda v=vertices: scenario_yaml(polygon_data(v)),
                                   expect="clean", extra=("--pad", "0,0")))
    degenerate = [
        polygon_data(regular(200, 1e-5), **{"grasp.pad_radius_m": 1e-6}),              # 200-gon, 10 um
        polygon_data(regular(200, 0.05)),                                              # 200-gon, 5 cm
        polygon_data([(-1e-7, -1e-7), (1e-7, -1e-7), (1e-7, 1e-7), (-1e-7, 1e-7)],
                     **{"grasp.pad_radius_m": 1e-8}),                                  # a 0.2 um square
        with_value("pushers.0.normal", [1.5e308, 1.5e308]),                            # its length overflows
        with_value("pushers.0.normal", [1e-300, 0.0]),
    ]
    for i, data in enumerate(degenerate):
        cases.append(scenario_case("degenerate", i, lambda d=data: scenario_yaml(d), expect="clean",
                                   extra=("--pad", "0,0")))
    return cases


def semantic_cases(rng: random.Random) -> list[Case]:
    cases = []
    for i, (path, value) in enumerate([("weights.lambda_s", 0), ("weights.lambda_theta", 0.0),
                                       ("weights.lambda_s", -0.9), ("weights.lambda_theta", -1e-3),
                                       ("weights.lambda_p", -0.1), ("weights.lambda_kl", -1),
                                       ("weights.sigmoid_alpha", 0), ("problem.num_steps", 61),
                                       ("problem.num_steps", 1000), ("problem.num_steps", 10 ** 9),
                                       ("problem.num_steps", 0), ("problem.epsilon", 0),
                                       ("problem.theta_limit_rad", -0.5), ("grasp.pad_radius_m", 0.2),
                                       ("problem.start", [0.2, 0.0, 0.0]), ("problem.goal", [0.0, 0.0, 3.0]),
                                       ("grasp.pressure_constant", 2.0), ("object.center_of_mass", [1.0, 0.0]),
                                       ("pushers.1.name", "floor"), ("pushers.2.normal", [0.0, 0.0]),
                                       ("problem.speed_limit_mps", 0.0), ("problem.speed_limit_mps", 1e3),
                                       ("problem.speed_limit_mps", -0.06), ("problem.speed_limit_mps", "fast")]):
        cases.append(scenario_case("semantic", i, lambda p=path, v=value: scenario_yaml(with_value(p, v))))
    pieces = [piece.tolist() for piece in load_scenario("l_shape").object.pieces]

    def l_with(new_pieces):
        data = copy.deepcopy(raw_scenario("l_shape"))
        data["object"]["pieces"] = new_pieces
        return data

    far = [pieces[0], [[x + 1.4, z] for x, z in pieces[1]]]
    scaled = [pieces[0], [[1.2 * x, 1.2 * z] for x, z in pieces[1]]]
    variants = [far, scaled, [pieces[0]], [pieces[1]], [pieces[0], pieces[0], pieces[1]],
                [pieces[0], [[x + 0.001, z] for x, z in pieces[1]]], [[[x * 1e-3, z * 1e-3] for x, z in p]
                                                                        for p in pieces]]
    for i, variant in enumerate(variants):
        cases.append(scenario_case("pieces", i, lambda v=variant: scenario_yaml(l_with(v))))
    cases.append(scenario_case("pieces", 10, lambda: scenario_yaml(l_with(pieces)), expect="clean",
                               extra=("--pad", "-0.035,0")))
    return cases


def syntax_cases(rng: random.Random) -> list[Case]:
    texts = [b"name: [unclosed\n", b"a: b: c\n", b"\t- tab\n", b"{{{{\n", b"key: 'open\n", b"- - -\n",
             b"? [1, 2]\n: x\n", b"!!python/object/apply:os.system ['true']\n", b"a: !!binary zzz\n",
             b"%YAML 9.9\n---\na: 1\n", b"a: 1\n---\nb: 2\n", b"&a a: *a\n"]
    for _ in range(6):
        texts.append(bytes(rng.choice(b"[]{}:,-?!&*#|>'\" abc\n\t0123") for _ in range(rng.randint(1, 200))))
    return [scenario_case("yaml-syntax", i, lambda t=t: t) for i, t in enumerate(texts)]


def scenario_cases(seed: int = SEED, family: str = "") -> list[Case]:
    """Every scenario case; a second `family` (another seed) draws only the groups that use the seed."""
    rng = random.Random(seed)
    groups = [non_utf8_cases, huge_file_cases, alias_bomb_cases, deep_nesting_cases, huge_int_cases,
              nan_cases, missing_field_cases, wrong_type_cases, bad_polygon_cases, semantic_cases, syntax_cases]
    if family:
        groups = [alias_bomb_cases, deep_nesting_cases, huge_int_cases, nan_cases, wrong_type_cases, syntax_cases,
                  random_value_cases]
    return [case for group in groups for case in group(rng)]


def in_family(cases: list[Case], family: str) -> list[Case]:
    """The cases with ids of their own (`family` in front), for a second seed family."""
    return [dataclasses.replace(case, id=f"{family}{case.id}") for case in cases] if family else cases


HOSTILE_VALUES = [".nan", "-.inf", "1.0e+400", "9" * 400, "-" + "9" * 5000, "'" + "x" * 5000 + "'", "[]", "{}", "''",
                  "!!binary aGVsbG8=", "'\u00e9\u00e9'", "\"\\ud800\"", "0x1F", "0o17", "1_000", "+.5", "~", "null",
                  "yes", "'1e-3'", "[1, [2, [3]]]", "-0.0", "1e-320", "5e-324", "1.7976931348623157e308"]


def random_value_cases(rng: random.Random, count: int = 30) -> list[Case]:
    """A random field of the square set to a random hostile value: no traceback, one clean line or a load."""
    cases = []
    for i in range(count):
        path = rng.choice(ANY_FIELDS + ["extra_key", "object.pieces", "problem.speed_limit_mps"])
        value = rng.choice(HOSTILE_VALUES)
        cases.append(scenario_case("random-value", i, lambda p=path, v=value: scenario_yaml(with_value(p, RAW), v),
                                   expect="clean"))
    return cases
