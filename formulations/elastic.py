"""Which constraint groups conflict: the elastic (L1) relaxation of an infeasible QP.

The paper's section "Feasibility Conditions" only raises a flag when the KKT system has no
solution and then drops the FoV constraint. To say *which* groups cannot hold together,
:func:`conflicting_groups` solves the linear program

.. math:: \\min_{z, s^\\pm \\ge 0} \\sum_g w_g \\sum_{i \\in g} (s_i^+ + s_i^-)
          \\quad\\text{s.t.}\\quad l_i - s_i^- \\le a_i^T z \\le u_i + s_i^+,

with slack only on the rows whose group is not *hard* (hard rows keep ``l <= A z <= u``).
This is the relaxation ``l <= A z + s^+ - s^- <= u`` with each slack on its own side; the two
agree when ``l <= u`` and this one also handles a row with ``l > u``. Slacks are in each row's
own units (m, m/s, m/s^2, ...), so the default unit weights compare a metre with a metre per
second; ``weights`` changes that. The QP's cost plays no part.

The groups that need slack at the LP's optimum (``slack_by_group``) form a small set whose
relaxation restores feasibility, not necessarily the one of fewest groups (that is a
combinatorial problem; the L1 norm is its usual convex stand-in). ``conflict`` is sharper: an
*irreducible* conflicting set. It starts from the groups that the LP's duals combine (the duals
are a Farkas certificate of the conflict, :func:`~avp_opt.formulations.kkt.check_farkas`
verifies them; at a simplex vertex their support is small) or, if they do not verify, from
Chinneck's elastic filter (make every group that needed slack hard and re-solve, until the
hardened groups conflict); then a deletion filter leaves out each group in turn and drops it for
good when the rest still conflict. Every group of ``conflict`` is needed: without any one of
them the others and the hard rows can all hold. Irreducible is not minimum either, and there may
be other, disjoint conflicts (they show in ``slack_by_group``).

The LPs are solved in their dual form (one multiplier per finite bound, at most the slack weight
on soft rows, under ``A'y = 0``: ``n`` equality rows), on an equilibrated copy of the rows (the
raw perching rows have entries from 1e-20 to 1e4), by HiGHS's dual simplex called through
``highspy`` (:func:`scipy.optimize.linprog` when it is missing or reports an error; vertex
solutions: exact zeros in the slacks, small dual supports), with the fallbacks of
:func:`~avp_opt.formulations.lp.lp_attempts` (dual simplex with presolve, HiGHS interior point,
Clarabel through CVXPY). A call with ``minimal=False`` solves one LP; the deletion filter
solves one more per group it leaves out, so a call with ``minimal=True`` costs several times as
much (``highspy`` is faster than linprog, and both than the CVXPY model used before;
``python -m benchmarks.replan`` times the LP inside the replanning step). No CVXPY import unless
a fallback reaches Clarabel. Only a failed solve needs this.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from .kkt import check_farkas
from .lp import (
    LP_INFEASIBLE_OR_UNBOUNDED,
    LP_OPTIMAL,
    LP_OPTIMAL_INACCURATE,
    LP_UNBOUNDED,
    LinearProgram,
    equilibrate,
    lp_attempts,
    lp_solver,
    multiplier_lp,
    row_multipliers,
    solve_lp,
)
from .problem import QPData

__all__ = ["ElasticResult", "conflicting_groups"]


@dataclass(frozen=True)
class ElasticResult:
    """Answer of :func:`conflicting_groups`.

    ``feasible``: every row can hold (no row needs more slack than ``tol (1 + |bound|)``).
    ``slack_by_group``: total slack per group at the LP's optimum, in the rows' units, only for
    groups with a row over that tolerance (a set of groups whose relaxation restores
    feasibility). ``total``: the sum of every slack (unweighted); ``objective`` the weighted one
    the LP minimised. ``z``: the LP's point, feasible for the hard rows and, when ``feasible``,
    for all of them (not the QP's optimum). ``conflict``: an irreducible conflicting set (module
    docstring), each group with the slack it alone needs when the other groups of the set and
    the hard rows hold, most relaxed first (empty when feasible); ``irreducible`` says so, and
    is False when ``minimal=False`` or an LP of the filters failed: ``conflict`` is then a copy
    of ``slack_by_group``. ``hard``: the hard groups present in the QP;
    ``hard_feasible`` is False when they cannot hold by themselves (then nothing else is
    computed). ``lp_solves``: the number of LPs solved (failed attempts included); ``solver``: what
    answered them, in order of first use, joined by ``+``: ``"HIGHS"`` (HiGHS dual simplex
    through highspy or scipy, with or without presolve), ``"HIGHS-IPM"`` (HiGHS interior point with
    crossover), ``"CLARABEL"`` (CVXPY), e.g. ``"HIGHS+HIGHS-IPM"`` after a fallback.
    """

    feasible: bool
    slack_by_group: dict[str, float]
    total: float
    z: np.ndarray
    conflict: dict[str, float] = field(default_factory=dict)
    hard: tuple[str, ...] = ()
    hard_feasible: bool = True
    objective: float = 0.0
    lp_solves: int = 0
    solver: str = ""
    irreducible: bool = False

    def describe(self) -> str:
        """One line, e.g. ``"fov[0] (0.31), trust_region[0] (0.05) conflict with the hard
        constraints (continuity)"``: the conflicting groups with the slack each needs."""
        hard = f"the hard constraints ({', '.join(self.hard)})" if self.hard else ""
        if not self.hard_feasible:
            return f"{hard or 'the hard constraints'} cannot all hold by themselves"
        if self.feasible:
            return "feasible: every group can hold" + (f" together with {hard}" if hard else "")
        named = self.conflict or self.slack_by_group
        parts = ", ".join(f"{g} ({v:.3g})" for g, v in named.items())
        verb = "conflicts" if len(named) == 1 else "conflict"
        line = f"{parts} {verb} with {hard}" if hard else f"{parts} {verb} with each other"
        others = {g: v for g, v in self.slack_by_group.items() if g not in named}
        if others:
            line += "; also relaxed: " + ", ".join(f"{g} ({v:.3g})" for g, v in others.items())
        return line


