"""Retries of MLflow writes (lpvkit.tracking.retry): which errors are retried, how often, how long, and the final error.

The errors are real ones: a UNIQUE violation and a locked database raised by sqlite3 itself, wrapped the
way MLflow's SQL store wraps them (an MlflowException from the sqlalchemy error) or as a tracking server
returns them (a RestException carrying the server's message). The race itself, between processes, is
tests/test_tracking_race.py.
"""

from __future__ import annotations

import sqlite3

import pytest
from mlflow.exceptions import MlflowException, RestException
from mlflow.protos.databricks_pb2 import INTERNAL_ERROR, TEMPORARILY_UNAVAILABLE

from lpvkit.cli import main
from lpvkit.tracking import retry
from lpvkit.tracking.retry import ATTEMPTS, MAX_DELAY, RetryingClient, TrackingWriteError, is_transient, retrying


def unique_violation(tmp_path) -> sqlite3.IntegrityError:
    """The IntegrityError sqlite3 raises on a second insert of the same key."""
    with sqlite3.connect(tmp_path / "unique.db") as connection:
        connection.execute("CREATE TABLE datasets (experiment_id INT, name TEXT, digest TEXT, UNIQUE (experiment_id, name, digest))")
        connection.execute("INSERT INTO datasets VALUES (1, 'pi_train', 'abc')")
        with pytest.raises(sqlite3.IntegrityError) as raised:
            connection.execute("INSERT INTO datasets VALUES (1, 'pi_train', 'abc')")
    return raised.value


def locked_database(tmp_path) -> sqlite3.OperationalError:
    """The OperationalError sqlite3 raises when another connection holds the database (no busy wait)."""
    holder = sqlite3.connect(tmp_path / "locked.db", isolation_level=None)
    holder.execute("CREATE TABLE runs (id TEXT)")
    holder.execute("BEGIN EXCLUSIVE")
    try:
        with pytest.raises(sqlite3.OperationalError) as raised:
            sqlite3.connect(tmp_path / "locked.db", timeout=0).execute("INSERT INTO runs VALUES ('a')")
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    return raised.value


def as_mlflow_store_raises(error: Exception) -> MlflowException:
    """An error wrapped as MLflow's SQL store wraps it (message from the error, raised from it)."""
    code = TEMPORARILY_UNAVAILABLE if isinstance(error, sqlite3.OperationalError) else INTERNAL_ERROR
    try:
        raise MlflowException(error, code) from error
    except MlflowException as wrapped:
        return wrapped


def as_server_returns(error: Exception) -> RestException:
    """The error as a tracking server sends it back: only its text survives."""
    return RestException({"error_code": "INTERNAL_ERROR", "message": f"(sqlite3.IntegrityError) {error}"})


@pytest.fixture
def pauses(monkeypatch) -> list[float]:
    """The pauses `retrying` takes, recorded instead of slept."""
    taken: list[float] = []
    monkeypatch.setattr(retry.time, "sleep", taken.append)
    return taken


def test_lost_races_and_busy_databases_are_transient_other_errors_are_not(tmp_path):
    unique, locked = unique_violation(tmp_path), locked_database(tmp_path)
    assert "UNIQUE constraint failed" in str(unique) and "database is locked" in str(locked)
    for error in (unique, locked, as_mlflow_store_raises(unique), as_mlflow_store_raises(locked), as_server_returns(unique)):
        assert is_transient(error), error
    try:  # found down the cause chain, under an error whose own text says nothing
        raise RuntimeError("logging failed") from as_mlflow_store_raises(unique)
    except RuntimeError as chained:
        assert is_transient(chained)
    for error in (ValueError("Run 'abc' not found"), MlflowException("Invalid value for metric"), KeyboardInterrupt()):
        assert not is_transient(error)


def test_a_write_that_loses_races_is_retried_until_it_succeeds(tmp_path, pauses):
    error = as_mlflow_store_raises(unique_violation(tmp_path))
    calls, cleanups = [], []

    def write(value, *, scale):
        calls.append(value)
        if len(calls) < 3:
            raise error
        return value * scale

    assert retrying(write, 7, scale=3, what="log inputs", store="sqlite:///x.db", on_retry=lambda: cleanups.append(1)) == 21
    assert calls == [7, 7, 7] and cleanups == [1, 1] and len(pauses) == 2
    assert 0.5 * retry.FIRST_DELAY <= pauses[0] <= 1.5 * retry.FIRST_DELAY
    assert 0.5 * 2 * retry.FIRST_DELAY <= pauses[1] <= 1.5 * 2 * retry.FIRST_DELAY


def test_other_errors_are_raised_at_once(pauses):
    calls = []

    def write():
        calls.append(1)
        raise MlflowException("Invalid value for metric 'x'")

    with pytest.raises(MlflowException, match="Invalid value"):
        retrying(write, what="log batch", store="sqlite:///x.db")
    assert calls == [1] and pauses == []


