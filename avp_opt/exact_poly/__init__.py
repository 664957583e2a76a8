"""Exact univariate polynomials over the rationals: :class:`QPoly` (module notes in
:mod:`avp_opt.exact_poly.qpoly`), computed by python-flint when it is installed and by pure
Python (:class:`fractions.Fraction`) otherwise, with identical results."""

from __future__ import annotations

from .qpoly import (
    BACKENDS,
    QPoly,
    Rational,
    as_fraction,
    default_backend,
    dot,
    exact_backend,
    interval,
    to_float,
)

__all__ = [
    "BACKENDS",
    "QPoly",
    "Rational",
    "as_fraction",
    "default_backend",
    "dot",
    "exact_backend",
    "interval",
    "to_float",
]
