"""The command line's front door: lazy imports, --version, and exit codes said the same everywhere."""

from __future__ import annotations

import functools
import re
import subprocess
import sys
from pathlib import Path

import pytest

from drake_prepush.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parent.parent


def modules_after(argv: list[str]) -> set[str]:
    """The modules a fresh interpreter has imported after `prepush ARGV` (which exits through --help);
    one interpreter per command line in the session."""
    return set(_modules_after(tuple(argv)))


@functools.cache
def _modules_after(argv: tuple) -> frozenset:
    code = ("import sys\nfrom drake_prepush.cli import main\ntry:\n    main(%r)\nexcept SystemExit:\n    pass\n"
            "print('\\n'.join(sorted(sys.modules)), file=sys.stderr)" % (list(argv),))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    return frozenset(done.stderr.split())


@pytest.mark.parametrize("argv", [["--help"], ["plan", "--help"], ["simulate", "--help"], ["view", "--help"]])
def test_help_imports_no_numerics(argv):
    loaded = modules_after(argv)
    heavy = {"numpy", "scipy", "pydrake", "matplotlib", "drake_prepush.mechanics", "drake_prepush.scenario"}
    assert not heavy & loaded, sorted(heavy & loaded)


def test_help_imports_only_the_named_subcommand():
    loaded = modules_after(["plan", "--help"])
    assert "drake_prepush.commands.plan" in loaded
    assert not {"drake_prepush.commands.simulate", "drake_prepush.commands.compare"} & loaded


def test_version_comes_from_the_package_metadata(capsys):
    from importlib import metadata
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"prepush (drake_prepush) {metadata.version('drake_prepush')}"


def exit_code_text(text: str) -> str:
    return " ".join(text.split())


def test_every_subcommand_documents_its_exit_codes(capsys):
    for name, _, _ in COMMANDS:
        with pytest.raises(SystemExit):
            main([name, "--help"])
        text = exit_code_text(capsys.readouterr().out)
        assert re.search(r"Exit codes: 0 ", text), name


def test_readme_cli_and_check_state_the_same_exit_codes(capsys):
    from drake_prepush import cli
    from drake_prepush.commands import check
    said = exit_code_text(cli.EXIT_CODES)
    assert "a plan that does not reach epsilon" in said
    assert said in exit_code_text((ROOT / "README.md").read_text())
    assert said in exit_code_text(cli.__doc__)
    with pytest.raises(SystemExit):
        main(["--help"])
    assert said in exit_code_text(capsys.readouterr().out)
    assert "valid but does not reach its goal" in exit_code_text(check.__doc__)