def conflicting_groups(
    qp: QPData,
    hard: Collection[str] = ("continuity",),
    weights: Mapping[str, float] | None = None,
    *,
    tol: float = 1e-6,
    minimal: bool = True,
) -> ElasticResult:
    """Relax every group of ``qp`` not in ``hard`` elastically and report which groups conflict.

    Parameters
    ----------
    qp : the QP (its cost is ignored).
    hard : groups that may not be relaxed. A name matches a group exactly or, for indexed
        groups, its family: ``"fov"`` matches ``fov[0]``, ``fov[1]``, ... Names of groups the QP
        does not have are ignored (a one-segment QP has no ``continuity``).
    weights : slack weight per group (same matching, an exact name first); default 1.
    tol : a row needs slack when it exceeds ``tol (1 + |bound|)``, in the row's units.
    minimal : compute the irreducible ``conflict`` (a few more LPs); when False, ``conflict``
        is a copy of ``slack_by_group``.

    Raises
    ------
    ValueError
        A weight that is not a positive finite number.
    SolverError
        The first LP did not solve with any solver and setting tried (neither optimal nor
        infeasible); a failure in the later ones only leaves ``irreducible`` False.
    """
    if isinstance(hard, str):
        hard = (hard,)
    groups = qp.groups()
    family = {g: r.group for g, r in qp.group_specs.items()}
    hard_names = tuple(g for g in groups if g in hard or family[g] in hard)
    soft_names = tuple(g for g in groups if g not in hard_names)
    for key, value in (weights or {}).items():
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"weight of '{key}' must be a positive number, got {value!r}")
    row_w = np.zeros(qp.m)
    for g in soft_names:
        row_w[groups[g]] = _weight(g, family[g], weights)
    lp = _ElasticLP(qp, row_w, groups, hard_names, tol)
    first = lp.solve(soft_names, hard_names)
    if first is None:
        return ElasticResult(
            feasible=False,
            slack_by_group={},
            total=float("inf"),
            z=np.full(qp.n, np.nan),
            hard=hard_names,
            hard_feasible=False,
            objective=float("inf"),
            lp_solves=lp.count,
            solver="+".join(lp.used),
        )
    by_group = lp.by_group(first, soft_names)
    conflict: dict[str, float] = {}
    irreducible = False
    if by_group and minimal:
        try:
            conflict = _irreducible(lp, first, soft_names, hard_names)
        except SolverError:  # the first LP answered: keep its relaxation as the conflict
            conflict = {}
        irreducible = bool(conflict)
    if by_group and not conflict:
        conflict = dict(by_group)
    return ElasticResult(
        feasible=not by_group,
        slack_by_group=by_group,
        total=float(first.slack.sum()),
        z=first.z,
        conflict=conflict,
        hard=hard_names,
        hard_feasible=True,
        objective=first.objective,
        lp_solves=lp.count,
        solver="+".join(lp.used),
        irreducible=irreducible,
    )


def _weight(group: str, family: str, weights: Mapping[str, float] | None) -> float:
    """The weight of ``group`` (e.g. ``fov[3]``): its own, else its family's (``fov``), else 1."""
    if not weights:
        return 1.0
    if group in weights:
        return float(weights[group])
    return float(weights.get(family, 1.0))


