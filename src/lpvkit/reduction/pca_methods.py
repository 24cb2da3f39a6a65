"""The reductions fitted in one job per cell (``lpvkit reduce-pca``): one entry each, the one place to add one.

Each method is a function ``fit(embedding, system, train, n, normalization)`` of the training Π table
(`lpvkit.data.pi.PiTable`) returning a `Fit`: the reduced model (`AffineLPV` with its scheduling map)
and the fitted `PCAReducer` whose spectrum the cell reports. `shares_map_of` names the method whose
scheduling map the method keeps unchanged (pca-ls re-fits only M̂ on PCA's map): such cells share
that map's boxes (`lpvkit.cells.map_name`). A method that changes the map (e.g. a weighted PCA) leaves
it None and gets boxes of its own.

This module is light (no NumPy at import): `lpvkit.cells` and the Snakefile read `PCA_METHODS` from here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:
    from lpvkit.data.pi import PiTable
    from lpvkit.reduction.lpv_model import AffineLPV
    from lpvkit.reduction.pca import PCAReducer


class Fit(NamedTuple):
    """A fitted cell: the reduced model and the PCA reducer behind its scheduling map."""

    model: AffineLPV
    reducer: PCAReducer


def _pca(embedding: Any, gamma: Any, n: int, normalization: str) -> Fit:
    """PCA of the training Γ rows and the model of its decoder."""
    from lpvkit.reduction.lpv_model import from_pca
    from lpvkit.reduction.pca import PCAReducer

    reducer = PCAReducer(n_components=n, normalization=normalization).fit(gamma, names=embedding.names)
    return Fit(from_pca(embedding, reducer), reducer)


def fit_pca(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """The paper's PCA (§3.1): θ̂ = U_sᵀ N(Γ), M̂ from the decoder N⁻¹(U_s θ̂)."""
    return _pca(embedding, train.gamma(), n, normalization)


class _Rows(NamedTuple):
    """The training table's Γ (N, n_Π), x (N, n_x) and u (N, n_u), stacked once per fit (each a copy of N columns)."""

    gamma: Any
    x: Any
    u: Any


def _rows(system: Any, train: PiTable) -> _Rows:
    x, u = train.signals(system)
    return _Rows(train.gamma(), x, u)


def _refit_on_xdot(fit: Fit, rows: _Rows, sample_weight: Any = None) -> Fit:
    """A fit's map kept, M̂_0, M̂_i re-fitted by least squares on ẋ over the rows (every ``-ls`` method), each row
    weighted ``sample_weight`` (None: 1)."""
    from lpvkit.reduction.lpv_model import refit_least_squares

    theta_hat = fit.reducer.transform(rows.gamma)
    model = refit_least_squares(fit.model, rows.gamma, theta_hat, target="derivative", x=rows.x, u=rows.u,
                                sample_weight=sample_weight)
    return Fit(model, fit.reducer)


