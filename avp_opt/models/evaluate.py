"""Batch evaluation of CasADi functions from numpy."""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["evaluate_many"]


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
    args = []
    for i, (arr, b) in enumerate(zip(arrays, batched, strict=True)):
        rows = fn.size1_in(i)
        col = arr.reshape(k, rows) if b else np.broadcast_to(arr.reshape(1, rows), (k, rows))
        args.append(ca.DM(np.ascontiguousarray(col.T)))
    out = fn.map(k)(*args)
    outs = list(out) if isinstance(out, (list, tuple)) else [out]
    result = []
    for j, o in enumerate(outs):
        r, c = fn.size1_out(j), fn.size2_out(j)
        arr = np.asarray(o).reshape(r, k, c).transpose(1, 0, 2)  # (k, r, c)
        if c == 1:
            arr = arr[:, :, 0] if r > 1 else arr[:, 0, 0]
        result.append(arr)
    return result
