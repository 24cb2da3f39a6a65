"""The wind study: can the wind be left out of the scheduling (paper §3), measured on windy descents.

Three formulations of the reduced model, each fitted by every method of the sweep (the PCA family of
`lpvkit.reduction.pca_methods` one n at a time, the DNN methods at every n in one stacked network,
`fit_models`), and the bound that the first two cannot beat:

* ``paper``: θ̂ = ψ̂(x, u) with Γ at w = 0, reduced on the calm Π_train; the wind enters only through
  B_w(x, u, 0) w (exact, not reduced). As a model of `wind_as_input(system, at_zero=True)` it is an affine
  LPV model whose scheduling is [θ̂, the varying entries of B_w(x, u, 0)] (`zero_wind_model`; for a DNN,
  its MLP joined by those entries, `lpvkit.reduction.zero_wind_map`).
* ``windy-fit``: the same model structure, reduced on the windy descents' (x, u) (Γ at w = 0 there): what
  one fits from windy flight data without a wind estimate. It separates the effect of the data from that
  of scheduling at w = 0.
* ``scheduled``: θ = ψ(x, u, w) with the B_w entries in Γ (`wind_as_input(system)`), reduced on the windy
  Π_train. It assumes the wind is known or estimated on board.
* ``exact-w0`` (not reduced): f₀ = A(x, u, 0)x + B_u(x, u, 0)u + B_w(x, u, 0)w, the exact embedding
  scheduled at w = 0: what the paper's formulation costs before any reduction. A reduction converges to it
  as n_θ̂ → n_θ; at small n_θ̂ its own error adds to (or, by chance, partly cancels) this one.

Each is measured against the true f(x, u, w): e_ẋ (paper eq. 14, per sample) on the calm and the windy
validation Π, e_Π of the wind-scheduled Γ on the windy one, and open-loop flights in wind on every windy
validation descent (the descent's brakes and wind replayed, held over each RK4 step, against the nonlinear
model flown the same way): survival, landing, touchdown distance.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lpvkit.cells import is_dnn
from lpvkit.data.pi import PiTable, names_hash
from lpvkit.data.shards import read_shard_metadata
from lpvkit.evaluation.errors import normalized_row_errors, paper_rms
from lpvkit.evaluation.wind_closed_loop import CONDITIONS
from lpvkit.evaluation.wind_formulations import EXACT, FORMULATIONS
from lpvkit.reduction.lpv_model import AffineLPV
from lpvkit.reduction.pca_methods import PCA_REGISTRY, fit_cell
from lpvkit.reduction.scheduling_map import PCASchedulingMap
from lpvkit.systems.base import System


def signals(table: PiTable, system: System) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x (N, n_x), u (N, n_u) and w (N, n_w) of a Π table; w = 0 for a calm one."""
    x, u = table.signals(system)
    if table.metadata.get("wind"):
        w = np.column_stack([table.columns[n] for n in system.disturbance_names])
    else:
        w = np.zeros((x.shape[0], system.n_w))
    return x, u, w


def view_table(x: np.ndarray, inputs: np.ndarray, system: System, embedding: Any, source: PiTable) -> PiTable:
    """A Π table of ``system`` (its states and inputs as columns, the source's descent ids) with ``embedding``'s Γ at (x, inputs)."""
    gamma = embedding.gamma(x, inputs)
    columns = {name: x[:, j] for j, name in enumerate(system.state_names)}
    columns.update({name: inputs[:, j] for j, name in enumerate(system.input_names)})
    columns.update({name: gamma[:, k] for k, name in enumerate(embedding.names)})
    if "descent_id" in source.columns:  # the DNN's early stopping holds out whole descents
        columns["descent_id"] = source.columns["descent_id"]
    metadata = {**source.metadata, "system": system.name, "parameter_hash": system.parameter_hash, "wind": False,
                "embedding_route": embedding.route, "n_theta": embedding.n_theta, "gamma_names": list(embedding.names),
                "names_hash": names_hash(embedding.names)}
    return PiTable(columns=columns, metadata=metadata)


