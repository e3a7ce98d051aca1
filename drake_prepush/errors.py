"""Errors the command line turns into one clear line and exit code 2."""


class PrepushError(Exception):
    """Bad input or a failed step, with a message meant for the user."""


class ScenarioError(PrepushError):
    """A scenario file or value is invalid. The message names file, field, value and expectation."""


class InputError(PrepushError):
    """A command-line value is invalid."""
