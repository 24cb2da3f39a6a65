"""Input checks shared by every evaluator: shapes, finiteness and input bounds, with messages that say what to fix."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Protocol

import numpy as np


class Signals(Protocol):
    """What the checks read of a system (`lpvkit.systems.System` has it all): its signals' sizes, names, input bounds."""

    n_x: int
    n_u: int
    n_w: int
    state_names: Sequence[str]
    input_names: Sequence[str]
    disturbance_names: Sequence[str]
    input_bounds: Sequence[tuple[float, float]] | None


class InputBoundsWarning(UserWarning):
    """An input lies outside the system's declared bounds: the model is evaluated, but extrapolated.

    Turn it into an error with ``warnings.simplefilter("error", InputBoundsWarning)``.
    """


def _as_2d(name: str, array, width: int) -> tuple[np.ndarray, bool]:
    a = np.asarray(array, dtype=np.float64)
    single = a.ndim == 1
    if single:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}) or ({width},), got {np.shape(array)}")
    return np.ascontiguousarray(a), single


def as_batch(system: Signals, x, u, w=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Check and convert (x, u, w) to float64 C-contiguous arrays of equal row count.

    Returns the three arrays and whether the caller passed single points (1-D), so results can be
    returned in the same form. Raises ValueError for wrong shapes, row counts or non-finite values;
    warns (InputBoundsWarning) for inputs outside the system's declared bounds.
    """
    xb, single_x = _as_2d("x", x, system.n_x)
    ub, single_u = _as_2d("u", u, system.n_u)
    if w is None:
        wb = np.zeros((xb.shape[0], system.n_w))
        single_w = single_x
    else:
        wb, single_w = _as_2d("w", w, system.n_w)
    if not (xb.shape[0] == ub.shape[0] == wb.shape[0]):
        raise ValueError(f"x, u and w must have the same number of rows, got {xb.shape[0]}, {ub.shape[0]}, {wb.shape[0]}")
    for name, a, names in (("x", xb, system.state_names), ("u", ub, system.input_names), ("w", wb, system.disturbance_names)):
        bad = ~np.isfinite(a)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise ValueError(f"{name} contains {bad.sum()} non-finite value(s); first at row {row}, column {col} ({names[col]})")
    if system.input_bounds is not None and ub.size:
        lo = np.array([b[0] for b in system.input_bounds])
        hi = np.array([b[1] for b in system.input_bounds])
        outside = (ub < lo) | (ub > hi)
        if outside.any():
            row, col = np.argwhere(outside)[0]
            warnings.warn(
                f"{outside.sum()} input value(s) outside the bounds {list(system.input_bounds)} of "
                f"{system.input_names}; first {system.input_names[col]} = {ub[row, col]:g} at row {row}. "
                "The model is evaluated as an extrapolation.",
                InputBoundsWarning,
                stacklevel=3,
            )
    return xb, ub, wb, single_x and single_u and single_w
