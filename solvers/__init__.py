"""QP backends behind one interface, looked up by name.

>>> from avp_opt.solvers import solve_qp, available_backends
>>> sorted(available_backends())  # doctest: +SKIP
['cvxpy', 'daqp', 'osqp', 'piqp', 'proxsuite']

A backend is imported only when first used; an unknown name or a missing package raises
:class:`~avp_opt.errors.SolverNotFound` saying what to install. OSQP, ProxSuite, DAQP and PIQP
receive the equality-eliminated, whitened problem (:mod:`avp_opt.formulations.reduce`: identity
Hessian, no equality rows), :attr:`Backend.eliminate_equalities` being set for all four; CVXPY,
the reference, receives the full problem. (DAQP's backend can pass equality rows with DAQP's
equality flag, but through :func:`solve_qp` it never sees any: on the full problem it stalls at
its iteration limit from degree 11, on the reduced one it does not; see
:mod:`avp_opt.solvers.daqp_backend`.)

The planner's default backend is :data:`DEFAULT_SOLVER` and its fallback chain
:data:`DEFAULT_FALLBACK`, named once here, beside the registry (the
:class:`~avp_opt.scenario.PlannerSettings` fields they are the defaults of import them, and
the scenario module validates solver names against :data:`BACKENDS`): the
replanning loop, ``avp-opt plan``, ``compare``, the experiments and the benchmarks take them from
here. The choice rests on measurements (the replanning step of ``benchmarks/replan.py`` per
backend, and the robustness campaign's scenarios planned by each backend alone); every backend of
:data:`BACKENDS` stays selectable by name, and ``compare`` and the ``solver-timing`` experiment
time all of them.

On a primal infeasible problem :attr:`Solution.certificate` carries the backend's Farkas
certificate, mapped to the rows of the full problem
(:meth:`~avp_opt.formulations.reduce.Reduction.recover_certificate`) and verified against the
full data (:func:`~avp_opt.formulations.kkt.check_farkas`); a candidate that fails is dropped.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..errors import SolverNotFound
from ..formulations.kkt import check_farkas, polish_certificate
from ..formulations.problem import QPData
from ..formulations.reduce import EqualityCache, eliminate_equalities
from ..formulations.solution import Solution, SolverOptions, SolveStatus

__all__ = [
    "Backend",
    "BACKENDS",
    "DEFAULT_FALLBACK",
    "DEFAULT_SOLVER",
    "Solution",
    "SolveStatus",
    "SolverOptions",
    "available_backends",
    "get_backend",
    "solve_qp",
]


@dataclass(frozen=True)
class Backend:
    """Registry entry: where the backend lives and how it wants the problem."""

    name: str
    module: str
    package: str
    eliminate_equalities: bool
    description: str
    accurate: SolverOptions
    """Options the planner uses by default: tighter than the backend's own defaults (OSQP's
    1e-3 leaves ~1e-3 relative error in the coefficients), so that backends agree to 1e-4
    (DAQP, PIQP and ProxSuite to 1e-6 on the perching QPs). ProxSuite runs at 1e-11: its
    duality-gap test on the whitened reduced problem (identity Hessian) bounds the distance to
    the minimum only by ``sqrt(2 gap)``, and at 1e-9 it stopped 2e-6 (relative) away on the
    1.5 m wall. PIQP runs at 1e-9: at 1e-11 it reaches its iteration limit on FoV
    subproblems of the Bernstein-basis program (every pad of ``test_solvers_daqp_piqp``)."""


BACKENDS: dict[str, Backend] = {
    b.name: b
    for b in (
        Backend(
            "osqp",
            "osqp_backend",
            "osqp",
            True,
            "OSQP, operator splitting (ADMM)",
            SolverOptions(eps_abs=1e-8, eps_rel=1e-8, polish=True, max_iter=20000),
        ),
        Backend(
            "proxsuite",
            "proxsuite_backend",
            "proxsuite",
            True,
            "ProxQP, dense proximal augmented Lagrangian",
            SolverOptions(eps_abs=1e-11, max_iter=100, max_inner_iter=300, check_duality_gap=True),
        ),
        Backend(
            "daqp",
            "daqp_backend",
            "daqp",
            True,
            "DAQP, dense dual active set",
            SolverOptions(eps_abs=1e-9, max_iter=1000),
        ),
        Backend(
            "piqp",
            "piqp_backend",
            "piqp",
            True,
            "PIQP, dense proximal interior point",
            SolverOptions(eps_abs=1e-9, eps_rel=1e-9, max_iter=250),
        ),
        Backend(
            "cvxpy",
            "cvxpy_backend",
            "cvxpy",
            False,
            "CVXPY model solved by Clarabel (reference)",
            SolverOptions(eps_abs=1e-9, eps_rel=1e-9),
        ),
    )
}


DEFAULT_SOLVER = "daqp"
"""The planner's default QP backend, named once, beside the registry (:mod:`avp_opt.scenario`,
which validates solver names against :data:`BACKENDS`, imports it from here):
:attr:`~avp_opt.scenario.PlannerSettings.solver`, the
replanning loop's :attr:`avp_opt.avp.settings.AvpSettings.solver`, ``avp-opt plan --solver``,
``compare``'s reference plan, the experiments and the benchmarks. DAQP, the dense dual
active-set solver: on the reduced perching QPs it stops after a few dozen iterations at an exact
active set, where OSQP's ADMM needs thousands at the planner's tolerances, and it was the
fastest backend on the replanning step (``benchmarks/replan.py``), also in the tail. Known
weakness (robustness campaign): on a FoV pass at the edge of feasibility, which OSQP and
ProxSuite report infeasible, DAQP, like PIQP, can return "optimal" at a point that fails the
planner's row re-check; the answer is refused, the fallback's infeasibility claim goes to the
elastic LP like any other, and the FoV step reports what it decided. Any name of
:data:`BACKENDS` may be chosen instead."""

DEFAULT_FALLBACK: tuple[str, ...] = ("piqp", "proxsuite", "osqp")
"""The default of :attr:`~avp_opt.scenario.PlannerSettings.fallback`, the backends tried after the
first one when its answer cannot be used: PIQP (a proximal interior point method), ProxSuite (a
proximal augmented Lagrangian), then OSQP (ADMM), other algorithms than :data:`DEFAULT_SOLVER`'s
active set, so that one method's failure is not repeated. PIQP is first: in the elastic SCP's
subproblems near convergence many trust-box and slack rows are active at once, and there DAQP's
answer can miss a box row by a few 1e-6 where the interior point method stays accurate. OSQP is
last: it is slow on the FoV QPs, but in the robustness campaign it planned the requests on which
DAQP's answer failed the row re-check and ProxSuite stopped at its iteration limit."""


