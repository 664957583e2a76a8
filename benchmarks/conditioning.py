"""Why the planner eliminates equalities: the naive monomial-in-seconds QP against ours.

The naive QP is the same problem in the paper's own basis (eq. "poly spline": coefficients of
``t**k`` in seconds) with the equalities kept, as a direct implementation would hand it to a
solver. We solve both with OSQP and ProxSuite at their *default* settings and print the
condition number of the Hessian projected on the equality null space (``N'PN``: what the solver
effectively sees), iterations, status, and the relative error of the coefficients against the
CVXPY/Clarabel reference at tight tolerances.

    python -m benchmarks.conditioning [--quick]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avp_opt.formulations.problem import QPData
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.formulations.reduce import eliminate_equalities
from avp_opt.planner import initial_duration
from avp_opt.scenario import scenario_from_flags
from avp_opt.solvers import SolverOptions, get_backend, solve_qp
from avp_opt.spline import monomial_to_bernstein

CASES = {
    "wall 1.5 m": dict(distance=1.5),
    "wall 3.5 m": dict(distance=3.5),
    "wall 7.5 m": dict(distance=7.5),
    "60 deg 3.5 m": dict(distance=3.5, incline_deg=60.0),
    "30 deg 3.5 m": dict(distance=3.5, incline_deg=30.0),
}
QUICK = ("wall 3.5 m",)


def to_planner_variables(durations: np.ndarray, degree: int) -> np.ndarray:
    """``K`` with ``z = K c``: the planner's Bernstein coefficients ``z`` of the monomial
    coefficients in seconds ``c`` (``z = M^-1 D c``, ``D = diag(T^k)`` per block,
    :func:`avp_opt.spline.monomial_to_bernstein`)."""
    k = np.arange(degree + 1)
    inv = monomial_to_bernstein(degree)
    return np.asarray(
        sp.block_diag([inv * (T**k)[None, :] for T in durations for _ in range(4)]).toarray()
    )


def naive_qp(qp: QPData, durations: np.ndarray, degree: int) -> QPData:
    """The same QP in monomial coefficients in seconds (:func:`to_planner_variables`)."""
    K = to_planner_variables(durations, degree)
    return QPData(
        P=sp.csc_matrix(K.T @ qp.P.toarray() @ K),
        q=K.T @ qp.q,
        A=sp.csc_matrix(qp.A.toarray() @ K),
        l=qp.l,
        u=qp.u,
        rows=qp.rows,
    )


@dataclass
class Row:
    case: str
    formulation: str
    cond: float
    results: dict[str, tuple[str, int, float]]
    """Per "backend options": (status, iterations, relative coefficient error)."""


def projected_condition(qp: QPData) -> float:
    """Condition number of ``N'PN``, ``N`` an orthonormal basis of the equality null space."""
    import scipy.linalg as sla

    eq = qp.equality_mask
    N = sla.null_space(qp.A.toarray()[eq]) if eq.any() else np.eye(qp.n)
    return float(np.linalg.cond(N.T @ qp.P.toarray() @ N))


def run(cases: tuple[str, ...]) -> list[Row]:
    rows = []
    for name in cases:
        s = scenario_from_flags(**CASES[name])
        T = initial_duration(s)
        pqp = build_perching_qp(s, np.full(2, T / 2))
        naive = naive_qp(pqp.data, pqp.durations, pqp.degree)
        K = to_planner_variables(pqp.durations, pqp.degree)
        red = eliminate_equalities(pqp.data)
        ref = solve_qp(pqp.data, "cvxpy").x  # Bernstein coefficients, tight tolerances
        for label, qp, shift, scale in (
            ("naive (seconds, equalities kept)", naive, np.zeros_like(ref), K),
            ("ours (Bernstein, eliminated)", red.reduced, red.z0, red.T),
        ):
            out = {}
            for backend in ("osqp", "proxsuite"):
                entry, fn = get_backend(backend)
                for tag, opts in (("default", SolverOptions()), ("accurate", entry.accurate)):
                    sol = fn(qp, opts)
                    err = np.linalg.norm(shift + scale @ sol.x - ref) / np.linalg.norm(ref)
                    out[f"{backend} {tag}"] = (sol.status.value, sol.iterations, float(err))
            rows.append(Row(name, label, projected_condition(qp), out))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the 3.5 m wall case")
    args = parser.parse_args(argv)
    rows = run(QUICK if args.quick else tuple(CASES))
    cols = list(rows[0].results)
    print("status, iterations and relative coefficient error against the CVXPY reference")
    print(f"{'case':13} {'formulation':33} {'cond':>7}  " + "  ".join(f"{c:22}" for c in cols))
    for r in rows:
        cells = "  ".join(f"{st[:6]} {it:5d} it {err:.0e}  " for st, it, err in r.results.values())
        print(f"{r.case:13} {r.formulation:33} {r.cond:7.1e}  {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
