"""Training protocols of the DNN scheduling reduction and per-cell seeds (NumPy only: cheap to import).

The defaults of `DNNProtocol` are the paper protocol (§4.2.2): 4 × 128 tanh, Adam lr 1e-5, batch 128,
200 epochs, ℓ2 1e-4, trained on the Γ loss of eq. 11. `PROTOCOLS` holds that preset and the variants
measured against it, among them the ẋ-loss presets "xdot" and "fast-xdot" (loss "xdot", see
`training_data.XdotLayout`) and "tdk", the ẋ loss with its rows priced in metres of touchdown.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

Schedule = Literal["constant", "onecycle", "cosine"]
Init = Literal["random", "pca"]
Loss = Literal["gamma", "xdot"]
XdotScale = Literal["spread", "touchdown"]
BackwardPrecision = Literal["auto", "float32", "bfloat16"]
SCHEDULES: tuple[str, ...] = ("constant", "onecycle", "cosine")
INITS: tuple[str, ...] = ("random", "pca")
LOSSES: tuple[str, ...] = ("gamma", "xdot")
XDOT_SCALES: tuple[str, ...] = ("spread", "touchdown")
BACKWARD_PRECISIONS: tuple[str, ...] = ("auto", "float32", "bfloat16")


@dataclass(frozen=True)
class DNNProtocol:
    """Training settings of the DNN reduction; the defaults are the paper protocol (§4.2.2).

    Parameters
    ----------
    name : str, default "paper"
        Name of the preset (cells name their protocol by it).
    epochs : int, default 200
        Passes over the fit rows.
    batch_size : int, default 128
        Rows per optimizer step.
    lr : float, default 1e-5
        Adam learning rate (peak rate of the scheduled ones).
    schedule : {"constant", "onecycle", "cosine"}, default "constant"
        "constant" (the paper), "onecycle" (linear warm-up over `warmup_fraction` of the steps from
        lr·`start_lr_fraction` to lr, then cosine down to lr·`final_lr_fraction`) or "cosine" (no warm-up).
    warmup_fraction : float, default 0.0
        Fraction of the steps spent warming up ("onecycle"), in [0, 1).
    start_lr_fraction : float, default 0.04
        Learning rate at the first step, as a fraction of lr ("onecycle").
    final_lr_fraction : float, default 1e-3
        Learning rate at the last step, as a fraction of lr (scheduled rates).
    l2 : float, default 1e-4
        λ of the penalty λ·Σ‖W‖_F² over every weight matrix.
    betas : tuple of float, default (0.9, 0.999)
        Adam's β1, β2.
    eps : float, default 1e-8
        Adam's ε.
    hidden : tuple of int, default (128, 128, 128, 128)
        Widths of the tanh hidden layers.
    init : {"random", "pca"}, default "random"
        "random" (Glorot, the paper) or "pca" (decoder = PCA components of the fit data, bypass =
        least-squares fit of the PCA scores from the normalized features, output layer zero, so
        training starts at the error of that linear-encoder PCA model).
    freeze_decoder_epochs : int, default 0
        Epochs at the start during which the decoder does not learn (with init "pca": the loss is then
        ‖θ̂ - PCA scores‖² plus a constant).
    early_stopping : bool, default False
        Hold out `holdout_fraction` of the training descents (whole trajectories, chosen with the split
        seed), stop a model when its held-out loss has not improved by `min_delta` for `patience`
        epochs and restore its best epoch.
    holdout_fraction : float, default 0.1
        Fraction of the descents held out, in (0, 1).
    patience : int, default 20
        Epochs without improvement before a model stops.
    min_delta : float, default 0.0
        Smallest decrease of the held-out loss that counts as an improvement.
    monitor_samples : int, default 16384
        Cap of the (seeded) subsample of training, held-out and validation rows on which the per-epoch
        curves are evaluated.
    eval_batch : int, default 8192
        Row chunk of those forward passes.
    loss : {"gamma", "xdot"}, default "gamma"
        Data term trained on (and monitored): "gamma" is eq. 11, mean over rows of ‖Γ̄̂ - Γ̄‖² on the
        normalized entries (the paper); "xdot" is the ẋ loss mean over rows of Σ_i ((ẋ̂_i - ẋ_i) / s_i)²,
        ẋ = A(θ)x + B_u(θ)u, with the per-state scale s_i of ``xdot_scale`` (dimensionless).
    xdot_scale : {"spread", "touchdown"}, default "spread"
        The ẋ loss's s_i: "spread", the fit rows' std or max |ẋ_i| per the cell's normalization
        (`training_data.state_scale`); "touchdown", the row sizes of ``pca-tdk-ls``
        (`lpvkit.reduction.touchdown_weighting.touchdown_row_sizes`, the position rows'
        sensitivity × `lpvkit.reduction.pca_methods.POSITION_EMPHASIS`), so that the loss prices each state's
        error in metres of touchdown (needs a descent system with trim points; `training_data.loss_layout`).
    backward_precision : {"auto", "float32", "bfloat16"}, default "auto"
        Arithmetic of the backward pass's products between hidden layers (each one's weight gradient and the
        gradient it passes down; the forward pass, the loss, the thin products and Adam stay float32):
        "float32"; "bfloat16", their operands rounded to bfloat16 and the products accumulated in float32 by
        the BLAS, each result rounded to bfloat16 (a gradient accurate to ~0.4 %; on a CPU with native bfloat16
        dot products the paper stack's step is 1.2× faster, and the paper protocol's validation losses were
        float32's to five digits, `benchmarks/train_dnn.py`); "auto", bfloat16 on such a CPU (AVX512_BF16 or
        AMX, `engine.backward_dtype`) and float32 elsewhere, CUDA included. The precision used is in each cell's
        training record.
    """

    name: str = "paper"
    epochs: int = 200
    batch_size: int = 128
    lr: float = 1e-5
    schedule: Schedule = "constant"
    warmup_fraction: float = 0.0
    start_lr_fraction: float = 0.04
    final_lr_fraction: float = 1e-3
    l2: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = 1e-8
    hidden: tuple[int, ...] = (128, 128, 128, 128)
    init: Init = "random"
    freeze_decoder_epochs: int = 0
    early_stopping: bool = False
    holdout_fraction: float = 0.1
    patience: int = 20
    min_delta: float = 0.0
    monitor_samples: int = 16384
    eval_batch: int = 8192
    loss: Loss = "gamma"
    xdot_scale: XdotScale = "spread"
    backward_precision: BackwardPrecision = "auto"

    def __post_init__(self) -> None:
        """Validate the settings so a typo in a config fails before any training."""
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {self.schedule!r}: allowed values are {', '.join(map(repr, SCHEDULES))}")
        if self.init not in INITS:
            raise ValueError(f"unknown init {self.init!r}: allowed values are {', '.join(map(repr, INITS))}")
        if self.loss not in LOSSES:
            raise ValueError(f"unknown loss {self.loss!r}: allowed values are {', '.join(map(repr, LOSSES))}")
        if self.xdot_scale not in XDOT_SCALES:
            raise ValueError(f"unknown xdot_scale {self.xdot_scale!r}: allowed values are {', '.join(map(repr, XDOT_SCALES))}")
        if self.backward_precision not in BACKWARD_PRECISIONS:
            raise ValueError(f"unknown backward_precision {self.backward_precision!r}: allowed values are "
                             f"{', '.join(map(repr, BACKWARD_PRECISIONS))}")
        if self.epochs < 1 or self.batch_size < 1 or self.lr <= 0 or self.l2 < 0:
            raise ValueError("epochs and batch_size must be >= 1, lr > 0 and l2 >= 0")
        if not 0.0 <= self.warmup_fraction < 1.0 or not 0.0 < self.holdout_fraction < 1.0:
            raise ValueError("warmup_fraction must be in [0, 1) and holdout_fraction in (0, 1)")
        if any(int(h) < 1 for h in self.hidden):
            raise ValueError(f"hidden layer widths must be >= 1, got {self.hidden}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))

    def replace(self, **changes: Any) -> DNNProtocol:
        """Return a copy with some settings changed (validated).

        Parameters
        ----------
        **changes : Any
            New values of settings, by name.

        Returns
        -------
        DNNProtocol
            The changed copy.
        """
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict.

        Returns
        -------
        dict
            Setting name to value (tuples as lists).
        """
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def lr_at(self, step: int, total_steps: int) -> float:
        """Return the learning rate of one optimizer step.

        Parameters
        ----------
        step : int
            The step, 0-based.
        total_steps : int
            Number of steps of the whole training.

        Returns
        -------
        float
            The learning rate.
        """
        if self.schedule == "constant":
            return self.lr
        warm = int(round(self.warmup_fraction * total_steps)) if self.schedule == "onecycle" else 0
        if step < warm:
            return self.lr * (self.start_lr_fraction + (1.0 - self.start_lr_fraction) * step / warm)
        progress = (step - warm) / max(total_steps - warm - 1, 1)
        floor = self.lr * self.final_lr_fraction
        return floor + 0.5 * (self.lr - floor) * (1.0 + np.cos(np.pi * min(progress, 1.0)))


