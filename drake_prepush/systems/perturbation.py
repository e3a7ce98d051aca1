"""World perturbations: the simulated world differs from the scenario the planner plans with.

A `WorldPerturbation` is applied to a copy of the scenario that only the station is built from
(`perturbed(scenario)`); the planner, the re-planner and the correction policy keep the nominal one
(drake_prepush.systems.execute.Executor's `model`). What it changes, as factors of the nominal value
(1 = unchanged) or an offset:

  friction  every pusher's friction mu_p (the fixture-object pair in the station)
  finger    the finger pads' friction mu_s, at the same pinch force (so the budget mu_s F changes too)
  force     the pinch force, at the same mu_s (the friction budget scales with it)
  mass      the object's mass
  com       the centre-of-mass offset (x, z) in m, in the object frame
  pad       the pad radius r (the simulated pads, their torsional ring and the pad region)

`parse_perturbation("friction=0.7,mass=1.2,com=0.003,0")` reads the command line's form: key=value
items separated by commas; com takes two numbers (x,z, or x:z), or one (x, with z = 0).
`sample_perturbation(kind, rng)` draws the robustness experiment's seeded perturbations
(drake_prepush.experiments.robustness): one kind alone, or "all" of them together.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from drake_prepush.errors import InputError
from drake_prepush.scenario import Scenario

# Half-widths of the sampled ranges (issue 15): factors drawn uniform in [1 - w, 1 + w]; the centre
# of mass offset uniform in direction with a length up to COM_MAX_M.
RANGES = {"friction": 0.3, "finger": 0.2, "force": 0.2, "mass": 0.2, "pad": 0.2}
COM_MAX_M = 0.005
KINDS = ("friction", "finger", "force", "mass", "com", "pad", "all")
# What --perturb accepts: factors in [0.2, 5], offsets up to 2 cm.
FACTOR_BOUNDS = (0.2, 5.0)
COM_BOUND_M = 0.02


@dataclass(frozen=True)
class WorldPerturbation:
    friction: float = 1.0
    finger: float = 1.0
    force: float = 1.0
    mass: float = 1.0
    com: tuple = (0.0, 0.0)
    pad: float = 1.0

    def __post_init__(self):
        for name in ("friction", "finger", "force", "mass", "pad"):
            value = getattr(self, name)
            low, high = FACTOR_BOUNDS
            if not isinstance(value, (int, float)) or not low <= value <= high:
                raise InputError(f"perturbation {name} = {value!r}: expected a factor in [{low:g}, {high:g}] "
                                 "(1 = the planner's value)")
        com = tuple(float(v) for v in self.com)
        if len(com) != 2 or not all(np.isfinite(com)) or np.hypot(*com) > COM_BOUND_M:
            raise InputError(f"perturbation com = {self.com!r}: expected an (x, z) offset in m of length "
                             f"at most {COM_BOUND_M:g}")
        object.__setattr__(self, "com", com)

    @property
    def is_nominal(self) -> bool:
        return self == WorldPerturbation()

    def label(self) -> str:
        """The changed fields, e.g. "friction=0.7,com=0.003:0" ("nominal" when none): parse_perturbation's form."""
        parts = [f"{name}={getattr(self, name):.4g}" for name in ("friction", "finger", "force", "mass", "pad")
                 if getattr(self, name) != 1.0]
        if self.com != (0.0, 0.0):
            parts.append(f"com={self.com[0]:.4g}:{self.com[1]:.4g}")
        return ",".join(parts) or "nominal"

    def perturbed(self, scenario: Scenario) -> Scenario:
        """The world's scenario: a copy of `scenario` with this perturbation (same name and problem).
        The centre of mass may lie off the material (that of an L does)."""
        if self.is_nominal:
            return scenario
        obj, grasp = scenario.object, scenario.grasp
        com = np.asarray(obj.center_of_mass, float) + np.asarray(self.com)
        # The budget is mu_s F: a finger factor keeps F (the budget follows mu_s), a force factor keeps mu_s.
        new_grasp = dataclasses.replace(
            grasp, finger_friction=grasp.finger_friction * self.finger,
            friction_budget_N=grasp.friction_budget_N * self.finger * self.force,
            pad_radius_m=grasp.pad_radius_m * self.pad)
        new_object = dataclasses.replace(obj, mass_kg=obj.mass_kg * self.mass, center_of_mass=com)
        pushers = tuple(dataclasses.replace(p, friction=p.friction * self.friction) for p in scenario.pushers)
        return scenario.with_changes(object=new_object, grasp=new_grasp, pushers=pushers)


def _number(key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--perturb {key}={text!r}: expected a number") from None
    if not np.isfinite(value):
        raise InputError(f"--perturb {key}={text!r}: expected a finite number")
    return value


def parse_perturbation(text: str | None) -> WorldPerturbation:
    """--perturb's value: "friction=0.7,mass=1.2,com=0.003,0" (module docstring). None or "" is nominal."""
    if not text:
        return WorldPerturbation()
    items: list[list[str]] = []
    for token in text.split(","):
        if "=" in token:
            key, _, value = token.partition("=")
            items.append([key.strip(), value.strip()])
        elif items and items[-1][0] == "com" and ":" not in items[-1][1]:
            items[-1][1] += ":" + token.strip()     # com=x,z: the second number of com
        else:
            raise InputError(f"--perturb {text!r}: item {token!r} is not KEY=VALUE; expected e.g. "
                             "friction=0.7,mass=1.2,com=0.003,0")
    fields = {}
    names = [f.name for f in dataclasses.fields(WorldPerturbation)]
    for key, value in items:
        if key not in names:
            raise InputError(f"--perturb {key}={value}: unknown key {key!r}; expected one of {', '.join(names)}")
        if key in fields:
            raise InputError(f"--perturb {text!r}: {key} given twice")
        if key == "com":
            parts = value.split(":")
            if len(parts) > 2:
                raise InputError(f"--perturb com={value}: expected x,z or x:z (m)")
            fields[key] = tuple(_number(key, part) for part in parts) + ((0.0,) if len(parts) == 1 else ())
        else:
            fields[key] = _number(key, value)
    return WorldPerturbation(**fields)


def sample_perturbation(kind: str, rng) -> WorldPerturbation:
    """A seeded perturbation of one kind (KINDS; "all": every kind at once), ranges RANGES and COM_MAX_M."""
    if kind not in KINDS:
        raise InputError(f"perturbation kind {kind!r}: expected one of {', '.join(KINDS)}")
    rng = np.random.default_rng(rng)
    chosen = list(RANGES) + ["com"] if kind == "all" else [kind]
    fields = {}
    for name in chosen:
        if name == "com":
            angle, length = rng.uniform(0, 2 * np.pi), COM_MAX_M * np.sqrt(rng.uniform())
            fields["com"] = (float(length * np.cos(angle)), float(length * np.sin(angle)))
        else:
            fields[name] = float(1.0 + rng.uniform(-RANGES[name], RANGES[name]))
    return WorldPerturbation(**fields)