_CLARABEL_RETRIES: list[tuple[str, dict[str, object]]] = [
    ("CLARABEL", {"static_regularization_constant": 1e-7}),
    ("CLARABEL", {"equilibrate_enable": False}),
]
"""Clarabel settings tried when an LP fails (after HiGHS and Clarabel's defaults): on the FoV
trials of the 7.5 m wall (1.5 s), Clarabel's default stopped with "NumericalError" at its first
step on one LP of the earlier (primal) model and these two solved it."""


@dataclass(frozen=True)
class _Point:
    z: np.ndarray
    slack: np.ndarray  # per row, 0 on hard and dropped rows
    objective: float
    y: np.ndarray  # LP duals per row, OSQP sign convention (0 on dropped rows)


class _ElasticLP:
    """The elastic LP of one QP, for any split of its groups into soft, hard and dropped.

    It is solved in its dual form (:func:`~avp_opt.formulations.lp.multiplier_lp`): one
    multiplier per finite bound of the hard and soft rows, at most the slack weight on soft
    rows (unbounded on hard ones), under ``A'y = 0``; ``n`` equality rows instead of one per
    bound. Its optimum is the Farkas certificate; ``z`` is the multiplier of ``A'y = 0`` and the
    slacks are the violations of ``l <= A z <= u`` at that ``z``. The hard rows cannot hold
    exactly when the multipliers are unbounded.
    """

    def __init__(
        self,
        qp: QPData,
        row_w: np.ndarray,
        groups: dict[str, np.ndarray],
        hard: Sequence[str],
        tol: float,
    ) -> None:
        self.qp = qp
        # Equilibrated copy (exact: rows to unit norm, then columns): the raw perching rows have
        # entries from 1e-20 to 1e4 (Clarabel fails on them; HiGHS takes more iterations).
        As, rn, cn = equilibrate(qp.A)
        self.AT = As.T.toarray()  # dense (80 x 160 on the perching QP): cheaper to slice
        self.rn, self.cn = rn, cn
        with np.errstate(invalid="ignore"):
            self.l, self.u = qp.l / rn, qp.u / rn
        self.row_w = row_w
        self.w_scaled = row_w * rn  # slack of the scaled row = slack / |row|
        self.groups = groups
        self.finite_l = np.isfinite(qp.l)
        self.finite_u = np.isfinite(qp.u)
        bound = np.maximum(
            np.where(self.finite_l, np.abs(qp.l), 0.0), np.where(self.finite_u, np.abs(qp.u), 0.0)
        )
        self.row_tol = tol * (1.0 + bound)
        self.solver = lp_solver()
        self.used: list[str] = []  # solvers that gave answers, in order of first use
        self.count = 0
        self.hard_rows = np.zeros(qp.m, dtype=bool)
        for g in hard:
            self.hard_rows[groups[g]] = True

    def _rows(self, names: Sequence[str]) -> np.ndarray:
        if not names:
            return np.zeros(0, dtype=int)
        return np.sort(np.concatenate([self.groups[g] for g in names]))

    def solve(self, soft: Sequence[str], hard: Sequence[str]) -> _Point | None:
        """Minimise the weighted slack of the ``soft`` groups with the ``hard`` ones enforced
        (other groups dropped); ``None`` when the hard rows cannot hold. Tries the attempts of
        :func:`~avp_opt.formulations.lp.lp_attempts` (HiGHS dual simplex, HiGHS interior point,
        Clarabel) and then more Clarabel settings, until one answers."""
        h, s = self._rows(hard), self._rows(soft)
        rows = np.concatenate([h, s])
        cap = np.full(self.qp.m, np.inf)
        cap[s] = self.w_scaled[s]
        lp, col_rows, sign = multiplier_lp(self.AT, self.l, self.u, rows, cap)
        attempts = lp_attempts(self.solver) + _CLARABEL_RETRIES
        for solver, options in attempts:
            self.count += 1
            try:
                status = solve_lp(lp, solver, **options)
            except (SolverError, ValueError, TypeError):  # e.g. a solver that raised
                continue
            if status in (LP_UNBOUNDED, LP_INFEASIBLE_OR_UNBOUNDED):
                point = None  # y = 0 is feasible: unbounded, so the hard rows conflict
            elif status in (LP_OPTIMAL, LP_OPTIMAL_INACCURATE) and lp.x is not None:
                point = self._point(lp, col_rows, sign, s)
                if point is None:
                    continue
            else:
                continue
            name = lp.solver or solver
            if name not in self.used:
                self.used.append(name)
            return point
        raise SolverError(
            f"the elastic LP did not solve ({' then '.join(dict(attempts))}, several settings)"
        )

    def _point(
        self, lp: LinearProgram, col_rows: np.ndarray, sign: np.ndarray, soft_rows: np.ndarray
    ) -> _Point | None:
        """The answer of the primal LP from the dual's: ``None`` without multipliers of
        ``A'y = 0`` (the solver gave none)."""
        assert lp.x is not None
        if lp.eq_marginals is None:
            return None
        zs = np.asarray(lp.eq_marginals, dtype=float)
        y = row_multipliers(lp.x, col_rows, sign, self.qp.m) / self.rn
        Az = zs @ self.AT[:, soft_rows]
        lo, hi = self.l[soft_rows], self.u[soft_rows]
        with np.errstate(invalid="ignore"):
            over = np.where(self.finite_u[soft_rows], np.maximum(Az - hi, 0.0), 0.0)
            under = np.where(self.finite_l[soft_rows], np.maximum(lo - Az, 0.0), 0.0)
        slack = np.zeros(self.qp.m)
        slack[soft_rows] = self.rn[soft_rows] * (over + under)
        # A slack within the row's tolerance is the LP's round-off, not a conflict: the point is
        # read off the dual's marginals, accurate to ~1e-10 on the equilibrated rows, which is
        # up to ~1e-6 in the units of a snap row of norm 4e3 (Bernstein d4 rows at 0.9 s).
        slack[slack <= self.row_tol] = 0.0
        return _Point(zs / self.cn, slack, float(self.row_w @ slack), y)

    def by_group(self, point: _Point, names: Sequence[str]) -> dict[str, float]:
        """Slack per group of ``names``, for groups with a row over its tolerance."""
        out = {}
        for g in names:
            rows = self.groups[g]
            if np.any(point.slack[rows] > self.row_tol[rows]):
                out[g] = float(point.slack[rows].sum())
        return out

    def support(self, point: _Point, names: Sequence[str]) -> list[str] | None:
        """The groups of ``names`` that the LP's duals combine, when those duals, restricted to
        them and the hard rows, pass :func:`check_farkas` (so those groups alone conflict with
        the hard rows); else ``None``. At a simplex vertex the support is small."""
        y = point.y
        scale = float(np.max(np.abs(y))) if y.size else 0.0
        if scale == 0.0:
            return None
        chosen = [g for g in names if np.any(np.abs(y[self.groups[g]]) > 1e-6 * scale)]
        keep = np.zeros(self.qp.m, dtype=bool)
        for g in chosen:
            keep[self.groups[g]] = True
        keep |= self.hard_rows
        if not chosen or not check_farkas(self.qp, np.where(keep, y, 0.0)).valid:
            return None
        return chosen


