"""The closed-loop landings of a cell: ground tracks calm and in wind, the LPV model's beside the nonlinear, altitude."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from lpvkit.plots.style import N_COLORS, new_figure, styled


@styled
def landings_figure(tracks: Mapping[str, np.ndarray], radius: float, target: Sequence[float], title: str = "") -> Figure:
    """Four panels of a cell's landings (`lpvkit.control.landings`).

    Parameters
    ----------
    tracks : mapping of str to ndarray
        "<condition>.<descent>.<controller>" (condition calm, wind or lpv: the reduced model flown) to rows of
        (t [s], r_x, r_y, r_z [m]).
    radius : float
        Touchdown radius R [m]: h = |r| − R.
    target : sequence of float
        The landing target (x, y) [m].
    title : str
        The figure's title (the cell).

    Returns
    -------
    Figure
    """
    fig = new_figure(4.2)
    (calm, wind), (model, altitude) = fig.subplots(2, 2)
    parsed = [(key.split(".", 2), value) for key, value in tracks.items()]
    controllers = sorted({name for (_, _, name), _ in parsed})
    colors = {name: N_COLORS[k % len(N_COLORS)] for k, name in enumerate(controllers)}
    panels = {"calm": calm, "wind": wind, "lpv": model}
    for (condition, descent, name), rows in parsed:
        style = {"color": colors[name], "linewidth": 0.7, "linestyle": "--" if condition == "lpv" else "-"}
        panels[condition].plot(rows[:, 1] / 1e3, rows[:, 2] / 1e3, **style)
        panels[condition].plot(rows[-1, 1] / 1e3, rows[-1, 2] / 1e3, marker="o", markersize=2, color=colors[name])
        if condition == "lpv":  # beside the nonlinear flight of the same controller and start
            twin = tracks.get(f"calm.{descent}.{name}")
            if twin is not None:
                model.plot(twin[:, 1] / 1e3, twin[:, 2] / 1e3, color=colors[name], linewidth=0.7)
        if condition == "calm":
            altitude.plot(rows[:, 0], np.linalg.norm(rows[:, 1:4], axis=1) - radius, **style)
    for ax, label in ((calm, "calm: nonlinear GPRV"), (wind, "§6 wind: nonlinear GPRV"), (model, "calm: nonlinear (—) vs LPV (--)")):
        ax.plot(target[0] / 1e3, target[1] / 1e3, marker="x", color="black", markersize=5)
        ax.set(xlabel=r"$r_x$ [km]", ylabel=r"$r_y$ [km]", title=label)
        ax.set_aspect("equal", adjustable="datalim")
        if not ax.lines[1:]:
            ax.text(0.5, 0.5, "no flights", transform=ax.transAxes, ha="center", va="center")
    altitude.set(xlabel="t [s]", ylabel="altitude h [m]", title="calm: altitude")
    handles = [Line2D([], [], color=colors[name], linewidth=1.0, label=name) for name in controllers]
    fig.legend(handles=handles, loc="outside upper center", ncols=min(len(handles), 4), title=title or None, title_fontsize=7)
    return fig
