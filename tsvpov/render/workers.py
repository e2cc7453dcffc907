"""Work on other processes: a local process pool or a Dask cluster, behind one
``concurrent.futures`` executor (:class:`Executor`), for the frames of an animation and the
tiles of a still.

* A local pool's workers are spawned, die with the run that started them (even by
  ``kill -9``), take Ctrl-C or SIGTERM as an order to stop quietly, and hand POV-Ray's
  progress back through a queue each is given as it starts.
* ``--scheduler local`` starts a Dask ``LocalCluster`` on TLS with a certificate made for
  the run; an address uses a running cluster, whose workers report through a
  ``distributed.Queue``.
* A job runs inside :func:`working`, so that a stopped worker unwinds it (POV-Ray killed,
  its temporaries removed) before it exits.
"""

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import queue
import re
import signal
from collections.abc import Callable, Iterator
from typing import Any

from tsvpov.util import interrupts
from tsvpov.util.errors import TsvpovError, shown
from tsvpov.util.extras import require
from tsvpov.util.files import sweep_temporaries


#: A running Dask cluster's address, as ``--scheduler`` takes it.
SCHEDULER_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.-]{0,252}):(\d{1,5})")


def check_scheduler(text: str | None) -> str | None:
    """``--scheduler``'s value, checked : None, ``"local"`` or a ``tcp://`` or ``tls://``
    address. Raises ValueError saying what is wrong."""
    if text is None or text == "local":
        return text
    m = SCHEDULER_ADDRESS.fullmatch(text)
    if not m or not 0 < int(m.group(3)) < 65536:
        raise ValueError(f"{shown(text, 60)!r} is not 'local' or a Dask scheduler's address such as "
                         "tcp://HOST:8786 or tls://HOST:8786")
    return text


class Executor:
    """A context manager around the executor that ``scheduler`` names, with a queue for
    the workers' progress messages when ``report``."""

    def __init__(self, jobs, scheduler, report=False):
        self.jobs, self.scheduler, self.report = jobs, check_scheduler(scheduler), report
        self.client = self.cluster = self.queue = None

    def __enter__(self):
        if self.scheduler is None:
            context = multiprocessing.get_context("spawn")
            # a plain queue handed to each worker as it starts: no manager process to outlive a killed run
            self.queue = context.Queue() if self.report else None
            self.pool = cf.ProcessPoolExecutor(max_workers=self.jobs, mp_context=context, initializer=_worker,
                                               initargs=(os.getpid(), self.queue))
            return self.pool
        distributed = require("distributed")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster
        if self.scheduler == "local":
            # TLS with a certificate made for this run: a local user who can reach the port
            # but not this process's memory cannot join the cluster or run code on it.
            security = _temporary_security()
            # Its worker processes start with Ctrl-C and SIGTERM ignored: they reach every
            # process of the run's group, and this cluster is stopped by the run itself.
            with interrupts.ignored():
                self.cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=True,
                                            protocol="tls://", host="127.0.0.1", security=security,
                                            dashboard_address=None, silence_logs=logging.CRITICAL,
                                            # no dashboard, but its HTTP server (health, metrics)
                                            # on a free port, not 8787: runs side by side
                                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
            self.client = Client(self.cluster, security=security)
        else:
            try:
                self.client = Client(self.scheduler, timeout=30)
            except Exception as e:  # refused, timed out, a TLS handshake without credentials
                hint = (" For a tls:// cluster, give Dask this client's certificate and key and the cluster's CA "
                        "(distributed.comm.tls.ca-file, .client.cert and .client.key in Dask's configuration)."
                        if self.scheduler.startswith("tls://") else "")
                raise TsvpovError(f"cannot reach the Dask scheduler at {self.scheduler} ({type(e).__name__}: "
                                  f"{shown(e, 200)}); start it with `dask scheduler` and workers with `dask worker "
                                  f"ADDRESS`.{hint}") from None
        self.pool = self.client.get_executor(pure=False)
        return self.pool

    def channel(self) -> tuple[Any, Callable[[], list[Any]]]:
        """A queue the workers can put messages on (None for the local pool, whose workers
        have it from the start), and a function that takes every message waiting :
        (queue, drain)."""
        if self.client is not None:
            q = require("distributed").Queue(client=self.client)
            return q, lambda: q.get(batch=True)

        def drain():
            out = []
            with contextlib.suppress(queue.Empty):
                while True:
                    out.append(self.queue.get_nowait())
            return out

        return None, drain

    def stopping(self) -> None:
        """The run stops early (interrupted, or failed): the scheduler of the cluster it
        started, in this process, would log each connection it then finds closed as
        critical, with a traceback; the run says itself why it stops."""
        if self.cluster is not None:
            logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)

    def __exit__(self, kind, value, tb):
        if self.client is None:
            if kind is not None:
                # Interrupted or failed: each worker stops its frame (POV-Ray killed, its
                # temporaries removed) before the pool is shut down and waited for.
                for process in list((getattr(self.pool, "_processes", None) or {}).values()):
                    with contextlib.suppress(OSError, AttributeError):
                        process.terminate()
            self.pool.shutdown(wait=True, cancel_futures=True)
            if self.queue is not None:
                self.queue.close()
                self.queue.join_thread()
        else:
            self.client.close()
            if self.cluster is not None:
                # Its workers stop without unwinding the frame in hand (it runs in a thread
                # of theirs, which no signal reaches): once they are gone, what they left goes.
                self.cluster.close()
                sweep_temporaries()
        return False


def _temporary_security():
    distributed = require("distributed")
    try:
        return distributed.security.Security.temporary()
    except ImportError:
        raise TsvpovError("--scheduler local needs the 'cryptography' package for the cluster's TLS "
                          "certificate: pip install 'tsvpov[dask]'.") from None


#: Seconds between looks at the workers' progress.
REPORT_EVERY = 0.5


#: The local pool worker's queue for POV-Ray's progress (set as it starts), or None.
_CHANNEL: "multiprocessing.queues.Queue[tuple[int, str]] | None" = None


def _worker(parent, channel=None):
    """A pool worker's first act: die when the run that started it dies (even by
    ``kill -9``, which leaves no chance to shut the pool down), take Ctrl-C or SIGTERM as
    an order to stop quietly (:func:`_stop`), and keep ``channel`` for its progress."""
    interrupts.die_with_parent(parent)
    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    global _CHANNEL
    _CHANNEL = channel
    interrupts.release()


def _stop(number, frame):
    """Ctrl-C or SIGTERM in a worker: waiting for work, it exits at once; at work, it
    unwinds the job (POV-Ray killed, temporaries removed) and then exits, without waiting
    for more work or for a second signal (:func:`working`)."""
    global _STOPPED
    if not _BUSY:  # nothing to unwind, and nothing to print
        os._exit(128 + number)
    if _STOPPED is None:
        _STOPPED = number
        raise SystemExit(128 + number)


#: The signal that told this worker to stop, or None.
_STOPPED: int | None = None
#: Whether this worker is at work on a job.
_BUSY = False


@contextlib.contextmanager
def working() -> Iterator[None]:
    """Around a job on a pool worker: a Ctrl-C or SIGTERM then unwinds the job (POV-Ray
    killed, temporaries removed) and the worker exits, wanting no result (:func:`_stop`)."""
    global _BUSY
    _BUSY = True
    try:
        yield
    finally:
        _BUSY = False
        if _STOPPED is not None:  # unwound: the run is stopping, and wants no result
            os._exit(128 + _STOPPED)


def channel() -> Any:
    """The local pool worker's queue for progress messages, or None."""
    return _CHANNEL
