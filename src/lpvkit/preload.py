"""The job preloader: a workflow's short jobs fork from one process that has imported lpvkit's stack once.

Every Snakemake job is a new ``lpvkit`` process, and a short job (a cell's reduction, boxes, regions,
evaluation, flight, figure) spends most of its time before its work: importing NumPy, SciPy,
scikit-learn, SymPy, numba and pyarrow, building the system's symbolic model and loading its compiled
kernels, 1.5–3 s a job on this project's 2-core machine (and MLflow and torch, 1 s and 1.5 s more, for the
tracking and DNN jobs). The workflow (Snakefile, ``onstart``) starts one server per run that does all of that
once (MLflow and torch where the run's jobs use them, once it listens, while no job waits) and then waits on a
Unix socket; each ``lpvkit`` job, seeing `SOCKET_ENV` in its environment, hands its command line, working directory,
environment and standard streams to the server, which forks a child to run the command as the job would
have run it itself. This is the application preloader of Rails' Spring or Java's Nailgun, for a Snakemake
workflow.

What a job sees is the same as without the server:

- its arguments, working directory, environment, umask and standard streams (the descriptors
  themselves, passed over the socket), so ``> {log} 2>&1`` and the terminal work as before;
- its exit status: the child's, or 128 + the signal that ended it;
- signals: the client forwards SIGINT, SIGTERM, SIGHUP and SIGQUIT to the child (a Ctrl-C or a cancelled
  run stops the command as before), and a client killed outright (SIGKILL) has its child killed by the
  server at once;
- its outputs: the same code on the same inputs, bit for bit (``tests/test_preload.py`` compares a real
  stage command's output served and not; a smoke run's models, metrics, boxes and flights were the same
  bytes with and without the server, 2026-12-22).

The server's log (``server.log`` beside its socket) has a line for each job it served or refused.

A job is served only where that is safe: the server refuses a request, and the job runs in its own
process as before, when its interpreter or lpvkit differ from the server's, when it asks for more than
one thread (the thread counts Snakemake puts in a job's environment: a forked BLAS or OpenMP pool
cannot be resized; the DNN stack runs on its own), or when the server has a thread besides its main
one (fork copies only the forking thread). A job that finds no server (none started, not started yet,
a node of a cluster) runs in its own process too; one that starts while the run's server is still starting
(the first jobs of a run: the server needs a few seconds to import and load what it preloads) waits for it,
at most `STARTUP_SECONDS`, instead of importing all of that itself beside it. The one thing that differs: Snakemake's ``benchmark:``
files measure a job's process tree, and a served job's work runs in the server's child, so their
``cpu_time`` and memory columns are the client's; the wall time ``s`` is exact. ``preload: false`` in
the config turns the server off (for CPU-time measurements, or to rule it out).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

SOCKET_ENV = "LPVKIT_PRELOAD_SOCKET"
"""The environment variable that names the server's socket; a job that finds it set asks the server first."""

THREAD_ENV = ("OMP_NUM_THREADS", "GOTO_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
              "NUMEXPR_NUM_THREADS")
"""The thread counts Snakemake sets in a job's environment; the server runs with each at 1 and serves only such jobs."""

FORWARDED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)
"""The signals a client passes on to the child that runs its command."""

HEADER = struct.Struct("!I")
"""The request's length prefix: a JSON object of that many bytes follows."""
STREAMS = (0, 1, 2)
"""The descriptors a client passes on: its standard input, output and error."""
PID_FILE = "server.pid"
"""The file beside the socket naming the server's pid, written by `start_server` before any job can start."""
STARTUP_SECONDS = 10.0
"""How long a job that finds the server still starting waits for it to listen before it runs in its own process
(a few seconds on a machine whose kernels are compiled; a fresh one compiles them in the server first)."""


# -- the client: an `lpvkit` job -------------------------------------------------------------------------------


def run_served(argv: Sequence[str]) -> int | None:
    """Run the command line `argv` on the workflow's preload server, if there is one and it takes it.

    The server runs lpvkit as installed: a program that changes lpvkit in its own process (a test's
    monkeypatch) before it calls `lpvkit.cli.main` removes `SOCKET_ENV` from its environment first.

    Parameters
    ----------
    argv : sequence of str
        The whole command line, program name first (``sys.argv``).

    Returns
    -------
    int or None
        The command's exit status, or None where it was not served (no `SOCKET_ENV`, no server listening,
        or the server refused it): the caller then runs the command itself.
    """
    path = os.environ.get(SOCKET_ENV)
    if not path:
        return None
    wait_while_starting(Path(path))
    # The child may print (and a caller read its output and signal this process) before the server's reply
    # names its pid: the signals wait, blocked, until `forward` is in place, then reach the child.
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, FORWARDED_SIGNALS)
    try:
        client = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            client.connect(path)
            request = {"argv": list(argv), "cwd": os.getcwd(), "env": dict(os.environ), "umask": _umask(),
                       "executable": sys.executable, "package": package_path(),
                       "sigint": signal.getsignal(signal.SIGINT) is signal.SIG_IGN}
            payload = json.dumps(request).encode()
            socket.send_fds(client, [HEADER.pack(len(payload)) + payload], list(STREAMS))
            reply = _read_line(client)
        except OSError:
            client.close()
            return None
        if not reply.startswith("pid "):
            client.close()
            return None
        pid = int(reply.split()[1])

        def forward(signum: int, frame: object) -> None:
            try:
                os.kill(pid, signum)
            except ProcessLookupError:
                pass

        for signum in FORWARDED_SIGNALS:
            if signal.getsignal(signum) is not signal.SIG_IGN:
                signal.signal(signum, forward)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a signal held meanwhile arrives here
    try:
        status = _read_line(client)
    except OSError:
        status = ""
    finally:
        client.close()
    if not status.startswith("exit "):
        print(f"lpvkit: the preload server ({path}) ended before the command did", file=sys.stderr)
        return 1
    return int(status.split()[1])


