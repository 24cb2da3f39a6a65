"""The lpvkit command line: info and embedding."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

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


@pytest.mark.slow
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


FAILING = SLEEPER.replace('sleep.add_argument("--teardown", action="store_true")',
                          'sleep.add_argument("--teardown", action="store_true")\n'
                          '    from lpvkit.cli_options import add_log_option\n'
                          '    add_log_option(sleep)').replace('time.sleep(30)', 'raise FAILURE')


@pytest.mark.parametrize("failure", ["ValueError('the input is bad')", "RuntimeError('a bug')"])
def test_a_command_with_log_writes_its_failure_to_the_log_and_to_the_terminal(tmp_path, failure):
    """--log (cli_options.add_log_option): the one error line, or a crash's traceback, lands in the log and on the terminal."""
    log = tmp_path / "job.log"
    script = FAILING.replace("raise FAILURE", f"raise {failure}")
    result = subprocess.run([sys.executable, "-c", script, "sleep", "--log", str(log)], capture_output=True, text=True,
                            timeout=60, check=False)
    text = log.read_text()
    assert text.startswith("working\n") and result.stdout == ""  # what the command printed: in the log only
    if failure.startswith("ValueError"):
        assert result.returncode == 2
        assert result.stderr == "lpvkit sleep: error: the input is bad\n" and text.endswith(result.stderr)
    else:
        assert result.returncode == 1
        assert text.rstrip().endswith("RuntimeError: a bug") and result.stderr.rstrip().endswith("RuntimeError: a bug")


SLOW_LOGGING = """
def slow_logging():
    # the logging, slowed down so that the test stops it halfway; on any error it cleans up as log_cell does
    try:
        print("logging", flush=True)
        time.sleep(30)
    except BaseException:
        print("discarding the unfinished run", flush=True)
        time.sleep(1)
        print("discarded", flush=True)
        raise
"""

TRACK_SLEEPER = """
import sys, time
from lpvkit.tracking import cell
""" + SLOW_LOGGING + """
def log_cell(*args, **kwargs):
    slow_logging()

cell.log_cell = log_cell
from lpvkit import cli
sys.argv = ["lpvkit", "track-cell", *sys.argv[1:]]
sys.exit(cli.main())
"""


TRACK_CELLS_SLEEPER = """
import sys, time
from lpvkit.tracking import batch
from lpvkit.tracking.cell import CellRun
""" + SLOW_LOGGING + """
def log_cell(store, directory, *args, **kwargs):
    # the first cell logs at once; the second is slowed down so that the test stops it halfway
    name = batch.CellKey.from_folder(directory).name
    if name.endswith("/n1"):
        return CellRun(name, "run-1", store.experiment_id, "e", store.tracking_uri, store.sweep_run_id, "a", None, None)
    slow_logging()

batch.finished_runs_by_cell = lambda store: {}  # no store to ask: no cell has a run yet
batch.log_cell = log_cell
from lpvkit import cli
sys.argv = ["lpvkit", "track-cells", *sys.argv[1:]]
sys.exit(cli.main())
"""


