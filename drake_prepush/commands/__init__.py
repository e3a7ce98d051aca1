"""Subcommands of `prepush` (see drake_prepush.cli)."""
