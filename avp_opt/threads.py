"""BLAS threads for the planner's small matrices.

The planner's matrices have at most a few hundred rows; a multi-threaded BLAS on a busy machine
spends more on its threads than on the arithmetic (measured: an SVD of 49 x 80 took 1 ms with
one thread and up to 69 ms with OpenBLAS's default threads while another process ran).
"""

from __future__ import annotations

import functools
from typing import Any

from threadpoolctl import ThreadpoolController

__all__ = ["one_blas_thread"]


@functools.cache
def _controller() -> ThreadpoolController:
    """The process's thread pools, found once (a fresh ``threadpool_limits`` scans the loaded
    libraries again: about 2 ms per call, against 0.03 ms for a controller's ``limit``)."""
    return ThreadpoolController()


def one_blas_thread() -> Any:
    """A context manager that limits BLAS to one thread (restored on exit)."""
    return _controller().limit(limits=1, user_api="blas")
