"""Loaded by each worker process of a ``--dask local[:N]`` cluster as it starts (a Dask preload).

The terminal sends Ctrl-C to every process of its group: the fitting process handles it (one line, and
it stops the cluster), and the workers, which would each print a traceback, ignore it.
"""
import signal


def dask_setup(worker) -> None:
    """Called by Dask in the worker process once it has started."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
