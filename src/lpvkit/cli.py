"""``lpvkit <command>``: the command line the Snakemake rules and users call.

Each pipeline stage contributes its subcommands through a ``register(subparsers)`` function in its own
``cli`` module, so this file only lists the stages. ``lpvkit --help`` lists the user commands apart from
the workflow stage commands (those the rules run; each also runs by hand). A Ctrl-C ends a command with
one line and exit status 130; once a command has done its work, a Ctrl-C during the interpreter's exit
no longer turns it into a failure. A command that handles SIGTERM (`lpvkit.termination`, e.g.
``track-cell``) ends on it the same way: one line and exit status 143 (128 + SIGTERM). A command with
``--log FILE`` (the long stage jobs: boxes, fly, control-cell, control-landings, track-cells) writes
everything to FILE, that one line or a traceback too, and its progress lines also to the terminal.
"""

from __future__ import annotations

import argparse
import importlib
import shutil
import signal
import sys
import textwrap
import traceback
from collections.abc import Sequence
from typing import IO

from lpvkit.preload import run_served
from lpvkit.progress import job_log
from lpvkit.termination import Terminated
from lpvkit.tracking.retry import TrackingWriteError

STAGE_MODULES = (
    "lpvkit.embedding.cli",
    "lpvkit.simulation.cli",
    "lpvkit.data.cli",
    "lpvkit.reduction.cli",
    "lpvkit.reduction.dnn.cli",
    "lpvkit.regions.cli",
    "lpvkit.evaluation.cli",
    "lpvkit.evaluation.wind_cli",
    "lpvkit.control.cli",
    "lpvkit.control.landings",
    "lpvkit.plots.cli",
    "lpvkit.tracking.cli",
)


USER_COMMANDS = ("info", "embedding", "check-descents", "summarize", "results-tables", "stage-times", "touchdown-budget", "plot",
                 "compare")
"""What a user runs: inspect a system, the data, the results; draw figures; compare runs in MLflow."""
DESCRIPTION = "From a nonlinear model to a reduced LPV model: the commands of lpvkit and of its Snakemake workflow."
STAGE_TITLE = "workflow stage commands (what the Snakemake rules run; each also runs by hand)"


def command_listing(choices: Sequence[argparse.Action], width: int | None = None) -> str:
    """The help's command listing: the user commands, then the workflow stage commands, each with its help."""
    width = width or min(shutil.get_terminal_size((100, 24)).columns, 120)
    helps = {action.dest: action.help or "" for action in choices}
    user = [name for name in USER_COMMANDS if name in helps]
    stage = [name for name in helps if name not in USER_COMMANDS]
    column = max(map(len, helps), default=0) + 4
    sections = []
    for title, names in (("user commands", user), (STAGE_TITLE, stage)):
        lines = [f"{title}:"]
        for name in names:
            wrapped = textwrap.wrap(helps[name], max(width - column, 30)) or [""]
            lines.append(f"  {name.ljust(column - 2)}{wrapped[0]}")
            lines += [" " * column + more for more in wrapped[1:]]
        sections.append("\n".join(lines))
    return "\n\n".join(sections) + "\n\n`lpvkit COMMAND --help` gives a command's arguments."


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every stage's subcommands, listed in two groups by ``--help``."""
    # the version is read from the package metadata (~0.1 s): here, not on a served job's way to the server
    from lpvkit import __version__

    parser = argparse.ArgumentParser(prog="lpvkit", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"lpvkit {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", help="one of the commands above")
    for name in STAGE_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name is None or not name.startswith(error.name):
                raise  # a missing dependency inside a stage, not a stage that is not installed
            continue
        module.register(subparsers)
    # The grouped listing replaces argparse's single one; every command stays a choice of `subparsers`.
    parser.description = f"{DESCRIPTION}\n\n{command_listing(subparsers._choices_actions)}"
    subparsers._choices_actions = []
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lpvkit`` console script.

    Exit status 0 on success, 2 on a bad input (one line naming it), 130 on Ctrl-C and 143 on a SIGTERM that
    the command handles (`lpvkit.termination`; one line, no traceback). Run as the console script inside a
    workflow, the command runs on the run's preload server where it takes it (`lpvkit.preload`).
    """
    if argv is None:
        status = run_served(sys.argv)
        if status is not None:
            return status
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("lpvkit COMMAND: interrupted", file=sys.stderr)
        return 130
    status = run_command(args)
    if status == 0 and argv is None:
        # Run as the console script, the work is done and its outputs are written (atomically): a Ctrl-C that
        # reaches the process while the interpreter exits (library exit hooks, threads joining) must not make a
        # finished job fail. (Called with argv, from Python, the caller's own Ctrl-C handling is left alone.)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


def run_command(args: argparse.Namespace, prog: str = "lpvkit") -> int:
    """Run a parsed command's handler: a known failure becomes one line ``{prog} {command}: ...`` and an exit status.

    A command with ``--log`` (`lpvkit.cli_options.add_log_option`) runs inside `lpvkit.progress.job_log`:
    everything it writes goes to that file, its error line (or traceback) too, and its progress lines
    (``args.terminal``) and that line also to the terminal it was started from.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line, with its ``handler``.
    prog : str
        The program name the error lines start with.

    Returns
    -------
    int
        The exit status: the handler's (0 if it returns None), 2 on a bad input, 130 on Ctrl-C, the
        signal's on a handled SIGTERM.
    """
    with job_log(getattr(args, "log", None)) as terminal:
        args.terminal = terminal
        return _run(args, terminal, prog)


def _run(args: argparse.Namespace, terminal: IO[str] | None, prog: str) -> int:
    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)
        if terminal is not None:
            print(line, file=terminal, flush=True)

    try:
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        say(f"{prog} {args.command}: interrupted")
        return 130
    except Terminated as stop:
        say(f"{prog} {args.command}: terminated")
        return int(stop.code)
    except (ValueError, FileNotFoundError, TrackingWriteError) as error:
        say(f"{prog} {args.command}: error: {error}")
        return 2
    except Exception:
        if terminal is not None:  # the traceback in the log too; Python prints it on the terminal
            traceback.print_exc()
        raise


if __name__ == "__main__":
    sys.exit(main())
