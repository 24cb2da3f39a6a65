"""Open-loop flights: replay a validation trajectory's held inputs on the nonlinear or a reduced model.

Both models start from the trajectory's initial state and step with RK4 at its dt, u held constant
over each step (the shard's sample at the step's start), w = 0 (the paper's setting). After the
replayed inputs the last one stays held for an overrun time, so a slower model can still land.
A flight stops where the system's flight spec says (`lpvkit.systems.base.FlightSpec`, turned into the
loop's arguments by `flight_stops`): at touchdown for a descent system (h = 0, interpolated), on a
non-finite state or beyond a state limit (recorded, never raised: a poorly reduced model may
diverge), else at the end of the inputs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lpvkit.data.shards import read_shard
from lpvkit.evaluation.compiled import CompiledDerivative
from lpvkit.evaluation.kernels import REASON_STATUS, STATUS_LANDED, STATUS_NAMES, STATUS_RUNNING
from lpvkit.io import write_npz
from lpvkit.systems.base import System

CHUNK_STEPS = 40_000  # steps per compiled call between progress lines (100 s of flight at 400 Hz)


@dataclass(frozen=True)
class FlightInputs:
    """What a flight replays: x0 (n_x,), inputs u (steps, n_u) held over each step of dt [s], and their source."""

    x0: np.ndarray
    u: np.ndarray
    dt: float
    replayed_steps: int
    source: str
    wind_ignored: bool = False

    @property
    def steps(self) -> int:
        """RK4 steps available (replayed plus overrun)."""
        return int(self.u.shape[0])


@dataclass(frozen=True)
class FlightStops:
    """Where flights of a system stop: its state limits, and touchdown below radius R [m] (R = 0: none).

    Built from the system's `FlightSpec` by `flight_stops`; ``arguments`` is what the compiled loop takes.

    Parameters
    ----------
    limit_state : ndarray of int, shape (L,)
        The limited states' indices (a state with several limits appears once per limit).
    limit_value : ndarray, shape (L,)
        Their bounds |x_j| ≤ limit, in the states' units.
    limit_status : ndarray of int, shape (L,)
        The status a flight stopped by each ends with (`lpvkit.evaluation.kernels.REASON_STATUS`).
    position : ndarray of int
        The position states' indices (r for a descent: h = |r| − R).
    radius : float
        Touchdown radius R [m]; 0: no touchdown.
    """

    limit_state: np.ndarray
    limit_value: np.ndarray
    limit_status: np.ndarray
    position: np.ndarray
    radius: float = 0.0

    @property
    def arguments(self) -> tuple:
        """(limit_state, limit_value, limit_status, position, radius): the ``stops`` of the compiled flight loop."""
        return self.limit_state, self.limit_value, self.limit_status, self.position, float(self.radius)


def flight_stops(system: System) -> FlightStops:
    """The stops of ``system``'s open-loop flights, from its flight spec (`System.flight`).

    Parameters
    ----------
    system : System
        The flown system.

    Returns
    -------
    FlightStops
        Its state limits (one row per limited state) and, for a descent system, the touchdown radius
        R [m] (the ``earth_radius`` parameter) with the position states r (h = |r| − R).
    """
    spec = system.flight
    index = {name: j for j, name in enumerate(system.state_names)}
    limited = [(index[name], limit) for limit in spec.limits for name in limit.states]
    radius = float(system.parameters["earth_radius"].value) if spec.touchdown else 0.0
    return FlightStops(limit_state=np.array([j for j, _ in limited], dtype=np.int64),
                       limit_value=np.array([limit.limit for _, limit in limited], dtype=np.float64),
                       limit_status=np.array([REASON_STATUS[limit.reason] for _, limit in limited], dtype=np.int64),
                       position=np.array([index[name] for name in spec.position], dtype=np.int64), radius=radius)


def inputs_from_shard(path: Path | str, system: System, duration: float | None = None, overrun: float = 0.0,
                      columns: Sequence[str] | None = None) -> FlightInputs:
    """The initial state and held inputs of a trajectory shard, its first ``duration`` (all if None) plus ``overrun``.

    Parameters
    ----------
    path : Path or str
        The trajectory shard (parquet): a descent, or an excitation trajectory.
    system : System
        The system whose state and input names the shard holds.
    duration : float or None
        Replay the first ``duration`` [s] of the trajectory; None: all of it.
    overrun : float
        Then hold the last input this long [s].
    columns : sequence of str, optional
        The shard's columns held as the flight's inputs; default the system's inputs. Its inputs and
        disturbances replay the wind too, for a view with the wind as an input
        (`lpvkit.systems.wind_input`).

    Returns
    -------
    FlightInputs
        x0, the held inputs (one row per step), dt [s] and the shard's split/id.
    """
    shard = read_shard(path, system)
    dt = float(shard.metadata["dt"])
    columns = tuple(system.input_names if columns is None else columns)
    u = shard.matrix(columns)
    x0 = shard.matrix(system.state_names)[0]
    steps = u.shape[0] - 1  # the last row is the touchdown sample inside the last step
    if duration is not None:
        steps = min(steps, int(round(duration / dt)))
    if steps < 1:
        raise ValueError(f"{path}: the trajectory has no step to replay (duration {duration})")
    extra = int(round(max(overrun, 0.0) / dt))
    held = np.vstack([u[:steps], np.repeat(u[steps - 1 : steps], extra, axis=0)])
    source = f"{shard.metadata['split']}/{int(shard.metadata['descent_id']):04d}"
    wind_ignored = shard.has_wind and not set(system.disturbance_names) <= set(columns)
    return FlightInputs(np.ascontiguousarray(x0), np.ascontiguousarray(held), dt, steps, source, wind_ignored)


@dataclass(frozen=True)
class Flight:
    """A flown trajectory: t (rows,) [s], x (rows, n_x), how it ended, RK4 steps and wall time [s]."""

    t: np.ndarray
    x: np.ndarray
    status: str
    steps: int
    wall_s: float
    compile_s: float = 0.0

    @property
    def landed(self) -> bool:
        """True when the flight ended at touchdown (its last row is the state at h = 0)."""
        return self.status == STATUS_NAMES[STATUS_LANDED]

    @property
    def diverged(self) -> bool:
        """True when the flight was stopped on a non-finite or blown-up state."""
        return self.status not in (STATUS_NAMES[STATUS_LANDED], STATUS_NAMES[STATUS_RUNNING])

    @property
    def grid_rows(self) -> int:
        """Rows on the step grid t = k·dt (all but an interpolated touchdown row)."""
        return self.t.size - 1 if self.landed else self.t.size

    @property
    def steps_per_s(self) -> float:
        """RK4 steps per wall-clock second (compilation excluded)."""
        return self.steps / self.wall_s if self.wall_s > 0 else float("nan")


def fly(compiled: CompiledDerivative, inputs: FlightInputs, stops: FlightStops, label: str = "flight",
        log: Callable[[str], None] | None = None, chunk_steps: int = CHUNK_STEPS) -> Flight:
    """Integrate ``compiled`` over ``inputs`` until touchdown, a divergence or the end of the inputs.

    Parameters
    ----------
    compiled : CompiledDerivative
        The model (nonlinear or reduced) and its compiled flight loop.
    inputs : FlightInputs
        x0, held inputs and dt [s].
    stops : FlightStops
        Where the flight stops (`flight_stops` of the system).
    label : str
        Name of the flight in progress lines.
    log : callable or None
        Receives a progress line after each chunk; None: silent.
    chunk_steps : int
        RK4 steps per compiled call between progress lines.

    Returns
    -------
    Flight
        t [s], states, how it ended, steps and wall / compile time [s].
    """
    X = np.empty((inputs.steps + 1, compiled.n_x))
    X[0] = inputs.x0
    w = np.zeros(compiled.n_w)
    start_compile = time.perf_counter()
    compiled.loop(X, inputs.u, w, inputs.dt, 0, 0, stops.arguments, compiled.params)  # compiles (or loads from the cache)
    compile_s = time.perf_counter() - start_compile
    begin = time.perf_counter()
    start, last, status, fraction = 0, 0, STATUS_RUNNING, 0.0
    while start < inputs.steps:
        stop = min(start + chunk_steps, inputs.steps)
        last, status, fraction = compiled.loop(X, inputs.u, w, inputs.dt, start, stop, stops.arguments, compiled.params)
        if log is not None:
            log(progress_line(label, last, inputs, time.perf_counter() - begin))
        if status != STATUS_RUNNING:
            break
        start = stop
    wall = time.perf_counter() - begin
    steps = int(last)
    if status in (STATUS_RUNNING, STATUS_LANDED):
        rows = last + 1
        t = inputs.dt * np.arange(rows)
        if status == STATUS_LANDED:
            t[-1] = (last - 1 + fraction) * inputs.dt
    else:
        rows = last  # the offending row is dropped: every kept state is finite and inside the limits
        t = inputs.dt * np.arange(rows)
    return Flight(t, X[:rows].copy(), STATUS_NAMES[int(status)], steps, wall, compile_s)


def progress_line(label: str, step: int, inputs: FlightInputs, elapsed: float) -> str:
    """A progress log line: flight time done, step rate, real-time factor and ETA.

    Parameters
    ----------
    label : str
        Name of the flight.
    step : int
        Steps done.
    inputs : FlightInputs
        The flight's inputs (their dt [s] and step count).
    elapsed : float
        Wall time so far [s].

    Returns
    -------
    str
        The line.
    """
    rate = step / elapsed if elapsed > 0 else float("inf")
    remaining = (inputs.steps - step) / rate if rate > 0 else float("inf")
    flown = step * inputs.dt
    return (f"{label}: {flown:.0f}/{inputs.steps * inputs.dt:.0f} s of flight, {rate:,.0f} steps/s "
            f"({rate * inputs.dt:,.0f}x real time), ETA {remaining:.1f} s at most")


def decimation(rows: int, dt: float, record_hz: float) -> np.ndarray:
    """Indices of ``rows`` samples at step dt that keep about ``record_hz`` per second, plus the last row.

    Parameters
    ----------
    rows : int
        Number of samples.
    dt : float
        Sample step [s].
    record_hz : float
        Samples to keep per second [1/s].

    Returns
    -------
    ndarray of int
        Sorted row indices.
    """
    every = max(1, int(round(1.0 / (record_hz * dt))))
    return np.unique(np.append(np.arange(0, rows, every), rows - 1))


def save_reference(path: Path | str, flight: Flight, inputs: FlightInputs, radius: float) -> Path:
    """Write the nonlinear flight at full rate with the inputs it replayed (what every LPV flight reuses) and R.

    Parameters
    ----------
    path : Path or str
        The .npz file to write.
    flight : Flight
        The nonlinear reference flight.
    inputs : FlightInputs
        The inputs it replayed.
    radius : float
        Touchdown radius R [m].

    Returns
    -------
    Path
        The written file.
    """
    return write_npz(path, t=flight.t, x=flight.x, u=inputs.u, dt=np.float64(inputs.dt), radius=np.float64(radius),
                     replayed_steps=np.int64(inputs.replayed_steps), source=np.str_(inputs.source),
                     status=np.str_(flight.status), steps=np.int64(flight.steps), wall_s=np.float64(flight.wall_s))


def load_reference(path: Path | str) -> tuple[Flight, FlightInputs]:
    """Read a reference flight and the inputs it replayed.

    Parameters
    ----------
    path : Path or str
        A file written by `save_reference`.

    Returns
    -------
    tuple of (Flight, FlightInputs)
        The flight and its inputs.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no reference flight at {path}: run `lpvkit fly-reference` (rule fly_reference) first")
    with np.load(path, allow_pickle=False) as data:
        flight = Flight(data["t"], data["x"], str(data["status"]), int(data["steps"]), float(data["wall_s"]))
        inputs = FlightInputs(np.ascontiguousarray(data["x"][0]), np.ascontiguousarray(data["u"]), float(data["dt"]),
                              int(data["replayed_steps"]), str(data["source"]))
    return flight, inputs