def test_a_write_that_keeps_failing_stops_with_one_clear_error(tmp_path, pauses):
    error = as_mlflow_store_raises(locked_database(tmp_path))
    calls = []

    def write():
        calls.append(1)
        raise error

    with pytest.raises(TrackingWriteError) as raised:
        retrying(write, what="pca/minmax/n3: log the model", store="sqlite:////r/mlflow.db")
    message = str(raised.value)
    assert len(calls) == ATTEMPTS and len(pauses) == ATTEMPTS - 1 and raised.value.__cause__ is error
    assert "\n" not in message and "pca/minmax/n3: log the model" in message and "sqlite:////r/mlflow.db" in message
    assert f"{ATTEMPTS} times" in message and "database is locked" in message and "rerun" in message
    assert all(p <= 1.5 * MAX_DELAY for p in pauses) and sum(pauses) < 1.5 * 10.0  # bounded: gives up within ~10 s
    assert not is_transient(raised.value)  # an outer retry does not start the attempts over


@pytest.mark.slow
def test_retrying_client_retries_a_real_store_call(tmp_path, monkeypatch, pauses):
    from mlflow import MlflowClient

    client = RetryingClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    experiment_id = client.create_experiment("retry")
    run_id = client.create_run(experiment_id).info.run_id
    original, failures = MlflowClient.set_tag, [as_mlflow_store_raises(unique_violation(tmp_path))]

    def set_tag_losing_once(self, *args, **kwargs):
        if failures:
            raise failures.pop()
        return original(self, *args, **kwargs)

    monkeypatch.setattr(MlflowClient, "set_tag", set_tag_losing_once)
    client.set_tag(run_id, "cell", "pca/minmax/n3")
    assert client.get_run(run_id).data.tags["cell"] == "pca/minmax/n3" and len(pauses) == 1
    assert client.tracking_uri.endswith("mlflow.db")  # plain attributes pass through
    assert client.set_tag.__name__ == "set_tag" and client.set_tag.__doc__ == MlflowClient.set_tag.__doc__


def test_the_command_line_prints_a_failed_write_in_one_line(tmp_path, monkeypatch, capsys):
    import lpvkit.tracking.cli as tracking_cli

    def refused(args):
        raise TrackingWriteError("dataset rows: the tracking store sqlite:///r/mlflow.db refused the write 8 times")

    monkeypatch.setattr(tracking_cli, "track_dataset", refused)
    arguments = ["track-dataset", "--pi-train", "a", "--pi-validation", "b", "--output", str(tmp_path / "d.json")]
    assert main(arguments) == 2
    assert capsys.readouterr().err == ("lpvkit track-dataset: error: dataset rows: the tracking store sqlite:///r/mlflow.db "
                                       "refused the write 8 times\n")


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGINT"])
def test_a_signal_inside_a_store_write_never_leaves_the_database_locked(tmp_path, signum, python_sigint):
    """SIGTERM or Ctrl-C inside SQLAlchemy as a write is about to commit: the write completes, `Terminated`
    (`KeyboardInterrupt`) comes as the next call begins, and the cleanup's write finds the database free.

    Raised there instead (before `termination_held`), the exception skipped the commit and left this
    process's connection in its write transaction: the cleanup (mark the run FAILED) then waited the store's
    20 s busy timeout on every attempt (CI failed on it, 8 attempts in 166 s). `os.kill` from SQLAlchemy's
    ``commit`` event puts the signal at that point on every run.
    """
    import os
    import signal

    from sqlalchemy import event

    from lpvkit.termination import Terminated, terminate_as_exit

    signum, raised = getattr(signal, signum), Terminated if signum == "SIGTERM" else KeyboardInterrupt

    database = tmp_path / "mlflow.db"
    client = RetryingClient(f"sqlite:///{database}")
    run_id = client.create_run(client.create_experiment("terminated")).info.run_id
    engine = client.client._tracking_client.store.engine
    sent: list[bool] = []

    def signal_at_commit(connection):
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signum)

    event.listen(engine, "commit", signal_at_commit)
    try:
        with pytest.raises(raised), terminate_as_exit():
            client.set_tag(run_id, "cell", "pca/minmax/n3")
            client.set_tag(run_id, "never", "written")
    finally:
        event.remove(engine, "commit", signal_at_commit)
    assert sent, "no write was committed"
    probe = sqlite3.connect(database, timeout=0.5)
    try:
        probe.execute("BEGIN IMMEDIATE")  # "database is locked" while this process holds the write lock
        probe.execute("ROLLBACK")
    finally:
        probe.close()
    tags = client.get_run(run_id).data.tags
    assert tags["cell"] == "pca/minmax/n3" and "never" not in tags
    client.set_terminated(run_id, "FAILED")  # the cleanup's write
    assert client.get_run(run_id).info.status == "FAILED"
