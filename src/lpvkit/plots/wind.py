"""The wind study's figure against n_θ̂, per formulation: e_ẋ in wind, the open-loop touchdown distance in wind and,
where the study flew them, how far the closed-loop landings in wind part from the nonlinear GPRV's."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from lpvkit.evaluation.wind_formulations import EXACT
from lpvkit.plots.style import N_COLORS, method_marker, new_figure, styled


@styled
def wind_figure(rows: Sequence[Mapping[str, Any]], exact: str = EXACT) -> Figure:
    """RMS e_ẋ per sample on the windy validation Π, the largest touchdown distance in wind and the closed-loop deviation.

    Parameters
    ----------
    rows : sequence of mapping
        The study's rows (`lpvkit.evaluation.wind_study.formulation_rows`): formulation, method, normalization,
        n, rms_e_xdot_per_sample_windy and, for the flown ones, touchdown_distance_max_m [m] (None: not every
        flight landed; drawn hollow at the top) and, where the closed loop was flown,
        closed_loop_wind_deviation_max_m [m] (a third panel, drawn where every closed-loop flight landed; hollow
        at the top where one did not).
    exact : str
        The formulation of the unreduced bound, drawn as a horizontal line.

    Returns
    -------
    Figure
    """
    closed = any("closed_loop_wind_flights" in r for r in rows)
    fig = new_figure(5.6 if closed else 4.0)
    panels = fig.subplots(3 if closed else 2, 1, sharex=True)
    error, touchdown = panels[:2]
    formulations = sorted({r["formulation"] for r in rows if r["formulation"] != exact})
    methods = sorted({r["method"] for r in rows if r["formulation"] != exact})
    colors = {f: N_COLORS[k % len(N_COLORS)] for k, f in enumerate(formulations)}
    offsets = {f: 0.12 * (k - (len(formulations) - 1) / 2) for k, f in enumerate(formulations)}  # lost markers side by side
    top = max([r["touchdown_distance_max_m"] for r in rows if r.get("touchdown_distance_max_m")] or [1.0]) * 3
    gaps = [r["closed_loop_wind_deviation_max_m"] for r in rows if r.get("closed_loop_wind_deviation_max_m")]
    closed_top = max(gaps or [1.0]) * 3
    for formulation in formulations:
        for method in methods:
            for normalization in sorted({r["normalization"] for r in rows if r["formulation"] == formulation}):
                cell = sorted((r for r in rows if (r["formulation"], r["method"], r["normalization"]) == (formulation, method, normalization)),
                              key=lambda r: r["n"])
                if not cell:
                    continue
                style = {"color": colors[formulation], "marker": method_marker(method, methods), "linestyle": "-"}
                error.plot([r["n"] for r in cell], [r["rms_e_xdot_per_sample_windy"] for r in cell], **style)
                flown = [r for r in cell if "touchdown_distance_max_m" in r]
                touchdown.plot([r["n"] for r in flown], [r["touchdown_distance_max_m"] or np.nan for r in flown], **style)
                lost = [r["n"] + offsets[formulation] for r in flown if r["touchdown_distance_max_m"] is None]
                hollow = {"linestyle": "none", "marker": style["marker"], "color": colors[formulation], "markerfacecolor": "none"}
                touchdown.plot(lost, [top] * len(lost), **hollow)
                looped = [r for r in cell if "closed_loop_wind_flights" in r]
                if closed and looped:
                    # a stopped flight's gap is short: drawn hollow at the top, not as a value
                    landed = [r["closed_loop_wind_landed"] == r["closed_loop_wind_flights"] for r in looped]
                    panels[2].plot([r["n"] for r in looped], [r["closed_loop_wind_deviation_max_m"] if ok else np.nan
                                                              for r, ok in zip(looped, landed)], **style)
                    short = [r["n"] + offsets[formulation] for r, ok in zip(looped, landed) if not ok]
                    panels[2].plot(short, [closed_top] * len(short), **hollow)
    notes = ["hollow, at the top: a flight did not land"]
    for row in (r for r in rows if r["formulation"] == exact):
        error.axhline(row["rms_e_xdot_per_sample_windy"], color="k", linewidth=0.8, linestyle="--")
        if row.get("touchdown_distance_max_m") is not None:
            touchdown.axhline(row["touchdown_distance_max_m"], color="k", linewidth=0.8, linestyle="--")
        elif "flights" in row:
            notes.append(f"{exact}: {row['flights_landed']} of {row['flights']} landed")
        landed_all = row.get("closed_loop_wind_landed") == row.get("closed_loop_wind_flights")
        if closed and row.get("closed_loop_wind_deviation_max_m") is not None and landed_all:
            panels[2].axhline(row["closed_loop_wind_deviation_max_m"], color="k", linewidth=0.8, linestyle="--")
    error.set_yscale("log")
    touchdown.set_yscale("log")
    error.set_ylabel("RMS $e_{\\dot x}$ / sample, windy")
    touchdown.set_ylabel("worst touchdown\ndistance, open loop [m]")
    if closed:
        panels[2].set_yscale("log")
        panels[2].set_ylabel("closed loop in wind: largest\ngap to nonlinear track [m]")
    panels[-1].set_xlabel("$n_{\\hat\\theta}$")
    panels[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    handles = [error.plot([], [], color=colors[f], label=f)[0] for f in formulations]
    handles += [error.plot([], [], color="gray", marker=method_marker(m, methods), linestyle="none", label=m)[0] for m in methods]
    handles.append(error.plot([], [], color="k", linestyle="--", label=f"{exact} (not reduced)")[0])
    fig.legend(handles=handles, loc="outside upper center", ncol=3, fontsize=6)
    touchdown.text(0.01, 0.03, "; ".join(notes), transform=touchdown.transAxes, va="bottom", fontsize=6)
    return fig
