"""The job preloader (lpvkit.preload): a served command runs as it would in its own process, and only where safe.

Each test starts a real server (`lpvkit.preload_server.serve`, through tests/preload_commands.py --serve)
on a real Unix socket and runs real clients; the test commands print their pid and parent pid, so where a
command ran is read from its output (the server's child, or the client's own process), never inferred
from timing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lpvkit import preload, preload_server

COMMANDS = Path(__file__).with_name("preload_commands.py")
SERVER_START_SECONDS = 180.0  # a bound for a failure only: a fresh machine compiles the kernels first


def alive(pid: int) -> bool:
    """Whether process `pid` runs (exists and is not a zombie)."""
    try:
        return "(zombie)" not in Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False


def fields(text: str) -> dict[str, str]:
    """The probe's "key value" lines."""
    return dict(line.split(" ", 1) for line in text.splitlines() if " " in line)


@pytest.fixture(params=[None])
def server(request, tmp_path):
    """A server on tmp_path/socket, its parent this test process; yields (its pid, the socket's path).

    Parametrized indirectly with a delay (s), the server replies with a child's pid that long after the fork;
    with "deferred", it imports the deferred modules as a run's server does.
    """
    path = tmp_path / "socket"
    delay = [] if request.param in (None, "deferred") else [str(request.param)]
    env = {**os.environ, **({"PRELOAD_TEST_DEFERRED": "1"} if request.param == "deferred" else {})}
    process = subprocess.Popen([sys.executable, str(COMMANDS), "--serve", str(path), str(os.getpid()), *delay],
                               start_new_session=True, env=env)
    deadline = time.monotonic() + SERVER_START_SECONDS
    while not path.exists():
        assert process.poll() is None, "the server ended before it listened"
        assert time.monotonic() < deadline, "the server did not listen in time"
        time.sleep(0.02)
    yield process.pid, path
    process.terminate()
    process.wait(timeout=30)


def client_env(path: Path | None, **extra: str) -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PRELOAD_TEST_VALUE": "from the client", **extra}
    env.pop(preload.SOCKET_ENV, None)
    if path is not None:
        env[preload.SOCKET_ENV] = str(path)
    return env


def run(args, env, cwd, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(COMMANDS), *args], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=120, check=False, **kwargs)


def test_a_served_command_runs_in_the_servers_child_with_the_clients_streams_directory_and_environment(server, tmp_path):
    server_pid, path = server
    work = tmp_path / "work"
    work.mkdir()
    done = run(["probe", "--status", "3"], client_env(path), work, umask=0o027)
    probe = fields(done.stdout)
    assert probe["ppid"] == str(server_pid)  # forked by the server, not the client's own process
    assert done.returncode == 3
    assert probe["cwd"] == str(work)
    assert probe["umask"] == "27"
    assert probe["argv"] == "['probe', '--status', '3']"
    assert probe["value"] == "from the client"
    assert probe["socket"] == "False"  # what the command starts runs where it runs, never on the server again
    assert done.stderr == "to stderr\n"
    # the interpreter's exit, as in a process of its own: the thread joined, then the exit hooks
    assert done.stdout.endswith("thread joined\nexit hook ran\n")


def test_a_served_command_prints_and_exits_as_the_same_command_run_on_its_own(server, tmp_path):
    _, path = server
    served = run(["probe", "--status", "0"], client_env(path), tmp_path)
    alone = run(["probe", "--status", "0"], client_env(None), tmp_path)
    assert fields(alone.stdout)["ppid"] != fields(served.stdout)["ppid"]
    def where_free(out: str) -> list[str]:
        return [line for line in out.splitlines() if not line.startswith(("pid ", "ppid ", "socket "))]

    assert where_free(served.stdout) == where_free(alone.stdout)
    assert (served.stderr, served.returncode) == (alone.stderr, alone.returncode)
    bad = run(["probe", "--status", "x"], client_env(path), tmp_path)  # argparse's error: status 2, usage on stderr
    assert bad.returncode == 2 and "invalid int value: 'x'" in bad.stderr


@pytest.mark.parametrize("reason", ["threads", "no server"])
def test_a_job_the_server_does_not_take_runs_in_its_own_process(server, tmp_path, reason):
    _, path = server
    env = client_env(path, OMP_NUM_THREADS="2") if reason == "threads" else client_env(tmp_path / "no-such-socket")
    done = run(["probe"], env, tmp_path)
    assert done.returncode == 0
    assert fields(done.stdout)["ppid"] == str(os.getpid())  # the client ran it: its parent is this test


