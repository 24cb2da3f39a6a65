"""The DNN scheduling reduction (paper §3.2 and §4.2.2), one job per module.

- `protocol`: the training settings (`DNNProtocol`), their presets (`PROTOCOLS`) and per-cell seeds.
- `forward`: the network as a function (features φ, input normalization, tanh layers, output plus
  bypass, affine decoder), once in NumPy and once in torch; every evaluation of a DNN map uses it.
- `scheduling_map`: `DNNSchedulingMap`, the saved encoder (map kind "dnn"), NumPy only.
- `weights`: one network's weights: its spec, the seeded Glorot or PCA start, the trained result.
- `training_data`: normalized tables, held-out descents and monitored rows of a stack, and the ẋ
  loss's layout and per-row weights (`XdotLayout`) (NumPy).
- `engine`: the torch training engine (threads and device, the stacked network and its hand-written
  backward, fused Adam, the CUDA-graph step, `train_stack`).
- `estimator`: `DNNReducer` (scikit-learn), `fit_many` (reducers trained as one stack), `from_dnn`.
- `stack`: the stack cache of ``train-dnn`` (a cell's request, taking a stacked cell, the manifest).
- `cli`: the ``train-dnn`` command.

Imports run one way (no cycle): protocol, forward → scheduling_map, weights, training_data → engine →
estimator → cli (engine and estimator only inside the functions that train). Names are exported
lazily (PEP 562), so importing this package, as the command line does, loads neither torch nor
scikit-learn.
"""

from importlib import import_module

_EXPORTS = {
    "DNNProtocol": "protocol",
    "INITS": "protocol",
    "LOSSES": "protocol",
    "PROTOCOLS": "protocol",
    "SCHEDULES": "protocol",
    "cell_seed": "protocol",
    "resolve_protocol": "protocol",
    "GPRV_ANGLE_COLUMNS": "forward",
    "features": "forward",
    "DNNSchedulingMap": "scheduling_map",
    "fit_input_normalizer": "training_data",
    "XdotLayout": "training_data",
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
