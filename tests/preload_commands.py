"""Two test commands for tests/test_preload.py, and the `lpvkit` command line with them added.

``python tests/preload_commands.py ARGS`` runs ``lpvkit ARGS`` as the console script does, and
``python tests/preload_commands.py --serve SOCKET PARENT [DELAY]`` runs a preload server: both with the commands
below added to lpvkit's stage modules, so a test can tell from their output where a command ran. With DELAY
(seconds), the server waits that long after each fork before it replies with the child's pid: the child has
printed by then, so a test can signal a client that does not yet know its child (the race a real run has). With
``PRELOAD_TEST_GATE`` in its environment, the server waits for that file to exist before it listens (a server
still starting); it imports `DEFERRED_MODULES` only with ``PRELOAD_TEST_DEFERRED`` set (MLflow and torch: 3 s of
a core that the other tests do not need).

- ``probe``: prints its pid, parent pid, working directory, umask, argv, one environment variable,
  whether a server socket is named in its environment and which of MLflow and torch it finds
  imported; an exit hook prints "exit hook ran" and a thread that is not a daemon prints "thread joined"
  late, as the interpreter's own exit waits for it.
- ``sleep-until-signal SECONDS MARKER``: inside `terminate_as_exit`, prints its pid and sleeps; on
  SIGTERM it writes MARKER (its cleanup) and lpvkit ends it with status 143.
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import lpvkit.cli
from lpvkit.preload import SOCKET_ENV
from lpvkit.termination import terminate_as_exit

lpvkit.cli.STAGE_MODULES = (*lpvkit.cli.STAGE_MODULES, "preload_commands")


def probe(args) -> int:
    mask = os.umask(0)
    os.umask(mask)
    print(f"pid {os.getpid()}", f"ppid {os.getppid()}", f"cwd {os.getcwd()}", f"umask {mask:o}", f"argv {sys.argv[1:]}",
          f"value {os.environ.get('PRELOAD_TEST_VALUE')}", f"socket {SOCKET_ENV in os.environ}",
          f"preloaded {' '.join(m for m in ('mlflow', 'torch') if m in sys.modules) or 'none'}", sep="\n", flush=True)
    print("to stderr", file=sys.stderr, flush=True)
    atexit.register(lambda: print("exit hook ran", flush=True))
    threading.Thread(target=lambda: (time.sleep(0.3), print("thread joined", flush=True))).start()
    return args.status


def sleep_until_signal(args) -> int:
    with terminate_as_exit():
        try:  # SIGTERM is handled, and the cleanup below armed, before a test can read the pid and send it
            print(f"pid {os.getpid()}", flush=True)
            time.sleep(args.seconds)
        finally:
            Path(args.marker).write_text("cleaned up")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("probe", help="print where and how this command runs")
    parser.add_argument("--status", type=int, default=0)
    parser.set_defaults(handler=probe)
    parser = subparsers.add_parser("sleep-until-signal", help="sleep; clean up on SIGTERM")
    parser.add_argument("seconds", type=float)
    parser.add_argument("marker")
    parser.set_defaults(handler=sleep_until_signal)


if __name__ == "__main__":
    if sys.argv[1] == "--serve":
        from lpvkit.preload_server import DEFERRED_MODULES, serve

        if len(sys.argv) > 4:
            fork, delay = os.fork, float(sys.argv[4])

            def slow_fork() -> int:
                pid = fork()
                if pid:
                    time.sleep(delay)
                return pid

            os.fork = slow_fork
        gate = os.environ.get("PRELOAD_TEST_GATE")
        while gate and not Path(gate).exists():
            time.sleep(0.02)
        serve(sys.argv[2], int(sys.argv[3]), system="gprv",
              deferred=DEFERRED_MODULES if os.environ.get("PRELOAD_TEST_DEFERRED") else ())
    else:
        sys.exit(lpvkit.cli.main())
