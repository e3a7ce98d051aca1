"""List the bundled scenarios, or copy one as the start of your own.

Without NAME it prints one line per bundled scenario: its name, the object
(size, convex or not, mass), its pushers and its one-line description (the
YAML's `description:` field). With NAME and --copy-to it copies that
scenario's YAML file, comments included, to FILE, named after FILE (a plan
that names a bundled scenario is checked against the bundled file, so an
edited copy needs a name of its own); every command then takes FILE in place
of a scenario name. An existing FILE is kept unless --force.

Examples:
  prepush scenarios
  prepush scenarios t_shape --copy-to my_t.yaml
  prepush plan --scenario my_t.yaml --out plan.json

Exit codes: 0 done; 2 an unknown name, or FILE exists without --force.
"""

from __future__ import annotations

import json
import re
import sys

from drake_prepush.commands.options import quote
from drake_prepush.errors import InputError


def add_arguments(parser) -> None:
    parser.add_argument("name", metavar="NAME", nargs="?", help="a bundled scenario (default: list them all)")
    parser.add_argument("--copy-to", metavar="FILE", help="copy NAME's YAML file here")
    parser.add_argument("--force", action="store_true", help="overwrite FILE if it exists")


def object_summary(scenario) -> str:
    """'100 x 100 mm convex, 0.5 kg': the bounding box, convexity and mass of the object."""
    vertices = scenario.object.vertices
    width, height = (vertices.max(axis=0) - vertices.min(axis=0)) * 1e3
    shape = "convex" if scenario.object.is_convex else "non-convex"
    return f"{width:.0f} x {height:.0f} mm {shape}, {scenario.object.mass_kg:g} kg"


def _bundled_file(name: str):
    from drake_prepush.scenario import bundled_scenarios, models_dir

    names = bundled_scenarios()
    if name not in names:
        raise InputError(f"scenario {quote(name)}: expected one of {', '.join(names)}")
    return models_dir() / "scenarios" / f"{name}.yaml"


def own_name(name: str, path) -> str:
    """The copy's scenario name: the file's stem (or STEM_copy where that is a bundled name), as YAML."""
    from drake_prepush.scenario import bundled_scenarios

    stem = path.stem or f"{name}_copy"
    if stem in bundled_scenarios():
        stem = f"{stem}_copy"
    return stem if re.fullmatch(r"[A-Za-z][A-Za-z0-9_.-]*", stem) else json.dumps(stem)


def copy_scenario(name: str, target: str, force: bool) -> None:
    """Copies the bundled YAML text of `name` to `target` (refusing to overwrite unless force)."""
    from pathlib import Path

    text = _bundled_file(name).read_text()
    path = Path(target)
    text = re.sub(r"^name: .*$", lambda _: f"name: {own_name(name, path)}   # a copy of {name}: a plan naming a "
                  "bundled scenario is checked against the bundled file", text, count=1, flags=re.M)
    if path.is_dir():
        raise InputError(f"--copy-to {quote(target)}: is a folder; expected a file name such as {name}.yaml")
    if path.exists() and not force:
        raise InputError(f"--copy-to {quote(target)}: the file exists; pass --force to overwrite it")
    try:
        path.write_text(text)
    except OSError as error:
        raise InputError(f"--copy-to {quote(target)}: cannot write it ({error.strerror or error})") from None


def run(args) -> int:
    from drake_prepush.scenario import bundled_scenarios, load_scenario

    if args.copy_to is not None:
        if args.name is None:
            raise InputError("--copy-to: expected a scenario NAME before it (see `prepush scenarios`)")
        copy_scenario(args.name, args.copy_to, args.force)
        print(f"wrote {args.copy_to} (a copy of {args.name}); use it as --scenario {args.copy_to}")
        return 0
    if args.force:
        print("prepush scenarios: note: --force does nothing without --copy-to", file=sys.stderr)
    names = bundled_scenarios() if args.name is None else [_bundled_file(args.name).name[:-5]]
    rows = []
    for name in names:
        scenario = load_scenario(name)
        rows.append((name, object_summary(scenario), ", ".join(p.name for p in scenario.pushers),
                     scenario.description or "(no description)"))
    widths = [max(len(row[k]) for row in rows + [("name", "object", "pushers", "")]) for k in range(3)]
    print(f"{'name':<{widths[0]}}  {'object':<{widths[1]}}  {'pushers':<{widths[2]}}  description")
    for row in rows:
        print(f"{row[0]:<{widths[0]}}  {row[1]:<{widths[1]}}  {row[2]:<{widths[2]}}  {row[3]}")
    return 0
