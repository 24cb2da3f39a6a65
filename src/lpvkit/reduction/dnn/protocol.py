"""Training protocols of the DNN scheduling reduction and per-cell seeds (NumPy only: cheap to import).

The defaults of `DNNProtocol` are the paper protocol (§4.2.2): 4 × 128 tanh, Adam lr 1e-5, batch 128,
200 epochs, ℓ2 1e-4. `PROTOCOLS` holds that preset and the variants measured against it.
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
SCHEDULES: tuple[str, ...] = ("constant", "onecycle", "cosine")
INITS: tuple[str, ...] = ("random", "pca")


@dataclass(frozen=True)
class DNNProtocol:
    """Training settings of the DNN reduction; the defaults are the paper protocol (§4.2.2).

    `schedule`: "constant" (the paper), "onecycle" (linear warm-up over `warmup_fraction` of the steps
    from lr·`start_lr_fraction` to lr, then cosine down to lr·`final_lr_fraction`) or "cosine" (no
    warm-up). `init`: "random" (Glorot, the paper) or "pca" (decoder = PCA components of the fit data,
    bypass = least-squares fit of the PCA scores from the normalized features, output layer zero, so
    training starts at the error of that linear-encoder PCA model; the decoder is then frozen for
    `freeze_decoder_epochs`, during which the loss is ‖θ̂ - PCA scores‖² plus a constant).
    `early_stopping`: hold out `holdout_fraction` of the training descents (whole trajectories, chosen
    with the split seed), stop a model when its held-out loss has not improved by `min_delta` for
    `patience` epochs and restore its best epoch. `monitor_samples` caps the (seeded) subsample of the
    validation and held-out data on which the per-epoch curves are evaluated; `eval_batch` is the
    chunk size of those forward passes.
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

    def __post_init__(self) -> None:
        """Validate the settings so a typo in a config fails before any training."""
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {self.schedule!r}: allowed values are {', '.join(map(repr, SCHEDULES))}")
        if self.init not in INITS:
            raise ValueError(f"unknown init {self.init!r}: allowed values are {', '.join(map(repr, INITS))}")
        if self.epochs < 1 or self.batch_size < 1 or self.lr <= 0 or self.l2 < 0:
            raise ValueError("epochs and batch_size must be >= 1, lr > 0 and l2 >= 0")
        if not 0.0 <= self.warmup_fraction < 1.0 or not 0.0 < self.holdout_fraction < 1.0:
            raise ValueError("warmup_fraction must be in [0, 1) and holdout_fraction in (0, 1)")
        if any(int(h) < 1 for h in self.hidden):
            raise ValueError(f"hidden layer widths must be >= 1, got {self.hidden}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))

    def replace(self, **changes: Any) -> DNNProtocol:
        """Return a copy with some settings changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def lr_at(self, step: int, total_steps: int) -> float:
        """Return the learning rate of optimizer step `step` (0-based) out of `total_steps`."""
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
    """Return a protocol from a preset name, a DNNProtocol or a mapping (with "preset" as the base), plus overrides."""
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


def cell_seed(seed: int, normalization: str, n_components: int) -> int:
    """Return the training seed of cell {normalization}/n{n}: independent of which cells train together.

    It does not depend on the protocol, so protocol variants of a cell start from the same weights and
    their comparison is paired.
    """
    key = zlib.crc32(f"{normalization}/n{int(n_components)}".encode())
    return int(np.random.SeedSequence([int(seed), key]).generate_state(1, np.uint32)[0])
