"""Errors that reach the user as one clear paragraph."""

import os
import re

#: Key names printed as they are; others are quoted and escaped.
_PLAIN_KEY = re.compile(r"[A-Za-z0-9_-]{1,64}")


def shown(text: object, limit: int = 80) -> str:
    """A string from a user's file or command line, fit for a one-paragraph message:
    control characters (terminal escapes, newlines) escaped, at most ``limit`` characters."""
    text = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in str(text))
    return text if len(text) <= limit else text[:limit - 1] + "…"


def key_part(name: str | int) -> str:
    """One component of a key path as printed: plain names as they are, others quoted."""
    if isinstance(name, int) or _PLAIN_KEY.fullmatch(str(name)):
        return str(name)
    return '"' + shown(name, 40).replace('"', '\\"') + '"'


class TsvpovError(Exception):
    """A failure the user can act on; the CLI prints it without a traceback."""

    exit_code = 1


class HairstyleError(TsvpovError):
    """Bad input in a hairstyle file, located by file and key path.

    Parameters
    ----------
    source : str
        The file the value came from (or ``"<hairstyle>"``).
    key : str
        Key path inside the file, e.g. ``patch[2].comb[0].teeth``; empty for the whole file.
    message : str
        What is wrong and what to do.
    """

    exit_code = 2

    def __init__(self, source: str | os.PathLike[str], key: str, message: str) -> None:
        self.source = str(source)
        self.key = key
        self.message = message
        where = f"{shown(self.source, 300)}: {key}" if key else shown(self.source, 300)
        super().__init__(f"{where}: {message}")
