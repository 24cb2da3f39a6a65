"""Interval arithmetic over sympy expressions: guaranteed outer bounds of Θ over an operating box.

The enclosure is rigorous (up to floating-point rounding) but can be loose, since each occurrence of a
variable is treated independently. An infinite bound means a denominator (or tan) can reach zero (or
its pole) inside the box: the entry is genuinely unbounded there unless the singularity is removable
in a way the expression does not show.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import sympy as sp

if TYPE_CHECKING:
    from lpvkit.systems.base import Auxiliary


Interval = tuple[float, float]
INF = math.inf
_SINC_MIN = -0.21723362821122166  # global minimum of sin(x)/x


def _mul(a: Interval, b: Interval) -> Interval:
    if a == (0.0, 0.0) or b == (0.0, 0.0):
        return (0.0, 0.0)
    products = [x * y for x in a for y in b]
    products = [0.0 if p != p else p for p in products]  # 0 · ∞ = 0 in extended interval arithmetic
    return (min(products), max(products))


def _reciprocal(a: Interval) -> Interval:
    lo, hi = a  # 1/±inf is ±0 in Python floats; only a zero bound needs care
    if lo > 0 or hi < 0:
        return (1.0 / hi, 1.0 / lo)
    if lo == 0 and hi > 0:
        return (1.0 / hi, INF)
    if hi == 0 and lo < 0:
        return (-INF, 1.0 / lo)
    return (-INF, INF)


def _power(a: Interval, exponent: float) -> Interval:
    lo, hi = a
    if float(exponent).is_integer():
        n = int(exponent)
        if n == 0:
            return (1.0, 1.0)
        if n < 0:
            return _power(_reciprocal(a), -n)
        if n % 2:
            return (lo**n, hi**n)
        if lo >= 0:
            return (lo**n, hi**n)
        if hi <= 0:
            return (hi**n, lo**n)
        return (0.0, max(lo**n, hi**n))
    lo = max(lo, 0.0)  # real powers are only defined for a non-negative base
    hi = max(hi, 0.0)
    if exponent > 0:
        return (lo**exponent, hi**exponent)
    return (hi**exponent if hi > 0 else INF, lo**exponent if lo > 0 else INF)


def _cos(a: Interval) -> Interval:
    lo, hi = a
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 2 * math.pi:
        return (-1.0, 1.0)
    values = [math.cos(lo), math.cos(hi)]
    k_max = math.ceil(lo / math.pi)
    while k_max * math.pi <= hi:
        values.append(1.0 if k_max % 2 == 0 else -1.0)
        k_max += 1
    return (min(values), max(values))


def _tan(a: Interval) -> Interval:
    lo, hi = a
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return (-INF, INF)
    k = math.ceil((lo - math.pi / 2) / math.pi)
    if math.pi / 2 + k * math.pi <= hi:
        return (-INF, INF)
    return (math.tan(lo), math.tan(hi))


def _monotone(fn, a: Interval, domain: Interval = (-INF, INF)) -> Interval:
    lo, hi = max(a[0], domain[0]), min(a[1], domain[1])
    return (fn(lo), fn(hi))


def _atan(value: float) -> float:
    return math.copysign(math.pi / 2, value) if math.isinf(value) else math.atan(value)


class IntervalEvaluator:
    """Evaluate sympy expressions over a box of variable intervals, with memoized sub-expressions."""

    def __init__(self, bounds: Mapping[sp.Symbol, Interval], auxiliaries: Sequence[Auxiliary] = ()):
        self.bounds: dict[sp.Basic, Interval] = {s: (float(lo), float(hi)) for s, (lo, hi) in bounds.items()}
        for aux in auxiliaries:
            lo, hi = self(aux.expression)
            if aux.bounds is not None:
                lo, hi = max(lo, aux.bounds[0]), min(hi, aux.bounds[1])
            self.bounds[aux.symbol] = (lo, hi)

    def __call__(self, expr: sp.Basic) -> Interval:
        cached = self.bounds.get(expr)
        if cached is not None:
            return cached
        result = self._evaluate(expr)
        self.bounds[expr] = result
        return result

    def _evaluate(self, expr: sp.Basic) -> Interval:
        if expr.is_Number:
            value = float(expr)
            return (value, value)
        if isinstance(expr, sp.Symbol):
            raise KeyError(f"no interval given for symbol {expr}")
        args = expr.args
        if expr.is_Add:
            parts = [self(a) for a in args]
            return (sum(p[0] for p in parts), sum(p[1] for p in parts))
        if expr.is_Mul:
            result = (1.0, 1.0)
            for a in args:
                result = _mul(result, self(a))
            return result
        if expr.is_Pow:
            base, exponent = args
            if not exponent.is_Number:
                raise NotImplementedError(f"interval power with a variable exponent: {expr}")
            return _power(self(base), float(exponent))
        if isinstance(expr, sp.cos):
            return _cos(self(args[0]))
        if isinstance(expr, sp.sin):
            lo, hi = self(args[0])
            return _cos((lo - math.pi / 2, hi - math.pi / 2))
        if isinstance(expr, sp.tan):
            return _tan(self(args[0]))
        if isinstance(expr, sp.asin):
            return _monotone(math.asin, self(args[0]), (-1.0, 1.0))
        if isinstance(expr, sp.atan):
            return _monotone(_atan, self(args[0]))
        if isinstance(expr, sp.atan2):
            y, x = (self(a) for a in args)
            if x[0] > 0:
                return _monotone(_atan, _mul(y, _reciprocal(x)))
            return (-math.pi, math.pi)
        if isinstance(expr, sp.exp):
            return _monotone(math.exp, self(args[0]))
        if isinstance(expr, sp.Abs):
            lo, hi = self(args[0])
            if lo >= 0:
                return (lo, hi)
            if hi <= 0:
                return (-hi, -lo)
            return (0.0, max(-lo, hi))
        if isinstance(expr, sp.sinc):
            return (_SINC_MIN, 1.0)
        raise NotImplementedError(f"no interval rule for {type(expr).__name__}: {expr}")
