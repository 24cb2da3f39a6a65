"""The preload server (`lpvkit.preload`): preload lpvkit's stack once, then fork a child for each job's command.

``python -m lpvkit.preload_server --socket PATH --system NAME --route ROUTE --parent PID --owned-folder`` is what
`lpvkit.preload.start_server` runs. Single-threaded: a child is forked only from a process with one
thread, and each child takes its job's streams, directory and environment and runs ``lpvkit.cli.main``.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import select
import signal
import socket
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from lpvkit.preload import (
    HEADER,
    SOCKET_ENV,
    STREAMS,
    THREAD_ENV,
    package_path,
    remove_folder,
)

PRELOADED_MODULES = (
    "numpy", "scipy.linalg", "scipy.optimize", "scipy.spatial", "scipy.io", "scipy.stats", "sklearn.decomposition",
    "sympy", "numba", "pyarrow.parquet", "yaml", "matplotlib.pyplot",
)
"""What the server imports besides lpvkit's command modules: the libraries the stage commands import at start."""

DEFERRED_GROUPS = {
    "tracking": ("mlflow", "mlflow.store.tracking.sqlalchemy_store", "lpvkit.tracking.models:scan_installed_packages"),
    "dnn": ("torch",),
    "dnn-tracking": ("mlflow.pytorch", "torch.export._trace"),
    "wind": ("lpvkit.systems.wind_input:load_wind_views",),
}
"""What the server loads once it listens, one entry at a time while no request waits, by the jobs that use it: a
module to import, or ``module:function``, a function of it to call as well, with the run's system name. The
tracking jobs (MLflow, 1.0 s; its SQLite store, 0.8 s, on the first store they open; the installed packages' map,
0.7 s, on the first model they log), the DNN jobs (torch, 1.5 s), the tracking of DNN cells (torch.export._trace,
1.7 s, on the first DNN model) and the wind study's jobs (the two wind views' symbolic models and kernels, 0.4 s)
would each load these themselves. A run loads the groups its planned jobs use (the Snakefile's ``onstart``,
`lpvkit.preload.start_server`): a run of descents and PCA cells none. Before the server listens, every job of the
run's start waits for it; a job that comes during one of these loads waits for that one only."""


def deferred_entries(groups: Sequence[str]) -> tuple[str, ...]:
    """The entries of the named `DEFERRED_GROUPS`, in the groups' order there (whatever the order given)."""
    return tuple(entry for group, entries in DEFERRED_GROUPS.items() if group in groups for entry in entries)


DEFERRED_MODULES = deferred_entries(tuple(DEFERRED_GROUPS))
"""Every group's entries, in order: what a server loads when it is not told which groups its run uses."""

STOP_SECONDS = 10.0
"""How long a stopping server waits for the commands it stopped with SIGTERM before it kills them."""


def preload(system: str, route: str) -> None:
    """Import what the stage commands import and build `system`'s model and kernels (and the boxes' kernels), in this process.

    Parameters
    ----------
    system : str
        The system to build.
    route : str
        The run's embedding route: its Γ kernels are loaded, and those of the system's other factorizations.
    """
    import importlib

    import matplotlib

    matplotlib.use("Agg")
    for name in PRELOADED_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    from lpvkit.cli import build_parser
    from lpvkit.systems import get_system

    build_parser()
    model = get_system(system)
    # Γ's kernel is ~0.06-0.1 s of every job that schedules; a sweep's methods may use another factorization route
    # than the run's (e.g. gravity-attitude)
    model.load_kernels(list(dict.fromkeys((route, *(name for name in model.routes if name != "ftc")))))
    from lpvkit.regions.calipers import compiled_rectangle
    from lpvkit.regions.ellipsoid import compiled_loop

    compiled_loop()  # the boxes jobs' MVEE kernel
    compiled_rectangle()  # and their min-area rectangles


