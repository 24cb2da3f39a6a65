"""Fig. 3: max and RMS of e_Π (3a) or e_ẋ (3b) against n_θ̂, PCA solid, DNN dashed, others dotted.

Colour is the normalization; line style and marker the method. Each method's points are shifted a little
along n_θ̂ (at most ±0.25), so curves with the same values (the DNN's often lie on PCA's) stay side by side
instead of one hiding the other, and the legend names such curves ("dnn (= pca)"). The legend sits
below the panels, out of the data.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from lpvkit.plots.style import method_linestyle, method_marker, new_figure, norm_color, styled

MAX_SHIFT = 0.25  # the largest shift of a method's points along n_θ̂
LEGEND_COLUMNS = 3
BASE_HEIGHT_IN = 3.2
ROW_HEIGHT_IN = 0.12  # what a legend row beyond the first three adds to the figure's height
LABELS = {"pi": (r"$\max_i e_{\Pi,i}$", r"$\mathrm{RMS}_i\, e_{\Pi,i}$"),
          "xdot": (r"$\max_i e_{\dot x,i}$", r"$\mathrm{RMS}_i\, e_{\dot x,i}$")}


def load_metrics(paths: Iterable[Path | str]) -> list[dict[str, Any]]:
    """The metrics.json records that exist (a partial sweep plots what is there)."""
    return [json.loads(Path(p).read_text()) for p in paths if Path(p).is_file()]


def _curves(records: list[dict[str, Any]], key: str) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """(method, normalization) -> (n sorted, value) of one scalar measure."""
    groups: dict[tuple[str, str], list[tuple[int, float]]] = {}
    for r in records:
        value = r.get(key)
        groups.setdefault((r["method"], r["normalization"]), []).append((int(r["n"]), np.nan if value is None else float(value)))
    return {k: tuple(np.array(c) for c in zip(*sorted(v))) for k, v in groups.items()}


def shifts(methods: list[str]) -> dict[str, float]:
    """Each method's shift along n_θ̂: evenly spread over ±MAX_SHIFT (0 for a single method)."""
    if len(methods) < 2:
        return dict.fromkeys(methods, 0.0)
    step = min(2 * MAX_SHIFT / (len(methods) - 1), 0.15)
    return {m: (k - (len(methods) - 1) / 2) * step for k, m in enumerate(methods)}


def coinciding(records: list[dict[str, Any]], measure: str, rtol: float = 1e-6) -> dict[str, str]:
    """method -> an earlier method (pca first, then by name) whose curves have the same values, for every
    normalization and both statistics, on the n_θ̂ both have (e.g. {"dnn": "pca"} when the DNN reproduces PCA)."""
    curves = {stat: _curves(records, f"{stat}_e_{measure}") for stat in ("max", "rms")}
    methods = sorted({r["method"] for r in records}, key=lambda m: (m != "pca", m))
    norms = sorted({r["normalization"] for r in records})
    same: dict[str, str] = {}

    def equal(a: str, b: str) -> bool:
        compared = False
        for stat in curves:
            for norm in norms:
                if (a, norm) not in curves[stat] or (b, norm) not in curves[stat]:
                    continue
                (na, va), (nb, vb) = curves[stat][(a, norm)], curves[stat][(b, norm)]
                common, ia, ib = np.intersect1d(na, nb, return_indices=True)
                if common.size == 0 or not np.allclose(va[ia], vb[ib], rtol=rtol, atol=0.0, equal_nan=True):
                    return False
                compared = True
        return compared

    for k, method in enumerate(methods):
        match = next((other for other in methods[:k] if other not in same and equal(method, other)), None)
        if match:
            same[method] = match
    return same


@styled
def error_figure(records: list[dict[str, Any]], measure: str) -> Figure:
    """Two panels (max, RMS) of e_Π ("pi") or e_ẋ ("xdot") against n_θ̂ for every method × normalization."""
    if measure not in LABELS:
        raise ValueError(f"measure must be 'pi' or 'xdot', got {measure!r}")
    methods = sorted({r["method"] for r in records})
    norms = sorted({r["normalization"] for r in records})
    rows = -(-(len(methods) + len(norms)) // LEGEND_COLUMNS)
    fig = new_figure(BASE_HEIGHT_IN + ROW_HEIGHT_IN * max(rows - 3, 0))
    axes = fig.subplots(2, 1, sharex=True)
    shift = shifts(methods)
    for ax, stat, label in zip(axes, ("max", "rms"), LABELS[measure]):
        for (method, norm), (n, value) in sorted(_curves(records, f"{stat}_e_{measure}").items()):
            ax.semilogy(n + shift[method], value, linestyle=method_linestyle(method), marker=method_marker(method, methods),
                        color=norm_color(norm), markerfacecolor="none" if method_linestyle(method) == "--" else None)
        ax.set_ylabel(f"{label} [-]")
    if not records:
        axes[0].text(0.5, 0.5, "no evaluated cells", transform=axes[0].transAxes, ha="center", va="center")
    sizes = sorted({int(r["n_samples"]) for r in records})
    axes[-1].set_xlabel(r"scheduling dimension $n_{\hat\theta}$ [-]")
    axes[-1].xaxis.get_major_locator().set_params(integer=True)
    axes[0].set_title("validation data, N = " + ", ".join(f"{n:,}" for n in sizes) if sizes else "")
    if records:
        # One entry per method (its line style and marker, in black) and one per normalization (its colour).
        same = coinciding(records, measure)
        handles = [Line2D([], [], color="black", linestyle=method_linestyle(m), marker=method_marker(m, methods),
                          markerfacecolor="none" if method_linestyle(m) == "--" else None,
                          label=f"{m} (= {same[m]})" if m in same else m) for m in methods]
        handles += [Line2D([], [], color=norm_color(norm), linewidth=2.0, label=norm) for norm in norms]
        fig.legend(handles=handles, loc="outside lower center", ncols=LEGEND_COLUMNS, handlelength=2.2, columnspacing=1.0)
    return fig
