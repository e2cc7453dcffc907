"""Progress of a long stage in words: the share done and the time left, at most every
:data:`REPORT_EVERY` seconds, for the ``progress(message)`` callbacks the stages take."""

import threading
import time
from collections.abc import Callable

#: Seconds between two reports of one stage. Read at each report, so that tests can set it
#: to 0 and see every step.
REPORT_EVERY = 2.0


def time_left(seconds: float) -> str:
    """``"about 4 s left"``, ``"about 3 min left"``."""
    if seconds < 90:
        return f"about {max(1, round(seconds))} s left"
    return f"about {round(seconds / 60)} min left"


class Meter:
    """``meter(done, total)`` tells ``say`` "``label``: 35%, about 4 s left", at most every
    :data:`REPORT_EVERY` seconds after the stage began (so a stage shorter than that says
    nothing). Safe to call from worker threads; the time left assumes the rest goes as fast
    as what is done."""

    def __init__(self, say: Callable[[str], object], label: str, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.say, self.label, self.clock = say, label, clock
        self.start = self.last = clock()
        self.lock = threading.Lock()

    def __call__(self, done: float, total: float) -> None:
        with self.lock:
            now = self.clock()
            if total <= 0 or done <= 0 or now - self.last < REPORT_EVERY:
                return
            self.last = now
            share = min(done / total, 1.0)
            if share >= 1.0:
                self.say(f"{self.label}: 100%, {now - self.start:.1f} s")
            else:
                left = (now - self.start) * (1.0 - share) / share
                self.say(f"{self.label}: {int(100 * share)}%, {time_left(left)}")


def meter(progress: Callable[[str], object] | None, label: str) -> Meter | None:
    """A :class:`Meter` telling ``progress``, or None when ``progress`` is None."""
    return None if progress is None else Meter(progress, label)


def counter(progress: Callable[[int, int], object] | None, total: int) -> Callable[[int], None]:
    """``add(n)``: adds ``n`` to a running count and tells ``progress(count, total)``;
    safe from several threads. Does nothing when ``progress`` is None."""
    if progress is None:
        return lambda n: None
    lock = threading.Lock()
    done = [0]

    def add(n: int) -> None:
        with lock:  # told in order: the count never goes back
            done[0] += n
            progress(done[0], total)

    return add