def serve(path: Path | str, parent: int, *, system: str, owned_folder: bool = False,
          deferred: Sequence[str] = DEFERRED_MODULES) -> None:
    """Serve jobs on the Unix socket `path` until SIGTERM or until the process `parent` has ended.

    Single-threaded: each request is read whole, then a child is forked for it; the loop sends each
    client its child's pid, then its exit status as soon as the child has ended (SIGCHLD wakes it), and
    kills the child of a client that went away without it. On its way out it stops the children still
    running (SIGTERM, then SIGKILL after `STOP_SECONDS`), so none outlives the run.

    Parameters
    ----------
    path : Path or str
        The socket to create and listen on (removed on the way out).
    parent : int
        The pid of the process that started the server (Snakemake's): once this process's parent is another,
        the run is over.
    system : str
        The run's system (`lpvkit.systems.REGISTRY`), passed to the deferred entries' functions.
    owned_folder : bool
        Whether the socket's folder is the server's own (`lpvkit.preload.start_server`'s temporary folder):
        then the server removes it and what it holds (its log) too, so that a run killed outright leaves
        nothing behind.
    deferred : sequence of str
        The entries loaded once the server listens, while no request waits (`DEFERRED_MODULES`: all of them).
    """
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    binding = f"{path}.binding"  # the socket appears at `path` only once it listens: a client that sees it can connect
    listener.bind(binding)
    listener.listen(64)
    os.replace(binding, path)
    wake_read, wake_write = os.pipe()
    for fd in (wake_read, wake_write):
        os.set_blocking(fd, False)
    signal.set_wakeup_fd(wake_write)
    stopping: list[int] = []
    signal.signal(signal.SIGTERM, lambda signum, frame: stopping.append(signum))
    signal.signal(signal.SIGCHLD, lambda signum, frame: None)  # only to wake the select below
    running: dict[int, socket.socket] = {}  # child pid -> its client's connection
    server = (listener, wake_read, wake_write)
    deferred = list(deferred)
    while not stopping and os.getppid() == parent:
        readable, _, _ = select.select([listener, wake_read, *running.values()], [], [], 0.05 if deferred else 1.0)
        if not readable and deferred:  # nothing waits: the next deferred import (a fork only ever follows a whole one)
            load_deferred(deferred.pop(0), system)
        for ready in readable:
            if ready is listener:
                _accept(listener, running, server)
            elif ready == wake_read:
                while _drain(wake_read):
                    pass
            else:
                pid = next(pid for pid, connection in running.items() if connection is ready)
                if not ready.recv(1):  # the client is gone (killed outright): so is its command
                    _kill(pid, signal.SIGKILL)
        _reap(running)
    listener.close()
    for pid in running:
        _kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_SECONDS
    while running and time.monotonic() < deadline:
        time.sleep(0.05)
        _reap(running)
    for pid in running:
        _kill(pid, signal.SIGKILL)
    _reap(running)
    if owned_folder:
        remove_folder(Path(path).parent)
    else:
        with contextlib.suppress(OSError):
            os.unlink(path)


def load_deferred(entry: str, system: str) -> None:
    """Load one entry of `DEFERRED_MODULES`: import ``module``, then call its ``function(system)`` if the entry names one.

    An entry that cannot be loaded (a library not installed) is reported on stdout and skipped: its jobs load it
    themselves.

    Parameters
    ----------
    entry : str
        ``module`` or ``module:function``.
    system : str
        The run's system (`lpvkit.systems.REGISTRY`), the function's one argument.
    """
    import importlib

    name, _, function = entry.partition(":")
    start = time.monotonic()
    try:
        module = importlib.import_module(name)
        if function:
            getattr(module, function)(system)
    except ImportError as error:
        print(f"did not preload {entry}: {error}", flush=True)
        return
    print(f"preloaded {entry} ({time.monotonic() - start:.1f} s)", flush=True)


def _drain(fd: int) -> bool:
    try:
        return bool(os.read(fd, 512))
    except BlockingIOError:
        return False


def _accept(listener: socket.socket, running: dict[int, socket.socket], server: tuple) -> None:
    connection, _ = listener.accept()
    try:
        connection.settimeout(5.0)
        request, fds = _read_request(connection)
    except (OSError, ValueError):
        connection.close()
        return
    command = " ".join(["lpvkit", *request.get("argv", [])[1:2]])
    refusal = _refusal(request, len(fds))
    if refusal:
        print(f"refused {command}: {refusal}", flush=True)
        for fd in fds:
            os.close(fd)
        with contextlib.suppress(OSError):
            connection.sendall(f"refuse {refusal}\n".encode())
        connection.close()
        return
    connection.settimeout(None)
    pid = os.fork()
    if pid == 0:
        for item in (*server, *running.values(), connection):
            if isinstance(item, int):
                os.close(item)
            else:
                item.close()
        _become_job(request, fds)  # never returns
    with contextlib.suppress(OSError):
        os.setpgid(pid, pid)  # here too, so that no kill of its group can come before the child's own call
    for fd in fds:
        os.close(fd)
    running[pid] = connection
    print(f"served {command} as pid {pid}", flush=True)
    with contextlib.suppress(OSError):
        connection.sendall(f"pid {pid}\n".encode())