@pytest.mark.parametrize("server", [None, 1.0], indirect=True, ids=["reply at once", "reply after the child printed"])
def test_a_sigterm_to_the_client_reaches_the_command_which_cleans_up_and_ends_with_143(server, tmp_path):
    """Whenever the signal comes: with the reply delayed, it comes before the client knows its child's pid."""
    _, path = server
    marker = tmp_path / "marker"
    client = subprocess.Popen([sys.executable, str(COMMANDS), "sleep-until-signal", "60", str(marker)],
                              env=client_env(path), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child = int(client.stdout.readline().split()[1])
    assert child != client.pid
    client.send_signal(signal.SIGTERM)
    _, err = client.communicate(timeout=60)
    assert client.returncode == 143
    assert marker.read_text() == "cleaned up"
    assert "lpvkit sleep-until-signal: terminated" in err


def test_a_client_killed_outright_has_its_command_killed(server, tmp_path):
    _, path = server
    client = subprocess.Popen([sys.executable, str(COMMANDS), "sleep-until-signal", "60", str(tmp_path / "marker")],
                              env=client_env(path), cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    child = int(client.stdout.readline().split()[1])
    client.kill()
    client.wait(timeout=30)
    deadline = time.monotonic() + 30
    while alive(child):
        assert time.monotonic() < deadline, "the command outlived its killed client"
        time.sleep(0.02)


def test_the_server_ends_with_its_parent_and_stops_what_it_still_runs(tmp_path):
    path = tmp_path / "socket"
    # the parent starts the server (as the workflow does), prints its pid, and lives until its stdin closes
    parent = subprocess.Popen([sys.executable, "-c", f"""
import os, subprocess, sys
server = subprocess.Popen([sys.executable, {str(COMMANDS)!r}, "--serve", {str(path)!r}, str(os.getpid())],
                          start_new_session=True)
print(server.pid, flush=True)
sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    server = int(parent.stdout.readline())
    deadline = time.monotonic() + SERVER_START_SECONDS
    while not path.exists():
        assert time.monotonic() < deadline and alive(server)
        time.sleep(0.02)
    client = subprocess.Popen([sys.executable, str(COMMANDS), "sleep-until-signal", "60", str(tmp_path / "marker")],
                              env=client_env(path), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    client.stdout.readline()
    parent.communicate("", timeout=30)  # the parent ends: the server (reparented) stops
    client.communicate(timeout=60)
    assert client.returncode == 143  # its command was stopped with SIGTERM, and cleaned up
    assert (tmp_path / "marker").read_text() == "cleaned up"
    deadline = time.monotonic() + 30
    while alive(server):
        assert time.monotonic() < deadline, "the server outlived its parent"
        time.sleep(0.02)
    assert not path.exists()
    assert tmp_path.exists()  # not its own folder (no --owned-folder): only the socket is removed


@pytest.mark.slow  # a real server process end to end: `make test` runs it, `make test-fast` does not
def test_a_job_that_starts_while_the_server_is_starting_waits_for_it_and_is_served(tmp_path):
    """The first jobs of a run start before the server listens: finding its pid file and no socket yet, a client
    waits (at most preload.STARTUP_SECONDS) and is served, where it used to run in its own process."""
    path, gate = tmp_path / "socket", tmp_path / "gate"
    server = subprocess.Popen([sys.executable, str(COMMANDS), "--serve", str(path), str(os.getpid())],
                              env={**os.environ, "PRELOAD_TEST_GATE": str(gate)}, start_new_session=True)
    try:
        (tmp_path / preload.PID_FILE).write_text(str(server.pid))
        client = subprocess.Popen([sys.executable, str(COMMANDS), "probe"], env=client_env(path), cwd=tmp_path,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(3.0)  # the client is waiting by now (the gate holds the server back): the wait is what is tested
        assert client.poll() is None and not path.exists()
        gate.touch()
        out, err = client.communicate(timeout=60)
        assert client.returncode == 0, err
        assert fields(out)["ppid"] == str(server.pid)  # served: the server's child ran it
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_a_job_waits_for_no_server_that_is_not_starting(tmp_path):
    """No pid file beside the socket (no server starting here), or one naming a process that has ended (a zombie, not
    yet reaped, included): the wait returns at once."""
    path = tmp_path / "socket"
    started = time.monotonic()
    preload.wait_while_starting(path, timeout=60)
    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    while alive(ended.pid):
        time.sleep(0.02)
    (tmp_path / preload.PID_FILE).write_text(str(ended.pid))  # exited and not reaped yet: a zombie
    preload.wait_while_starting(path, timeout=60)
    ended.wait()
    preload.wait_while_starting(path, timeout=60)  # reaped: no such process
    assert time.monotonic() - started < 30


@pytest.mark.slow  # a real server process end to end: `make test` runs it, `make test-fast` does not
def test_start_server_serves_a_real_stage_command_with_the_same_output_bytes_and_stop_server_removes_it(
        monkeypatch, tmp_path):
    """The workflow's own server (imports and the arm's kernels preloaded) runs `lpvkit embedding` to the bytes
    the same command writes in a process of its own."""
    monkeypatch.delenv(preload.SOCKET_ENV, raising=False)
    path = preload.start_server("robot_arm", "physical")
    try:
        assert os.environ[preload.SOCKET_ENV] == str(path)
        assert path.parent.name.startswith("lpvkit-preload-")
        server = preload._servers[str(path)]
        deadline = time.monotonic() + SERVER_START_SECONDS
        while not path.exists():
            assert server.poll() is None, (path.parent / "server.log").read_text()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        outputs = {}
        for way, env in (("served", client_env(path)), ("own process", client_env(None))):
            folder = tmp_path / way.replace(" ", "-")
            subprocess.run([sys.executable, "-m", "lpvkit.cli", "embedding", "--system", "robot_arm", "--samples", "500",
                            "--summary", str(folder / "embedding.json"), "--bounds", str(folder / "bounds.csv")],
                           env=env, check=True, capture_output=True, timeout=120)
            outputs[way] = [(folder / name).read_bytes() for name in ("embedding.json", "bounds.csv")]
        assert "served lpvkit embedding as pid" in (path.parent / "server.log").read_text()
        assert outputs["served"] == outputs["own process"]
    finally:
        preload.stop_server()
    assert server.poll() is not None
    assert preload.SOCKET_ENV not in os.environ
    assert not path.parent.exists()


@pytest.mark.slow  # a real server process end to end: `make test` runs it, `make test-fast` does not
def test_a_run_killed_outright_leaves_no_server_and_no_socket_folder():
    """Snakemake killed with SIGKILL cannot stop its server: the server notices, ends and removes its folder."""
    parent = subprocess.Popen([sys.executable, "-c", """
import sys
from lpvkit import preload
print(preload.start_server("robot_arm", "physical"), preload._servers and next(iter(preload._servers.values())).pid,
      flush=True)
sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=client_env(None))
    path, server = parent.stdout.readline().split()
    path, server = Path(path), int(server)
    deadline = time.monotonic() + SERVER_START_SECONDS
    while not path.exists():
        assert time.monotonic() < deadline and alive(server), "the server did not listen in time"
        time.sleep(0.05)
    parent.kill()
    parent.wait(timeout=30)
    deadline = time.monotonic() + 30
    while alive(server) or path.parent.exists():
        assert time.monotonic() < deadline, "the server or its folder outlived the killed run"
        time.sleep(0.05)


@pytest.mark.slow  # a real server process end to end: `make test` runs it, `make test-fast` does not
def test_the_server_loads_the_kernels_of_f_and_of_the_embeddings_schedule():
    """Every forked job finds f's and Γ's compiled kernels loaded (Γ's first call costs a job ~0.1 s otherwise): the
    run's route's and those of the system's other factorizations (a sweep method may use one), not the ftc route's."""
    script = ("import sys; from lpvkit.preload_server import preload; from lpvkit.systems import get_system; "
              "preload('gprv', 'physical'); tag = get_system('gprv').kernel_tag; "
              "print(sorted(m[len('lpvkit_generated_'):].split('_')[-2] for m in sys.modules if m.startswith('lpvkit_generated_' + tag)))")
    loaded = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert loaded.split() == ["['f',", "'gravity-attitude',", "'physical']"]


@pytest.mark.slow  # a process that builds the wind views: `make test` runs it, `make test-fast` does not
def test_the_wind_group_loads_both_wind_views_and_their_kernels():
    """The "wind" group (a run with the wind study) builds both wind views once: their symbolic models, so a wind job's
    view takes none to build, and f's and every factorization route's Γ kernels, as the base preload does for the system."""
    script = ("import sys, time; from lpvkit.preload_server import load_deferred, DEFERRED_GROUPS; "
              "from lpvkit.systems import get_system; from lpvkit.systems.wind_input import wind_as_input; "
              "[load_deferred(entry, 'gprv') for entry in DEFERRED_GROUPS['wind']]; "
              "views = [wind_as_input(get_system('gprv'), at_zero=z) for z in (False, True)]; "
              "start = time.perf_counter(); [view.embedding('physical') for view in views]; "
              "print(time.perf_counter() - start); "
              "[print(sorted(m[len('lpvkit_generated_' + v.kernel_tag) + 1:].rsplit('_', 1)[0] for m in sys.modules "
              "if m.startswith('lpvkit_generated_' + v.kernel_tag + '_'))) for v in views]")
    *_, seconds, wind, at_zero = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                                                check=True).stdout.splitlines()  # after the "preloaded" line
    kernels = [wind, at_zero]
    assert kernels == ["['f', 'gravity-attitude', 'physical']"] * 2
    assert float(seconds) < 0.05  # both views' embeddings from the cached symbolic models (~0.4 s to build them)


@pytest.mark.slow  # a real server importing MLflow and torch: `make test` runs it, `make test-fast` does not
@pytest.mark.parametrize("server", ["deferred"], indirect=True)
def test_the_server_imports_mlflow_and_torch_once_it_listens_and_its_jobs_find_them(server, tmp_path):
    """The tracking and DNN jobs' libraries (DEFERRED_MODULES) are imported after the server listens, while
    nothing waits, so no job of a run's start waits for them; a command run on its own has neither."""
    _, path = server
    deadline = time.monotonic() + 60
    while (served := fields(run(["probe"], client_env(path), tmp_path).stdout))["preloaded"] != "mlflow torch":
        assert time.monotonic() < deadline, served
        time.sleep(0.2)
    assert int(served["ppid"]) == server[0]
    assert fields(run(["probe"], client_env(None), tmp_path).stdout)["preloaded"] == "none"


@pytest.mark.parametrize(("groups", "entries"), [
    (None, preload_server.DEFERRED_MODULES),  # a server not told: everything
    (["tracking"], preload_server.DEFERRED_GROUPS["tracking"]),  # a run that tracks and trains no DNN: no torch
    (["dnn-tracking", "tracking", "dnn"], (*preload_server.DEFERRED_GROUPS["tracking"], *preload_server.DEFERRED_GROUPS["dnn"],
                                           *preload_server.DEFERRED_GROUPS["dnn-tracking"])),  # in DEFERRED_GROUPS' order
    (["wind"], preload_server.DEFERRED_GROUPS["wind"]),
    ([], ()),  # descents and PCA cells only: nothing after the preload
])
def test_the_server_loads_the_deferred_groups_its_run_uses_and_only_those(monkeypatch, groups, entries):
    served = {}
    monkeypatch.delenv(preload.SOCKET_ENV, raising=False)  # start_server sets it; restored after the test
    monkeypatch.setattr(preload_server, "preload", lambda system, route: served.update(system=system, route=route))
    monkeypatch.setattr(preload_server, "serve", lambda path, parent, **options: served.update(path=path, **options))
    monkeypatch.setattr(preload.subprocess, "Popen", lambda command, **options: served.update(command=command) or FakeServer())
    socket_path = preload.start_server("gprv", "physical", groups)  # the command line the Snakefile's onstart runs
    try:
        preload_server.main(served["command"][3:])
    finally:
        preload._servers.pop(str(socket_path))
        preload.remove_folder(socket_path.parent)
    assert served["deferred"] == list(entries) and served["owned_folder"] and served["system"] == "gprv"
    assert set(preload_server.DEFERRED_MODULES) == {e for group in preload_server.DEFERRED_GROUPS.values() for e in group}


class FakeServer:
    """What `start_server` keeps of the server it started: its pid."""

    pid = os.getpid()
