"""Oriented boxes as scheduling regions, with the coordinate maps a model author needs.

Convention: a box is ``{center + Q @ t : lower <= t <= upper}``. ``Q`` (n, n) has orthonormal
columns, the box axes written in θ̂ coordinates, so box coordinates are ``t = Q.T @ (θ̂ - center)``
and ``θ̂ = center + Q @ t``. The normalized coordinates ``s ∈ [-1, 1]^n`` are
``t = (lower + upper) / 2 + (upper - lower) / 2 * s``, giving ``θ̂ = Q_eff @ s + c_eff`` (see
:meth:`Box.affine_map`). Boxes built by :mod:`lpvkit.regions` put ``center`` at the box midpoint
(so ``lower = -upper``) and use a proper rotation (``det Q = +1``). ``Box.kind`` names the
construction: "hypercube", "min-volume", "mvee-axes", "pca-axes", or "rotated" for
:func:`aligned_box` with given axes; ``Box.info`` holds construction details (not compared).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.regions.point_clouds import as_point_cloud

MAX_VERTEX_DIM = 16
_ORTHONORMAL_TOL = 1e-8


@dataclass(frozen=True, eq=False)
class Box:
    """Oriented box ``{center + rotation @ t : lower <= t <= upper}`` enclosing a scheduling cloud.

    Parameters
    ----------
    center : ndarray, shape (n,)
        The box origin in θ̂ coordinates.
    rotation : ndarray, shape (n, n)
        The box axes as orthonormal columns.
    lower : ndarray, shape (n,)
        The lower bounds of t along each axis (θ̂ units).
    upper : ndarray, shape (n,)
        The upper bounds of t, ``upper >= lower``.
    kind : str
        How the box was built, e.g. "hypercube", "rotated", "min-volume".
    info : dict
        Free-form notes on the construction (not compared).

    Raises
    ------
    ValueError
        If the shapes disagree, a value is not finite, the rotation is not orthonormal or lower > upper.
    """

    center: NDArray[np.float64]
    rotation: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    kind: str = "rotated"
    info: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate shapes, orthonormality and bound order once, so every method can trust them."""
        center = np.array(self.center, dtype=np.float64).reshape(-1)
        n = center.size
        rotation = np.array(self.rotation, dtype=np.float64)
        lower = np.array(self.lower, dtype=np.float64).reshape(-1)
        upper = np.array(self.upper, dtype=np.float64).reshape(-1)
        if n < 1:
            raise ValueError("Box center must have at least one entry")
        if rotation.shape != (n, n) or lower.shape != (n,) or upper.shape != (n,):
            raise ValueError(
                f"Box shapes disagree: center {center.shape}, rotation {rotation.shape} (expected {(n, n)}),"
                f" lower {lower.shape}, upper {upper.shape} (expected {(n,)})"
            )
        for label, value in (("center", center), ("rotation", rotation), ("lower", lower), ("upper", upper)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"Box {label} contains NaN or inf")
        if not np.allclose(rotation.T @ rotation, np.eye(n), atol=_ORTHONORMAL_TOL, rtol=0.0):
            raise ValueError("Box rotation must have orthonormal columns (rotation.T @ rotation == I)")
        if np.any(lower > upper):
            raise ValueError("Box lower bounds must not exceed upper bounds")
        for label, value in (("center", center), ("rotation", rotation), ("lower", lower), ("upper", upper)):
            value.setflags(write=False)
            object.__setattr__(self, label, value)

    @property
    def dim(self) -> int:
        """Number of scheduling variables n."""
        return int(self.center.size)

    @property
    def widths(self) -> NDArray[np.float64]:
        """Edge lengths along the box axes (``upper - lower``)."""
        return self.upper - self.lower

    @property
    def volume(self) -> float:
        """Lebesgue volume of the box, the numerator of the conservatism measure."""
        return float(np.prod(self.widths))

    def to_box_coordinates(self, theta: ArrayLike, normalized: bool = False) -> NDArray[np.float64]:
        """Map θ̂ samples to box coordinates t (or to s ∈ [-1, 1]^n when `normalized`).

        Parameters
        ----------
        theta : array_like, shape (N, n) or (n,)
            θ̂ samples.
        normalized : bool
            Whether to return the normalized s instead of t.

        Returns
        -------
        ndarray, shape (N, n) or (n,)
            The box coordinates.
        """
        points, single = self._points(theta)
        t = (points - self.center) @ self.rotation
        if normalized:
            half = self._half_widths_for_normalizing()
            t = (t - (self.lower + self.upper) / 2.0) / half
        return t[0] if single else t

    def from_box_coordinates(self, theta_prime: ArrayLike, normalized: bool = False) -> NDArray[np.float64]:
        """Map box coordinates t (or normalized s when `normalized`) back to θ̂, inverting to_box_coordinates.

        Parameters
        ----------
        theta_prime : array_like, shape (N, n) or (n,)
            Box coordinates t, or s when `normalized`.
        normalized : bool
            Whether `theta_prime` holds the normalized s.

        Returns
        -------
        ndarray, shape (N, n) or (n,)
            The θ̂ coordinates.
        """
        points, single = self._points(theta_prime, name="theta_prime")
        if normalized:
            q_eff, c_eff = self.affine_map(normalized=True)
            theta = points @ q_eff.T + c_eff
        else:
            theta = points @ self.rotation.T + self.center
        return theta[0] if single else theta

    def contains(self, theta: ArrayLike, tol: float | None = None) -> NDArray[np.bool_] | bool:
        """Tell which θ̂ samples lie in the box, with slack `tol` in box units.

        Parameters
        ----------
        theta : array_like, shape (N, n) or (n,)
            θ̂ samples.
        tol : float, optional
            The slack in box units; None for 1e-9 × max(largest edge, 1).

        Returns
        -------
        ndarray of bool, shape (N,), or bool
            Whether each sample (or the single sample) lies in the box.
        """
        if tol is None:
            tol = 1e-9 * max(float(np.max(self.widths)), 1.0)
        t = self.to_box_coordinates(theta)
        inside = np.all((t >= self.lower - tol) & (t <= self.upper + tol), axis=-1)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def vertices(self) -> NDArray[np.float64]:
        """Return the 2^n box corners in θ̂ coordinates (row k has bit i of k choosing upper along axis i).

        Returns
        -------
        ndarray, shape (2^n, n)
            The corners.

        Raises
        ------
        ValueError
            If n > MAX_VERTEX_DIM (16).
        """
        n = self.dim
        if n > MAX_VERTEX_DIM:
            raise ValueError(
                f"a box in n={n} dimensions has 2^{n} vertices; vertices() refuses n > {MAX_VERTEX_DIM}"
                " (use affine_map() and work in normalized coordinates instead)"
            )
        bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
        t = np.where(bits.astype(bool), self.upper, self.lower)
        return t @ self.rotation.T + self.center

    def affine_map(self, normalized: bool = True) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return (Q_eff, c_eff) with θ̂ = Q_eff @ s + c_eff, s ∈ [-1, 1]^n (or s = t when not normalized).

        Parameters
        ----------
        normalized : bool
            Whether s is the normalized coordinate in [-1, 1]^n (else s = t).

        Returns
        -------
        tuple of ndarray
            Q_eff (n, n) and c_eff (n,).
        """
        if not normalized:
            return self.rotation.copy(), self.center.copy()
        half = self.widths / 2.0
        mid = (self.lower + self.upper) / 2.0
        return self.rotation * half, self.center + self.rotation @ mid

    def _half_widths_for_normalizing(self) -> NDArray[np.float64]:
        """Half edge lengths, refusing flat boxes because normalized coordinates would divide by zero."""
        half = self.widths / 2.0
        if np.any(half <= 0.0):
            raise ValueError(
                "the box has zero width along some axis, so normalized coordinates are undefined;"
                " use normalized=False or drop that scheduling direction"
            )
        return half

    def _points(self, values: ArrayLike, name: str = "theta") -> tuple[NDArray[np.float64], bool]:
        """Accept (N, n) or (n,) input for this box's n and report whether a single point was given."""
        arr = np.asarray(values, dtype=np.float64)
        single = arr.ndim == 1
        arr = arr.reshape(1, -1) if single else arr
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise ValueError(f"{name} must have shape (N, {self.dim}) or ({self.dim},); got {np.shape(values)}")
        return arr, single