def _read_request(connection: socket.socket) -> tuple[dict, list[int]]:
    """The request's JSON object and the descriptors that came with it (closed again if the request is bad)."""
    message, fds, _, _ = socket.recv_fds(connection, 1 << 16, len(STREAMS))
    try:
        if len(message) < HEADER.size:
            raise OSError("short request")
        (size,) = HEADER.unpack_from(message)
        data = message[HEADER.size:]
        while len(data) < size:
            chunk = connection.recv(size - len(data))
            if not chunk:
                raise OSError("truncated request")
            data += chunk
        return json.loads(data), fds
    except (OSError, ValueError):
        for fd in fds:
            os.close(fd)
        raise


def _refusal(request: dict, n_fds: int) -> str:
    """Why `request` is not served here ("" if it is)."""
    if SOCKET_ENV not in request.get("env", {}):
        return "not a workflow job"
    if n_fds != len(STREAMS):
        return "no standard streams"
    if request.get("executable") != sys.executable or request.get("package") != package_path():
        return "another interpreter or lpvkit"
    env = request.get("env", {})
    if any(env.get(name, "1") != "1" for name in THREAD_ENV):
        return "more than one thread"
    if threading.active_count() > 1:
        return "the server has a thread besides its main one"
    return ""


def _become_job(request: dict, fds: list[int]) -> NoReturn:
    """In the forked child: take the job's streams, directory and environment, run its command, and exit."""
    signal.set_wakeup_fd(-1)
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)  # the server kills the command's whole group when its client is killed
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGCHLD):
        signal.signal(signum, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN if request["sigint"] else signal.default_int_handler)
    for target, fd in zip(STREAMS, fds):
        os.dup2(fd, target)
        os.close(fd)
    # the job's streams, for as long as the process lives (not a with-block)
    sys.stdin = open(0, closefd=False)  # noqa: SIM115
    sys.stdout = open(1, "w", buffering=1 if os.isatty(1) else -1, closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", buffering=1, errors="backslashreplace", closefd=False)  # noqa: SIM115
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    del os.environ[SOCKET_ENV]  # the command, and whatever it starts, runs here: never on the server again
    os.umask(request["umask"])
    tempfile.tempdir = None  # gettempdir() reads TMPDIR again
    sys.argv = list(request["argv"])
    try:
        from lpvkit.cli import main

        status = main()
    except SystemExit as stop:
        status = stop.code
    except BaseException as error:  # noqa: BLE001 - what the interpreter does with an exception nobody caught
        traceback.print_exc()
        status = 128 + signal.SIGINT if isinstance(error, KeyboardInterrupt) else 1
    _exit(status)


def _exit(status: object) -> NoReturn:
    """End a served command's process as the interpreter ends one, less the teardown of the preloaded heap.

    The interpreter's own exit joins the threads that are not daemons, runs the exit hooks, flushes the
    streams, then frees every module and object: for the server's heap that last step alone takes ~1 s,
    and nothing of it is observable. So this does the first three (``threading._shutdown`` is the very
    call the interpreter makes) and leaves with ``os._exit``.
    """
    if status is None:
        code = 0
    elif isinstance(status, int):
        code = status
    else:
        print(status, file=sys.stderr)
        code = 1
    try:
        threading._shutdown()
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code & 0xFF)


def _reap(running: dict[int, socket.socket]) -> None:
    while running:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        connection = running.pop(pid, None)
        if connection is None:
            continue
        code = os.waitstatus_to_exitcode(status)
        try:
            connection.sendall(f"exit {code if code >= 0 else 128 - code}\n".encode())
        except OSError:
            pass
        connection.close()


def _kill(pid: int, signum: int) -> None:
    try:
        os.killpg(pid, signum)
    except (ProcessLookupError, PermissionError):
        pass


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m lpvkit.preload_server --socket PATH --system NAME --route ROUTE --parent PID``: run a server."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m lpvkit.preload_server", description=main.__doc__)
    parser.add_argument("--socket", required=True, help="the Unix socket to listen on")
    parser.add_argument("--system", required=True, help="the system whose model and kernels are preloaded")
    parser.add_argument("--route", required=True, help="the embedding route of the run")
    parser.add_argument("--parent", type=int, required=True, help="the server ends when this process has ended")
    parser.add_argument("--owned-folder", action="store_true",
                        help="the socket's folder is the server's own: remove it, its log too, on the way out")
    parser.add_argument("--deferred", nargs="*", choices=list(DEFERRED_GROUPS), default=list(DEFERRED_GROUPS),
                        help="the groups of DEFERRED_GROUPS loaded once the server listens (default: all)")
    args = parser.parse_args(argv)
    preload(args.system, args.route)
    serve(args.socket, args.parent, system=args.system, owned_folder=args.owned_folder,
          deferred=list(deferred_entries(args.deferred)))


if __name__ == "__main__":
    main()
