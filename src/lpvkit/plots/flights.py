"""Fig. 4: open-loop flights of the reduced models (n_θ̂ ∈ {3, 5, 10}) beside the nonlinear model.

A descent system (`flights_figure`): ground track, altitude, heading ψ, roll φ, forward speed u, and the
position error against the nonlinear flight (log axis). Any other system (`states_figure`, e.g. the
arm): every state against time, and the position error. A flight stopped on a diverging state ends in
a cross.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from lpvkit.plots.style import N_COLORS, new_figure, styled
from lpvkit.systems.base import System

REFERENCE_HZ = 10.0

LEGEND_TWO_COLUMNS_CHARS = 24  # longest legend label that still fits two columns at column width


@dataclass(frozen=True)
class Track:
    """A flight to draw: label, t (rows,) [s], x (rows, n_x), and (t, position error) where compared."""

    label: str
    t: np.ndarray
    x: np.ndarray
    status: str
    error_t: np.ndarray | None = None
    error: np.ndarray | None = None


def load_reference_track(path: Path | str, record_hz: float = REFERENCE_HZ) -> tuple[Track, float]:
    """The nonlinear reference flight decimated to about ``record_hz`` for drawing, and the radius R [m] of h = |r| − R."""
    with np.load(path, allow_pickle=False) as data:
        t, x, dt = data["t"], data["x"], float(data["dt"])
        status, radius = str(data["status"]), float(data["radius"])
    every = max(1, int(round(1.0 / (record_hz * dt))))
    rows = np.unique(np.append(np.arange(0, t.size, every), t.size - 1))
    return Track("nonlinear", t[rows], x[rows], status), radius


def load_flight_track(path: Path | str, label: str) -> Track:
    """A reduced-model flight from its flight.npz."""
    with np.load(path, allow_pickle=False) as data:
        return Track(label, data["t"], data["x"], str(data["status"]), data["error_t"], data["position_error"])


@styled
def flights_figure(reference: Track, flights: Sequence[Track], radius: float, title: str = "") -> Figure:
    """The six-panel flight comparison; ``radius`` [m] turns |r| into altitude."""
    fig = new_figure(4.4)
    axes = fig.subplots(3, 2)
    (track, alt), (heading, roll), (speed, error) = axes
    handles = []
    for k, flight in enumerate([reference, *flights]):
        style = _style(k)
        color = style["color"]
        t, x = flight.t, flight.x
        h = np.linalg.norm(x[:, :3], axis=1) - radius
        track.plot(x[:, 0] / 1e3, x[:, 1] / 1e3, **style)
        alt.plot(t, h, **style)
        heading.plot(t, np.degrees(np.unwrap(x[:, 5])), **style)
        roll.plot(t, np.degrees(x[:, 3]), **style)
        speed.plot(t, x[:, 6], **style)
        if flight.error is not None and flight.error.size:
            error.semilogy(flight.error_t, np.where(flight.error > 0, flight.error, np.nan), **style)
        if flight.status not in ("landed", "time-up"):
            for ax, value in ((track, (x[-1, 0] / 1e3, x[-1, 1] / 1e3)), (alt, (t[-1], h[-1]))):
                ax.plot(*value, marker="x", color=color, markersize=4)
        stopped = "" if flight.status in ("landed", "time-up") else f" (stopped: {flight.status})"
        handles.append(Line2D([], [], **style, label=flight.label + stopped))
    track.set(xlabel=r"$r_x$ [km]", ylabel=r"$r_y$ [km]", title="ground track")
    track.set_aspect("equal", adjustable="datalim")
    alt.set(xlabel="t [s]", ylabel="altitude h [m]")
    heading.set(xlabel="t [s]", ylabel=r"heading $\psi$ [deg]")
    roll.set(xlabel="t [s]", ylabel=r"roll $\phi$ [deg]")
    speed.set(xlabel="t [s]", ylabel=r"forward speed $u$ [m/s]")
    error.set(xlabel="t [s]", ylabel="position error [m]")
    if not flights:
        error.text(0.5, 0.5, "no reduced-model flights", transform=error.transAxes, ha="center", va="center")
    _legend(fig, handles, title)
    return fig


def _style(k: int) -> dict:
    """Line style of the k-th track: the nonlinear reference (k = 0) solid black, reduced models dashed in colour."""
    return {"color": "black" if k == 0 else N_COLORS[(k - 1) % len(N_COLORS)], "linewidth": 1.2 if k == 0 else 0.9,
            "linestyle": "-" if k == 0 else "--"}


def _legend(fig: Figure, handles: Sequence[Line2D], title: str) -> None:
    """The legend above the panels, in two columns where its labels fit."""
    wide = max(len(h.get_label()) for h in handles) > LEGEND_TWO_COLUMNS_CHARS  # two such columns overflow the width
    fig.legend(handles=handles, loc="outside upper center", ncols=1 if wide else 2, title=title or None, title_fontsize=7)


@styled
def states_figure(reference: Track, flights: Sequence[Track], system: System, title: str = "") -> Figure:
    """Every state of a system without touchdown against time, and the position error (log axis), two panels a row."""
    panels = system.n_x + 1
    rows = (panels + 1) // 2
    fig = new_figure(1.3 * rows + 0.6)
    axes = fig.subplots(rows, 2, sharex=True).ravel()
    handles = []
    for k, flight in enumerate([reference, *flights]):
        style = _style(k)
        for j, ax in enumerate(axes[: system.n_x]):
            ax.plot(flight.t, flight.x[:, j], **style)
            if flight.status not in ("landed", "time-up"):
                ax.plot(flight.t[-1], flight.x[-1, j], marker="x", color=style["color"], markersize=4)
        if flight.error is not None and flight.error.size:
            axes[system.n_x].semilogy(flight.error_t, np.where(flight.error > 0, flight.error, np.nan), **style)
        stopped = "" if flight.status in ("landed", "time-up") else f" (stopped: {flight.status})"
        handles.append(Line2D([], [], **style, label=flight.label + stopped))
    for ax, state in zip(axes, system.states):
        ax.set(ylabel=f"{state.name} [{state.unit}]")
    unit = system.states[system.state_names.index(system.flight.position[0])].unit if system.flight.position else ""
    axes[system.n_x].set(ylabel=f"position error [{unit}]")
    if not flights:
        axes[system.n_x].text(0.5, 0.5, "no reduced-model flights", transform=axes[system.n_x].transAxes, ha="center", va="center")
    for ax in axes[panels:]:
        ax.set_axis_off()
    for ax in axes[max(0, panels - 2): panels]:
        ax.set(xlabel="t [s]")
        ax.xaxis.set_tick_params(labelbottom=True)
    _legend(fig, handles, title)
    return fig