def zero_wind_model(model: AffineLPV, base: System, zero_wind: System) -> AffineLPV:
    """The paper-formulation model ``model`` (of ``base``) as a model of ``zero_wind`` (u' = [u; w]).

    ẋ̂ = M̂(θ̂)[x; u] + B_w(x, u, 0) w with θ̂ = ψ̂(x, u) at w = 0: the scheduling becomes [θ̂, γ_w], γ_w the
    varying entries of B_w(x, u, 0), each passed through with coefficient 1, and the constant entries of
    B_w(x, u, 0) join M̂_0. A PCA map folds into one PCA map of ``zero_wind``'s embedding; any other map (the
    DNN's MLP) is joined by γ_w in a `ZeroWindSchedulingMap`.

    Parameters
    ----------
    model : AffineLPV
        A reduced model of ``base`` scheduled by a PCA map (its embedding's Γ at w = 0) or by a map of (x, u)
        alone (the DNN's).
    base : System
        The system reduced (with disturbances).
    zero_wind : System
        ``wind_as_input(base, at_zero=True)``.

    Returns
    -------
    AffineLPV
        The same derivative for every (x, u, w), as a model of ``zero_wind`` with n + (varying B_w entries)
        scheduling variables.

    Raises
    ------
    TypeError
        If the model has no scheduling map.
    ValueError
        If an entry the model schedules is constant at w = 0 (it varies with w alone).
    """
    from lpvkit.reduction.zero_wind_map import ZeroWindSchedulingMap

    smap = model.scheduling_map
    if smap is None:
        raise TypeError(f"the {model.method} model has no scheduling map: a zero-wind form needs ψ̂(x, u)")
    embedding = zero_wind.embedding(model.embedding_route or "physical")
    n_x, n_u, n = base.n_x, base.n_u, model.n_theta_hat
    base_index = {name: k for k, name in enumerate(model.names)}
    constant_at_zero = sorted(set(base_index) - set(embedding.names))
    if constant_at_zero:
        raise ValueError(f"entries {constant_at_zero} vary with the disturbances only: they are constant at w = 0, and this "
                         "conversion keeps every scheduled entry of the model (not the case for the GPRV)")
    passthrough = [j for j, name in enumerate(embedding.names) if name not in base_index]
    n_total = n + len(passthrough)
    M0 = np.zeros((n_x, n_x + zero_wind.n_u))
    M = np.zeros((n_total, *M0.shape))
    M0[:, : n_x + n_u] = model.M0
    M[:n, :, : n_x + n_u] = model.M
    B0 = embedding.constant_part()[1]
    M0[:, n_x + n_u:] = B0[:, n_u:]
    for k, j in enumerate(passthrough):
        matrix, row, col = embedding.entries[j].matrix, embedding.entries[j].row, embedding.entries[j].col
        if matrix not in ("B", "B_u") or col < n_u:
            raise ValueError(f"entry {embedding.names[j]} of the zero-wind embedding is not one of B_w's")
        M[n + k, row, n_x + col] = 1.0
    if isinstance(smap, PCASchedulingMap):
        center, scale = np.zeros(len(embedding.names)), np.ones(len(embedding.names))
        components = np.zeros((len(embedding.names), n_total))
        for j, name in enumerate(embedding.names):
            if name in base_index:
                b = base_index[name]
                center[j], scale[j], components[j, :n] = smap.center[b], smap.scale[b], smap.components[b]
        for k, j in enumerate(passthrough):
            components[j, n + k] = 1.0
        zmap = PCASchedulingMap(embedding, center, scale, components)
    else:
        zmap = ZeroWindSchedulingMap(smap, embedding, passthrough, n_u)
    return AffineLPV(M0, M, embedding.names, embedding.entries, zmap, model.method, zero_wind.name, embedding.route,
                     {**model.extra, "formulation": "zero-wind form of the paper's model"})


