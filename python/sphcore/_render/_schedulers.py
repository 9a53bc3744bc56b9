"""Where ``sphcore render`` computes: Dask's synchronous scheduler in this process, a local
cluster, or a running scheduler; each with its progress bar, and stopped at once on Ctrl-C."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib
import logging
import os
import sys
import time
from collections.abc import Iterator
from typing import Any

from ._settings import BAR_SECONDS, BAR_SECONDS_LOGGED, KILL_SECONDS, POLL_SECONDS, RunError


def _bar_seconds() -> float:
    return BAR_SECONDS if sys.stderr.isatty() else BAR_SECONDS_LOGGED


class _Scheduler:
    """Computes dask arrays with a progress bar; ``block_threads`` is the thread count of each
    block's call to the single-machine code."""

    block_threads = 1

    def __init__(self, progress: bool) -> None:
        self.progress = progress

    def compute(self, arrays: list[Any], what: str) -> list[Any]:
        raise NotImplementedError

    def _announce(self, what: str) -> None:
        if self.progress:
            sys.stderr.write(f"computing {what}\n")
            sys.stderr.flush()


class _Local(_Scheduler):
    """Dask's synchronous scheduler, in this process (the blocks one after another, each on
    every thread)."""

    def __init__(self, progress: bool, threads: int) -> None:
        super().__init__(progress)
        self.block_threads = threads

    def compute(self, arrays: list[Any], what: str) -> list[Any]:
        dask: Any = importlib.import_module("dask")
        self._announce(what)
        bar: Any = contextlib.nullcontext()
        if self.progress:
            diagnostics: Any = importlib.import_module("dask.diagnostics")
            bar = diagnostics.ProgressBar(out=sys.stderr, dt=_bar_seconds())
        with bar:
            return list(dask.compute(*arrays))


class _Client(_Scheduler):
    """A ``distributed.Client``: the futures cancelled when interrupted or failed."""

    def __init__(self, progress: bool, client: Any) -> None:
        super().__init__(progress)
        self.client = client

    def compute(self, arrays: list[Any], what: str) -> list[Any]:
        distributed: Any = importlib.import_module("distributed")
        futures = self.client.compute(arrays)
        try:
            self._announce(what)
            if self.progress:
                with contextlib.redirect_stdout(sys.stderr):  # its bar writes to stdout
                    distributed.progress(futures, notebook=False, interval=f"{_bar_seconds()}s")
                sys.stderr.write("\n")  # it ends its line with none
            # Waiting here rather than in gather(): Ctrl-C then finds no gather pending in the
            # client's event loop, which would report its cancellation as an unretrieved error.
            while not all(future.done() for future in futures):
                time.sleep(POLL_SECONDS)
            return list(self.client.gather(futures))
        except BaseException:
            self.client.cancel(futures)
            raise


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _scheduler(args: argparse.Namespace) -> Iterator[_Scheduler]:
    progress = not args.no_progress
    if args.scheduler is None and args.workers is None:
        dask: Any = importlib.import_module("dask")
        threads = args.threads if args.threads is not None else _cores()
        # num_workers: sphcore.distributed cuts four blocks per thread of the active scheduler.
        with dask.config.set(scheduler="synchronous", num_workers=threads):
            yield _Local(progress, threads)
        return
    distributed: Any = importlib.import_module("distributed")
    with contextlib.ExitStack() as stack:
        target: Any = args.scheduler
        cluster: Any = None
        if args.workers is not None:
            try:
                # Warnings of the workers' own (a cancelled task, a slow shutdown) are not the
                # user's business; errors still show.
                cluster = distributed.LocalCluster(
                    n_workers=args.workers,
                    threads_per_worker=1,
                    dashboard_address=":0",  # any free port: 8787 may be taken
                    silence_logs=logging.ERROR,
                )
            except Exception as error:  # noqa: BLE001  (whatever stops it, said in one line)
                raise RunError(
                    f"--workers {args.workers}: could not start a local cluster ({error})"
                ) from None
            stack.callback(cluster.close)
            target = cluster
        try:
            client = distributed.Client(target, timeout=args.timeout)
        except Exception as error:  # noqa: BLE001  (refused, timed out, a bad address: one line)
            where = f"--scheduler {args.scheduler!r}" if args.scheduler is not None else "--workers"
            raise RunError(f"{where}: could not connect ({error})") from None
        stack.callback(client.close)
        try:
            yield _Client(progress, client)
        except KeyboardInterrupt:
            if cluster is not None:
                _stop_workers(cluster)
            raise


def _stop_workers(cluster: Any) -> None:
    """The worker processes of a local cluster stopped at once (on Ctrl-C), rather than after
    the blocks they run, which cannot be interrupted, or after a nanny's grace period (4 s)."""

    async def kill() -> None:
        nannies = [worker for worker in list(cluster.workers.values()) if hasattr(worker, "kill")]
        await asyncio.gather(*(nanny.kill(timeout=KILL_SECONDS) for nanny in nannies), return_exceptions=True)

    with contextlib.suppress(Exception):  # the cluster's own close() follows in any case
        cluster.sync(kill)
