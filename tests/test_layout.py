"""scripts/check_layout.py: functions over 80 lines (without a reason) and modules over 500, by `ast`."""

from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "scripts" / "check_layout.py"
# Breaches in files another change is splitting (path:function), allowed until then. Empty this set
# when that lands: then the package must be clean.
PENDING: set[str] = set()


@pytest.fixture(scope="module")
def layout():
    return runpy.run_path(str(SCRIPT))


def function(name: str, body_lines: int, docstring: str = "") -> str:
    """Source of a function of exactly 1 + (docstring line) + body_lines lines."""
    lines = [f"def {name}():"]
    if docstring:
        lines.append(f'    """{docstring}"""')
    lines += [f"    x{i} = {i}" for i in range(body_lines)]
    return "\n".join(lines) + "\n"


def test_a_long_function_is_reported_with_its_line_and_length(tmp_path, layout):
    path = tmp_path / "mod.py"
    path.write_text("import os\n\n\n" + function("short", 79) + "\n\n" + function("long", 80))
    found = layout["breaches"](path, "mod.py")
    assert found == ["mod.py:86: function long is 81 lines (limit 80)"]


def test_a_reason_in_the_docstring_excuses_a_long_function_and_nothing_else_does(tmp_path, layout):
    path = tmp_path / "mod.py"
    excused = function("excused", 80, "Does one thing.\n\n    (Over 80 lines: one table of cases, kept together.)")
    blank = function("blank", 80, "Does one thing.\n\n    Over 80 lines:")
    elsewhere = function("elsewhere", 80, "Is it over 80 lines: no reason at the start of a line.")
    path.write_text(excused + "\n\n" + blank + "\n\n" + elsewhere)
    names = [line.split("function ")[1].split()[0] for line in layout["breaches"](path, "mod.py")]
    assert names == ["blank", "elsewhere"]


def test_methods_and_nested_functions_are_measured_too(tmp_path, layout):
    inner = "\n".join("    " + line for line in function("inner", 85).splitlines())
    path = tmp_path / "mod.py"
    path.write_text("class C:\n" + inner + "\n")
    assert layout["breaches"](path, "mod.py") == ["mod.py:2: function inner is 86 lines (limit 80)"]


def test_a_long_module_is_reported(tmp_path, layout):
    path = tmp_path / "big.py"
    path.write_text("".join(f"x{i} = {i}\n" for i in range(501)))
    assert layout["breaches"](path, "big.py") == ["big.py: module is 501 lines (limit 500)"]
    path.write_text("".join(f"x{i} = {i}\n" for i in range(500)))
    assert layout["breaches"](path, "big.py") == []


def test_the_command_exits_1_on_a_breach_and_0_on_a_clean_tree(tmp_path):
    clean, dirty = tmp_path / "clean", tmp_path / "dirty"
    clean.mkdir()
    dirty.mkdir()
    (clean / "a.py").write_text(function("fine", 10))
    (dirty / "b.py").write_text(function("long", 90))
    ok = subprocess.run([sys.executable, str(SCRIPT), str(clean)], capture_output=True, text=True, timeout=60)
    bad = subprocess.run([sys.executable, str(SCRIPT), str(dirty)], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and ok.stdout == ""
    assert bad.returncode == 1 and "function long is 91 lines (limit 80)" in bad.stdout


def test_the_package_keeps_its_layout_limits(layout):
    found = []
    for path in sorted((REPO / "drake_prepush").rglob("*.py")):
        found += layout["breaches"](path, str(path.relative_to(REPO)))
    named = {f"{line.split(':')[0]}:{line.split('function ')[1].split()[0]}" if "function " in line else line
             for line in found}
    assert named <= PENDING, sorted(named - PENDING)


# Files that live outside this repository (the project's private notes): what users get never names them.
OUTSIDE = ("drake-notes", "style.md", "../shared", "shared/docs", "shared/paper")


def shipped_text_files():
    """README, docs, bundled models and the package's sources: what a user reads."""
    yield REPO / "README.md"
    for folder, patterns in (("docs", ("*.md",)), ("models", ("*.yaml", "*.md")), ("drake_prepush", ("*.py",))):
        for pattern in patterns:
            yield from sorted((REPO / folder).rglob(pattern))


def test_nothing_users_read_points_outside_the_repository():
    found = []
    for path in shipped_text_files():
        text = path.read_text()
        found += [f"{path.relative_to(REPO)}: {name}" for name in OUTSIDE if name in text]
        # A bare "mechanics.md 4.1" cites the private notes' numbering; the project's own is docs/mechanics.md.
        found += [f"{path.relative_to(REPO)}: {line.strip()}" for line in text.splitlines()
                  if "mechanics.md" in line and "docs/mechanics.md" not in line and path.name != "mechanics.md"]
    assert found == []
