"""The processes of a local cluster's workers: forked from a server that has the imports.

A local cluster's worker processes are forked from one server process (multiprocessing's
``forkserver``) that imported, once, what a worker runs -- Drake and vservo's workers,
about 3 s of imports on a 2-core machine --, so each worker starts with them done
instead of making them itself after it is spawned. The command line starts the server
first thing for a command that runs a local cluster (:func:`start_worker_server`), so
its imports go on while the command's own do; a sweep run from Python starts it when it
starts its cluster.

The server is started with SIGINT and SIGTERM ignored, which a process keeps across
exec and passes to what it forks: the workers ignore both from birth, and only the client
handles them (a terminal's Ctrl-C reaches the whole process group). This module imports
nothing heavy: the command line imports it before anything else.
"""

import contextlib
import multiprocessing
import multiprocessing.forkserver
import signal
import threading

__all__ = ["STOP_SIGNALS", "WORKER_IMPORTS", "METHOD", "start_worker_server",
           "stop_signals_handled_by"]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a sweep cleanly (the client's alone to handle)."""

WORKER_IMPORTS = ("distributed", "vservo.analysis.batch.worker", "vservo.analysis.basin.worker")
"""What the server imports for the workers: Dask's worker, the sweep's and the basin's
(and through them Drake, numba and vservo's diagrams)."""

METHOD = "forkserver"
"""How the local workers are started (Dask's ``distributed.worker.multiprocessing-method``)."""


@contextlib.contextmanager
def stop_signals_handled_by(handler):
    """Handle SIGINT and SIGTERM with ``handler`` inside the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, previous in old.items():
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)


def start_worker_server() -> None:
    """Start the server local workers are forked from, unless it runs; return at once.

    It imports :data:`WORKER_IMPORTS` in its own process while this one goes on; it
    ignores the stop signals (and so do the workers it forks), and ends with this
    process. A server this process started before (with other imports) is kept.
    """
    context = multiprocessing.get_context(METHOD)
    context.set_forkserver_preload(list(WORKER_IMPORTS))
    with stop_signals_handled_by(signal.SIG_IGN):   # milliseconds: the server is exec'd
        multiprocessing.forkserver.ensure_running()
