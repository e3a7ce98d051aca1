"""Layout limits of the package: functions over 80 lines and modules over 500 lines.

Walks a package (drake_prepush/ by default) with `ast` and prints one line per breach:

  path:line: function NAME is N lines (limit 80)
  path: module is N lines (limit 500)

then exits 1 if there was any, 0 otherwise. A function's length runs from its `def` line to its
last line (decorators excluded); nested functions and methods are measured on their own as well.

A function may be longer when its docstring says why, on a line of its own that starts with
"Over 80 lines:" followed by the reason (an opening parenthesis before it is allowed), e.g.

    (Over 80 lines: one loop whose steps are the paper's, in the order of the random draws.)

Modules have no such escape: split them.

  python scripts/check_layout.py                 # drake_prepush/ next to this script
  python scripts/check_layout.py PATH [PATH ...] # other packages or files
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

FUNCTION_LIMIT = 80
MODULE_LIMIT = 500
# "Over 80 lines: <reason>", optionally after "(", at the start of a docstring line.
REASON = re.compile(r"^\(?Over 80 lines:\s*\S")
ROOT = Path(__file__).resolve().parent.parent


def has_reason(node: ast.AST) -> bool:
    """Whether the function's docstring has a line 'Over 80 lines: <reason>'."""
    docstring = ast.get_docstring(node) or ""
    return any(REASON.match(line.strip()) for line in docstring.splitlines())


def breaches(path: Path, shown: str) -> list[str]:
    """The layout breaches of one Python file, as printable lines."""
    text = path.read_text(encoding="utf-8")
    found = []
    module_lines = len(text.splitlines())
    if module_lines > MODULE_LIMIT:
        found.append(f"{shown}: module is {module_lines} lines (limit {MODULE_LIMIT})")
    for node in ast.walk(ast.parse(text, filename=str(path))):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        length = node.end_lineno - node.lineno + 1
        if length > FUNCTION_LIMIT and not has_reason(node):
            found.append(f"{shown}:{node.lineno}: function {node.name} is {length} lines "
                         f"(limit {FUNCTION_LIMIT})")
    return found


def python_files(target: Path) -> list[Path]:
    if target.is_file():
        return [target]
    if not target.is_dir():
        raise SystemExit(f"check_layout: {target}: no such file or directory")
    return sorted(target.rglob("*.py"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", type=Path, default=[ROOT / "drake_prepush"],
                        help="packages or files to check (default: drake_prepush/)")
    args = parser.parse_args(argv)
    found = []
    for target in args.paths:
        for path in python_files(target):
            try:
                shown = str(path.resolve().relative_to(ROOT))
            except ValueError:
                shown = str(path)
            found.extend(breaches(path, shown))
    for line in found:
        print(line)
    print(f"{len(found)} layout breach(es): functions over {FUNCTION_LIMIT} lines without an "
          f"'Over 80 lines:' reason, modules over {MODULE_LIMIT} lines", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
