"""``python -m tsvpov``: the command line."""

from .cli import main

main(prog_name="tsvpov")