def fit_pca_ls(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """PCA's map, then M̂_0, M̂_i re-fitted by least squares on ẋ over the training rows (ours)."""
    rows = _rows(system, train)
    return _refit_on_xdot(_pca(embedding, rows.gamma, n, normalization), rows)


def _xdot_pca(embedding: Any, system: Any, rows: _Rows, n: int, normalization: str, center: Any = None,
              touchdown: bool = False, position_emphasis: float = 1.0) -> Fit:
    """PCA of (Γ − Π_c)·w with the ẋ weights w of `lpvkit.reduction.xdot_weighting`, and the model of its decoder.

    ``touchdown``: the rows sized by their touchdown sensitivity (`lpvkit.reduction.touchdown_weighting`), each
    signal by its RMS ("std", "none") or its largest |value| ("minmax"), instead of the ẋ rows' spread; the
    position rows ṙ weighted ``position_emphasis`` times their sensitivity (`touchdown_row_sizes`).
    """
    import numpy as np

    from lpvkit.reduction.lpv_model import derivative_from_gamma, from_pca
    from lpvkit.reduction.normalization import FixedNormalizer
    from lpvkit.reduction.pca import PCAReducer
    from lpvkit.reduction.xdot_weighting import xdot_weights

    gamma, x, u = rows
    if touchdown:  # the rows' sizes come from the trim, not from ẋ on the data
        from lpvkit.reduction.touchdown_weighting import touchdown_row_sizes

        weights = xdot_weights(embedding.entries, x, u, None, normalization,
                               row_size=touchdown_row_sizes(system, position_emphasis),
                               signal_size="max" if normalization == "minmax" else "rms")
    else:
        xdot = derivative_from_gamma(embedding.entries, gamma, x, u, np.hstack(embedding.constant_part()[:2]))
        weights = xdot_weights(embedding.entries, x, u, xdot, normalization)
    weighting = FixedNormalizer(weights, center)
    reducer = PCAReducer(n_components=n, normalization=normalization, normalizer=weighting).fit(gamma, names=embedding.names)
    return Fit(from_pca(embedding, reducer), reducer)


def trim_gamma(embedding: Any, system: Any) -> Any:
    """Γ at the system's first trim point (`System.trim_points`), the centre of the trim-preserving reductions."""
    if system.trim_points is None:
        raise ValueError(f"system {system.name!r} declares no trim points: a trim-preserving reduction needs one")
    x, u = next(iter(system.trim_points(system).values()))
    return embedding.gamma(x[None, :], u[None, :])[0]


def fit_pca_xdot(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """ẋ-weighted PCA (ours): entry j scaled by RMS(signal it multiplies) / size of its ẋ row, centred at the mean."""
    return _xdot_pca(embedding, system, _rows(system, train), n, normalization)


def fit_pca_xdot_trim(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """ẋ-weighted PCA centred at the trim's Γ (ours): θ̂ = 0 and Γ̂ = Γ exactly there, so f̂(x*, u*) = f(x*, u*)."""
    return _xdot_pca(embedding, system, _rows(system, train), n, normalization, trim_gamma(embedding, system))


def fit_pca_xdot_ls(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """The ẋ-weighted PCA's map, then M̂_0, M̂_i re-fitted by least squares on ẋ (ours, as pca-ls on PCA's map)."""
    rows = _rows(system, train)
    return _refit_on_xdot(_xdot_pca(embedding, system, rows, n, normalization), rows)


def fit_pca_td(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """Touchdown-weighted PCA (ours): entry j scaled by size(signal it multiplies) × touchdown shift per unit of its ẋ row."""
    return _xdot_pca(embedding, system, _rows(system, train), n, normalization, touchdown=True)


def fit_pca_td_ls(embedding: Any, system: Any, train: PiTable, n: int, normalization: str) -> Fit:
    """The touchdown-weighted PCA's map, then M̂_0, M̂_i re-fitted by least squares on ẋ (ours, as pca-xdot-ls)."""
    rows = _rows(system, train)
    return _refit_on_xdot(_xdot_pca(embedding, system, rows, n, normalization, touchdown=True), rows)


POSITION_EMPHASIS = 7.0
"""The factor on the position rows' touchdown sensitivity in ``pca-tdk-ls``'s map: the value with the smallest worst
touchdown over both norms on 8 training descents at n_θ̂ = 10 (docs/reduction.md, scripts/scan_position_emphasis.py)."""


def fit_pca_tdk_ls(embedding: Any, system: Any, train: PiTable, n: int, normalization: str,
                   position_emphasis: float = POSITION_EMPHASIS) -> Fit:
    """pca-td-ls with the position rows ṙ weighted more than their touchdown sensitivity in the map (ours).

    The position rows' errors (the heading-dependent R(η)v) swing through every turn, so a constant error
    understates what the map must resolve there (`lpvkit.reduction.touchdown_weighting`). ``position_emphasis``:
    the factor.
    """
    rows = _rows(system, train)
    return _refit_on_xdot(_xdot_pca(embedding, system, rows, n, normalization, touchdown=True,
                                    position_emphasis=position_emphasis), rows)


def _block_pca(embedding: Any, system: Any, rows: _Rows, n: int, normalization: str, position_emphasis: float) -> Fit:
    """Block PCA (`lpvkit.reduction.block_pca`) of pca-tdk-ls's weighted Γ, and the model of its decoder."""
    from lpvkit.reduction.block_pca import block_pca, entry_blocks
    from lpvkit.reduction.lpv_model import from_pca
    from lpvkit.reduction.pca import BLOCK_ROWS, gram, normalized_blocks

    reducer = _xdot_pca(embedding, system, rows, n, normalization, touchdown=True, position_emphasis=position_emphasis).reducer
    G = gram(normalized_blocks(rows.gamma, reducer.normalizer_, BLOCK_ROWS), len(embedding.names))  # no normalized copy of Π
    reducer.components_, _ = block_pca(G, entry_blocks(embedding, system), n)
    return Fit(from_pca(embedding, reducer), reducer)


def fit_pca_tdkb_ls(embedding: Any, system: Any, train: PiTable, n: int, normalization: str,
                    position_emphasis: float = POSITION_EMPHASIS) -> Fit:
    """pca-tdk-ls's weights, each component confined to the kinematic or the dynamic rows, then M̂ re-fitted on ẋ (ours).

    Block PCA (`lpvkit.reduction.block_pca`): a heading change then moves only the kinematics' θ̂, as in the
    exact model, instead of every row's.
    """
    rows = _rows(system, train)
    return _refit_on_xdot(_block_pca(embedding, system, rows, n, normalization, position_emphasis), rows)


TRIM_WEIGHT = 3.0
"""w of the trim-held re-fit: its trim rows together weigh w² times the training rows (each of the K rows w²·N/K).
Chosen on 8 training descents at n_θ̂ = 5, worst touchdown over both norms, among w = 0, 1, 2, 3, 5, 10, 30
(docs/reduction.md, "Trim-held re-fit")."""


def trim_held_refit(fit: Fit, embedding: Any, system: Any, rows: _Rows, weight: float = TRIM_WEIGHT) -> Fit:
    """A fit's map kept, M̂ re-fitted on ẋ over the training rows and the system's trim family (`System.trim_family`).

    The trim rows (steady glides and turns over the envelope) are appended to the training rows, each with weight
    w²·N/K, so that together they weigh w² times the N training rows: the re-fit then nearly holds f̂ = f there,
    so the reduced model's steady flights (its glide speed at every altitude, its turns) are the exact model's.

    Parameters
    ----------
    fit : Fit
        The fit whose scheduling map is kept.
    embedding : Embedding
        Its embedding (Γ of the trim rows).
    system : System
        The exact model, with a trim family.
    rows : _Rows
        The training rows.
    weight : float
        w (`TRIM_WEIGHT`), > 0.

    Returns
    -------
    Fit
        The re-fitted model and the fit's reducer.

    Raises
    ------
    ValueError
        If the system has no trim family or the weight is not a finite number > 0.
    """
    import numpy as np

    if system.trim_family is None:
        raise ValueError(f"system {system.name!r} declares no trim family: a trim-held re-fit needs one (System.trim_family)")
    if not (np.isfinite(weight) and weight > 0):
        raise ValueError(f"the trim weight must be a finite number > 0, got {weight}")
    trim_x, trim_u = system.trim_family(system)
    n_rows, n_trims = rows.x.shape[0], trim_x.shape[0]
    stacked = _Rows(np.vstack([rows.gamma, embedding.gamma(trim_x, trim_u)]), np.vstack([rows.x, trim_x]), np.vstack([rows.u, trim_u]))
    sample_weight = np.concatenate([np.ones(n_rows), np.full(n_trims, weight**2 * n_rows / n_trims)])
    return _refit_on_xdot(fit, stacked, sample_weight)


def fit_pca_tdkbt_ls(embedding: Any, system: Any, train: PiTable, n: int, normalization: str,
                     position_emphasis: float = POSITION_EMPHASIS, weight: float = TRIM_WEIGHT) -> Fit:
    """pca-tdkb-ls's block PCA, then M̂ re-fitted on ẋ holding the system's steady glides and turns (ours).

    `trim_held_refit`: the ẋ least squares of every ``-ls`` method with the trim family's rows weighted in.
    """
    rows = _rows(system, train)
    return trim_held_refit(_block_pca(embedding, system, rows, n, normalization, position_emphasis), embedding, system, rows, weight)


@dataclass(frozen=True)
class PCAMethod:
    """A reduction method fitted by reduce-pca: its fit, the method whose map it keeps (if any), its embedding route.

    `route` None fits the sweep's embedding (config ``embedding.route``); a route name fits that
    factorization instead (its Γ evaluated from the Π table's x, u: `PiTable.in_route`).
    """

    fit: Callable[..., Fit]
    shares_map_of: str | None = None
    route: str | None = None


GRAVITY_ATTITUDE = "gravity-attitude"
PCA_REGISTRY: dict[str, PCAMethod] = {
    "pca": PCAMethod(fit_pca),
    "pca-ls": PCAMethod(fit_pca_ls, shares_map_of="pca"),
    "pca-xdot": PCAMethod(fit_pca_xdot),
    "pca-xdot-ls": PCAMethod(fit_pca_xdot_ls, shares_map_of="pca-xdot"),
    "pca-xdot-trim": PCAMethod(fit_pca_xdot_trim),
    # Weighted by each entry's effect on the touchdown point (a descent system with a trim: the GPRV).
    "pca-td": PCAMethod(fit_pca_td),
    "pca-td-ls": PCAMethod(fit_pca_td_ls, shares_map_of="pca-td"),
    "pca-tdk-ls": PCAMethod(fit_pca_tdk_ls),  # its own map: the position rows emphasised
    # The same reductions of the GPRV's "gravity-attitude" factorization (gravity through the attitude, not r).
    "pca-ga": PCAMethod(fit_pca, route=GRAVITY_ATTITUDE),
    "pca-ls-ga": PCAMethod(fit_pca_ls, shares_map_of="pca-ga", route=GRAVITY_ATTITUDE),
    "pca-xdot-ga": PCAMethod(fit_pca_xdot, route=GRAVITY_ATTITUDE),
    "pca-xdot-ls-ga": PCAMethod(fit_pca_xdot_ls, shares_map_of="pca-xdot-ga", route=GRAVITY_ATTITUDE),
    "pca-tdkb-ls-ga": PCAMethod(fit_pca_tdkb_ls, route=GRAVITY_ATTITUDE),  # block PCA of pca-tdk-ls's weights
    "pca-tdkbt-ls-ga": PCAMethod(fit_pca_tdkbt_ls, shares_map_of="pca-tdkb-ls-ga", route=GRAVITY_ATTITUDE),  # + trims held
}
PCA_METHODS: tuple[str, ...] = tuple(PCA_REGISTRY)


def fit_cell(method: str, system: Any, train: PiTable, n: int, normalization: str, route: str = "physical",
             embedding: Any = None) -> Fit:
    """Fit one cell of a registered method: on its own route if it has one (else ``route``), the model named ``method``.

    Parameters
    ----------
    method : str
        A key of `PCA_REGISTRY`.
    system : System
        The system reduced.
    train : PiTable
        The training Π table (its Γ columns are re-evaluated when the method's route is another).
    n : int
        n_θ̂, the number of components kept.
    normalization : {"std", "minmax", "none"}
        The cell's normalization.
    route : str
        The sweep's embedding route (config ``embedding.route``), used unless the method names its own.
    embedding : Embedding, optional
        The embedding on the method's route, if the caller has it already (None: built here).

    Returns
    -------
    Fit
        The model (method ``method``, on its embedding) and the fitted reducer.
    """
    entry = PCA_REGISTRY[method]
    if embedding is None:
        embedding = system.embedding(entry.route or route)
    model, reducer = entry.fit(embedding, system, train.in_route(embedding, system), n, normalization)
    return Fit(model if model.method == method else model.replace(model.M0, model.M, method), reducer)
