"""One look for every figure: paper column width (3.5 in), 8 pt fonts, line styles per method, atomic saving.

PCA is drawn solid, DNN dashed and every other method (pca-ls, DNN protocol variants) dotted, with a
marker per method so several dotted ones stay apart; the normalization sets the colour.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from lpvkit.io import atomic_path  # noqa: E402
from lpvkit.plots import FORMATS  # noqa: E402

COLUMN_WIDTH_IN = 3.5
DPI = 300
PAPER_RC = {
    "font.size": 8, "axes.labelsize": 8, "axes.titlesize": 8, "legend.fontsize": 7, "xtick.labelsize": 7,
    "ytick.labelsize": 7, "lines.linewidth": 1.0, "lines.markersize": 3, "axes.grid": True, "grid.alpha": 0.3,
    "grid.linewidth": 0.5, "legend.frameon": False, "savefig.dpi": DPI, "figure.dpi": DPI, "pdf.fonttype": 42,
    "mathtext.fontset": "dejavuserif", "font.family": "DejaVu Serif",
}
NORM_COLORS = {"minmax": "tab:blue", "std": "tab:orange", "none": "tab:green"}
N_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
MARKERS = ("o", "s", "^", "v", "D", "x", "+", "P", "*", "<", ">", "h", "d", "X")


def method_linestyle(method: str) -> str:
    """Solid for PCA, dashed for DNN, dotted for anything else (paper Fig. 3 convention)."""
    return {"pca": "-", "dnn": "--"}.get(method, ":")


def method_marker(method: str, methods: Sequence[str]) -> str:
    """A marker per method, stable for a given list of methods."""
    return MARKERS[sorted(methods).index(method) % len(MARKERS)] if method in methods else "o"


def norm_color(normalization: str) -> str:
    """The colour of a normalization."""
    return NORM_COLORS.get(normalization, "tab:gray")


def styled(draw: Callable[..., Figure]) -> Callable[..., Figure]:
    """Run a figure-drawing function inside the paper style (fonts are fixed when the artists are made)."""

    @functools.wraps(draw)
    def wrapper(*args: Any, **kwargs: Any) -> Figure:
        with plt.rc_context(PAPER_RC):
            return draw(*args, **kwargs)

    return wrapper


def new_figure(height_in: float, width_in: float = COLUMN_WIDTH_IN, layout: str | None = "constrained") -> Figure:
    """A figure of the given size [in], by default with a constrained layout (the saved size stays exactly this)."""
    return plt.figure(figsize=(width_in, height_in), layout=layout)


def save_figure(fig: Figure, stem: Path | str, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write ``stem``.png / .pdf through temporary names renamed into place, then close the figure.

    The layout (constrained, where the figure has one) is solved for the first format and kept for the others:
    every format shows the same axes positions, and each further format saves a layout pass (~0.5 s a figure).
    """
    stem = Path(stem)
    paths = []
    with plt.rc_context(PAPER_RC):
        for fmt in formats:
            path = stem.with_name(f"{stem.name}.{fmt}")
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt, dpi=DPI)
            fig.set_layout_engine("none")  # the positions just solved stay
            paths.append(path)
    plt.close(fig)
    return paths
