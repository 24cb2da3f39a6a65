"""Samples in rows, the one layout of every reduction routine; light (NumPy only), for code that loads models."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def as_samples(Pi: ArrayLike, name: str = "Pi") -> NDArray[np.float64]:
    """Return `Pi` as a 2-D float64 array (samples in rows) so every routine sees one layout.

    Parameters
    ----------
    Pi : array_like, shape (N, n)
        The data, one sample per row.
    name : str
        The name the error messages give the data.

    Returns
    -------
    ndarray of float64, shape (N, n)
        `Pi` itself when it is already a float64 array, else a converted copy.

    Raises
    ------
    TypeError
        If `Pi` is a scipy sparse matrix or array (Π tables are dense).
    ValueError
        If `Pi` is complex or not 2-D.
    """
    if type(Pi).__module__.startswith("scipy.sparse"):  # without importing SciPy
        raise TypeError(f"{name}: sparse input is not supported, pass a dense array")
    arr = np.asarray(Pi)
    if np.iscomplexobj(arr):
        raise ValueError(f"Complex data not supported ({name} has dtype {arr.dtype})")
    arr = arr.astype(np.float64, copy=False)
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must be 2-D with samples in rows and one column per entry, got shape {arr.shape}. "
            "Reshape your data: one sample per row."
        )
    return arr
