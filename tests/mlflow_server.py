"""A real MLflow server (or UI) on loopback for the tracking tests, and the REST calls the tests make to it.

`serving` starts `mlflow server` or `mlflow ui` in its own process group with its output (the access log
included) in a file, waits a bounded time for GET /health, and always stops the whole group afterwards.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from lpvkit.tracking.store import ENV_URI

BIN = Path(sys.executable).parent
READY_TIMEOUT = 180.0
# No job runner (8 huey worker processes for GenAI jobs the tracking never uses): a faster start and stop.
SERVER_ENV = {"MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def request(url: str, body: dict | None = None) -> dict:
    """GET (or POST a JSON body to) a URL of the tracking server and decode the JSON answer."""
    data = None if body is None else json.dumps(body).encode()
    headers = {"Content-Type": "application/json"} if body is not None else {}
    with urllib.request.urlopen(urllib.request.Request(url, data, headers), timeout=30) as answer:
        return json.loads(answer.read())


def get(base: str, endpoint: str, **query: str) -> dict:
    """GET /api/2.0/mlflow/<endpoint>?<query> of the server at `base`."""
    return request(f"{base}/api/2.0/mlflow/{endpoint}?{urllib.parse.urlencode(query)}")


def search_runs(base: str, experiment_id: str, filter_string: str = "", view: str = "ACTIVE_ONLY") -> list[dict]:
    """Every run of the experiment matching the filter (POST runs/search, page by page)."""
    runs, token = [], None
    while True:
        body = {"experiment_ids": [experiment_id], "filter": filter_string, "run_view_type": view, "max_results": 1000}
        answer = request(f"{base}/api/2.0/mlflow/runs/search", {**body, **({"page_token": token} if token else {})})
        runs += answer.get("runs", [])
        token = answer.get("next_page_token")
        if not token:
            return runs


def entries(run: dict, kind: str) -> dict[str, object]:
    """key → value of a REST run's "tags", "params" or "metrics" (for metrics: the latest value)."""
    return {entry["key"]: entry["value"] for entry in run["data"].get(kind, [])}


def list_artifacts(base: str, run_id: str, path: str = "") -> set[str]:
    """The artifact paths of a run directly under `path`, listed by the server."""
    query = {"run_id": run_id, **({"path": path} if path else {})}
    return {f["path"] for f in get(base, "artifacts/list", **query).get("files", [])}


def env_without_uri() -> dict[str, str]:
    """This process's environment without a tracking URI and with telemetry off (servers, `lpvkit compare`)."""
    return {**{k: v for k, v in os.environ.items() if k != ENV_URI}, "MLFLOW_DISABLE_TELEMETRY": "true"}


def stop(process: subprocess.Popen) -> None:
    """SIGTERM to the process group, SIGKILL after 20 s; a group already gone is fine."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)


@contextlib.contextmanager
def serving(arguments: list[str], log: Path, timeout: float = READY_TIMEOUT) -> Iterator[str]:
    """Run `mlflow <arguments> --host 127.0.0.1 --port <free> --workers 1`, output to `log`; yield its base URL.

    The base URL is yielded once GET /health answers 200; the process group is stopped on every way out.
    """
    port = free_port()
    command = [str(BIN / "mlflow"), *arguments, "--host", "127.0.0.1", "--port", str(port), "--workers", "1"]
    with open(log, "w") as handle:
        server = subprocess.Popen(command, env={**env_without_uri(), **SERVER_ENV}, stdout=handle, stderr=subprocess.STDOUT,
                                  start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout
        while True:
            with contextlib.suppress(OSError), urllib.request.urlopen(f"{base}/health", timeout=2) as answer:
                if answer.status == 200:
                    break
            assert server.poll() is None, f"mlflow {arguments[0]} exited ({server.returncode}): {log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, f"mlflow {arguments[0]} did not answer within {timeout} s: {log.read_text()[-3000:]}"
            time.sleep(0.5)
        yield base
    finally:
        stop(server)