def xdot_errors(predicted: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """max and RMS (paper's, per sample) of e_ẋ (eq. 14) for predicted and true ẋ rows."""
    per_state = normalized_row_errors(truth, predicted)
    root_n = np.sqrt(truth.shape[0])
    return {"max_e_xdot_per_sample": float(per_state.max() / root_n), "rms_e_xdot_per_sample": paper_rms(per_state) / root_n}


def measure(derivative: Callable[[np.ndarray, np.ndarray], np.ndarray], calm: tuple, windy: tuple,
            true_calm: np.ndarray, true_windy: np.ndarray) -> dict[str, float]:
    """e_ẋ of a derivative(x, u') on the calm and the windy validation rows (u' = [u; w])."""
    record = {}
    for label, (x, inputs), truth in (("calm", calm, true_calm), ("windy", windy, true_windy)):
        with np.errstate(all="ignore"):
            errors = xdot_errors(derivative(x, inputs), truth)
        record.update({f"{key}_{label}": value for key, value in errors.items()})
    return record


def pi_errors(model: AffineLPV, x: np.ndarray, inputs: np.ndarray, gamma: np.ndarray, names: Sequence[str]) -> dict[str, float]:
    """e_Π (eq. 13, per sample) of the model's Γ̂ against the wind-scheduled Γ, on the entries both have (by name)."""
    with np.errstate(all="ignore"):
        hat = model.gamma_hat(model.schedule(x, inputs))
    index = {name: k for k, name in enumerate(model.names)}
    shared = [k for k, name in enumerate(names) if name in index]
    per_entry = normalized_row_errors(gamma[:, shared], hat[:, [index[names[k]] for k in shared]])
    root_n = np.sqrt(gamma.shape[0])
    return {"max_e_pi_windy_per_sample": float(per_entry.max() / root_n), "rms_e_pi_windy_per_sample": paper_rms(per_entry) / root_n}


def windy_flight_inputs(path: Path | str, base: System, overrun: float):
    """A windy descent's x0 and held [brakes; wind] inputs for a flight of a wind-as-input view."""
    from lpvkit.evaluation.flight import inputs_from_shard

    if not read_shard_metadata(path, base)[0].get("wind", False):
        raise ValueError(f"{path}: the descent has no wind columns: the wind study flies windy descents (simulation.wind)")
    return inputs_from_shard(path, base, overrun=overrun, columns=(*base.input_names, *base.disturbance_names))


def flight_record(compiled: Any, references: Sequence[tuple[Any, Any]], system: System, stops: Any) -> dict[str, Any]:
    """Fly a compiled model on every windy descent against its nonlinear reference; the study's flight fields.

    Parameters
    ----------
    compiled : CompiledDerivative
        The model, compiled (`lpvkit.evaluation.compiled`).
    references : sequence of (Flight, FlightInputs)
        The nonlinear flights in wind and the [brakes; wind] inputs they replayed (`windy_flight_inputs`).
    system : System
        The flown system (its flight spec: position, touchdown).
    stops : FlightStops
        Where flights stop.

    Returns
    -------
    dict
        flights, flights_landed, flights_diverged, survival_min_s [s], touchdown_distance_max_m [m] (None unless
        every flight landed), the touchdown distance of each descent and the largest position error [m].
    """
    from lpvkit.evaluation.flight import fly
    from lpvkit.evaluation.flight_metrics import compare_flights

    outcomes = [compare_flights(reference, fly(compiled, inputs, stops), system, stops.radius) for reference, inputs in references]
    distances = [o.get("touchdown_distance_m") for o in outcomes]
    return {
        "flights": len(outcomes),
        "flights_landed": sum(bool(o["landed"]) for o in outcomes),
        "flights_diverged": sum(bool(o["diverged"]) for o in outcomes),
        "survival_min_s": min(float(o["end_s"]) for o in outcomes),
        "touchdown_distance_max_m": max(distances) if None not in distances else None,
        "touchdown_distances_m": distances,
        "position_error_max_m": max(float(o["position_error_max_m"]) for o in outcomes),
    }


@dataclass(frozen=True)
class StudyData:
    """What every cell of the study measures on: the system's views, the validation rows and the windy training rows.

    Built by `study_data`. ``calm`` and ``windy`` are (x, u') validation rows with u' = [u; w] (w = 0 calm),
    ``true_calm`` and ``true_windy`` the true f(x, u, w) on them.
    """

    base: System
    scheduled: System
    zero_wind: System
    calm_train: PiTable
    windy_train: PiTable
    calm: tuple[np.ndarray, np.ndarray]
    windy: tuple[np.ndarray, np.ndarray]
    true_calm: np.ndarray
    true_windy: np.ndarray
    route: str

    def summary(self) -> dict[str, Any]:
        """Sizes of the tables and the wind on the windy validation rows [m/s]."""
        w = self.windy[1][:, self.base.n_u:]
        speed = np.linalg.norm(w[:, :2], axis=1)
        return {"calm_train_rows": int(self.calm_train.n_rows), "windy_train_rows": int(self.windy_train.n_rows),
                "calm_validation_rows": int(self.calm[0].shape[0]), "windy_validation_rows": int(self.windy[0].shape[0]),
                "horizontal_wind_median_m_s": float(np.median(speed)), "horizontal_wind_max_m_s": float(speed.max()),
                "vertical_wind_max_abs_m_s": float(np.abs(w[:, 2]).max())}


def study_data(base: System, calm_train: PiTable, calm_validation: PiTable, windy_train: PiTable, windy_validation: PiTable,
               route: str = "physical") -> StudyData:
    """Gather the study's data: the system's two wind-as-input views and the calm and windy rows.

    Parameters
    ----------
    base : System
        The system, with disturbances (the GPRV).
    calm_train, calm_validation : PiTable
        The calm Π tables of the sweep.
    windy_train, windy_validation : PiTable
        The Π tables of the windy descents (with their w columns).
    route : str
        The sweep's embedding route (a method with a route of its own uses that).

    Returns
    -------
    StudyData
    """
    from lpvkit.systems.wind_input import wind_as_input

    for name, table in (("windy training", windy_train), ("windy validation", windy_validation)):
        if not table.metadata.get("wind"):
            raise ValueError(f"the {name} Π table has no wind columns: build it from windy descents (wind_study.enabled)")
    rows = {}
    for label, table in (("calm", calm_validation), ("windy", windy_validation)):
        x, u, w = signals(table, base)
        rows[label] = ((x, np.hstack([u, w])), base.f(x, u, w))
    return StudyData(base, wind_as_input(base), wind_as_input(base, at_zero=True), calm_train, windy_train, rows["calm"][0],
                     rows["windy"][0], rows["calm"][1], rows["windy"][1], route)


def method_route(method: str, route: str) -> str:
    """The embedding route a method reduces on: its own (the "-ga" methods') or the sweep's ``route``."""
    entry = PCA_REGISTRY.get(method)
    return (entry.route if entry is not None else None) or route


@dataclass(frozen=True)
class Training:
    """What a formulation is fitted on: the system (a wind-as-input view or the base), its Π table and embedding."""

    system: System
    table: PiTable
    embedding: Any


def training(data: StudyData, formulation: str, method: str) -> Training:
    """The training data of a formulation for a method (on the method's route).

    Parameters
    ----------
    data : StudyData
        The study's data.
    formulation : str
        A key of `FORMULATIONS`.
    method : str
        A method of the sweep (`lpvkit.cells.methods`).

    Returns
    -------
    Training
        paper: the base system's calm Π_train; windy-fit: the windy descents' (x, u) with Γ at w = 0;
        scheduled: the wind-as-input view with Γ(x, u, w), B_w entries included.
    """
    if formulation not in FORMULATIONS:
        raise ValueError(f"unknown formulation {formulation!r}; allowed: {', '.join(FORMULATIONS)}")
    route = method_route(method, data.route)
    x, u, w = signals(data.windy_train, data.base)
    if formulation == "scheduled":
        embedding = data.scheduled.embedding(route)
        return Training(data.scheduled, view_table(x, np.hstack([u, w]), data.scheduled, embedding, data.windy_train), embedding)
    embedding = data.base.embedding(route)
    table = data.calm_train.in_route(embedding, data.base) if formulation == "paper" else view_table(x, u, data.base, embedding,
                                                                                                       data.windy_train)
    return Training(data.base, table, embedding)


def fit_formulation(data: StudyData, formulation: str, method: str, normalization: str, n: int,
                    fitted_on: Training | None = None) -> AffineLPV:
    """Fit one formulation with a PCA-family method: a model of ``data.zero_wind`` (paper, windy-fit) or ``data.scheduled``.

    Parameters
    ----------
    data : StudyData
        The study's data.
    formulation : str
        A key of `FORMULATIONS`.
    method : str
        A key of `lpvkit.reduction.pca_methods.PCA_REGISTRY`.
    normalization : str
        The normalization of Π.
    n : int
        n_θ̂.
    fitted_on : Training, optional
        `training(data, formulation, method)`, if the caller has it already.

    Returns
    -------
    AffineLPV
        The model, taking u' = [u; w].
    """
    fitted_on = fitted_on or training(data, formulation, method)
    model = fit_cell(method, fitted_on.system, fitted_on.table, n, normalization, data.route, fitted_on.embedding).model
    return model if formulation == "scheduled" else zero_wind_model(model, data.base, data.zero_wind)


@dataclass(frozen=True)
class DNNSettings:
    """How the study's DNN methods train, as `lpvkit train-dnn` trains the sweep's DNN cells.

    ``protocol`` is the plain "dnn" method's protocol (a "dnn-{preset}" method uses its preset), ``overrides``
    the settings changed in either (the config's ``dnn.settings``), ``seed`` the run's base seed (each n's
    weights and shuffles by `cell_seed`, the held-out descents, the row subsample), ``max_rows`` a seeded
    subsample of the training rows (None: all), ``threads`` and ``device`` torch's, ``workers`` the sub-stacks the
    n train in (`lpvkit.reduction.dnn.engine.train_stack`; None: one per thread).
    """

    protocol: str = "paper"
    overrides: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 20261213
    max_rows: int | None = None
    threads: int | None = None
    device: str = "auto"
    workers: int | None = None


def fit_dnn_formulation(data: StudyData, formulation: str, method: str, normalization: str, ns: Sequence[int],
                        settings: DNNSettings = DNNSettings(), fitted_on: Training | None = None) -> dict[int, AffineLPV]:
    """Fit one formulation with a DNN method at every n, trained together as one stacked network.

    The paper and windy-fit formulations train the paper's encoder–decoder on (x, u) and Γ at w = 0 and take the
    wind through B_w(x, u, 0) (`zero_wind_model`); the scheduled one trains it on (x, u, w) and the Γ with the
    B_w entries.

    Parameters
    ----------
    data : StudyData
        The study's data.
    formulation : str
        A key of `FORMULATIONS`.
    method : str
        "dnn" or "dnn-{preset}".
    normalization : str
        The normalization of Π (and of the network's inputs).
    ns : sequence of int
        The n_θ̂ trained.
    settings : DNNSettings
        Protocol, seed, rows, threads, device, workers.
    fitted_on : Training, optional
        `training(data, formulation, method)`, if the caller has it already.

    Returns
    -------
    dict of int to AffineLPV
        The model of each n, taking u' = [u; w].
    """
    from lpvkit.reduction.dnn.cli import angle_columns, epoch_reporter, subsample
    from lpvkit.reduction.dnn.estimator import DNNReducer, fit_many, from_dnn
    from lpvkit.reduction.dnn.protocol import cell_seed, method_protocol
    from lpvkit.reduction.dnn.training_data import loss_layout

    fitted_on = fitted_on or training(data, formulation, method)
    protocol = method_protocol(method, settings.protocol, **settings.overrides)
    system, table, embedding = fitted_on.system, fitted_on.table, fitted_on.embedding
    X = np.hstack(table.signals(system))
    gamma = np.column_stack([table.columns[name] for name in embedding.names])
    groups = table.columns.get("descent_id")
    rows = subsample(X.shape[0], settings.max_rows, settings.seed)
    X, gamma, groups = X[rows], gamma[rows], None if groups is None else np.asarray(groups)[rows]
    reducers = [DNNReducer(n, normalization, protocol, cell_seed(settings.seed, normalization, n), settings.seed, angle_columns(system),
                           settings.threads, settings.device) for n in ns]
    layout = loss_layout(embedding, system, protocol)
    print(f"{formulation} {method}/{normalization}: {len(ns)} network(s), protocol {protocol.name!r}, on {X.shape[0]} rows", flush=True)
    fit_many(reducers, X, gamma, groups=groups, names=tuple(embedding.names), layout=layout,
             progress=epoch_reporter(protocol.epochs, X.shape[0], len(ns)), workers=settings.workers)
    models = {n: from_dnn(embedding, reducer, method) for n, reducer in zip(ns, reducers)}
    if formulation == "scheduled":
        return models
    return {n: zero_wind_model(model, data.base, data.zero_wind) for n, model in models.items()}


def fit_models(data: StudyData, formulation: str, method: str, normalization: str, ns: Sequence[int],
               dnn: DNNSettings = DNNSettings()) -> dict[int, AffineLPV]:
    """Fit one formulation with any method of the sweep at every n: `fit_formulation` per n, or `fit_dnn_formulation`.

    Parameters
    ----------
    data : StudyData
        The study's data.
    formulation, method, normalization : str
        As for `fit_formulation` (method: any of `lpvkit.cells.methods`).
    ns : sequence of int
        The n_θ̂ fitted.
    dnn : DNNSettings
        How a DNN method trains.

    Returns
    -------
    dict of int to AffineLPV
        The model of each n, taking u' = [u; w].
    """
    fitted_on = training(data, formulation, method)
    if is_dnn(method):
        return fit_dnn_formulation(data, formulation, method, normalization, ns, dnn, fitted_on)
    return {n: fit_formulation(data, formulation, method, normalization, n, fitted_on) for n in ns}


def exact_row(data: StudyData, references: Sequence[tuple[Any, Any]] = (), closed_loop: Any = None) -> dict[str, Any]:
    """The row of f₀, the exact embedding scheduled at w = 0: e_ẋ calm and windy and, with references, its flights in wind
    (with a `ClosedLoopSetup`, its closed-loop landings in wind and calm too)."""
    from lpvkit.evaluation.compiled import compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops
    from lpvkit.evaluation.wind_closed_loop import closed_loop_record

    row: dict[str, Any] = {"formulation": EXACT, "method": "exact", "normalization": "", "n": data.zero_wind.embedding(data.route).n_theta}
    row.update(measure(data.zero_wind.f, data.calm, data.windy, data.true_calm, data.true_windy))
    compiled = compile_nonlinear(data.zero_wind)
    if references:
        row.update(flight_record(compiled, references, data.base, flight_stops(data.base)))
    if closed_loop is not None:
        row.update(closed_loop_record(compiled, closed_loop))
    return row


def formulation_rows(data: StudyData, formulation: str, method: str, normalization: str, ns: Sequence[int],
                     flight_ns: Sequence[int] = (), references: Sequence[tuple[Any, Any]] = (),
                     log: Callable[[str], None] = print, dnn: DNNSettings = DNNSettings(),
                     closed_loop: Any = None) -> list[dict[str, Any]]:
    """Fit a formulation with one method and normalization at every n, measure each, fly the ``flight_ns`` in wind.

    Parameters
    ----------
    data : StudyData
        The study's data.
    formulation, method, normalization : str
        As for `fit_models`.
    ns : sequence of int
        The n_θ̂ measured.
    flight_ns : sequence of int
        The n_θ̂ also flown (on every reference).
    references : sequence of (Flight, FlightInputs)
        The nonlinear flights in wind and their inputs.
    log : callable
        Receives one line per n.
    dnn : DNNSettings
        How a DNN method trains.
    closed_loop : ClosedLoopSetup, optional
        The fixed controller and validation starts (`lpvkit.evaluation.wind_closed_loop`): the flown n also
        land under it, in wind and calm.

    Returns
    -------
    list of dict
        One row per n: formulation, method, normalization, n, e_ẋ per sample (max, RMS) calm and windy, e_Π of
        the wind-scheduled Γ on the windy rows and, for the flown n, `flight_record`'s fields (and
        `closed_loop_record`'s); seconds (the fit's share, a DNN stack's split evenly over its n, and the
        evaluation).
    """
    from lpvkit.evaluation.compiled import compile_model
    from lpvkit.evaluation.flight import flight_stops
    from lpvkit.evaluation.wind_closed_loop import closed_loop_record

    gamma_route = data.scheduled.embedding(method_route(method, data.route))
    gamma_windy = gamma_route.gamma(*data.windy)
    view = data.scheduled if formulation == "scheduled" else data.zero_wind
    began = time.perf_counter()
    models = fit_models(data, formulation, method, normalization, ns, dnn)
    fit_share = (time.perf_counter() - began) / max(len(ns), 1)
    rows = []
    for n in ns:
        began = time.perf_counter()
        model = models[n]
        row: dict[str, Any] = {"formulation": formulation, "method": method, "normalization": normalization, "n": n}
        row.update(measure(model.derivative, data.calm, data.windy, data.true_calm, data.true_windy))
        row.update(pi_errors(model, *data.windy, gamma_windy, gamma_route.names))
        compiled = compile_model(model, view) if n in flight_ns else None
        if compiled is not None and references:
            row.update(flight_record(compiled, references, data.base, flight_stops(data.base)))
        if compiled is not None and closed_loop is not None:
            row.update(closed_loop_record(compiled, closed_loop))
        row["seconds"] = fit_share + time.perf_counter() - began
        rows.append(row)
        log(f"{formulation} {method}/{normalization}/n{n}: e_xdot rms/sample calm {row['rms_e_xdot_per_sample_calm']:.4g}, "
            f"windy {row['rms_e_xdot_per_sample_windy']:.4g}"
            + (f"; {row['flights_landed']}/{row['flights']} flights landed, touchdown max {row['touchdown_distance_max_m']}"
               if "flights" in row else "")
            + "".join(f"; closed loop {c}: {row[f'closed_loop_{c}_landed']}/{row[f'closed_loop_{c}_flights']} landed, miss max "
                      f"{row[f'closed_loop_{c}_miss_max_m']}, deviation max {row[f'closed_loop_{c}_deviation_max_m']}"
                      for c in CONDITIONS if f"closed_loop_{c}_flights" in row)
            + f" ({row['seconds']:.1f} s)")
    return rows
