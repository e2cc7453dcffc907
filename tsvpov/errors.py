"""Errors that reach the user as one clear paragraph."""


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

    def __init__(self, source, key, message):
        self.source = str(source)
        self.key = key
        self.message = message
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(f"{where}: {message}")