def wait_while_starting(path: Path, timeout: float = STARTUP_SECONDS) -> None:
    """Wait until the socket `path` exists while the server that is to listen on it is starting, at most `timeout` s.

    The server is starting while the socket is not there yet and `PID_FILE` beside it names a process that runs;
    this returns at once when there is no such file (no server is starting: a cluster node, a run without one) or
    the process has ended (its preload failed: the job runs in its own process).

    Parameters
    ----------
    path : Path
        The server's socket.
    timeout : float
        The longest wait [s].
    """
    deadline = time.monotonic() + timeout
    while not path.exists() and time.monotonic() < deadline:
        try:
            pid = int((path.parent / PID_FILE).read_text())
        except (OSError, ValueError):
            return
        if not _running(pid):
            return
        time.sleep(0.02)


def _running(pid: int) -> bool:
    """Whether process `pid` runs: it exists and, where /proc tells, is not a zombie (a server that has ended)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        return "State:\tZ" not in Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return True


def _read_line(connection: socket.socket) -> str:
    """One newline-ended line from `connection` ("" if it closes first); interrupted reads are retried."""
    data = b""
    while not data.endswith(b"\n"):
        chunk = connection.recv(64)
        if not chunk:
            return ""
        data += chunk
    return data.decode().strip()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def package_path() -> str:
    """The folder of this lpvkit package: a server serves only clients of the same one."""
    return str(Path(__file__).resolve().parent)


# -- the workflow's side: start and stop -----------------------------------------------------------------------


def start_server(system: str, route: str, deferred: Sequence[str] | None = None) -> Path:
    """Start a preload server for a run of `system`'s workflow and name its socket in this process's environment.

    Called by the Snakefile's ``onstart``: the jobs Snakemake starts inherit `SOCKET_ENV`. The server
    runs in a session of its own (a Ctrl-C at the terminal reaches the jobs, not it) and ends when this
    process does, or on `stop_server`. This returns at once: jobs that start before the server listens
    wait for it a while (`wait_while_starting`).

    Parameters
    ----------
    system : str
        The system of the run (`lpvkit.systems.REGISTRY`), whose symbolic model and kernels are preloaded.
    route : str
        The embedding route of the run.
    deferred : sequence of str, optional
        The groups of `lpvkit.preload_server.DEFERRED_GROUPS` the run's jobs use, loaded once the server listens
        (None: all of them).

    Returns
    -------
    Path
        The socket's path (in a new private temporary folder).
    """
    folder = Path(tempfile.mkdtemp(prefix="lpvkit-preload-"))
    path = folder / "socket"
    env = {**os.environ, **{name: "1" for name in THREAD_ENV}}
    env.pop(SOCKET_ENV, None)
    command = [sys.executable, "-m", "lpvkit.preload_server", "--socket", str(path), "--system", system, "--route", route,
               "--parent", str(os.getpid()), "--owned-folder", *([] if deferred is None else ["--deferred", *deferred])]
    with open(folder / "server.log", "w") as log:
        server = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                  start_new_session=True)
    (folder / PID_FILE).write_text(str(server.pid))  # before any job can see the socket's name: they wait for it
    os.environ[SOCKET_ENV] = str(path)
    _servers[str(path)] = server
    return path


def stop_server() -> None:
    """Stop the server `start_server` started in this process (if any) and remove its socket's folder."""
    path = os.environ.get(SOCKET_ENV)
    server = _servers.pop(path, None) if path else None
    if server is None:
        return
    del os.environ[SOCKET_ENV]
    server.terminate()
    try:
        server.wait(timeout=30)
    except subprocess.TimeoutExpired:
        server.kill()
        server.wait()
    remove_folder(Path(path).parent)  # the server removes it on its way out; not if it was killed, or never listened


def remove_folder(folder: Path) -> None:
    """Remove `start_server`'s temporary folder and what it holds (the socket, the server's log), if still there.

    Parameters
    ----------
    folder : Path
        The socket's folder.
    """
    for item in folder.glob("*"):
        with contextlib.suppress(OSError):
            item.unlink()
    with contextlib.suppress(OSError):
        folder.rmdir()


_servers: dict[str, subprocess.Popen] = {}
