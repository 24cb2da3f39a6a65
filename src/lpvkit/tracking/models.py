"""A cell's reduced model as an MLflow model, logged in the cell's run under the cell's name (pca-minmax-n3).

Both flavours predict θ̂ = ψ̂(x, u), the reduced scheduling variables (N, n), from rows of states and
inputs; the matrices follow from `lpvkit.load_model(cell).matrices(θ̂)` (or M0, M in model.npz):

- PCA cells (pca, pca-ls): an `mlflow.pyfunc` model, `ScheduleModel`, wrapping `lpvkit.load_model`
  on the logged model.npz, saved as code (`pyfunc_code.py`, nothing pickled). Input: a DataFrame with the
  system's state and input columns (r_x, ..., delta_r); output: θ̂ as a float64 array. Loading it needs lpvkit
  (the PCA map evaluates Γ(x, u)).
- DNN cells: the encoder as a torch module (`encoder.SchedulingEncoder`, pt2 format) through
  `mlflow.pytorch`. Input: a float64 tensor of rows [x u] in the system's column order; output θ̂.
  Loading it needs torch only.

Requirements are given explicitly (pinned to the versions installed here): MLflow's inference of
them costs seconds per model.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

import mlflow
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from lpvkit.cells import is_dnn
from lpvkit.reduction import load_model
from lpvkit.systems import get_system

from .review import model_name

EXAMPLE_ROWS = 5
CHECK_ROWS = 4096
PYFUNC_REQUIREMENTS = ("mlflow", "lpvkit", "numpy", "scipy", "sympy", "numba", "scikit-learn", "pandas")
PYTORCH_REQUIREMENTS = ("mlflow", "torch", "numpy")
PYFUNC_CODE = Path(__file__).with_name("pyfunc_code.py")


@dataclass(frozen=True)
class LoggedCellModel:
    """Where a cell's model went: its MLflow model URI and id, flavour, and the torch encoder's largest error (DNN)."""

    model_uri: str
    model_id: str
    flavor: str
    encoder_error: float | None = None


@functools.cache
def _pinned(distributions: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"{name}=={version(name).split('+')[0]}" for name in distributions)


def pinned(distributions: tuple[str, ...]) -> list[str]:
    """pip requirements 'name==version' for installed distributions (local labels such as +cpu dropped; read once
    per process: each lookup parses the distribution's metadata)."""
    return list(_pinned(distributions))


def scan_installed_packages(system: str | None = None) -> None:
    """Read, once per process, what logging a model reads on its first call: the installed packages' metadata.

    MLflow checks a model's requirements against the installed packages through a map of every installed
    package's modules that it builds on first use (0.7 s here, each tracking job the first time it logs a model),
    and `pinned` reads our requirements' versions. The preload server calls this before it forks the tracking
    jobs (`lpvkit.preload_server.DEFERRED_GROUPS`). The map is MLflow's private state: with an MLflow that
    builds it elsewhere, only our versions are read here and each job builds the map itself, as before.

    Parameters
    ----------
    system : str, optional
        The run's system, which the server passes to every function it preloads; the packages do not depend on it.
    """
    from mlflow.utils import requirements_utils

    pinned(PYFUNC_REQUIREMENTS)
    pinned(PYTORCH_REQUIREMENTS)
    build_map = getattr(requirements_utils, "_init_packages_to_modules_map", None)
    if build_map is not None:
        build_map()


def input_columns(system_name: str) -> list[str]:
    """The model input columns: the system's states, then its inputs."""
    system = get_system(system_name)
    return [*system.state_names, *system.input_names]


def example_rows(pi_table: Path | str, columns: list[str], rows: int) -> pd.DataFrame:
    """The first `rows` rows of the named columns of a Π table (the models' input example)."""
    import pyarrow.parquet as pq

    table = pq.ParquetFile(pi_table).iter_batches(batch_size=rows, columns=columns)
    return next(table).to_pandas().astype(np.float64)


class ScheduleModel(mlflow.pyfunc.PythonModel):
    """θ̂ = ψ̂(x, u) of a saved lpvkit model (artifact "model": its model.npz)."""

    def load_context(self, context: mlflow.pyfunc.PythonModelContext) -> None:
        """Load the model folder holding the model.npz artifact, and its input columns."""
        self.model = load_model(Path(context.artifacts["model"]).parent)
        system = get_system(self.model.system_name)
        self.states, self.inputs = list(system.state_names), list(system.input_names)

    def predict(self, context: Any, model_input: pd.DataFrame, params: dict[str, Any] | None = None) -> NDArray[np.float64]:
        """θ̂ (N, n) for a DataFrame with the state and input columns."""
        missing = [c for c in (*self.states, *self.inputs) if c not in model_input.columns]
        if missing:
            raise ValueError(f"the input lacks the columns {', '.join(missing)}")
        x = model_input[self.states].to_numpy(dtype=np.float64)
        u = model_input[self.inputs].to_numpy(dtype=np.float64)
        return self.model.schedule(x, u)


def log_pca_model(cell: Path, example: pd.DataFrame, metadata: dict[str, Any], name: str) -> LoggedCellModel:
    """Log the pyfunc ScheduleModel of a PCA cell into the active run, checked on the input example."""
    from mlflow.models import infer_signature

    model = load_model(cell)
    states = example.iloc[:, :model.n_x].to_numpy()
    theta = model.schedule(states, example.iloc[:, model.n_x:].to_numpy())
    info = mlflow.pyfunc.log_model(
        name=name, python_model=str(PYFUNC_CODE), artifacts={"model": str(cell / "model.npz")},
        input_example=example, signature=infer_signature(example, theta), pip_requirements=pinned(PYFUNC_REQUIREMENTS),
        metadata=metadata,
    )
    return LoggedCellModel(info.model_uri, info.model_id, "pyfunc")


def log_dnn_model(cell: Path, example: pd.DataFrame, check: NDArray[np.float64], metadata: dict[str, Any],
                  name: str) -> LoggedCellModel:
    """Log the torch encoder of a DNN cell into the active run, after checking it against the NumPy map on `check` rows."""
    import mlflow.pytorch
    from mlflow.models import infer_signature

    from .encoder import SchedulingEncoder, check_encoder, encoder_output

    scheduling_map = load_model(cell).scheduling_map
    module = SchedulingEncoder(scheduling_map).eval()
    error = check_encoder(module, scheduling_map, check)
    rows = np.array(example, dtype=np.float64)  # a writable copy: torch warns on read-only arrays
    info = mlflow.pytorch.log_model(
        module, name=name, input_example=rows, signature=infer_signature(rows, encoder_output(module, rows)),
        pip_requirements=pinned(PYTORCH_REQUIREMENTS), metadata=metadata,
    )
    return LoggedCellModel(info.model_uri, info.model_id, "pytorch", error)


def log_cell_model(cell: Path | str, name: str, method: str, system_name: str, pi_validation: Path | str) -> LoggedCellModel:
    """Log a cell's model (pyfunc for PCA cells, pytorch for DNN cells) into the active MLflow run.

    The input example is the first rows of the validation Π table; a DNN encoder is checked on up to
    CHECK_ROWS of its rows.
    """
    cell = Path(cell)
    columns = input_columns(system_name)
    rows = example_rows(pi_validation, columns, CHECK_ROWS)
    metadata = {"cell": name, "input_columns": columns, "output": "theta_hat = psi_hat(x, u), (N, n)"}
    if is_dnn(method):
        return log_dnn_model(cell, rows.head(EXAMPLE_ROWS), rows.to_numpy(dtype=np.float64), metadata, model_name(name))
    return log_pca_model(cell, rows.head(EXAMPLE_ROWS), metadata, model_name(name))