def _terminated(tmp_path, signals: int, script: str = TRACK_SLEEPER, arguments: tuple[str, ...] | None = None
                ) -> subprocess.CompletedProcess:
    """Run `lpvkit track-cell` (its logging slowed down; or `script` with `arguments`) and send it SIGTERM
    `signals` times: once it logs, once it cleans up."""
    import os
    import signal

    store = {"tracking_uri": "sqlite:///unused.db", "experiment_id": "1", "experiment_name": "e", "artifact_location": "a",
             "sweep_run_id": "r", "sweep_name": "sweep"}
    (tmp_path / "experiment.json").write_text(json.dumps(store))
    settings = tmp_path / "settings.json"
    settings.write_text('{"seed": 1}')
    if arguments is None:
        arguments = ("--cell", str(tmp_path / "cell"), "--settings", str(settings), "--output", str(tmp_path / "run.json"))
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    process = subprocess.Popen([sys.executable, "-c", script, "--store", str(tmp_path / "experiment.json"), *arguments],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines = [process.stdout.readline()]
    while lines[-1].startswith("["):  # track-cells' line for a cell it logged: wait for the slow one
        lines.append(process.stdout.readline())
    process.send_signal(signal.SIGTERM)
    if signals > 1:
        lines.append(process.stdout.readline())
        process.send_signal(signal.SIGTERM)  # again, as Snakemake and process-group kills do, while it cleans up
    out, err = process.communicate(timeout=60)
    return subprocess.CompletedProcess(process.args, process.returncode, "".join(lines) + out, err)


@pytest.mark.slow
@pytest.mark.parametrize("signals", [1, 2])
def test_sigterm_ends_track_cell_with_one_line_and_status_143_after_its_cleanup(tmp_path, signals):
    result = _terminated(tmp_path, signals)
    assert result.returncode == 143, result.stderr
    assert result.stderr == "lpvkit track-cell: terminated\n"  # no traceback
    assert result.stdout == "logging\ndiscarding the unfinished run\ndiscarded\n"  # a second SIGTERM does not cut the cleanup
    assert not (tmp_path / "run.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize("signals", [1, 2])
def test_sigterm_ends_track_cells_after_the_cell_it_was_logging_is_cleaned_up(tmp_path, signals):
    cells = [tmp_path / "sweep" / "pca" / "minmax" / f"n{n}" for n in (1, 2)]
    for cell in cells:
        cell.mkdir(parents=True)
    settings = {"pca/minmax/n1": {"seed": 1}, "pca/minmax/n2": {"seed": 1}}
    result = _terminated(tmp_path, signals, TRACK_CELLS_SLEEPER, ("--cells", *map(str, cells), "--settings", json.dumps(settings),
                                                                  "--output", str(tmp_path / "cells.json")))
    assert result.returncode == 143, result.stderr
    assert result.stderr == "lpvkit track-cells: terminated\n"  # no traceback
    logged, rest = result.stdout.split("\n", 1)
    assert logged.startswith("[1/2] pca/minmax/n1: run run-1 ")
    assert rest == "logging\ndiscarding the unfinished run\ndiscarded\n"  # a second SIGTERM does not cut the cleanup
    assert json.loads((cells[0] / "mlflow_run.json").read_text())["run_id"] == "run-1"  # the cell logged before it keeps its record
    assert not (cells[1] / "mlflow_run.json").exists() and not (tmp_path / "cells.json").exists()


def test_terminated_outside_main_still_exits_with_its_status():
    from lpvkit.termination import Terminated

    result = subprocess.run([sys.executable, "-c", "from lpvkit.termination import Terminated; raise Terminated(143)"],
                            check=False, capture_output=True, text=True, timeout=60)
    assert issubclass(Terminated, SystemExit)
    assert result.returncode == 143 and result.stderr == ""


def test_json_arguments_are_files_or_inline_json(tmp_path):
    from lpvkit.io import json_argument

    path = tmp_path / "settings.json"
    path.write_text('{"dt": 0.002, "wind": {"enabled": true}}\n')
    assert json_argument(str(path), "--settings") == {"dt": 0.002, "wind": {"enabled": True}}
    assert json_argument(' {"dt": 0.002}', "--settings") == {"dt": 0.002}
    assert json_argument(None, "--settings") is None
    with pytest.raises(FileNotFoundError, match=r"--settings .*missing.json: no such file"):
        json_argument(str(tmp_path / "missing.json"), "--settings")
    path.write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"--settings .*settings.json must be a JSON object"):
        json_argument(str(path), "--settings")
    with pytest.raises(ValueError, match="--config is not valid JSON"):
        json_argument("{dt: 1}", "--config")


def test_simulate_reads_its_settings_from_a_file_over_the_config(tmp_path):
    from lpvkit.cli import build_parser
    from lpvkit.simulation.cli import _simulation_settings

    path = tmp_path / "simulation.json"
    path.write_text('{"dt": 0.002, "excitation": {"duration": 1.0}}')
    args = build_parser().parse_args(["simulate", "--config", "config/smoke.yaml", "--settings", str(path), "--split", "train",
                                      "--descent", "0", "--output", "x.parquet"])
    section, seed, system = _simulation_settings(args)
    assert section["dt"] == 0.002 and section["excitation"] == {"duration": 1.0}  # the file's values win
    assert section["max_duration"] == 600.0 and seed == 20261213 and system == "gprv"  # the rest from the config
