"""Scheduling-dimension reduction: normalizers, the PCA and DNN reducers, and the reduced affine LPV model.

Names are imported lazily (PEP 562) so that ``lpvkit.reduction.cli`` and the command line stay fast:
scikit-learn and scipy load only when a reducer or model is used; torch only when a DNN is trained.
"""

from importlib import import_module

# The vocabularies other stages name cells by (lpvkit.cells), defined here so that naming them is cheap.
NORMALIZATION_KINDS: tuple[str, ...] = ("std", "minmax", "none")  # normalization of Π (paper Remark 1; "none": raw)
PAPER_NORMALIZATIONS: tuple[str, ...] = ("std", "minmax")  # the paper's two (the default sweep and DNN cells)


def check_kind(kind: str, parameter: str | None = None) -> str:
    """Return `kind` if it is a known normalization, else raise ValueError naming the allowed ones.

    Parameters
    ----------
    kind : str
        The normalization to check, one of `NORMALIZATION_KINDS`.
    parameter : str, optional
        The name of the parameter that holds `kind`, named in the error message.

    Returns
    -------
    str
        `kind`, unchanged.

    Raises
    ------
    ValueError
        If `kind` is not in `NORMALIZATION_KINDS`.
    """
    if kind not in NORMALIZATION_KINDS:
        where = f" (parameter {parameter})" if parameter else ""
        raise ValueError(f"unknown normalization {kind!r}{where}; allowed: {', '.join(map(repr, NORMALIZATION_KINDS))}")
    return kind


_EXPORTS = {
    "PCA_METHODS": "pca_methods",  # the reductions fitted one job per cell: paper §3.1, and its LS re-fit
    "SCHEDULING_MAPS": "scheduling_map",
    "AffineLPV": "lpv_model",
    "PCASchedulingMap": "scheduling_map",
    "SchedulingMap": "scheduling_map",
    "entry_positions": "lpv_model",
    "from_pca": "lpv_model",
    "refit_least_squares": "lpv_model",
    "scheduling_map_from_arrays": "scheduling_map",
    "DNNReducer": "dnn.estimator",
    "DNNSchedulingMap": "dnn.scheduling_map",
    "from_dnn": "dnn.estimator",
    "DNNProtocol": "dnn.protocol",
    "PROTOCOLS": "dnn.protocol",
    "resolve_protocol": "dnn.protocol",
    "FORMAT_VERSION": "model_io",
    "ModelFormatError": "model_io",
    "load_model": "model_io",
    "save_model": "model_io",
    "Normalizer": "normalization",
    "SOLVERS": "pca",
    "PCAReducer": "pca",
}

__all__ = sorted([*_EXPORTS, "NORMALIZATION_KINDS", "PAPER_NORMALIZATIONS", "check_kind"])


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"lpvkit.reduction.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lpvkit.reduction' has no attribute {name!r}")
