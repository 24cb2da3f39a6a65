"""Excitation trajectories: seeded random-step inputs on a system without a guidance programme (e.g. the arm).

A trajectory starts from a state drawn uniformly in a fraction of the system's operating region (about
its centre), and holds each input at a level drawn uniformly within the input's bounds for a time drawn
uniformly in ``hold``; RK4 steps of ``dt`` with the input held over each step, for ``duration`` seconds.
Every draw comes from the trajectory's own generators (`lpvkit.simulation.seeds`), so a trajectory
depends only on (seed, split, id) and the settings. One trajectory is one shard, like a descent.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from lpvkit.data.shards import write_shard
from lpvkit.simulation.integrate import INTEGRATOR, rk4
from lpvkit.simulation.seeds import descent_generators
from lpvkit.systems.base import System


@dataclass(frozen=True)
class ExcitationSettings:
    """The settings of excitation trajectories (config ``simulation.excitation``).

    Parameters
    ----------
    duration : float
        Length of a trajectory [s], > 0.
    dt : float
        RK4 step [s], > 0.
    hold : tuple of (float, float)
        Range of the time [s] each input level is held, 0 < min ≤ max.
    amplitude : float
        Input levels are drawn within this fraction of each input's range about its centre, in (0, 1].
    initial_fraction : float
        The initial state is drawn within this fraction of the operating region about its centre, in [0, 1].
    """

    duration: float = 20.0
    dt: float = 0.01
    hold: tuple[float, float] = (0.2, 2.0)
    amplitude: float = 1.0
    initial_fraction: float = 0.5

    def __post_init__(self) -> None:
        lo, hi = self.hold
        if not (self.duration > 0 and self.dt > 0 and 0 < lo <= hi and 0 < self.amplitude <= 1 and 0 <= self.initial_fraction <= 1):
            raise ValueError(f"simulation.excitation: need duration > 0, dt > 0, 0 < hold[0] <= hold[1], amplitude in (0, 1] "
                             f"and initial_fraction in [0, 1]; got {asdict(self)}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ExcitationSettings:
        """Build from a config section; unknown keys are an error naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"simulation.excitation: unknown key(s) {unknown}; allowed: {sorted(known)}")
        merged = dict(values)
        if "hold" in merged:
            merged["hold"] = tuple(float(v) for v in merged["hold"])
        return cls(**merged)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready), the inverse of `from_mapping`: what a shard's metadata records."""
        return {**asdict(self), "hold": list(self.hold)}

    @property
    def steps(self) -> int:
        """RK4 steps of a trajectory."""
        return int(round(self.duration / self.dt))


def _scaled_box(bounds: tuple[tuple[float, float], ...], fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """The box of ``fraction`` times the bounds' widths about their centres."""
    lo, hi = np.array(bounds, dtype=np.float64).reshape(-1, 2).T
    centre, half = (lo + hi) / 2, fraction * (hi - lo) / 2
    return centre - half, centre + half


def excitation_inputs(system: System, settings: ExcitationSettings, rng: np.random.Generator) -> np.ndarray:
    """Random-step inputs (steps, n_u): each held for a uniform time in ``hold`` at a uniform level within the bounds."""
    bounds = system.input_bounds or system.operating_region.u
    lo, hi = _scaled_box(bounds, settings.amplitude)
    steps = settings.steps
    switches = int(np.ceil(settings.duration / settings.hold[0])) + 1
    edges = np.cumsum(rng.uniform(*settings.hold, switches))
    levels = lo + (hi - lo) * rng.random((switches + 1, system.n_u))
    return levels[np.searchsorted(edges, settings.dt * np.arange(steps), side="right")]


def run_excitation(system: System, settings: ExcitationSettings, seed: int, split: str, trajectory_id: int, output: Path | str,
                   log: Callable[[str], None] = print) -> Path:
    """Simulate excitation trajectory ``trajectory_id`` of ``split`` and write its shard to ``output``.

    Parameters
    ----------
    system : System
        The system simulated (its compiled f, operating region and input bounds).
    settings : ExcitationSettings
        Duration, step and input settings.
    seed : int
        The config's master seed.
    split : {"train", "validation"}
        The split the trajectory belongs to.
    trajectory_id : int
        Its id within the split (≥ 0).
    output : path
        The shard to write (atomically).
    log : callable
        Receives the progress line.

    Returns
    -------
    Path
        The shard written.
    """
    start = time.perf_counter()
    generators = descent_generators(seed, split, trajectory_id)
    lo, hi = _scaled_box(system.operating_region.x, settings.initial_fraction)
    x0 = lo + (hi - lo) * generators["initial"].random(system.n_x)
    u = excitation_inputs(system, settings, generators["programme"])
    trajectory = rk4(system, x0, settings.dt, settings.steps, u)
    if not np.all(np.isfinite(trajectory.x)):
        raise FloatingPointError(f"{split}/{trajectory_id:04d}: the trajectory left the finite range; lower simulation.excitation.amplitude")
    u_rows = np.vstack([u, u[-1:]])  # row k is held over step k; the last row repeats the last held input
    metadata = {"seed": int(seed), "split": split, "descent_id": int(trajectory_id), "dt": settings.dt, "integrator": INTEGRATOR,
                "trajectory": "excitation", "samples": int(trajectory.t.size), "duration": float(trajectory.t[-1]),
                "landed": False, "simulation": {"excitation": settings.to_dict()}}
    path = write_shard(output, system, trajectory.t, trajectory.x, u_rows, None, metadata)
    log(f"trajectory {split}/{trajectory_id:04d}: {trajectory.t.size:,} samples, {trajectory.t[-1]:.1f} s simulated in "
        f"{time.perf_counter() - start:.2f} s; state range " + ", ".join(
            f"{name} [{trajectory.x[:, k].min():.2f}, {trajectory.x[:, k].max():.2f}]" for k, name in enumerate(system.state_names)))
    return path


def trajectory_row(system: System, path: Path | str) -> dict[str, Any]:
    """One row of the trajectory report (check-descents for non-descent systems): length, ranges, share inside the region.

    Parameters
    ----------
    system : System
        The system the shard was simulated with (checked against the shard's metadata).
    path : path
        The shard.

    Returns
    -------
    dict
        name, samples, duration [s], the min and max of every state and input, and ``inside_region``: the
        fraction of samples inside the operating region (x and u).
    """
    from lpvkit.data.shards import read_shard

    shard = read_shard(path, system)
    meta = shard.metadata
    x, u = shard.matrix(system.state_names), shard.matrix(system.input_names)
    xu = np.hstack([x, u])
    lo, hi = np.array([*system.operating_region.x, *system.operating_region.u]).T
    row: dict[str, Any] = {"name": f"{meta['split']}/{int(meta['descent_id']):04d}", "samples": int(x.shape[0]),
                           "duration": float(shard.column("t")[-1])}
    for k, name in enumerate((*system.state_names, *system.input_names)):
        row[f"min_{name}"], row[f"max_{name}"] = float(xu[:, k].min()), float(xu[:, k].max())
    row["inside_region"] = float(np.mean(np.all((xu >= lo) & (xu <= hi), axis=1)))
    return row