def _irreducible(
    lp: _ElasticLP, first: _Point, soft: Sequence[str], hard: Sequence[str]
) -> dict[str, float]:
    """An irreducible conflicting set of soft groups, each with the slack it needs when the
    others and ``hard`` hold (module docstring); empty if the filters find none (round-off).

    The starting set is the support of the LP's duals when they certify the conflict (one LP,
    usually the answer already), else Chinneck's elastic filter. The deletion filter then leaves
    out one group at a time; when the rest still conflict, the duals of that LP (if they
    certify it) shrink the set to their support at once.
    """
    needed0 = lp.by_group(first, soft)
    start = lp.support(first, soft)
    if start is None:  # elastic filter: harden what needed slack until it conflicts
        start = []
        point: _Point | None = first
        while point is not None:
            relaxed = lp.by_group(point, soft)
            needed = [g for g in soft if g not in start and g in relaxed]
            if not needed:
                return {}  # everything holds once hardened: only round-off said otherwise
            start += needed
            point = lp.solve([g for g in soft if g not in start], [*hard, *start])
    # Deletion filter, the groups least relaxed first (so the most relaxed tend to stay).
    keep = sorted(start, key=lambda g: needed0.get(g, 0.0))
    tested: set[str] = set()
    while True:
        untested = [g for g in keep if g not in tested]
        if not untested:
            break
        g = untested[0]
        tested.add(g)
        trial = [h for h in keep if h != g]
        point = lp.solve(trial, hard) if trial else None
        if point is None or not lp.by_group(point, trial):
            continue  # without g the rest holds: g is needed
        support = lp.support(point, trial)
        keep = [h for h in trial if support is None or h in support]
    out = {}
    for g in keep:
        others = [h for h in keep if h != g]
        alone = lp.solve([g], [*hard, *others])
        out[g] = float(alone.slack[lp.groups[g]].sum()) if alone is not None else float("nan")
    return dict(sorted(out.items(), key=lambda item: -item[1]))  # most relaxed first