PROTOCOLS: dict[str, DNNProtocol] = {
    "paper": DNNProtocol(),
    "paper-pca": DNNProtocol(name="paper-pca", init="pca"),
    "paper-es": DNNProtocol(name="paper-es", early_stopping=True),
    "fast": DNNProtocol(
        name="fast", epochs=20, batch_size=512, lr=2e-3, schedule="onecycle", warmup_fraction=0.1
    ),
    "fast-pca": DNNProtocol(
        name="fast-pca", epochs=20, batch_size=512, lr=2e-3, schedule="onecycle", warmup_fraction=0.1, init="pca",
        freeze_decoder_epochs=1,
    ),
    "fast-es": DNNProtocol(
        name="fast-es", epochs=20, batch_size=512, lr=2e-3, schedule="onecycle", warmup_fraction=0.1,
        early_stopping=True, patience=4,
    ),
    # The ẋ loss from the PCA start at 30× the paper's rate: lr 1e-5 is still far from converged after 200 epochs
    # (docs/reduction.md, "The ẋ loss"); from the Glorot start it ends above the PCA start's loss.
    "xdot": DNNProtocol(name="xdot", lr=3e-4, init="pca", loss="xdot"),
    "fast-xdot": DNNProtocol(
        name="fast-xdot", epochs=20, batch_size=512, lr=2e-3, schedule="onecycle", warmup_fraction=0.1, init="pca",
        freeze_decoder_epochs=1, loss="xdot",
    ),
    # "xdot" with each state's error priced in metres of touchdown (pca-tdk-ls's row sizes), for 20 epochs: on 8
    # training descents its minmax n_θ̂ = 5 cell landed all 8 (worst 185 m) after 20 epochs, where "xdot" landed
    # none; 60 epochs (cosine from 1e-3) lowered the loss by a quarter and not the worst touchdown (219 m).
    "tdk": DNNProtocol(name="tdk", epochs=20, lr=3e-4, init="pca", loss="xdot", xdot_scale="touchdown"),
}


