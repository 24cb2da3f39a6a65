"""`Auxiliary`: an intermediate quantity of a system's symbolic model, in a module of its own.

`lpvkit.systems.base` (which declares systems with it) and `lpvkit.embedding.codegen` (which prints it
into the kernels) both need the type, and neither should import the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Auxiliary:
    """An intermediate quantity (airspeed, angle of attack, ...) defined once and reused by f and A.

    ``bounds`` are the quantity's known range (e.g. cos α ∈ [-1, 1]); interval bounds of the
    embedding intersect with it, which keeps the enclosure from blowing up on removable issues.

    Parameters
    ----------
    symbol : sympy.Symbol
        The symbol f and the factorization use for the quantity.
    expression : sympy.Expr
        Its definition in terms of (x, u, w) and earlier auxiliaries.
    bounds : tuple of (float, float), optional
        Its known range (lower, upper), in the quantity's unit; None if unknown.
    """

    symbol: sp.Symbol
    expression: sp.Expr
    bounds: tuple[float, float] | None = None
