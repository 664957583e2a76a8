"""CasADi NLP solvers for :class:`~avp_opt.formulations.nlp.problem.NLPProblem`.

Names (:data:`NLP_SOLVERS`):

* ``sqp-qrqp``: CasADi ``sqpmethod`` (exact Hessian, regularised when indefinite, line search)
  with CasADi's own active-set QP solver ``qrqp`` inside (the one that code-generates);
* ``sqp-osqp``: the same SQP with OSQP inside (the Hessian convexified, OSQP needs a convex QP);
* ``ipopt``: interior point (MUMPS), exact Hessian;
* ``fatrop``: the structure-exploiting interior-point OCP solver shipped with CasADi (its
  structure detected from the stage order of :attr:`NLPProblem.stage_layout`), exact Hessian;
* ``sqp-hpipm``: ``sqpmethod`` with HPIPM inside (the QP solver of ACADOS, Riccati-based, given
  the stage sizes), the Hessian convexified block by block (HPIPM needs a convex QP).

The last two solve the discretised NLP only (an optimal-control program in stage order,
:data:`OCP_SOLVERS`); the coefficient NLP and a free final time have no such structure.

:func:`make_nlp_solver` builds the solver once (CasADi's construction costs far more than a solve)
and returns a callable; :func:`solve_nlp` is the one-call form. Warm starts: the primal point and,
for SQP, the multipliers of a previous :class:`NLPResult` are passed on; ipopt additionally gets
``warm_start_init_point``.

Every answer is re-checked from the problem alone: its KKT residuals
(:func:`~avp_opt.formulations.nlp.problem.nlp_kkt_residuals`) and constraint violations are
computed, and a "success" whose constraints are violated by more than ``FEAS_TOL`` is reported as
``solved_inaccurate``, never as solved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ...errors import SolverNotFound
from ...trajectory import Trajectory
from ..kkt import KKTResiduals
from ..solution import SolveStatus
from .problem import NLPProblem, constraint_violation, nlp_kkt_residuals

__all__ = [
    "NLP_SOLVERS",
    "OCP_SOLVERS",
    "FEAS_TOL",
    "STATIONARITY_TOL",
    "NLPResult",
    "NLPSolver",
    "make_nlp_solver",
    "solve_nlp",
]

NLP_SOLVERS = ("sqp-qrqp", "sqp-osqp", "ipopt", "fatrop", "sqp-hpipm")
"""Solver names accepted by :func:`make_nlp_solver`. CasADi's ProxQP plugin is deliberately not
offered: valgrind shows it reading out of bounds inside ``ProxqpInterface::solve``
(casadi/casadi#3205, open)."""

OCP_SOLVERS = ("fatrop", "sqp-hpipm")
"""The solvers that need a stage-ordered program (:attr:`NLPProblem.stage_layout`)."""

FEAS_TOL = 1e-6
"""Largest constraint violation (in the rows' units) of an answer reported as solved."""
STATIONARITY_TOL = 1e-6
"""Largest stationarity residual (of the scaled objective) accepted from an SQP that stopped on
a vanishing step."""

_IPOPT_STATUS = {
    "Solve_Succeeded": SolveStatus.SOLVED,
    "Solved_To_Acceptable_Level": SolveStatus.SOLVED_INACCURATE,
    "Maximum_Iterations_Exceeded": SolveStatus.MAX_ITER,
    "Maximum_CpuTime_Exceeded": SolveStatus.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": SolveStatus.TIME_LIMIT,
    "Infeasible_Problem_Detected": SolveStatus.PRIMAL_INFEASIBLE,
}
_SQP_STATUS = {
    "Solve_Succeeded": SolveStatus.SOLVED,
    "Maximum_Iterations_Exceeded": SolveStatus.MAX_ITER,
    "Search_Direction_Becomes_Too_Small": SolveStatus.SOLVED_INACCURATE,
}


@dataclass(frozen=True)
class NLPResult:
    """One NLP solve: native and mapped status, primal and multipliers (CasADi convention,
    positive on an active upper bound), iterations, wall time of the solver call (s), objective
    ``f``, the snap cost of eq. "cost integral", the duration (s), the KKT residuals and the
    largest violation per constraint group, all recomputed from the problem."""

    status: SolveStatus
    native_status: str
    solver: str
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    iterations: int
    solve_time_s: float
    objective: float
    snap_cost: float
    duration_s: float
    kkt: KKTResiduals
    violation: dict[str, float] = field(default_factory=dict)
    trajectory: Trajectory | None = None

    @property
    def max_violation(self) -> float:
        """Largest constraint violation over all groups and bounds."""
        return max(self.violation.values(), default=0.0)


def _hpipm_structure(problem: NLPProblem) -> dict:
    """HPIPM's stage sizes of a stage-ordered program (its :class:`~.problem.StageLayout`):
    ``N`` stages, the states per node, the inputs per step (none after the last node), and
    each node's rows besides the dynamics."""
    lay, K = problem.stage_layout, problem.stages
    assert lay is not None and K is not None
    return {
        "N": K,
        "nx": [lay.states] * (K + 1),
        "nu": [lay.inputs] * K + [0],
        "ng": list(lay.rows),
    }


def _options(
    name: str,
    max_iter: int,
    tol: float,
    warm: bool,
    convexify: str | None = None,
    problem: NLPProblem | None = None,
) -> tuple[str, dict]:
    if name == "fatrop":
        assert problem is not None
        equality = [bool(lo == hi) for lo, hi in zip(problem.lbg, problem.ubg, strict=True)]
        return "fatrop", {
            "structure_detection": "auto",
            "equality": equality,
            "expand": True,
            "print_time": False,
            "fatrop": {"print_level": 0, "tol": tol, "max_iter": max_iter},
        }
    if name == "ipopt":
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": tol,
            "ipopt.constr_viol_tol": tol,
            "ipopt.max_iter": max_iter,
            # Every start here is a plan already (the QP's answer, a previous plan): a small
            # initial barrier and the adaptive update keep ipopt near it. With the defaults
            # (mu_init 0.1, monotone) it wandered off the 7.5 m wall's coefficient NLP for one
            # cost scale and solved it for another 3e-8 away (issue 16).
            "ipopt.mu_strategy": "adaptive",
            "ipopt.mu_init": 1e-4,
        }
        if warm:
            opts.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.mu_init": 1e-6,
                    "ipopt.warm_start_bound_push": 1e-9,
                    "ipopt.warm_start_mult_bound_push": 1e-9,
                }
            )
        return "ipopt", opts
    inner = name.removeprefix("sqp-")
    qp_opts: dict
    if inner == "hpipm":
        assert problem is not None
        res = {f"res_{k}_max": tol * 1e-2 for k in "gbdm"}
        qp_opts = {**_hpipm_structure(problem), "hpipm": {"iter_max": 200, **res}}
        convexify = convexify or "eigen-clip"
    elif inner == "qrqp":
        qp_opts = {
            "print_iter": False,
            "print_header": False,
            "print_info": False,
            "max_iter": 300,
        }
    else:
        qp_opts = {
            "osqp": {
                "verbose": False,
                "eps_abs": 1e-9,
                "eps_rel": 1e-9,
                "max_iter": 20000,
                "polish": True,
            },
        }
    qp_opts["error_on_fail"] = False
    # CasADi's symmetric QR (casadi_cvx_symm_schur) deflates an off-diagonal entry only below
    # 1e-10 (|d_i| + |d_i+1|), so Lagrangian Hessians with eigenvalues near zero take thousands
    # of its iterations (O(n) each). At the default limit of 50 the convexification fails and
    # CasADi 3.8's sqpmethod stops without a status ("basic_string: construction from null"):
    # on the 3.5 m wall's coefficient NLP in the Bernstein basis it needed more than 1000.
    extra = {} if convexify is None else {"convexify_strategy": convexify, "max_iter_eig": 100_000}
    return "sqpmethod", {
        **extra,
        "qpsol": inner,
        "qpsol_options": qp_opts,
        "hessian_approximation": "exact",
        "max_iter": max_iter,
        "tol_pr": tol,
        "tol_du": tol,
        # A start at the optimum (a plan's own NLP) has a first step at round-off (6e-14 on the
        # 3.5 m wall) whose line search fails on merit noise; CasADi's default minimum step
        # then stops it as "search direction too small" before the QP's multipliers are taken.
        # Steps are in the whitened coordinates (O(1)): 1e-16 is below double precision there.
        "min_step_size": 1e-16,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "print_time": False,
        "error_on_fail": False,
    }