def _coerce(name: str, value: Any, like: Any) -> Any:
    """Convert a config value (possibly a string from the command line) to the type of the default."""
    if isinstance(like, bool):
        if isinstance(value, str):
            if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(f"protocol setting {name} must be a boolean, got {value!r}")
            return value.lower() in ("true", "1", "yes")
        return bool(value)
    if isinstance(like, tuple):
        items = [s for s in value.split(",") if s.strip()] if isinstance(value, str) else list(value)
        kind = type(like[0]) if like else int
        return tuple(kind(s) for s in items)
    if isinstance(like, (int, float)) and not isinstance(like, bool):
        return type(like)(float(value)) if isinstance(like, int) and isinstance(value, str) else type(like)(value)
    return value


def resolve_protocol(spec: str | DNNProtocol | Mapping[str, Any] = "paper", **overrides: Any) -> DNNProtocol:
    """Return a protocol from a preset name, a DNNProtocol or a mapping (with "preset" as the base), plus overrides.

    Parameters
    ----------
    spec : str or DNNProtocol or mapping, default "paper"
        A preset name of PROTOCOLS, a protocol, or a mapping of settings with an optional "preset" (the base).
    **overrides : Any
        Settings to change; strings (from a config or the command line) are converted to the setting's type.

    Returns
    -------
    DNNProtocol
        The protocol.

    Raises
    ------
    ValueError
        For an unknown preset or setting, or an invalid value.
    """
    if isinstance(spec, DNNProtocol):
        base, settings = spec, {}
    elif isinstance(spec, str):
        if spec not in PROTOCOLS:
            raise ValueError(f"unknown DNN protocol {spec!r}: presets are {', '.join(map(repr, PROTOCOLS))}")
        base, settings = PROTOCOLS[spec], {}
    else:
        settings = dict(spec)
        base = resolve_protocol(settings.pop("preset", "paper"))
    settings.update(overrides)
    known = {f.name: getattr(base, f.name) for f in dataclasses.fields(DNNProtocol)}
    unknown = sorted(set(settings) - set(known))
    if unknown:
        raise ValueError(f"unknown DNN protocol setting(s) {unknown}: known settings are {sorted(known)}")
    return base.replace(**{k: _coerce(k, v, known[k]) for k, v in settings.items()})


def method_protocol(method: str, protocol: str | DNNProtocol | Mapping[str, Any] = "paper", **overrides: Any) -> DNNProtocol:
    """Return the protocol of a DNN method: ``protocol`` for plain "dnn", the preset for "dnn-{preset}", with the overrides.

    Parameters
    ----------
    method : str
        "dnn" or "dnn-{preset}" (a key of PROTOCOLS after the dash).
    protocol : str or DNNProtocol or mapping, default "paper"
        The protocol of the plain "dnn" method (as for `resolve_protocol`).
    **overrides : Any
        Settings to change in either (the config's ``dnn.settings``).

    Returns
    -------
    DNNProtocol
        The protocol.

    Raises
    ------
    ValueError
        If the method is not a DNN method, or as `resolve_protocol`.
    """
    if method == "dnn":
        return resolve_protocol(protocol, **overrides)
    if not method.startswith("dnn-"):
        raise ValueError(f"{method!r} is not a DNN method: expected 'dnn' or 'dnn-{{preset}}' with a preset of {', '.join(PROTOCOLS)}")
    return resolve_protocol(method[4:], **overrides)


def cell_seed(seed: int, normalization: str, n_components: int) -> int:
    """Return the training seed of cell {normalization}/n{n}: independent of which cells train together.

    It does not depend on the protocol, so protocol variants of a cell start from the same weights and
    their comparison is paired.

    Parameters
    ----------
    seed : int
        The run's base seed.
    normalization : str
        The cell's normalization kind.
    n_components : int
        The cell's n_θ̂.

    Returns
    -------
    int
        The cell's seed (32 bits).
    """
    key = zlib.crc32(f"{normalization}/n{int(n_components)}".encode())
    return int(np.random.SeedSequence([int(seed), key]).generate_state(1, np.uint32)[0])
