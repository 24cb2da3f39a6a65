"""A reduced model over a box as a polytope of vertex systems, and the weights that interpolate them.

In a box's normalized coordinates s ∈ [-1, 1]^n (the regions stage's `M0_box`, `M_box`), the affine model
[A(s) B(s)] = M'_0 + Σ_i s_i M'_i is exactly Σ_v λ_v(s) [A_v B_v] over the 2^n vertex systems
M'_0 + Σ_i σ_vi M'_i, σ_v ∈ {−1, 1}^n, with the multilinear weights λ_v(s) = Π_i (1 + σ_vi s_i) / 2:
nonnegative on the box, summing to one, and Σ_v λ_v σ_v = s. The vertex order is that of
`lpvkit.regions.scheduling.vertex_systems` (and of regions.npz's ``vertex_signs``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.regions.scheduling import vertex_systems


def box_vertex_systems(M0_box: ArrayLike, M_box: ArrayLike, n_x: int) -> tuple[NDArray, NDArray, NDArray]:
    """The 2^n vertex systems (A_v, B_v) of a model in a box's coordinates, and their sign patterns.

    Parameters
    ----------
    M0_box : array_like, shape (n_x, n_x + n_u)
        M'_0 = [A'_0 B'_0], the model at the box's centre.
    M_box : array_like, shape (n, n_x, n_x + n_u)
        M'_1 .. M'_n, the parts scheduled by s_1 .. s_n.
    n_x : int
        Number of states (the first n_x columns are A).

    Returns
    -------
    A_vertices : ndarray, shape (2^n, n_x, n_x)
    B_vertices : ndarray, shape (2^n, n_x, n_u)
    signs : ndarray, shape (2^n, n)
        σ_v of each vertex, in the order of `lpvkit.regions.scheduling.vertex_systems`.
    """
    M_vertices, signs = vertex_systems(np.asarray(M0_box, dtype=float), np.asarray(M_box, dtype=float))
    return M_vertices[:, :, :n_x], M_vertices[:, :, n_x:], signs


def multilinear_weights(s: ArrayLike, signs: ArrayLike) -> NDArray:
    """The weights λ_v(s) = Π_i (1 + σ_vi s_i) / 2 of each vertex at points s of the box.

    Parameters
    ----------
    s : array_like, shape (N, n) or (n,)
        Points in the box's normalized coordinates, [-1, 1]^n; a point outside is clipped onto the box
        (its weights would be negative), so a gain interpolated there is the gain at the nearest face.
    signs : array_like, shape (2^n, n)
        The vertices' sign patterns (`box_vertex_systems`).

    Returns
    -------
    ndarray, shape (N, 2^n) or (2^n,)
        Nonnegative weights summing to one, with Σ_v λ_v σ_v = s (for s inside the box).
    """
    single = np.ndim(s) == 1
    points = np.clip(np.atleast_2d(np.asarray(s, dtype=float)), -1.0, 1.0)
    signs = np.asarray(signs, dtype=float)
    if points.shape[1] != signs.shape[1]:
        raise ValueError(f"points have {points.shape[1]} coordinates, the vertices {signs.shape[1]}")
    weights = np.prod((1.0 + points[:, None, :] * signs[None, :, :]) / 2.0, axis=2)
    return weights[0] if single else weights


def subsystem(A: ArrayLike, B: ArrayLike, states: Sequence[int], inputs: Sequence[int] | None = None) -> tuple[NDArray, NDArray]:
    """The rows and columns of ``states`` (and the columns of ``inputs``) of stacked systems (A, B).

    Parameters
    ----------
    A : array_like, shape (..., n_x, n_x)
    B : array_like, shape (..., n_x, n_u)
    states : sequence of int
        The states kept, in the order given.
    inputs : sequence of int, optional
        The inputs kept; default every input.

    Returns
    -------
    tuple of ndarray
        A[..., states, states] and B[..., states, inputs]. The subsystem is closed only if no kept row
        depends on a dropped state: `coupling` measures that.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    rows = np.asarray(states, dtype=np.intp)
    cols = np.arange(B.shape[-1]) if inputs is None else np.asarray(inputs, dtype=np.intp)
    return A[..., rows[:, None], rows], B[..., rows[:, None], cols]


def coupling(A: ArrayLike, states: Sequence[int]) -> float:
    """The largest |A[..., i, j]| from a dropped state j into a kept row i: zero when the subsystem is closed."""
    A = np.asarray(A, dtype=float)
    kept = np.asarray(states, dtype=np.intp)
    dropped = np.setdiff1d(np.arange(A.shape[-1]), kept)
    if dropped.size == 0:
        return 0.0
    return float(np.max(np.abs(A[..., kept[:, None], dropped]), initial=0.0))