def get_backend(name: str) -> tuple[Backend, Callable[[QPData, SolverOptions], Solution]]:
    """The registry entry and solve function of backend ``name``."""
    entry = BACKENDS.get(name)
    if entry is None:
        raise SolverNotFound(
            f"unknown solver '{name}'; choose one of: " + ", ".join(sorted(BACKENDS))
        )
    try:
        module = importlib.import_module(f"{__name__}.{entry.module}")
    except ModuleNotFoundError as e:
        missing = (e.name or "").split(".")[0]
        if not missing or missing == "avp_opt":
            raise  # a module of ours that does not import: a bug, not a missing backend
        raise SolverNotFound(
            f"solver '{name}' needs the Python package '{missing}', which is not installed: "
            f"pip install {entry.package if missing == entry.package else missing}"
        ) from e
    return entry, module.solve


def available_backends() -> list[str]:
    """Names of the backends whose packages import."""
    names = []
    for name in BACKENDS:
        try:
            get_backend(name)
        except SolverNotFound:
            continue
        names.append(name)
    return names


def solve_qp(
    qp: QPData,
    solver: str = DEFAULT_SOLVER,
    options: SolverOptions | None = None,
    cache: EqualityCache | None = None,
) -> Solution:
    """Solve ``qp`` with backend ``solver``; the answer is always in the full variables of ``qp``
    (primal and one dual per row), whatever the backend saw. ``options=None`` uses the backend's
    :attr:`Backend.accurate` options; pass ``SolverOptions()`` for the backend's own defaults.
    A certificate of infeasibility is in the full rows too, and verified (module docstring).
    ``cache``: where the equality elimination keeps what the equality rows and the cost alone
    determine, for the next QPs that share them
    (:class:`~avp_opt.formulations.reduce.EqualityCache`, held by the caller; ``None``:
    computed afresh)."""
    entry, fn = get_backend(solver)
    opts = entry.accurate if options is None else options
    if not entry.eliminate_equalities:
        return _verified(qp, fn(qp, opts), None)
    t0 = time.perf_counter()
    red = eliminate_equalities(qp, cache)
    t_reduce = time.perf_counter() - t0
    sol = fn(red.reduced, opts)
    z, y = red.recover(sol.x, sol.y)
    cert = None if sol.certificate is None else red.recover_certificate(sol.certificate)
    full = replace(
        sol,
        x=z,
        y=y,
        objective=qp.objective(z),
        setup_time_s=sol.setup_time_s + t_reduce,
        extra={**sol.extra, "reduce_time_s": t_reduce},
    )
    return _verified(qp, full, cert)


def _verified(qp: QPData, sol: Solution, cert: np.ndarray | None) -> Solution:
    """``sol`` with the full-row certificate ``cert`` (default: its own), or its projection on
    ``ker A'`` (:func:`polish_certificate`) when that checks better, kept only if it passes
    :func:`check_farkas` on ``qp``; the check's figures go to ``extra`` either way."""
    cert = sol.certificate if cert is None else cert
    if cert is None:
        return sol
    check = check_farkas(qp, cert)
    polished = polish_certificate(qp, cert)
    again = check_farkas(qp, polished)
    if again.valid and not (check.valid and check.residual <= again.residual):
        cert, check = polished, again
    extra = {
        **sol.extra,
        "certificate_residual": check.residual,
        "certificate_margin": check.margin,
    }
    return replace(sol, certificate=cert if check.valid else None, extra=extra)
