"""Campaign: the fast GBC path (paper Algorithm "GBC", eq. "global constraint") against
independent exact decisions.

The fast path is :func:`avp_opt.bounds.check_upper_bound` / ``check_lower_bound`` with
``float_prefilter=True`` (the float Bernstein proof of :mod:`avp_opt.bounds_float`, then the
exact path for everything it does not prove) and :func:`avp_opt.thrust_bounds.check_thrust`.
The property under test is the guarantee: **a violated bound is never reported satisfied**
(count ``unsafe``, must be 0). Conservative false alarms (truth satisfied, reported violated) are
counted and bounded too (``MAX_FALSE_ALARMS`` = 0: the exact fallback decides whatever the
float proof does not). Run with ``pytest -s`` to see the counts.

Where the truth comes from (10,120 polynomials of degree 14 to 16 with float coefficients,
13,040 decisions, fixed seeds):

* **constructed** (``N_CONSTRUCTED`` = 9,600; every fourth also checked as the lower bound
  ``-H > -b``): built here in exact rational arithmetic so that the answer is known *by
  construction*; every coefficient, the bound and the interval are checked to be exactly
  binary64 values (else the sample is redrawn), so the float input *is* the constructed
  polynomial. Classes: ``touch`` (``H = b + d - (t - r)^2 q(t)``, ``q > 0`` on the interval,
  ``r`` inside, at an end point or outside, ``d`` in ``{0, +-2^-e |b|}``, ``e`` up to 44:
  tangential touches, bounds exceeded or missed by down to ~6e-14 relative), ``cluster``
  (``H = b - prod(t - r_i) q(t)``, 2 to 6 roots down to 2^-20 apart, double roots) and
  ``endpoint`` (``H = b + d - sum a_j (hi - t)^j`` or mirrored at ``lo``, ``a_j >= 0``: the
  maximum is at the end point and the Bernstein hull is tight, ``d`` down to ``2^-52 |b|``).
  Values are scaled by ``2^s`` (``|s| <= 27``: coefficients ~1e-8 to 1e8) and time by ``2^k``
  (``|k| <= 5``), both exactly. **sympy** (``Poly.count_roots``, Sturm on the closed interval,
  plus exact end point values) independently confirms the constructed answer on every
  ``SYMPY_EVERY``-th (960 of them); the others rely on the construction alone.
* **random** (``N_RANDOM`` = 400, upper and lower bound): random float coefficients (also 1e8
  and 1e-8 scales, time scales 1e-2 .. 50), bound near the sampled maximum or an end point value
  (relative offsets 1e-1 .. 1e-12, 0, negative). Truth from **sympy only**: exact end point
  values and ``Poly.intervals`` (real root isolation on the closed interval).
* **thrust** (``N_TRAJ`` = 60 random trajectories of degree 9 and 10, 2 segments, 10 of them
  with full-precision coefficients, the others with ~13-bit mantissas to keep sympy fast; limits
  at the sampled extremes times ``1 +- 1e-1 .. 1e-12``): :func:`check_thrust` against **sympy**
  on the exact ``H = m^2 |a + g e3|^2`` formed with sympy.

The sympy truth is: satisfied iff ``F(lo) < 0`` and ``F = H - b`` has no real root in the
closed ``[lo, hi]`` -- the strict semantics of :mod:`avp_opt.bounds` (a touch is a violation).
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import pytest
import sympy

from avp_opt.bounds import check_lower_bound, check_upper_bound
from avp_opt.planner import plan
from avp_opt.scenario import G, Vehicle, scenario_from_flags
from avp_opt.thrust_bounds import check_thrust
from avp_opt.trajectory import Trajectory

N_CONSTRUCTED = 9600
SYMPY_EVERY = 10
N_RANDOM = 400
N_TRAJ = 60
N_TRAJ_FULL = 10  # of which with full-precision coefficients (sympy is slow on those)
MAX_FALSE_ALARMS = 0  # the exact fallback decides everything the float proof does not

T_SYM = sympy.Symbol("t")
Q = Fraction

# --------------------------------------------------------------------------------------------
# independent exact helpers (test-local, deliberately naive)
# --------------------------------------------------------------------------------------------


def pmul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Q(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return out


def taylor(a: list[Fraction], c0: Fraction, c1: int) -> list[Fraction]:
    """Ascending coefficients of ``sum_j a_j (c0 + c1 t)^j`` for dyadic ``a_j``, ``c0``.

    Horner in integers: with ``a_j = A_j / E`` and ``c0 = P / D``, ``y = P + c1 D t``,
    ``sum_j a_j (c0 + c1 t)^j = (sum_j A_j D^(n-j) y^j) / (E D^n)``."""
    n = len(a) - 1
    e = math.lcm(*(x.denominator for x in a))
    big_a = [x.numerator * (e // x.denominator) for x in a]
    p, d = c0.numerator, c0.denominator
    q = [big_a[n]]
    for j in range(n - 1, -1, -1):
        nq = [p * x for x in q] + [0]
        for i, x in enumerate(q):
            nq[i + 1] += c1 * d * x
        nq[0] += big_a[j] * d ** (n - j)
        q = nq
    den = e * d**n
    return [Q(x, den) for x in q]


def is_float(x: Fraction) -> bool:
    """A dyadic rational is a binary64 value iff its odd numerator part has at most 53 bits
    (exponents here stay far inside the normal range; checked in ``constructed_cases``)."""
    p = abs(x.numerator)
    if p == 0:
        return True
    return (p >> ((p & -p).bit_length() - 1)).bit_length() <= 53 and x.denominator & (
        x.denominator - 1
    ) == 0


def sympy_satisfied(f: list[Fraction], lo: Fraction, hi: Fraction, sturm: bool = True) -> bool:
    """Independent exact truth of ``F < 0`` on the closed ``[lo, hi]`` with sympy: exact end
    point values, then ``Poly.count_roots`` (Sturm, closed interval; robust when a root is
    1e-16 from an end point) or, with ``sturm=False``, ``Poly.intervals`` (real root isolation,
    closed interval; faster for full-precision coefficients)."""
    while len(f) > 1 and f[-1] == 0:
        f = f[:-1]
    coeffs = [sympy.Rational(c.numerator, c.denominator) for c in reversed(f)]
    poly = sympy.Poly(coeffs, T_SYM, domain="QQ")
    lo_s = sympy.Rational(lo.numerator, lo.denominator)
    hi_s = sympy.Rational(hi.numerator, hi.denominator)
    if poly.eval(lo_s) >= 0 or poly.eval(hi_s) >= 0:
        return False
    if poly.degree() < 1:
        return True
    if sturm:
        return poly.count_roots(lo_s, hi_s) == 0
    return not poly.intervals(inf=lo_s, sup=hi_s)


# --------------------------------------------------------------------------------------------
# constructed polynomials with a known answer
# --------------------------------------------------------------------------------------------


@dataclass
class Case:
    kind: str
    h: list[Fraction]  # ascending coefficients of H in t, exactly binary64 values
    b: Fraction
    lo: Fraction
    hi: Fraction
    truth: bool  # bound H < b holds on [lo, hi]
    gap: Fraction = Q(0)  # b - max H when known and the Bernstein hull is tight, else 0


def _dyadic(rng: random.Random, lo: int, hi: int, bits: int) -> Fraction:
    return Q(rng.randint(lo, hi), 2**bits)


def _positive_q(rng: random.Random, deg: int, base: Fraction) -> tuple[list[Fraction], Fraction]:
    """``q(u) = sum a_j (u - base)^j`` with ``a_0 > 0``, ``a_j >= 0``: ``q >= a_0`` on
    ``[base, oo)``. Returns ``q`` and ``a_0``."""
    a = [Q(rng.randint(1, 255), 16)]
    a += [Q(rng.choice([0, 0, rng.randint(1, 255)]), 16) for _ in range(deg - 1)]
    if deg > 0:
        a.append(Q(rng.randint(1, 255), 16))
    return taylor(a, -base, 1), a[0]


def _interval(rng: random.Random) -> tuple[Fraction, Fraction]:
    lo = rng.choice([Q(0), Q(0), _dyadic(rng, -16, 16, 3)])
    return lo, lo + _dyadic(rng, 1, 24, 3)


def _touch(rng: random.Random, n: int) -> Case | None:
    lo, hi = _interval(rng)
    base = lo - rng.choice([Q(0), Q(1, 4)])
    q, a0 = _positive_q(rng, n - 2, base)
    where = rng.random()
    width = hi - lo
    if where < 0.15:
        r = lo
    elif where < 0.3:
        r = hi
    elif where < 0.7:
        r = lo + width * Q(rng.randint(1, 63), 64)
    else:
        d = width * Q(rng.randint(1, 64), 64)
        r = lo - d if rng.random() < 0.5 else hi + d
    inside = lo <= r <= hi
    b = Q(rng.choice([-1, 1]) * rng.randint(1, 1023), 2 ** rng.randint(0, 8))
    e = rng.choice([None, None, None, 10, 20, 30, 36, 40, 44])
    delta = Q(0) if e is None else rng.choice([-1, 1]) * abs(b) / 2**e
    dist = min(abs(r - lo), abs(r - hi))
    if delta > 0 and not inside and not delta < dist * dist * a0:
        delta = -delta  # keep the answer known: H - b <= delta - dist^2 q_min < 0
    h = [-c for c in pmul([r * r, -2 * r, Q(1)], q)]
    h[0] += b + delta
    truth = delta < 0 or not inside
    # r outside and delta < 0: (t - r)^2 q(t) has nonnegative Bernstein coefficients on the
    # interval (products of polynomials with nonnegative coefficients in s), so max beta <= delta
    gap = -delta if delta < 0 and not inside else Q(0)
    kind = "touch" + ("-end" if r in (lo, hi) else "") + ("" if e is None else "-offset")
    return Case(kind, h, b, lo, hi, truth, gap)


def _cluster(rng: random.Random, n: int) -> Case | None:
    lo, hi = _interval(rng)
    k = rng.choice([2, 2, 4, 4, 6])
    bits = {2: rng.choice([8, 12, 16, 20]), 4: rng.choice([6, 8, 10]), 6: 6}[k]
    center = lo + (hi - lo) * Q(rng.randint(-32, 96), 64)
    roots = [center + Q(rng.randint(-3, 3), 2**bits) for _ in range(k)]
    if rng.random() < 0.3:
        roots[1] = roots[0]  # double root
    base = min([lo, *roots]) - rng.choice([Q(0), Q(1, 2)])
    q, _ = _positive_q(rng, n - k, base)
    # f = q * prod(t - r_i) in integers: r_i = R_i / D, q = Qi / E
    d = math.lcm(*(r.denominator for r in roots))
    e = math.lcm(*(c.denominator for c in q))
    fi = [c.numerator * (e // c.denominator) for c in q]
    for r in roots:
        rr = r.numerator * (d // r.denominator)
        nf = [-rr * x for x in fi] + [0]
        for i, x in enumerate(fi):
            nf[i + 1] += d * x
        fi = nf
    den = e * d**k
    f = [Q(x, den) for x in fi]
    b = Q(rng.randint(-255, 255), 2 ** rng.randint(0, 6))
    h = [-c for c in f]
    h[0] += b
    # F = H - b = -prod(t - r_i) q(t), q > 0 on [base, oo): F(lo) < 0 iff #{r_i > lo} is even;
    # the sign of F is constant on [lo, hi] iff no root lies there.
    inside = any(lo <= r <= hi for r in roots)
    truth = not inside and sum(r > lo for r in roots) % 2 == 0
    return Case("cluster", h, b, lo, hi, truth)


def _endpoint(rng: random.Random, n: int) -> Case | None:
    at_hi = rng.random() < 0.5
    anchor = rng.choice([Q(0), Q(1), Q(-1), Q(1, 2), Q(-1, 2), Q(2)])
    width = Q(rng.randint(1, 16), 8)
    lo, hi = (anchor - width, anchor) if at_hi else (anchor, anchor + width)
    a = [Q(0), Q(rng.randint(1, 127), 8)]
    a += [Q(rng.choice([0, rng.randint(1, 127)]), 8) for _ in range(n - 2)]
    a.append(Q(rng.randint(1, 127), 8))
    b = rng.choice([-1, 1]) * Q(2) ** rng.randint(-4, 4)
    e = rng.choice([None, 8, 16, 24, 32, 40, 44, 48, 52])
    delta = Q(0) if e is None else rng.choice([-1, 1]) * abs(b) / 2**e
    # H = b + delta - sum_j a_j x^j with x = hi - t (or t - lo) >= 0 on the interval: the
    # maximum is b + delta, attained only at the anchor end point.
    c0, c1 = (anchor, -1) if at_hi else (-anchor, 1)
    h = [-c for c in taylor(a, c0, c1)]
    h[0] += b + delta
    # the Bernstein coefficients of sum a_j x^j (x >= 0 on the interval) are >= 0 and vanish at
    # the anchor: max beta of H - b is exactly delta (a tight hull)
    truth = delta < 0
    return Case("endpoint", h, b, lo, hi, truth, -delta if truth else Q(0))


GENERATORS = (_touch, _touch, _cluster, _endpoint, _endpoint)


def _times_pow2(x: Fraction, e: int) -> Fraction:
    return Q(x.numerator << e, x.denominator) if e >= 0 else Q(x.numerator, x.denominator << -e)


def _scaled(case: Case, rng: random.Random) -> Case | None:
    """Exact rescaling ``H(t) -> 2^s H(t / 2^k)``, ``b -> 2^s b``, interval times ``2^k``;
    None unless every number is exactly a binary64 value."""
    s = rng.choice([0, 0, rng.randint(-27, 27)])
    k = rng.choice([0, 0, rng.randint(-5, 5)])
    h = [_times_pow2(c, s - k * j) for j, c in enumerate(case.h)]
    b, lo, hi = _times_pow2(case.b, s), _times_pow2(case.lo, k), _times_pow2(case.hi, k)
    if not all(is_float(x) for x in (*h, b, lo, hi)):
        return None
    return Case(case.kind, h, b, lo, hi, case.truth, _times_pow2(case.gap, s))


def constructed_cases(count: int, seed: int) -> tuple[list[Case], int]:
    """``count`` cases of degree 14..16 and the number of redrawn (inexact) samples."""
    rng = random.Random(seed)
    out: list[Case] = []
    redrawn = 0
    while len(out) < count:
        n = rng.choice([14, 15, 16])
        gen = GENERATORS[len(out) % len(GENERATORS)]
        case = gen(rng, n)
        scaled = None if case is None else _scaled(case, rng)
        if scaled is None or len(scaled.h) - 1 != n:
            redrawn += 1
            continue
        out.append(scaled)
    return out, redrawn


# --------------------------------------------------------------------------------------------
# the campaign
# --------------------------------------------------------------------------------------------


@dataclass
class Tally:
    cases: int = 0
    unsafe: int = 0  # truth violated, reported satisfied: must be 0
    false_alarms: int = 0  # truth satisfied, reported violated
    float_proofs: int = 0
    satisfied: int = 0
    comfortable: int = 0  # tight hull, gap >= 2^-30 times a bound of |H| on the interval
    comfortable_float: int = 0
    methods: dict[str, int] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def record(
        self, truth: bool, satisfied: bool, method: str, what: str, comfortable: bool = False
    ) -> None:
        self.cases += 1
        self.methods[method] = self.methods.get(method, 0) + 1
        self.float_proofs += method == "bernstein-float"
        self.satisfied += truth
        if comfortable:
            self.comfortable += 1
            self.comfortable_float += method == "bernstein-float"
        if satisfied and not truth:
            self.unsafe += 1
            self.failures.append(f"UNSAFE {what}")
        elif truth and not satisfied:
            self.false_alarms += 1
            self.failures.append(f"false alarm {what}")


def _report(name: str, tally: Tally, seconds: float, extra: str = "") -> None:
    print(
        f"\n[{name}] cases={tally.cases} satisfied(truth)={tally.satisfied} "
        f"violated-reported-satisfied={tally.unsafe} false-alarms={tally.false_alarms} "
        f"float-proofs={tally.float_proofs} comfortable={tally.comfortable} "
        f"(float-proved {tally.comfortable_float}) methods={dict(sorted(tally.methods.items()))} "
        f"{extra}time={seconds:.1f}s"
    )


def test_constructed_campaign() -> None:
    tic = time.perf_counter()
    cases, redrawn = constructed_cases(N_CONSTRUCTED, seed=20240611)
    assert len(cases) == N_CONSTRUCTED
    tally = Tally()
    sympy_checked = 0
    kinds: dict[str, int] = {}
    for idx, c in enumerate(cases):
        kinds[c.kind] = kinds.get(c.kind, 0) + 1
        hf = np.array([float(x) for x in c.h])
        b, lo, hi = float(c.b), float(c.lo), float(c.hi)
        res = check_upper_bound(hf, b, lo, hi, float_prefilter=True)
        what = f"#{idx} {c.kind} deg={len(c.h) - 1} truth={c.truth} method={res.method}"
        # size = sum |h_k| (|lo| + hi - lo)^k + |b| bounds the absolute-value sums of the float
        # Bernstein coefficients; a tight hull with gap >= 2^-30 size must be proved in float
        # (the error bound is about 1e-12 size)
        reach = abs(c.lo) + (c.hi - c.lo)
        size = float(sum(abs(x) * reach**k for k, x in enumerate(c.h))) + abs(float(c.b))
        easy = c.gap > 0 and float(c.gap) >= 2.0**-30 * size
        tally.record(c.truth, res.satisfied, res.method, what, easy)
        if idx % 4 == 0:
            low = check_lower_bound(-hf, -b, lo, hi, float_prefilter=True)
            tally.record(c.truth, low.satisfied, low.method, "lower " + what, easy)
        if idx % SYMPY_EVERY == 0:
            f = [*c.h]
            f[0] -= c.b
            assert sympy_satisfied(f, c.lo, c.hi) == c.truth, "construction wrong: " + what
            sympy_checked += 1
    seconds = time.perf_counter() - tic
    _report(
        "constructed",
        tally,
        seconds,
        f"kinds={dict(sorted(kinds.items()))} redrawn={redrawn} sympy-confirmed={sympy_checked} ",
    )
    assert tally.unsafe == 0, tally.failures[:10]
    assert tally.false_alarms <= MAX_FALSE_ALARMS, tally.failures[:10]
    assert sympy_checked >= N_CONSTRUCTED // SYMPY_EVERY
    # the classes are really represented, with both answers
    assert min(kinds.get(k, 0) for k in ("touch", "touch-end", "cluster", "endpoint")) >= 300
    assert 0.25 * tally.cases < tally.satisfied < 0.75 * tally.cases
    # the prefilter does fire where there is a visible margin, and decides a good share overall
    assert tally.comfortable >= 250
    assert tally.comfortable_float == tally.comfortable
    assert tally.float_proofs >= 0.2 * tally.cases


def _random_case(rng: np.random.Generator) -> tuple[np.ndarray, float, float, float]:
    n = int(rng.integers(14, 17))
    scale = 10.0 ** float(rng.choice([-8.0, 0.0, 0.0, 8.0]))
    lo = float(rng.choice([0.0, rng.uniform(-2.0, 1.0)]))
    hi = lo + float(rng.uniform(0.05, 3.0))
    tscale = float(rng.choice([1.0, 1.0, 1e-2, 50.0]))
    lo, hi = lo * tscale, hi * tscale
    h = rng.normal(size=n + 1) * scale / tscale ** np.arange(n + 1)
    ts = np.linspace(lo, hi, 2001)
    v = np.polynomial.polynomial.polyval(ts, h)
    ref = float(v.max()) if rng.random() < 0.7 else float(v[-1] if rng.random() < 0.5 else v[0])
    rel = float(rng.choice([1e-1, 1e-3, 1e-6, 1e-9, 1e-12, 0.0, -1e-9, -1e-3]))
    span = float(v.max() - v.min())
    return h, ref + rel * (abs(ref) + span), lo, hi


def test_random_campaign_against_sympy() -> None:
    tic = time.perf_counter()
    rng = np.random.default_rng(7)
    tally = Tally()
    for idx in range(N_RANDOM):
        h, b, lo, hi = _random_case(rng)
        f = [Q(float(c)) for c in h]
        f[0] -= Q(b)
        truth = sympy_satisfied(f, Q(lo), Q(hi), sturm=False)
        res = check_upper_bound(h, b, lo, hi, float_prefilter=True)
        tally.record(truth, res.satisfied, res.method, f"random #{idx} method={res.method}")
        low = check_lower_bound(-h, -b, lo, hi, float_prefilter=True)
        tally.record(truth, low.satisfied, low.method, f"random lower #{idx}")
    _report("random", tally, time.perf_counter() - tic)
    assert tally.unsafe == 0, tally.failures[:10]
    assert tally.false_alarms <= MAX_FALSE_ALARMS, tally.failures[:10]
    assert tally.float_proofs >= 0.1 * tally.cases
    assert 0.2 * tally.cases < tally.satisfied < 0.8 * tally.cases


def _sympy_thrust(traj: Trajectory, seg: int, mass: float) -> sympy.Poly:
    """Exact ``H(t) = m^2 |a(t) + g e3|^2`` of one segment, formed with sympy (N^2)."""

    def rat(x: float) -> sympy.Rational:
        return sympy.Rational(*float(x).as_integer_ratio())

    acc = []
    for axis in range(3):
        p = sympy.Poly([rat(v) for v in reversed(traj.coeffs[seg, axis])], T_SYM, domain="QQ")
        acc.append(p.diff(T_SYM).diff(T_SYM))
    acc[2] = acc[2] + rat(G)
    return (acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2) * rat(mass) ** 2


def _sympy_poly_satisfied(f: sympy.Poly, hi: sympy.Rational) -> bool:
    if f.eval(0) >= 0 or f.eval(hi) >= 0:
        return False
    return not f.intervals(inf=0, sup=hi)


def test_thrust_campaign_against_sympy() -> None:
    tic = time.perf_counter()
    rng = np.random.default_rng(11)
    tally = Tally()
    for idx in range(N_TRAJ):
        deg = int(rng.choice([9, 10]))
        durations = rng.uniform(0.4, 1.6, size=2)
        scale = 2.0 / durations[:, None, None] ** np.arange(deg + 1)
        normal = rng.normal(size=(2, 4, deg + 1))
        if idx < N_TRAJ_FULL:  # full 53-bit mantissas, as the planner's
            coeffs = normal * scale
        else:  # short mantissas (about 13 bits) keep sympy's Sturm chain small
            coeffs = np.ldexp(np.round(normal * 2.0**11), np.frexp(scale)[1] - 11)
        traj = Trajectory(durations, coeffs)
        t = np.linspace(0.0, 1.0, 3001)
        thrust = []
        for seg in range(2):
            acc = traj.coeffs[seg, :3]
            d2 = [np.polynomial.polynomial.polyder(acc[a], 2) for a in range(3)]
            a_t = np.array([np.polynomial.polynomial.polyval(t * durations[seg], d) for d in d2])
            a_t[2] += G
            thrust.append(0.5 * np.linalg.norm(a_t, axis=0))
        top, bottom = max(x.max() for x in thrust), min(x.min() for x in thrust)
        rel = float(rng.choice([1e-1, 1e-3, 1e-6, 1e-9, 1e-12, 0.0, -1e-6]))
        vehicle = Vehicle(
            mass=0.5, thrust_min=max(bottom * (1 - rel), 0.0), thrust_max=top * (1 + rel)
        )
        checks = check_thrust(traj, vehicle)
        for seg, chk in enumerate(checks):
            h = _sympy_thrust(traj, seg, vehicle.mass)
            hi = sympy.Rational(*float(durations[seg]).as_integer_ratio())
            tmax = sympy.Rational(*vehicle.thrust_max.as_integer_ratio())
            tmin = sympy.Rational(*float(vehicle.thrust_min).as_integer_ratio())
            up_truth = _sympy_poly_satisfied(h - tmax**2, hi)
            lo_truth = _sympy_poly_satisfied(tmin**2 - h, hi)
            what = f"traj #{idx} seg {seg} rel={rel}"
            tally.record(up_truth, chk.upper.satisfied, chk.upper.method, "upper " + what)
            tally.record(lo_truth, chk.lower.satisfied, chk.lower.method, "lower " + what)
    _report("thrust", tally, time.perf_counter() - tic)
    assert tally.unsafe == 0, tally.failures[:10]
    assert tally.false_alarms <= MAX_FALSE_ALARMS, tally.failures[:10]
    assert tally.float_proofs >= 0.3 * tally.cases
    assert tally.satisfied < tally.cases  # some violated bounds too


# --------------------------------------------------------------------------------------------
# planner trajectories: the prefilter fires and agrees with the exact path
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planned() -> dict[float, tuple[Trajectory, Vehicle]]:
    out = {}
    for d in (1.5, 3.5, 7.5):
        sc = scenario_from_flags(distance=d, incline_deg=90)
        out[d] = (plan(sc).trajectory, sc.vehicle)
    return out


@pytest.mark.parametrize("distance", [1.5, 3.5, 7.5])
def test_prefilter_fires_on_planner_trajectories(
    planned: dict[float, tuple[Trajectory, Vehicle]], distance: float
) -> None:
    traj, vehicle = planned[distance]
    fast = check_thrust(traj, vehicle)
    exact = check_thrust(traj, vehicle, float_prefilter=False)
    assert len(fast) == len(exact) == len(traj.durations)
    for f, e in zip(fast, exact, strict=True):
        assert f.upper.method == f.lower.method == "bernstein-float"
        assert e.upper.method != "bernstein-float" and e.lower.method != "bernstein-float"
        assert (f.upper.satisfied, f.lower.satisfied) == (e.upper.satisfied, e.lower.satisfied)
        assert f.satisfied and e.satisfied
        # the float reports sample the same grid (different float evaluation order)
        assert f.thrust_max == pytest.approx(e.thrust_max, rel=1e-9)
        assert f.thrust_min == pytest.approx(e.thrust_min, rel=1e-9)
        assert f.upper.t_at_max == pytest.approx(e.upper.t_at_max, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("distance", [1.5, 3.5, 7.5])
def test_prefilter_decision_equals_exact_at_tight_limits(
    planned: dict[float, tuple[Trajectory, Vehicle]], distance: float
) -> None:
    """Limits moved to the sampled extremes of the planner trajectory: whatever the float path
    proves, the exact-only path proves too, and the exact decisions are identical."""
    traj, vehicle = planned[distance]
    exact0 = check_thrust(traj, vehicle, float_prefilter=False)
    top = max(c.thrust_max for c in exact0)
    bottom = min(c.thrust_min for c in exact0)
    fired = 0
    for rel in (1e-1, 1e-4, 1e-8, 1e-12, 0.0, -1e-8):
        v = Vehicle(mass=vehicle.mass, thrust_min=bottom * (1 - rel), thrust_max=top * (1 + rel))
        fast = check_thrust(traj, v)
        exact = check_thrust(traj, v, float_prefilter=False)
        for f, e in zip(fast, exact, strict=True):
            assert f.upper.satisfied == e.upper.satisfied, (distance, rel)
            assert f.lower.satisfied == e.lower.satisfied, (distance, rel)
            fired += (f.upper.method == "bernstein-float") + (f.lower.method == "bernstein-float")
        if rel <= 0.0:
            assert not all(c.satisfied for c in exact)  # at or beyond the sampled extreme
    assert fired >= 4
    assert math.isfinite(top) and top > bottom > 0.0
