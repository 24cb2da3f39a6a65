"""The tracking store: which URI, and the one init step that creates the store, experiment and parent run.

Two races of MLflow 3 (docs: /work/shared/design/workflow.md) decide the shape of this module: several
processes creating a fresh sqlite store at once crash in the schema migration, and two processes
creating the same experiment at once can send a run to the Default experiment. So `init_store` runs
once (Snakemake rule ``mlflow_init``) before every logging job; it writes `experiment.json`
(`StoreInfo`), and the logging jobs only read it and log to the experiment id it names. It also sets
the experiment's review tags (`review.experiment_tags`: its kind, description and review view).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlparse

from lpvkit.io import read_json, write_json

from .retry import RetryingClient
from .review import experiment_tags, source_tags

if TYPE_CHECKING:
    from mlflow.entities import Run

ENV_URI = "MLFLOW_TRACKING_URI"
DEFAULT_DB = "mlflow.db"
STORE_FILE = Path("mlflow") / "experiment.json"  # under the results folder: what track-init writes
DEFAULT_ARTIFACTS = "mlartifacts"
REMOTE_SCHEMES = ("http", "https", "databricks")
KIND_TAG = "lpvkit.kind"
SWEEP_TAG = "lpvkit.sweep"
PARENT_TAG = "mlflow.parentRunId"
COLUMNS_TAG = "lpvkit.summary_columns"
"""A cell run's summary columns beyond the fixed ones (trims, controller), comma-separated: `lpvkit compare` lists a
column that is empty in every cell (a metric is never logged as None) as summary.csv does."""


@dataclass(frozen=True)
class StoreInfo:
    """What a logging job needs to find its experiment and parent run (the content of experiment.json)."""

    tracking_uri: str
    experiment_id: str
    experiment_name: str
    artifact_location: str
    sweep_run_id: str
    sweep_name: str

    def write(self, path: Path | str) -> Path:
        """Write the info as JSON, atomically."""
        return write_json(path, asdict(self))

    @classmethod
    def read(cls, path: Path | str) -> StoreInfo:
        """Read experiment.json; the env MLFLOW_TRACKING_URI, when set, must name the same store."""
        info = cls(**read_json(path))
        env = os.environ.get(ENV_URI)
        if env and absolute_uri(env) != info.tracking_uri:
            raise ValueError(
                f"{path} was written for the store {info.tracking_uri}, but {ENV_URI} is {env}: rerun track-init "
                f"(snakemake -R {path}) to create the experiment in that store"
            )
        return info


def resolve_tracking_uri(configured: str | None, results: Path | str) -> str:
    """The tracking URI: env MLFLOW_TRACKING_URI, else the configured one, else sqlite:///<results>/mlflow.db."""
    return os.environ.get(ENV_URI) or configured or f"sqlite:///{Path(results) / DEFAULT_DB}"


def store_file(results: Path | str) -> Path:
    """The experiment.json of a results folder: the store, experiment and sweep run its workflow run logs to.

    Parameters
    ----------
    results : Path or str
        A config's results folder (`lpvkit.configuration.results_folder`).

    Returns
    -------
    Path
        ``<results>/mlflow/experiment.json`` (rule mlflow_init writes it).
    """
    return Path(results) / STORE_FILE


