"""The DNN scheduling reduction (paper §3.2 and §4.2.2): protocol, engine, estimator and the train-dnn command.

Names are exported lazily (PEP 562), so importing this package, as the command line does, loads
neither torch nor scikit-learn.
"""

from importlib import import_module

_EXPORTS = {
    "DNNProtocol": "protocol",
    "INITS": "protocol",
    "PROTOCOLS": "protocol",
    "SCHEDULES": "protocol",
    "cell_seed": "protocol",
    "resolve_protocol": "protocol",
    "GPRV_ANGLE_COLUMNS": "estimator",
    "features": "estimator",
    "DNNSchedulingMap": "estimator",
    "fit_input_normalizer": "estimator",
    "DNNReducer": "estimator",
    "fit_many": "estimator",
    "from_dnn": "estimator",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """Import a lazily exported name from the module that defines it."""
    if name in _EXPORTS:
        return getattr(import_module(f"lpvkit.reduction.dnn.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lpvkit.reduction.dnn' has no attribute {name!r}")
