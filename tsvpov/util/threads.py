"""Work spread over the cores with threads: NumPy lets go of the interpreter in its loops,
so independent pieces of array work (patches, lights, blocks of samples) run side by side."""

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

_T = TypeVar("_T")
_R = TypeVar("_R")


def in_parallel(work: Callable[[_T], _R], items: Iterable[_T]) -> list[_R]:
    """``[work(x) for x in items]``, on as many threads as there are cores (and items).

    The pieces must not depend on each other or on the order they finish in: each patch,
    for one, draws from random streams of its own.
    """
    items = list(items)
    threads = min(len(items), os.cpu_count() or 1)
    if threads < 2:
        return [work(x) for x in items]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(work, items))
