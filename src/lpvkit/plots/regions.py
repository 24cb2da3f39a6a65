"""Fig. 5: the θ̂ points of an n_θ̂ = 3 model with their minimum enclosing ball and minimum-volume box.

One 3-D panel per method (PCA, DNN, ... whichever cells exist). Ball and box are read from the
cell's regions.json (built on θ̂ of the training and validation Π tables), else computed here.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from lpvkit.plots.style import COLUMN_WIDTH_IN, new_figure, styled
from lpvkit.regions.ball import minimum_enclosing_ball
from lpvkit.regions.box import Box
from lpvkit.regions.build import build_region

MAX_POINTS = 3000


@dataclass(frozen=True)
class RegionPanel:
    """One panel: its title, θ̂ points (N, 3), the ball (centre, radius) and the box."""

    title: str
    theta: np.ndarray
    center: np.ndarray
    radius: float
    box: Box


def panel_from_cell(title: str, theta: np.ndarray, regions_json: Path | str | None, box_method: str = "min-volume") -> RegionPanel:
    """A panel from θ̂ and the cell's regions.json (ball and box), computing them when the file is absent."""
    path = Path(regions_json) if regions_json else None
    if path is not None and path.is_file():
        regions = json.loads(path.read_text())
        if box_method not in regions["regions"]:
            raise ValueError(f"{path} has no box {box_method!r} (it has {sorted(regions['regions'])}): "
                             f"draw one of those with --box")
        spec = regions["regions"][box_method]
        box = Box(np.array(spec["center"]), np.array(spec["rotation"]), np.array(spec["lower"]), np.array(spec["upper"]), spec["kind"])
        return RegionPanel(title, theta, np.array(regions["ball"]["center"]), float(regions["ball"]["radius"]), box)
    center, radius = minimum_enclosing_ball(theta)
    return RegionPanel(title, theta, np.asarray(center), float(radius), build_region(theta, box_method))


def box_edges(box: Box) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 12 edges of a 3-D box as pairs of corners (corners that differ in one bit of Box.vertices)."""
    corners = box.vertices()
    return [(corners[a], corners[a | (1 << i)]) for a in range(8) for i in range(3) if not a & (1 << i)]


def _legible_ticks(ax) -> None:
    """At most three ticks per axis, the one where the θ̂_1 and θ̂_2 axes meet left out, labels clear of them.

    In the default view the θ̂_1 axis ends where the θ̂_2 axis starts, so their end labels would print on
    top of each other; three ticks leave room for the axis labels beside the tick labels.
    """
    for axis, prune in ((ax.xaxis, "upper"), (ax.yaxis, "lower"), (ax.zaxis, None)):
        axis.set_major_locator(MaxNLocator(nbins=3, prune=prune))
    ax.tick_params(pad=-3, labelsize=5)
    ax.set_xlabel(r"$\hat\theta_1$ [-]", labelpad=-4)
    ax.set_ylabel(r"$\hat\theta_2$ [-]", labelpad=-4)
    ax.set_zlabel(r"$\hat\theta_3$ [-]", labelpad=-7)


@styled
def regions_figure(panels: Sequence[RegionPanel], seed: int = 0) -> Figure:
    """Side-by-side 3-D panels: θ̂ in blue, the minimum enclosing ball in green, the box in red."""
    fig = new_figure(2.1 if len(panels) > 1 else 3.2, COLUMN_WIDTH_IN, layout=None)  # constrained layout cramps 3-D axes
    fig.subplots_adjust(left=0.0, right=0.9, bottom=0.12, top=0.86, wspace=0.15)
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1, projection="3d")
        n_points = panel.theta.shape[0]
        shown = panel.theta if n_points <= MAX_POINTS else panel.theta[rng.choice(n_points, MAX_POINTS, replace=False)]
        ax.scatter(*shown.T, s=0.5, color="tab:blue", alpha=0.5, depthshade=False, rasterized=True)
        ball = panel.center[:, None, None] + panel.radius * sphere
        ax.plot_wireframe(*ball, color="tab:green", linewidth=0.3, alpha=0.6)
        for a, b in box_edges(panel.box):
            ax.plot(*np.stack([a, b]).T, color="tab:red", linewidth=0.8)
        _legible_ticks(ax)
        ax.set_box_aspect(None, zoom=0.95)
        ax.set_aspect("equal")  # after the zoom: set_box_aspect(None) would reset the aspect to 4:4:3
        ax.set_title(panel.title, pad=2)
    if not panels:
        fig.text(0.5, 0.5, "no n = 3 cells", ha="center", va="center")
    return fig
