"""The lpvkit command line: info and embedding."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

from lpvkit.cli import main


def test_info_prints_states_inputs_entries_and_trim(capsys):
    assert main(["info", "--system", "gprv"]) == 0
    out = capsys.readouterr().out
    assert "n_theta = 69" in out
    assert "delta_l" in out and "r_z" in out and "A[6,0]" in out and "B[11,1]" in out
    assert "trim at 5.5 km" in out and "airspeed 20.20 m/s" in out


def test_info_for_the_robot_arm_ftc_route(capsys):
    assert main(["info", "--system", "robot_arm", "--route", "ftc"]) == 0
    assert "n_theta = 12" in capsys.readouterr().out


def test_embedding_writes_summary_and_bounds(tmp_path):
    summary, bounds = tmp_path / "emb.json", tmp_path / "theta.csv"
    assert main(["embedding", "--summary", str(summary), "--bounds", str(bounds), "--samples", "5000"]) == 0
    data = json.loads(summary.read_text())
    assert data["n_theta"] == 69 and len(data["entries"]) == 69
    assert "A[3,10]" in data["unbounded_over_region"]
    rows = list(csv.DictReader(bounds.open()))
    assert [r["entry"] for r in rows] == data["entries"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["emb.json", "theta.csv"]  # no temporary leftovers


def test_console_script_reports_bad_arguments():
    result = subprocess.run([sys.executable, "-m", "lpvkit.cli", "info", "--system", "x38"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "invalid choice: 'x38'" in result.stderr


def test_help_lists_user_commands_apart_from_the_workflow_stage_commands():
    from lpvkit.cli import STAGE_TITLE, USER_COMMANDS, build_parser

    parser = build_parser()
    text = parser.format_help()
    user, stage = text.index("user commands:"), text.index(f"{STAGE_TITLE}:")
    assert user < stage
    commands = next(a for a in parser._actions if a.dest == "command").choices  # every command is still a choice
    listed = {line.split()[0]: i for i, line in enumerate(text.splitlines()) if line.startswith("  ") and not line.startswith("   ")}
    assert set(commands) <= set(listed)
    stage_line = text[:stage].count("\n")
    assert all(listed[name] < stage_line for name in USER_COMMANDS if name in commands)
    assert all(listed[name] > stage_line for name in ("simulate", "pi", "reduce-pca", "regions", "evaluate-cell") if name in commands)
    assert all(listed[name] > stage_line for name in commands if name.startswith("track-"))


def test_every_command_still_parses_as_the_workflow_calls_it():
    from lpvkit.cli import build_parser

    args = build_parser().parse_args(["pi", "--system", "gprv", "--route", "physical", "--split", "train", "--samples", "5",
                                      "--seed", "1", "--exact", "--shards", "a.parquet", "b.parquet", "--output", "pi.parquet"])
    assert args.command == "pi" and args.samples == 5 and args.shards == ["a.parquet", "b.parquet"] and callable(args.handler)


SLEEPER = """
import atexit, signal, sys, time
# a process started in the background by a non-interactive shell inherits SIGINT ignored: restore Python's default
# (KeyboardInterrupt), so the test proves what lpvkit does with a Ctrl-C however the suite was launched
signal.signal(signal.SIGINT, signal.default_int_handler)
from lpvkit import cli
build = cli.build_parser

def build_parser():
    parser = build()
    sub = next(a for a in parser._actions if a.dest == "command")
    def work(args):
        if args.teardown:  # the work is done; the interpreter's exit takes a while (library exit hooks)
            atexit.register(lambda: (print("tearing down", flush=True), time.sleep(3)))
            return 0
        print("working", flush=True)
        time.sleep(30)
    sleep = sub.add_parser("sleep")
    sleep.add_argument("--teardown", action="store_true")
    sleep.set_defaults(handler=work)
    return parser

cli.build_parser = build_parser
sys.argv = ["lpvkit", *sys.argv[1:]]
sys.exit(cli.main())
"""


def _interrupted(*args: str) -> subprocess.CompletedProcess:
    """Run the sleeper command as the console script and send it SIGINT (Ctrl-C) once it prints."""
    import signal

    process = subprocess.Popen([sys.executable, "-c", SLEEPER, "sleep", *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    process.stdout.readline()
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    return subprocess.CompletedProcess(process.args, process.returncode, out, err)


def test_ctrl_c_ends_a_command_with_one_line_and_status_130():
    result = _interrupted()
    assert result.returncode == 130
    assert result.stderr == "lpvkit sleep: interrupted\n"  # no traceback


def test_ctrl_c_after_the_work_is_done_does_not_fail_the_command():
    result = _interrupted("--teardown")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def test_keyboard_interrupt_in_process_returns_130(monkeypatch, capsys):
    from lpvkit.cli import build_parser

    def interrupted(args):
        raise KeyboardInterrupt

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    sub.choices["info"].set_defaults(handler=interrupted)
    monkeypatch.setattr("lpvkit.cli.build_parser", lambda: parser)
    assert main(["info"]) == 130
    assert capsys.readouterr().err == "lpvkit info: interrupted\n"
