"""``python -m tsvpov``: the command line."""

from tsvpov.cli import run

run()