def aligned_box(theta: ArrayLike, axes: ArrayLike, kind: str = "rotated", info: dict | None = None) -> Box:
    """Return the tightest box with the given orthonormal axes (columns) that contains every θ̂ sample.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud.
    axes : array_like, shape (n, n)
        Orthonormal box axes as columns (the last is flipped if needed to make a rotation).
    kind : str
        The `Box.kind` of the result.
    info : dict, optional
        The `Box.info` of the result.

    Returns
    -------
    Box
        The min/max box along `axes`.

    Raises
    ------
    ValueError
        If `axes` is not (n, n).
    """
    points = as_point_cloud(theta, require_full=False)
    rotation = np.array(axes, dtype=np.float64)
    n = points.shape[1]
    if rotation.shape != (n, n):
        raise ValueError(f"axes must have shape {(n, n)}; got {rotation.shape}")
    if np.linalg.det(rotation) < 0.0:
        rotation[:, -1] = -rotation[:, -1]
    origin = points.mean(axis=0)
    t = (points - origin) @ rotation
    t_min, t_max = t.min(axis=0), t.max(axis=0)
    half = (t_max - t_min) / 2.0
    center = origin + rotation @ ((t_min + t_max) / 2.0)
    return Box(center=center, rotation=rotation, lower=-half, upper=half, kind=kind, info=dict(info or {}))


def transform_affine(
    m0: ArrayLike, m: ArrayLike, box: Box, normalized: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rewrite M(θ̂) = M0 + Σ θ̂_i M_i as M0' + Σ s_i M'_i in the box's (normalized) coordinates s.

    Parameters
    ----------
    m0 : array_like
        M0, any shape.
    m : array_like, shape (n, *m0.shape)
        M_1 .. M_n.
    box : Box
        The box in n dimensions whose coordinates s replace θ̂.
    normalized : bool
        Whether s ∈ [-1, 1]^n (else s = t, the unscaled box coordinates).

    Returns
    -------
    tuple of ndarray
        M0' (shape of m0) and M' (shape of m).

    Raises
    ------
    ValueError
        If `m` does not have shape (n, *m0.shape).
    """
    m0_arr = np.asarray(m0, dtype=np.float64)
    m_arr = np.asarray(m, dtype=np.float64)
    n = box.dim
    if m_arr.ndim < 1 or m_arr.shape[0] != n or m_arr.shape[1:] != m0_arr.shape:
        raise ValueError(
            f"M must have shape (n, *M0.shape) = {(n, *m0_arr.shape)} for a box in n={n} dimensions;"
            f" got {m_arr.shape}"
        )
    q_eff, c_eff = box.affine_map(normalized=normalized)
    m0_new = m0_arr + np.tensordot(c_eff, m_arr, axes=(0, 0))
    m_new = np.tensordot(q_eff, m_arr, axes=(0, 0))
    return m0_new, m_new
