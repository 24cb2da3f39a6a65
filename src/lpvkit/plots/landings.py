"""The closed-loop landings of a cell: ground tracks calm and in wind, the LPV model's beside the nonlinear, altitude."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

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
    fig.legend(handles=handles, loc="outside upper center", ncols=min(len(handles), 2), title=title or None, title_fontsize=7)
    return fig


def load_landings(paths: Sequence[str]) -> list[dict]:
    """The landings.json records of the given files that exist (a partial sweep draws what is there).

    Parameters
    ----------
    paths : sequence of str
        landings.json files of controlled cells.

    Returns
    -------
    list of dict
        The records, each with its cell's method, normalization and n_θ̂ added.
    """
    import json
    from pathlib import Path

    from lpvkit.cells import CellKey

    records = []
    for path in (Path(p) for p in paths):
        if path.is_file():
            record = json.loads(path.read_text())
            key = CellKey.from_folder(path.parent)
            records.append({**record, "method": key.method, "normalization": key.normalization, "n": key.n})
    return records


BASELINES = {"lqr-scheduled": "--", "lqr-trim": ":"}  # exact-model references, drawn as horizontal lines


@styled
def landing_miss_figure(records: Sequence[dict]) -> Figure:
    """The largest landing miss over the validation starts against n_θ̂, per method and box, calm and in wind.

    Parameters
    ----------
    records : sequence of dict
        `load_landings` records.

    Returns
    -------
    Figure
        One panel per condition: a line per (method, box) of the LPV gains' largest miss [m] (a flight that did
        not land is drawn as × at the panel's top), the exact-model baselines as horizontal lines.
    """
    conditions = [c for c in ("calm", "wind") if any(c in r["conditions"] for r in records)] or ["calm"]
    fig = new_figure(2.0 + 0.4 * len(conditions))
    axes = fig.subplots(1, len(conditions), squeeze=False)[0]
    series = sorted({(r["method"], r["normalization"], box) for r in records for box in r["controllers"] if box not in BASELINES})
    methods = sorted({m for m, _, _ in series})
    boxes = sorted({b for _, _, b in series})
    for ax, condition in zip(axes, conditions):
        top = max([f[condition]["miss_max_m"] or 0.0 for r in records for f in r["controllers"].values() if condition in f] + [1.0])
        for method, norm, box in series:
            rows = sorted((r["n"], r["controllers"][box][condition]["miss_max_m"]) for r in records
                          if (r["method"], r["normalization"]) == (method, norm) and box in r["controllers"]
                          and condition in r["controllers"][box])
            n = np.array([k for k, _ in rows], dtype=float)
            miss = np.array([np.nan if m is None else m for _, m in rows])
            color = N_COLORS[methods.index(method) % len(N_COLORS)]
            style = ("-", "--", ":", "-.")[boxes.index(box) % 4]
            ax.plot(n, miss, color=color, linestyle=style, marker="o", markersize=3, linewidth=0.9)
            lost = np.isnan(miss)
            ax.plot(n[lost], np.full(lost.sum(), 1.05 * top), linestyle="none", marker="x", color=color, markersize=4)
        for name, style in BASELINES.items():
            values = [r["controllers"][name][condition]["miss_max_m"] for r in records if name in r["controllers"]]
            values = [v for v in values if v is not None]
            if values:
                ax.axhline(float(np.median(values)), color="black", linestyle=style, linewidth=0.8)
        ax.set(xlabel=r"$n_{\hat\theta}$", ylabel="largest landing miss [m]", title=condition)
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    handles = [Line2D([], [], color=N_COLORS[k % len(N_COLORS)], label=m) for k, m in enumerate(methods)]
    handles += [Line2D([], [], color="gray", linestyle=("-", "--", ":", "-.")[k % 4], label=b) for k, b in enumerate(boxes)]
    handles += [Line2D([], [], color="black", linestyle=s, linewidth=0.8, label=n) for n, s in BASELINES.items()]
    fig.legend(handles=handles, loc="outside upper center", ncols=3, fontsize=6)
    return fig
