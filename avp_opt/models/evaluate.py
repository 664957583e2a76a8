"""Batch evaluation of CasADi functions from numpy."""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["evaluate_many"]


@functools.lru_cache(maxsize=256)
def _packed(fn: ca.Function, k: int) -> ca.Function:
    """``fn.map(k)`` behind one input and one output: the rows of every input stacked into a
    ``(sum n_i, k)`` matrix and every mapped output flattened (column-major) into one column.
    Each numpy-to-CasADi conversion costs more than evaluating the function on a few samples,
    so one conversion each way instead of one per argument makes small batches several times
    faster. Built once per function and sample count."""
    sym: Any = ca.SX if fn.is_a("SXFunction") else ca.MX
    rows = [fn.size1_in(i) for i in range(fn.n_in())]
    X = sym.sym("X", sum(rows), k)
    parts = ca.vertsplit(X, np.cumsum([0, *rows]).tolist())
    mapped: Any = fn.map(k)(*parts)
    outs = list(mapped) if isinstance(mapped, (list, tuple)) else [mapped]
    return ca.Function(f"{fn.name()}_packed{k}", [X], [ca.vertcat(*[ca.vec(o) for o in outs])])


def evaluate_many(fn: ca.Function, *inputs: np.ndarray | float) -> list[np.ndarray]:
    """Evaluate ``fn`` on ``K`` samples in one mapped call.

    A batched input is ``(K, n)`` for a vector input of size ``n`` or ``(K,)`` for a scalar one;
    a shared input is ``(n,)`` for a vector or a plain number for a scalar. Returns one array per
    output: ``(K,)`` for scalars, ``(K, r)`` for vectors, ``(K, r, c)`` for matrices.
    """
    arrays = [np.asarray(v, dtype=float) for v in inputs]
    batched = [
        arr.ndim == 2 or (arr.ndim == 1 and fn.size1_in(i) == 1) for i, arr in enumerate(arrays)
    ]
    sizes = {arr.shape[0] for arr, b in zip(arrays, batched, strict=True) if b}
    if len(sizes) != 1:
        raise ValueError(f"batched inputs must share one sample count, got sizes {sorted(sizes)}")
    k = sizes.pop()
    cols = []
    for i, (arr, b) in enumerate(zip(arrays, batched, strict=True)):
        rows = fn.size1_in(i)
        cols.append(arr.reshape(k, rows) if b else np.broadcast_to(arr.reshape(1, rows), (k, rows)))
    stacked = np.ascontiguousarray(np.concatenate(cols, axis=1).T)
    flat = np.asarray(_packed(fn, k)(stacked)).ravel()
    result = []
    offset = 0
    for j in range(fn.n_out()):
        r, c = fn.size1_out(j), fn.size2_out(j)
        # the mapped output is (r, k c) and was flattened column-major
        o = flat[offset : offset + r * k * c].reshape((r, k * c), order="F")
        offset += r * k * c
        arr = o.reshape(r, k, c).transpose(1, 0, 2)  # (k, r, c)
        if c == 1:
            arr = arr[:, :, 0] if r > 1 else arr[:, 0, 0]
        result.append(arr)
    return result
