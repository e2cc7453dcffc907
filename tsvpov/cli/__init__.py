"""The command line: a click group and its commands (parse, call, report)."""

from tsvpov.cli.app import main

__all__ = ["main"]
