r""":class:`QPoly`, the exact univariate polynomial over the rationals, and the choice of its
kernel.

A :class:`QPoly` is immutable; its coefficients are exact rationals (ascending, no trailing
zeros), and every operation -- :math:`+`, :math:`-`, :math:`\times`, powers, derivatives,
remainders, evaluation at a rational point, the primitive Sturm chain, distinct-root counts and
Bernstein coefficients -- is exact, so its result does not depend on the kernel that computes
it:

* ``"flint"`` (:mod:`avp_opt.exact_poly.flint_kernel`, python-flint's ``fmpq_poly`` /
  ``fmpz_poly``), the default when the package is installed;
* ``"python"`` (:mod:`avp_opt.exact_poly.python_kernel`, tuples of
  :class:`fractions.Fraction` and Python integers), always available.

Each polynomial keeps the kernel it was made with; an operation between polynomials of two
kernels converts the second operand (exactly) to the kernel of the first.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from fractions import Fraction
from types import ModuleType
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from . import python_kernel

try:
    from . import flint_kernel
except ImportError:  # python-flint is not installed: the pure-Python kernel only
    _KERNELS: dict[str, ModuleType] = {python_kernel.NAME: python_kernel}
else:
    _KERNELS = {flint_kernel.NAME: flint_kernel, python_kernel.NAME: python_kernel}

BACKENDS: tuple[str, ...] = tuple(_KERNELS)
"""Names of the available kernels, the default first."""

Rational: TypeAlias = "int | float | Fraction"
"""A scalar accepted as a coefficient or point: used at its exact rational value (a binary
float :math:`m\\,2^e` is the rational :math:`m\\,2^e`)."""

_default: list[str] = [BACKENDS[0]]


def default_backend() -> str:
    """Name of the kernel new polynomials use unless told otherwise."""
    return _default[0]


@contextmanager
def exact_backend(name: str) -> Iterator[None]:
    """Within the ``with`` block new polynomials use the kernel ``name`` (one of
    :data:`BACKENDS`); results are the same either way, only the time differs.

    Raises
    ------
    ValueError
        If ``name`` is not an available kernel.
    """
    if name not in _KERNELS:
        raise ValueError(f"unknown or unavailable exact backend {name!r}; have {BACKENDS}")
    old = _default[0]
    _default[0] = name
    try:
        yield
    finally:
        _default[0] = old


def as_fraction(x: object, what: str = "value") -> Fraction:
    """Exact rational value of the finite real scalar ``x`` (int, float, Fraction, numpy
    scalar or other :class:`numbers.Rational`); ``what`` names it in error messages.

    Raises
    ------
    ValueError
        If ``x`` is NaN or infinite.
    TypeError
        If ``x`` is not a real number.
    """
    if isinstance(x, Fraction):
        return x
    if isinstance(x, int):  # includes bool
        return Fraction(x)
    if isinstance(x, np.integer):
        return Fraction(int(x))
    if isinstance(x, float):
        if not math.isfinite(x):
            raise ValueError(f"{what} must be finite, got {x!r}")
        return Fraction(x)
    if isinstance(x, np.floating):
        if not np.isfinite(x):
            raise ValueError(f"{what} must be finite, got {x!r}")
        num, den = x.as_integer_ratio()  # exact, also for float32 / longdouble
        return Fraction(int(num), int(den))
    if isinstance(x, numbers.Rational):
        return Fraction(int(x.numerator), int(x.denominator))
    raise TypeError(f"{what} must be a real number (int, float or Fraction), got {type(x)!r}")


class QPoly:
    r"""An exact polynomial :math:`p(t) = \sum_k a_k t^k` with rational :math:`a_k`.

    Parameters
    ----------
    coeffs : iterable of int, float or Fraction, default ()
        Ascending coefficients (``coeffs[k]`` multiplies :math:`t^k`), each used at its exact
        rational value; trailing zeros are dropped and ``()`` is the zero polynomial.
    backend : str, optional
        Kernel name (:data:`BACKENDS`); :func:`default_backend` if omitted.

    Raises
    ------
    ValueError, TypeError
        For a NaN, an infinity or a non-real coefficient (:func:`as_fraction`).
    """

    __slots__ = ("_c", "_k")

    _k: ModuleType
    _c: Any

    def __init__(self, coeffs: Iterable[Rational] = (), *, backend: str | None = None) -> None:
        name = default_backend() if backend is None else backend
        if name not in _KERNELS:
            raise ValueError(f"unknown or unavailable exact backend {name!r}; have {BACKENDS}")
        self._k = _KERNELS[name]
        self._c = self._k.from_fractions(
            [as_fraction(c, f"coefficient {k}") for k, c in enumerate(coeffs)]
        )

    @classmethod
    def _wrap(cls, kernel: ModuleType, native: Any) -> QPoly:
        out = cls.__new__(cls)
        out._k = kernel
        out._c = native
        return out

    def _new(self, native: Any) -> QPoly:
        return QPoly._wrap(self._k, native)

    def _native(self, other: QPoly | Rational) -> Any:
        """``other`` (a polynomial or a rational constant) in this polynomial's kernel."""
        if isinstance(other, QPoly):
            if other._k is self._k:
                return other._c
            return self._k.from_fractions(other._k.coeffs(other._c))
        return self._k.from_fractions([as_fraction(other)])

    # ---------------------------------------------------------------------------- inspection

    @property
    def backend(self) -> str:
        """Name of the kernel holding this polynomial."""
        return str(self._k.NAME)

    @property
    def coeffs(self) -> tuple[Fraction, ...]:
        """Exact ascending coefficients, no trailing zeros; ``(Fraction(0),)`` for zero."""
        return tuple(self._k.coeffs(self._c))

    @property
    def degree(self) -> int:
        """Degree; -1 for the zero polynomial."""
        return int(self._k.degree(self._c))

    def is_zero(self) -> bool:
        """True for the zero polynomial."""
        return self.degree < 0

    def to_floats(self) -> npt.NDArray[np.float64]:
        """Coefficients rounded to the nearest binary64 (:attr:`coeffs` order, zero gives
        ``[0.0]``); a magnitude beyond the float range becomes ``+-inf``."""
        return np.array([to_float(c) for c in self.coeffs], dtype=float)

    def __call__(self, x: Rational) -> Fraction:
        """Exact value :math:`p(x)` at the rational (or float, used exactly) point ``x``."""
        return Fraction(self._k.evaluate(self._c, as_fraction(x, "t")))

    def sign_at(self, x: Rational) -> int:
        """Sign (-1, 0 or 1) of :math:`p(x)`, exactly."""
        return int(self._k.sign_at(self._c, as_fraction(x, "t")))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, QPoly):
            return self.coeffs == other.coeffs
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.coeffs)

    def __repr__(self) -> str:
        return f"QPoly([{', '.join(str(c) for c in self.coeffs)}], backend={self.backend!r})"

    # ---------------------------------------------------------------------------- arithmetic

    def __add__(self, other: QPoly | Rational) -> QPoly:
        return self._new(self._k.add(self._c, self._native(other)))

    __radd__ = __add__

    def __neg__(self) -> QPoly:
        return self._new(self._k.neg(self._c))

    def __sub__(self, other: QPoly | Rational) -> QPoly:
        return self._new(self._k.add(self._c, self._k.neg(self._native(other))))

    def __rsub__(self, other: Rational) -> QPoly:
        return self._new(self._k.add(self._k.neg(self._c), self._native(other)))

    def __mul__(self, other: QPoly | Rational) -> QPoly:
        if isinstance(other, QPoly):
            return self._new(self._k.mul(self._c, self._native(other)))
        return self._new(self._k.scale(self._c, as_fraction(other)))

    __rmul__ = __mul__

    def __pow__(self, k: int) -> QPoly:
        """:math:`p^k` for an integer ``k >= 0`` (:math:`p^0 = 1`)."""
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"exponent must be an integer >= 0, got {k!r}")
        return self._new(self._k.power(self._c, k))

    def __mod__(self, other: QPoly) -> QPoly:
        """Remainder of the division by the nonzero ``other`` over the rationals."""
        divisor = self._native(other)
        if self._k.degree(divisor) < 0:
            raise ZeroDivisionError("polynomial remainder by the zero polynomial")
        return self._new(self._k.rem(self._c, divisor))

    def derivative(self, order: int = 1) -> QPoly:
        """The ``order``-th derivative :math:`p^{(order)}`, ``order >= 0``."""
        if isinstance(order, bool) or not isinstance(order, int) or order < 0:
            raise ValueError(f"derivative order must be an integer >= 0, got {order!r}")
        return self._new(self._k.derivative(self._c, order) if order else self._c)

    # ---------------------------------------------------------------------------- exact algorithms

    def sturm_chain(self) -> list[QPoly]:
        r"""Primitive Sturm chain of the nonzero :math:`p`: element :math:`i` is the positive
        multiple with coprime integer coefficients of :math:`S_i` of :math:`S_0 = p,
        S_1 = p', S_{i+1} = -\operatorname{rem}(S_{i-1}, S_i)`; it ends with (a multiple of)
        :math:`\gcd(p, p')`.

        Raises
        ------
        ValueError
            For the zero polynomial.
        """
        if self.is_zero():
            raise ValueError("the Sturm sequence of the zero polynomial is undefined")
        return [self._new(s) for s in self._k.sturm_chain(self._c)]

    def count_roots(self, lo: Rational, hi: Rational) -> int:
        r"""Exact number of distinct real roots in :math:`(lo, hi]` (Sturm's theorem, made
        square-free when :math:`\gcd(p, p')` is not constant); 0 for a nonzero constant.

        Raises
        ------
        ValueError
            For the zero polynomial or ``lo >= hi``.
        """
        lo_q, hi_q = interval(lo, hi)
        if self.is_zero():
            raise ValueError("the zero polynomial has infinitely many roots")
        if self.degree == 0:
            return 0
        return int(self._k.count_roots(self._c, lo_q, hi_q))

    def bernstein(self, lo: Rational, hi: Rational) -> list[Fraction]:
        r"""Exact Bernstein coefficients :math:`\beta_0, \dots, \beta_n` on :math:`[lo, hi]`,
        :math:`n` the degree: :math:`p(lo + (hi - lo)s) = \sum_i \beta_i \binom{n}{i} s^i
        (1-s)^{n-i}`; ``[0]`` for the zero polynomial.

        Raises
        ------
        ValueError
            If ``lo >= hi``.
        """
        lo_q, hi_q = interval(lo, hi)
        if self.is_zero():
            return [Fraction(0)]
        return [Fraction(b) for b in self._k.bernstein(self._c, lo_q, hi_q)]

    def bernstein_signs(self, lo: Rational, hi: Rational) -> list[int]:
        """Signs (-1, 0 or 1) of :meth:`bernstein` ``(lo, hi)``, computed without forming the
        coefficients where that is cheaper (the pure-Python kernel's integer multiples).

        Raises
        ------
        ValueError
            If ``lo >= hi``.
        """
        lo_q, hi_q = interval(lo, hi)
        if self.is_zero():
            return [0]
        return [int(s) for s in self._k.bernstein_signs(self._c, lo_q, hi_q)]


