"""Block PCA: principal components confined to the Γ entries of the kinematic rows or of the dynamic rows.

A PCA component mixes every entry it loads on, so θ̂ of a plain PCA map moves the body dynamics (the v̇, ω̇
rows) whenever the heading moves the kinematics' entries (ṙ = R(η)v), where the exact model's dynamics do not
depend on the heading at all. Block PCA splits the entries by the state row they sit in, into the
configuration rows (states in m or rad: position and attitude, whose derivatives are kinematics) and the
velocity rows (m/s, rad/s: the dynamics), and takes each component from one block: the eigenvectors of each
block's weighted Gram matrix, zero on the other block. The blocks are orthogonal coordinate subspaces, so the
weighted reconstruction error of a set of such components is the sum of the blocks' own, and the n components
of largest eigenvalue over both blocks are the best block-confined subspace of dimension n
(`block_pca`, checked by brute force in tests/test_block_pca.py).

`allocation` then keeps at least `DYNAMIC_MINIMUM` components for the dynamics and one for the kinematics
where n allows: on 8 training descents of the GPRV the merged order gives the kinematics so many of n = 5 and 6
that two are left for the dynamics, and those cells have a spurious mode and stop within 5 s, while three left
for the dynamics fly every descent (docs/reduction.md, "Block PCA").
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

DYNAMIC_MINIMUM = 3
"""The fewest components the dynamic block keeps where n_θ̂ allows (n_θ̂ - 1 at most: the kinematics keep one)."""

KINEMATIC_UNITS = ("m", "rad")
"""The state units of the configuration rows (their derivatives are kinematics); every other row is dynamics."""


def entry_blocks(embedding: Any, system: Any) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Return the indices of the Γ entries in the kinematic rows and in the dynamic rows.

    Parameters
    ----------
    embedding : Embedding
        The embedding whose Γ is reduced (each entry's state row).
    system : System
        Its system (the states' units).

    Returns
    -------
    kinematic, dynamic : ndarray of int
        Entry indices, in Γ's column order; together every entry once.
    """
    kinematic_rows = {i for i, state in enumerate(system.states) if state.unit in KINEMATIC_UNITS}
    is_kinematic = np.array([entry.row in kinematic_rows for entry in embedding.entries], dtype=bool)
    return np.flatnonzero(is_kinematic), np.flatnonzero(~is_kinematic)


def block_spectra(G: ArrayLike, blocks: tuple[NDArray[np.intp], ...]) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Return each block's eigenvalues (descending) and eigenvectors of its Gram matrix Z_bᵀ Z_b.

    Parameters
    ----------
    G : array_like, shape (n_Π, n_Π)
        The Gram matrix ZᵀZ of the normalized (weighted, centred) Γ of the fit rows (`lpvkit.reduction.pca.gram`);
        block b's own is its sub-matrix G[b, b].
    blocks : tuple of ndarray of int
        Disjoint entry index sets.

    Returns
    -------
    list of (ndarray, ndarray)
        Per block: eigenvalues (n_b,) descending, eigenvectors (n_b, n_b) as columns, each with the sign
        that makes its largest-magnitude entry positive (`lpvkit.reduction.pca.fix_signs`, as PCA's).
    """
    from lpvkit.reduction.pca import fix_signs

    G = np.asarray(G, dtype=np.float64)
    out = []
    for block in blocks:
        values, vectors = np.linalg.eigh(G[np.ix_(block, block)])
        out.append((np.maximum(values[::-1], 0.0), fix_signs(vectors[:, ::-1])))
    return out


def merged_counts(spectra: list[tuple[NDArray[np.float64], NDArray[np.float64]]], n: int) -> tuple[int, ...]:
    """Return how many of the n largest eigenvalues over all blocks each block holds (the unconstrained optimum).

    Parameters
    ----------
    spectra : list of (ndarray, ndarray)
        `block_spectra`'s output.
    n : int
        Number of components.

    Returns
    -------
    tuple of int
        Components per block, summing to n.
    """
    owner = np.concatenate([np.full(values.size, b) for b, (values, _) in enumerate(spectra)])
    values = np.concatenate([values for values, _ in spectra])
    order = np.argsort(-values, kind="stable")[:n]
    return tuple(int(np.count_nonzero(owner[order] == b)) for b in range(len(spectra)))


def allocation(merged: tuple[int, int], n: int, sizes: tuple[int, int], dynamic_minimum: int = DYNAMIC_MINIMUM) -> tuple[int, int]:
    """Return (kinematic, dynamic) component counts: the merged order, the dynamics kept at ``dynamic_minimum``.

    The dynamic block keeps at least min(``dynamic_minimum``, n - 1) components and the kinematic block at least
    one (where n ≥ 2), each at most its own size.

    Parameters
    ----------
    merged : (int, int)
        The counts of the merged eigenvalue order (`merged_counts`).
    n : int
        Number of components, at most the number of entries.
    sizes : (int, int)
        The blocks' entry counts.
    dynamic_minimum : int
        The fewest dynamic components wanted.

    Returns
    -------
    (int, int)
        Components of the kinematic and of the dynamic block, summing to n.

    Raises
    ------
    ValueError
        If n is not in 1..sum(sizes).
    """
    if not 1 <= n <= sum(sizes):
        raise ValueError(f"n must be in 1..{sum(sizes)} (the number of entries), got {n}")
    low = min(dynamic_minimum, n - 1, sizes[1])
    dynamic = min(max(merged[1], low), sizes[1])
    kinematic = min(n - dynamic, sizes[0])
    return kinematic, n - kinematic


def block_pca(G: ArrayLike, blocks: tuple[NDArray[np.intp], NDArray[np.intp]], n: int,
              dynamic_minimum: int = DYNAMIC_MINIMUM) -> tuple[NDArray[np.float64], tuple[int, int]]:
    """Return the block-confined components U (n_Π, n) and how many each block holds (`allocation`).

    Each block contributes its leading eigenvectors of Z_bᵀ Z_b, zero on the other block; the columns are ordered
    by eigenvalue over both blocks (descending), so θ̂_1 carries the most weighted variance.

    Parameters
    ----------
    G : array_like, shape (n_Π, n_Π)
        The Gram matrix ZᵀZ of the normalized (weighted, centred) Γ of the fit rows (as `block_spectra`).
    blocks : (ndarray, ndarray)
        The kinematic and the dynamic entry indices (`entry_blocks`).
    n : int
        Number of components.
    dynamic_minimum : int
        As `allocation`.

    Returns
    -------
    U : ndarray, shape (n_Π, n)
        Orthonormal columns.
    counts : (int, int)
        Components of the kinematic and of the dynamic block.
    """
    spectra = block_spectra(G, blocks)
    counts = allocation(merged_counts(spectra, n), n, (blocks[0].size, blocks[1].size), dynamic_minimum)
    n_entries = sum(block.size for block in blocks)
    columns, values = [], []
    for (value, vectors), block, count in zip(spectra, blocks, counts):
        for k in range(count):
            column = np.zeros(n_entries)
            column[block] = vectors[:, k]
            columns.append(column)
            values.append(value[k])
    order = np.argsort(-np.asarray(values), kind="stable")
    return np.column_stack([columns[k] for k in order]), counts