class NLPSolver:
    """A CasADi solver built once for one problem; call it to solve (optionally warm)."""

    def __init__(
        self,
        problem: NLPProblem,
        name: str,
        max_iter: int = 200,
        tol: float = 1e-8,
        convexify: str | None = "auto",
    ) -> None:
        if name not in NLP_SOLVERS:
            raise SolverNotFound(
                f"unknown NLP solver '{name}'; choose one of: " + ", ".join(NLP_SOLVERS)
            )
        if name in OCP_SOLVERS and problem.stage_layout is None:
            raise SolverNotFound(
                f"{name} solves the discretised NLP at a fixed final time only (an "
                f"optimal-control program in stage order); this {problem.kind} NLP"
                f"{' with a free final time' if problem.free_time else ''} has no such "
                "structure: use ipopt or sqp-qrqp"
            )
        if convexify == "auto":
            convexify = "eigen-clip" if name in ("sqp-osqp", "sqp-hpipm") else None
        plugin, opts = _options(name, max_iter, tol, False, convexify, problem)
        conic = opts.get("qpsol")
        if conic is not None and not ca.has_conic(conic):
            raise SolverNotFound(f"this CasADi build has no '{conic}' QP plugin for {name}")
        self.problem = problem
        self.name = name
        self.max_iter = max_iter
        nlp = {"x": problem.x, "f": problem.f, "g": problem.g}
        self._cold = ca.nlpsol(f"avp_{name.replace('-', '_')}", plugin, nlp, opts)
        self._warm: ca.Function | None = None if name == "ipopt" else self._cold
        self._nlp, self._tol = nlp, tol

    def _warm_solver(self) -> ca.Function:
        """ipopt's warm-start instance, built on first use (its construction costs as much as
        the cold one's, about a second on the 41-node rigid-body NLP)."""
        if self._warm is None:
            _, warm_opts = _options(self.name, self.max_iter, self._tol, warm=True)
            self._warm = ca.nlpsol("avp_ipopt_warm", "ipopt", self._nlp, warm_opts)
        return self._warm

    @property
    def function(self) -> ca.Function:
        """The CasADi solver of a cold start (what :mod:`avp_opt.codegen.ocp_export` generates
        as C): ``nlpsol``'s inputs ``x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0``."""
        return self._cold

    def __call__(self, x0: np.ndarray | None = None, warm: NLPResult | None = None) -> NLPResult:
        """Solve from ``x0`` (default: the problem's guess), or warm from a previous result."""
        p = self.problem
        args: dict = {"lbx": p.lbx, "ubx": p.ubx, "lbg": p.lbg, "ubg": p.ubg}
        solver = self._cold
        if warm is not None:
            args.update({"x0": warm.x, "lam_g0": warm.lam_g, "lam_x0": warm.lam_x})
            solver = self._warm_solver()
        else:
            args["x0"] = p.guess if x0 is None else np.asarray(x0, float)
        tic = time.perf_counter()
        try:
            out = solver(**args)
        except RuntimeError as e:  # e.g. OSQP refusing an indefinite QP subproblem
            elapsed = time.perf_counter() - tic
            return self._failed(str(e).strip().splitlines()[-1], elapsed)
        elapsed = time.perf_counter() - tic
        try:
            stats = solver.stats()
            native = str(stats.get("return_status", "unknown"))
            unreported = False
        except RuntimeError as e:
            # CasADi 3.8's sqpmethod has no status after its QP solver failed (over OSQP after
            # some failed solves; over HPIPM near the optimum of the 50 ms discretisation, where
            # HPIPM cannot reach its residual tolerances): its last iterate is still returned,
            # and the independent KKT check below decides.
            stats = {}
            native = "no status (" + str(e).strip().splitlines()[-1] + ")"
            unreported = True
        if self.name == "fatrop" and not unreported:  # fatrop's integer code (0: converged)
            native = f"fatrop {native}"
            iters = int(stats.get("iter_count", -1))
            status = (
                SolveStatus.SOLVED
                if stats.get("success")
                else SolveStatus.MAX_ITER
                if iters >= self.max_iter
                else SolveStatus.ERROR
            )
        else:
            table = _IPOPT_STATUS if self.name == "ipopt" else _SQP_STATUS
            status = table.get(native, SolveStatus.ERROR)
        xv = np.asarray(out["x"], float).ravel()
        lam_g = np.asarray(out["lam_g"], float).ravel()
        lam_x = np.asarray(out["lam_x"], float).ravel()
        finite = bool(np.all(np.isfinite(xv)) and np.all(np.isfinite(lam_g)))
        if not finite:
            status = SolveStatus.ERROR
            viol = {"all": float("inf")}
            nan = float("nan")
            kkt = KKTResiduals(nan, nan, nan, nan)
        else:
            viol = constraint_violation(p, xv)
            kkt = nlp_kkt_residuals(p, xv, lam_g, lam_x)
        worst = max(viol.values(), default=0.0)
        if status is SolveStatus.SOLVED and worst > FEAS_TOL:
            status = SolveStatus.SOLVED_INACCURATE
        elif (
            status is SolveStatus.SOLVED_INACCURATE
            and native in _SQP_STATUS
            and worst <= FEAS_TOL
            and kkt.stationarity <= STATIONARITY_TOL
        ):
            # sqpmethod stops on a vanishing step before its own dual test when the multipliers
            # carry round-off; the independent KKT check decides.
            status = SolveStatus.SOLVED
        elif unreported and finite:
            # no status from CasADi: a KKT point within the tolerances of every residual
            # (stationarity, feasibility, signs, complementarity) is solved, anything else not
            ok = worst <= FEAS_TOL and kkt.max() <= STATIONARITY_TOL
            status = SolveStatus.SOLVED if ok else SolveStatus.ERROR
        traj = p.to_trajectory(xv) if finite else None
        if traj is not None:  # the file's solver block (avp_opt.trajectory/1)
            traj.meta["solver"] = {
                **traj.meta.get("solver", {}),
                "name": self.name,
                "status": status.value,
                "solve_time_s": elapsed,
                "iterations": int(stats.get("iter_count", -1)),
            }
        return NLPResult(
            status=status,
            native_status=native,
            solver=self.name,
            x=xv,
            lam_g=lam_g,
            lam_x=lam_x,
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=elapsed,
            objective=float(out["f"]) * p.cost_scale,
            snap_cost=p.snap_cost_of(xv) if finite else float("nan"),
            duration_s=p.duration_of(xv) if finite else float("nan"),
            kkt=kkt,
            violation=viol,
            trajectory=traj,
        )

    def _failed(self, message: str, elapsed: float) -> NLPResult:
        n, m = self.problem.n, self.problem.m
        nan = float("nan")
        return NLPResult(
            status=SolveStatus.ERROR,
            native_status=message,
            solver=self.name,
            x=np.full(n, nan),
            lam_g=np.full(m, nan),
            lam_x=np.full(n, nan),
            iterations=-1,
            solve_time_s=elapsed,
            objective=nan,
            snap_cost=nan,
            duration_s=nan,
            kkt=KKTResiduals(nan, nan, nan, nan),
            violation={"all": float("inf")},
        )


