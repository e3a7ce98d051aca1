"""The command-line option table's constants agree with the package's own limits."""

from drake_prepush import scenario
from drake_prepush.commands import options


def test_steps_limit_matches_the_scenario_limit():
    # commands.options keeps its own copy so that --help imports no numerics.
    assert options.MAX_STEPS == scenario.MAX_STEPS


def test_help_imports_no_numerics():
    import subprocess
    import sys
    code = ("import sys; from drake_prepush.cli import build_parser; build_parser(['plan', '--help'])"
            "; print(sorted(m for m in ('numpy', 'shapely', 'yaml', 'pydrake') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