def dot(u: Sequence[QPoly], v: Sequence[QPoly]) -> QPoly:
    r""":math:`\sum_i u_i v_i` of two equally long vectors of polynomials (kernel of ``u[0]``).

    Raises
    ------
    ValueError
        If the lengths differ or the vectors are empty.
    """
    if not u or len(u) != len(v):
        raise ValueError(f"need two nonempty vectors of equal length, got {len(u)} and {len(v)}")
    total = u[0] * v[0]
    for a, b in zip(u[1:], v[1:], strict=True):
        total = total + a * b
    return total


def to_float(x: Fraction) -> float:
    """``float(x)``, with ``+-inf`` for a rational beyond the float range (never raises)."""
    try:
        return float(x)
    except OverflowError:
        return math.inf if x > 0 else -math.inf


def interval(lo: object, hi: object) -> tuple[Fraction, Fraction]:
    """The exact ends of the interval ``[lo, hi]`` (any finite real scalars, numpy ones
    included: :func:`as_fraction`).

    Raises
    ------
    ValueError
        If an end is not finite or ``lo >= hi``.
    """
    lo_q = as_fraction(lo, "lo")
    hi_q = as_fraction(hi, "hi")
    if not lo_q < hi_q:
        raise ValueError(f"need lo < hi, got lo={lo!r}, hi={hi!r}")
    return lo_q, hi_q