def store_name(uri: str) -> str:
    """A store as people read it: a local sqlite store by its file (relative to the working directory where it
    lies under it), any other store by its URI.

    Parameters
    ----------
    uri : str
        Tracking URI.

    Returns
    -------
    str
        E.g. ``results/quick/mlflow.db``.
    """
    path = sqlite_file(uri)
    if path is None:
        return uri
    try:
        return str(path.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def local_stores(root: Path | str, depth: int = 2) -> list[Path]:
    """The local sqlite stores of the results folders at and below `root`: ``root/mlflow.db``, ``root/*/mlflow.db``, ...

    Parameters
    ----------
    root : Path or str
        The default config's results folder, below which the other configs' results folders lie.
    depth : int
        How many folder levels below `root` to look (``results/robot_arm``: 1).

    Returns
    -------
    list of Path
        The store files found, shallowest first, then by name.
    """
    root = Path(root)
    return [path for level in range(depth + 1) for path in sorted(root.glob("/".join(["*"] * level + [DEFAULT_DB])))
            if path.is_file()]


def is_remote(uri: str) -> bool:
    """Whether the URI names a tracking server (which then also chooses where artifacts go)."""
    return urlparse(uri).scheme in REMOTE_SCHEMES


def absolute_uri(uri: str) -> str:
    """The URI with a relative sqlite path made absolute, so it names the same store from any folder."""
    prefix = "sqlite:///"
    if uri.startswith(prefix) and not uri.startswith(prefix + "/") and uri[len(prefix):] != ":memory:":
        return prefix + str(Path(uri[len(prefix):]).resolve())
    return uri


def artifact_location(uri: str, configured: str | None, results: Path | str) -> str | None:
    """Where the experiment keeps artifacts: the configured folder or URI, else <results>/mlartifacts.

    A relative folder is relative to the results folder. For a tracking server without a configured
    location this is None: the server's own artifact root.
    """
    if configured and "://" in configured:
        return configured
    if configured:
        folder = Path(configured)
        return (folder if folder.is_absolute() else Path(results) / folder).resolve().as_uri()
    return None if is_remote(uri) else (Path(results) / DEFAULT_ARTIFACTS).resolve().as_uri()


def client(uri: str) -> RetryingClient:
    """An MlflowClient on the store whose calls are retried on a lost race or a busy database (`retry`).

    mlflow is imported only here: it takes seconds to import. A local SQLite store that does not exist yet
    starts as a copy of an empty one (`seed_sqlite_store`).
    """
    seed_sqlite_store(uri)
    return RetryingClient(uri)


def sqlite_file(uri: str) -> Path | None:
    """The database file of a local SQLite tracking URI (made absolute), None for any other store."""
    prefix = "sqlite:///"
    if not uri.startswith(prefix):
        return None
    path = uri[len(prefix):].split("?", 1)[0]
    return None if path in ("", ":memory:") else Path(path).resolve()


def seed_sqlite_store(uri: str) -> None:
    """Start a new local SQLite store as a copy of an empty one, if `uri` names one whose file does not exist.

    MLflow builds a new store by running its ~70 schema migrations (1.5 s on the project's machine, in every
    `mlflow_init` and in every test that makes a store); the empty store is built that way once per MLflow
    version (`empty_store`) and copied. The copy has MLflow's tables and schema version and no experiment:
    MLflow adds the Default experiment, with its artifact location, when it opens the store. The copy is put
    in place with a hard link, which never replaces a store made meanwhile. Where the copy cannot be made,
    nothing is done and MLflow builds the store itself.
    """
    import sqlite3

    path = sqlite_file(uri)
    if path is None or path.exists():
        return
    seed = path.with_name(f".{path.name}.{os.getpid()}.seed")
    try:
        template = empty_store()
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(template, seed)
        with contextlib.suppress(FileExistsError):
            os.link(seed, path)
    except (OSError, sqlite3.Error):
        pass
    finally:
        seed.unlink(missing_ok=True)


def empty_store() -> Path:
    """An MLflow SQLite store with every table and no experiment, built once per MLflow version in lpvkit's cache
    folder (``mlflow-<version>-empty-store.db``; `lpvkit.user_cache.cache_dir`)."""
    import sqlite3
    import tempfile

    import mlflow
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    from lpvkit.user_cache import cache_dir

    path = cache_dir() / f"mlflow-{mlflow.__version__}-empty-store.db"
    if path.is_file():
        return path
    folder = Path(tempfile.mkdtemp(prefix=".mlflow-store-", dir=path.parent))
    try:
        database = folder / "store.db"
        SqlAlchemyStore(f"sqlite:///{database}", str(folder)).engine.dispose()  # migrated, with the Default experiment
        with contextlib.closing(sqlite3.connect(database)) as connection, connection:
            connection.execute("DELETE FROM experiments")  # MLflow adds Default, with the store's own location, on open
        os.replace(database, path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return path


@contextlib.contextmanager
def fluent_uri(uri: str) -> Iterator[None]:
    """Point MLflow's fluent API (mlflow.start_run, log_model, search_runs) at `uri` for the block.

    mlflow.set_tracking_uri also sets MLFLOW_TRACKING_URI in the process environment; both are put back
    afterwards, so logging one store never redirects a later lookup (or a child process) in this process.
    """
    import mlflow

    saved_env = os.environ.get(ENV_URI)
    previous = mlflow.get_tracking_uri() if mlflow.is_tracking_uri_set() else None
    mlflow.set_tracking_uri(uri)
    try:
        yield
    finally:
        mlflow.set_tracking_uri(previous)
        if saved_env is None:
            os.environ.pop(ENV_URI, None)
        else:
            os.environ[ENV_URI] = saved_env


def _experiment_id(mlflow_client: RetryingClient, name: str, location: str | None) -> str:
    """The id of the experiment `name`, created (or restored from deleted) when needed."""
    from mlflow.entities import LifecycleStage

    experiment = mlflow_client.get_experiment_by_name(name)
    if experiment is None:
        return mlflow_client.create_experiment(name, artifact_location=location, tags={KIND_TAG: "sweep-experiment"})
    if experiment.lifecycle_stage == LifecycleStage.DELETED:
        mlflow_client.restore_experiment(experiment.experiment_id)
    return experiment.experiment_id


def sweep_runs(mlflow_client: RetryingClient, experiment_id: str, sweep_name: str) -> list[Run]:
    """The active parent runs named `sweep_name` in the experiment, oldest first."""
    found = mlflow_client.search_runs(
        [experiment_id],
        f"tags.`{KIND_TAG}` = 'sweep' and tags.`{SWEEP_TAG}` = '{quoted(sweep_name)}'",
        order_by=["attributes.start_time ASC"],
    )
    return list(found)


def quoted(value: str) -> str:
    """A value checked to be safe inside a single-quoted MLflow filter string."""
    if "'" in value or "\\" in value:
        raise ValueError(f"{value!r}: quotes and backslashes are not allowed in experiment, sweep or cell names")
    return value


def find_store(uri: str, experiment: str, sweep_name: str) -> StoreInfo:
    """Look up (never create) the experiment and its sweep run, e.g. on a shared tracking server."""
    uri = absolute_uri(uri)
    mlflow_client = client(uri)
    found = mlflow_client.get_experiment_by_name(quoted(experiment))
    if found is None:
        raise ValueError(f"no experiment {experiment!r} in the store {uri}")
    runs = sweep_runs(mlflow_client, found.experiment_id, sweep_name)
    if not runs:
        raise ValueError(f"no sweep run {sweep_name!r} in the experiment {experiment!r} of {uri}")
    return StoreInfo(uri, found.experiment_id, experiment, found.artifact_location, runs[0].info.run_id, sweep_name)


def init_store(uri: str, experiment: str, sweep_name: str, location: str | None, tags: dict[str, Any] | None = None) -> StoreInfo:
    """Create (or find) the store, the experiment and its parent sweep run; idempotent.

    The parent run is created FINISHED: cell runs point at it with mlflow.parentRunId and the sweep's
    artifacts are added later (`lpvkit.tracking.sweep`); MLflow accepts both on a finished run.
    """
    uri = absolute_uri(uri)
    if not experiment.strip() or not sweep_name.strip():
        raise ValueError("the experiment and the sweep run need non-empty names")
    mlflow_client = client(uri)
    experiment_id = _experiment_id(mlflow_client, quoted(experiment), location)
    existing = sweep_runs(mlflow_client, experiment_id, sweep_name)
    if existing:
        run_id = existing[0].info.run_id
    else:
        run_tags = {KIND_TAG: "sweep", SWEEP_TAG: sweep_name, **source_tags(), **{k: str(v) for k, v in (tags or {}).items()}}
        run_id = mlflow_client.create_run(experiment_id, tags=run_tags, run_name=sweep_name).info.run_id
        mlflow_client.set_terminated(run_id, "FINISHED")
    for key, value in experiment_tags(experiment, experiment_id, sweep_name, run_id).items():  # the review (review.py)
        mlflow_client.set_experiment_tag(experiment_id, key, value)
    actual = mlflow_client.get_experiment(experiment_id).artifact_location
    return StoreInfo(uri, experiment_id, experiment, actual, run_id, sweep_name)
