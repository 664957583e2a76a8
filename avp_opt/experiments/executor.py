"""One interface to run independent tasks: a local process pool, or a Dask cluster.

Experiments split their work into tasks ``fn(item)`` whose items carry everything they need,
seeds included (:func:`task_seeds`), so the results do not depend on the executor, the number of
workers or the order in which tasks finish: :meth:`Executor.map` returns them in input order.

* :class:`LocalExecutor` (default): a ``spawn`` process pool of ``workers`` processes, or the
  calling process itself for ``workers=1`` (no pickling, easiest to debug).
* :class:`DaskExecutor`: a ``dask.distributed`` cluster, from a scheduler address
  (``tcp://host:8786``) or a ``Client`` created in a notebook. Dask is an optional extra
  (``pip install 'avp-opt[dask]'``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Protocol, TypeVar

import numpy as np
from tqdm import tqdm

from ..errors import AvpError

__all__ = [
    "DaskExecutor",
    "Executor",
    "ExecutorError",
    "LocalExecutor",
    "make_executor",
    "task_seeds",
]

T = TypeVar("T")
R = TypeVar("R")


class ExecutorError(AvpError):
    """An executor cannot be created (Dask missing, scheduler unreachable) or a task failed."""


class Executor(Protocol):
    """Runs ``fn`` on every item and returns the results in the items' order."""

    name: str

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str | None = None) -> list[R]: ...


def task_seeds(seed: int, count: int) -> list[int]:
    """``count`` independent 32-bit seeds derived from ``seed`` (numpy ``SeedSequence``): task
    ``i`` gets the same seed whatever runs it."""
    states = np.random.SeedSequence(seed).generate_state(count)
    return [int(s) for s in states]


def _bar(total: int, desc: str | None) -> tqdm:
    return tqdm(total=total, desc=desc, unit="task", disable=None, leave=False)


class LocalExecutor:
    """``workers`` local processes (default: the CPUs this process may use); 1 runs in-process."""

    def __init__(self, workers: int | None = None) -> None:
        available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.workers = int(workers) if workers is not None else max(1, available)
        if self.workers < 1:
            raise ExecutorError(f"workers must be at least 1, got {workers}")
        self.name = f"local ({self.workers} process{'es' if self.workers > 1 else ''})"

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str | None = None) -> list[R]:
        items = list(items)
        out: list[Any] = [None] * len(items)
        with _bar(len(items), desc) as bar:
            if self.workers == 1 or len(items) <= 1:
                for i, item in enumerate(items):
                    out[i] = fn(item)
                    bar.update()
                return out
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx) as pool:
                futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
                for fut in as_completed(futures):
                    out[futures[fut]] = fut.result()
                    bar.update()
        return out


class DaskExecutor:
    """Tasks on a ``dask.distributed`` cluster: pass a ``Client`` or a scheduler address."""

    def __init__(
        self, client: Any = None, address: str | None = None, timeout: float = 10.0
    ) -> None:
        try:
            from dask.distributed import Client
        except ImportError as e:
            raise ExecutorError(
                "Dask is not installed: pip install 'avp-opt[dask]' (dask[distributed])"
            ) from e
        if client is None:
            if not address:
                raise ExecutorError("DaskExecutor needs a Client or a scheduler address")
            try:
                client = Client(address, timeout=f"{timeout}s")
            except (OSError, TimeoutError) as e:
                raise ExecutorError(f"cannot reach the Dask scheduler at {address}: {e}") from e
        self.client = client
        self.name = f"dask ({client.scheduler.address})"

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str | None = None) -> list[R]:
        from dask.distributed import as_completed as dask_completed

        items = list(items)
        futures = self.client.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        out: list[Any] = [None] * len(items)
        with _bar(len(items), desc) as bar:
            for fut in dask_completed(futures):
                out[index[fut.key]] = fut.result()
                bar.update()
        return out


def make_executor(
    scheduler: str | None = None, workers: int | None = None, client: Any = None
) -> Executor:
    """A :class:`DaskExecutor` when a ``client`` or a ``scheduler`` address is given, else a
    :class:`LocalExecutor` of ``workers`` processes."""
    if client is not None or scheduler:
        return DaskExecutor(client=client, address=scheduler)
    return LocalExecutor(workers)