def make_nlp_solver(
    problem: NLPProblem,
    name: str = "sqp-qrqp",
    max_iter: int = 200,
    tol: float = 1e-8,
    convexify: str | None = "auto",
) -> NLPSolver:
    """Build solver ``name`` (:data:`NLP_SOLVERS`) for ``problem``; ``tol`` is the primal and
    dual stopping tolerance, ``max_iter`` the iteration limit. ``convexify`` is sqpmethod's
    ``convexify_strategy`` for an indefinite Hessian of the Lagrangian (``None``,
    ``"regularize"``, ``"eigen-reflect"``, ``"eigen-clip"``). ``"auto"``: ``"eigen-clip"`` for
    ``sqp-osqp`` (OSQP rejects a non-convex QP; with it the 1.5, 3.5 and 7.5 m coefficient NLPs
    are solved) and none for the others, which is what converged on the
    most paper cases (regularising stalls at the iteration limit on 10 of 18 SQP runs,
    eigen-reflect fails inside CasADi 3.8 on 5 of them; without it qrqp diverges on the 1.5 m
    discretised case, which ``avp-opt compare`` reports)."""
    return NLPSolver(problem, name, max_iter, tol, convexify)


def solve_nlp(
    problem: NLPProblem,
    name: str = "sqp-qrqp",
    x0: np.ndarray | None = None,
    warm: NLPResult | None = None,
    max_iter: int = 200,
    tol: float = 1e-8,
    convexify: str | None = "auto",
) -> NLPResult:
    """Build and call :class:`NLPSolver` once (arguments of :func:`make_nlp_solver`)."""
    return make_nlp_solver(problem, name, max_iter, tol, convexify)(x0, warm)
