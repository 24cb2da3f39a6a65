"""Can the reduced models fly? Shortest flight, worst touchdown error and spurious eigenvalue against n_θ̂.

One column per normalization, one curve per method (a colour and marker each, the paper's rows solid):

* the shortest open-loop flight over the validation descents [s] (flight.json ``survival_min_s``), beside
  the nonlinear model's (the dashed line: the reference descents' shortest duration);
* the largest touchdown distance [m] where every descent landed (``touchdown_distance_max_m``); for a
  system without touchdown (the arm) the largest position error over its flights instead
  (``position_error_max_all_<unit>``, in the unit of its position states);
* the spurious instability, max over the validation rows of λ_max(∂f̂/∂x) − λ_max(∂f/∂x) [1/s]
  (metrics.json ``dynamics.descents.eig_excess_max``), with the 0.01 /s line of "no spurious mode".
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from lpvkit.cells import CellKey
from lpvkit.evaluation.dynamics_metrics import EXCESS_TOL
from lpvkit.plots.style import MARKERS, new_figure, styled

PAPER_METHODS = ("pca", "dnn")


def load_cells(folders: Iterable[Path | str]) -> list[dict[str, Any]]:
    """Per cell folder that has a metrics.json: method, normalization, n, its metrics and (where flown) its flight record."""
    cells = []
    for folder in map(Path, folders):
        if not (folder / "metrics.json").is_file():
            continue
        key = CellKey.from_folder(folder)
        flight = folder / "flight.json"
        cells.append({"method": key.method, "normalization": key.normalization, "n": key.n,
                      "metrics": json.loads((folder / "metrics.json").read_text()),
                      "flight": json.loads(flight.read_text()) if flight.is_file() else None})
    return cells


def _series(cells: list[dict[str, Any]], method: str, norm: str, value) -> tuple[np.ndarray, np.ndarray]:
    """(n, value) of one method × normalization, sorted by n, cells without a value left out."""
    points = sorted((c["n"], value(c)) for c in cells if c["method"] == method and c["normalization"] == norm)
    points = [(n, v) for n, v in points if v is not None and np.isfinite(v)]
    return (np.array([p[0] for p in points]), np.array([p[1] for p in points])) if points else (np.zeros(0), np.zeros(0))


def _flight(key: str):
    return lambda c: None if c["flight"] is None else c["flight"].get(key)


def _excess(c: dict[str, Any]) -> float | None:
    return c["metrics"].get("dynamics", {}).get("descents", {}).get("eig_excess_max")


def _error_row(cells: list[dict[str, Any]]) -> tuple:
    """The second row: the worst touchdown distance of a descent system, else the worst position error in its unit."""
    flights = [c["flight"] for c in cells if c["flight"]]
    if not flights or any("touchdown_distance_max_m" in f for f in flights):
        return "touchdown", "worst touchdown\ndistance [m]", _flight("touchdown_distance_max_m")
    key = next((k for f in flights for k in f if k.startswith("position_error_max_all_")), "position_error_max_all_m")
    return "position", f"worst position\nerror [{key.rsplit('_', 1)[1]}]", _flight(key)


@styled
def fitness_figure(cells: list[dict[str, Any]]) -> Figure:
    """Three rows (shortest flight, worst touchdown or position error, spurious eigenvalue) × one column per normalization."""
    norms = sorted({c["normalization"] for c in cells}) or ["minmax"]
    methods = sorted({c["method"] for c in cells}, key=lambda m: (m not in PAPER_METHODS, m))
    palette = matplotlib.colormaps["tab20"].colors
    colors = {m: palette[(2 * k) % 20 + (2 * k) // 20 % 2] for k, m in enumerate(methods)}  # the dark shades first
    fig = new_figure(5.2)
    axes = np.atleast_2d(fig.subplots(3, len(norms), sharex=True, sharey="row").reshape(3, len(norms)))
    rows = (("survival_min_s", "shortest flight [s]", _flight("survival_min_s")), _error_row(cells),
            ("excess", r"$\max\,\Delta\lambda_{\max}$ [1/s]", _excess))
    for col, norm in enumerate(norms):
        for row, (_, label, value) in enumerate(rows):
            ax = axes[row, col]
            for k, method in enumerate(methods):
                n, v = _series(cells, method, norm, value)
                if n.size:
                    ax.plot(n, v, color=colors[method], marker=MARKERS[k % len(MARKERS)],
                            linestyle="-" if method in PAPER_METHODS else ":", label=method)
            if col == 0:
                ax.set_ylabel(label)
        axes[0, col].set_title(norm)
        reference = [c["flight"]["reference_end_s"] for c in cells if c["flight"] and c["normalization"] == norm
                     and "reference_end_s" in c["flight"]]
        durations = [d.get("reference_end_s") for c in cells if c["flight"] for d in c["flight"].get("descents", [])]
        if durations or reference:
            axes[0, col].axhline(min(durations or reference), color="k", linestyle="--", linewidth=0.7)
        axes[2, col].axhline(EXCESS_TOL, color="k", linestyle="--", linewidth=0.7)
        axes[2, col].set_xlabel(r"$n_{\hat\theta}$ [-]")
        axes[2, col].xaxis.get_major_locator().set_params(integer=True)
    axes[0, 0].set_yscale("log")
    axes[1, 0].set_yscale("log")
    axes[2, 0].set_yscale("symlog", linthresh=1e-3)
    axes[2, 0].set_ylim(bottom=max(axes[2, 0].get_ylim()[0], -1e-3))  # a negative excess is no concern: keep it small
    if not cells:
        axes[0, 0].text(0.5, 0.5, "no evaluated cells", transform=axes[0, 0].transAxes, ha="center", va="center")
    else:
        handles, labels = axes[2, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=6)
    return fig
