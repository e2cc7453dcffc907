"""``python -m tsvpov``: the command line."""

from tsvpov.cli.app import main

main(prog_name="tsvpov")
