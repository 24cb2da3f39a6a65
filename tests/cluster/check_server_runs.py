"""After the SLURM smoke sweep: every cell has exactly one FINISHED run on the tracking server, through its REST API.

Usage (slurm_smoke.sh runs it): check_server_runs.py URI RESULTS CONFIGFILE... — the config files in the
order given to Snakemake. Each cell of the sweep must have one active run under the sweep run of
RESULTS/mlflow/experiment.json, FINISHED, the one its mlflow_run.json names; the sweep run must count
every cell, and RESULTS must hold no sqlite store of its own. Exits 1 with what is wrong.
"""

from __future__ import annotations

import sys
from itertools import product
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: mlflow_server.py (not a package)
from mlflow_server import entries, get, search_runs

from lpvkit.configuration import load_config
from lpvkit.io import read_json


def problems(uri: str, results: Path, config: dict) -> tuple[list[str], str]:
    """What is wrong with the server's runs of the sweep (empty when nothing is), and a summary line."""
    sweep = config["sweep"]
    cells = sorted(f"{m}/{k}/n{n}" for m, k, n in product(sweep["methods"], sweep["normalizations"], sweep["n"]))
    store = read_json(results / "mlflow" / "experiment.json")
    experiment = get(uri, "experiments/get-by-name", experiment_name=config["mlflow"]["experiment"])["experiment"]
    found = []
    if store["tracking_uri"] != uri or store["experiment_id"] != experiment["experiment_id"]:
        found.append(f"experiment.json names {store['tracking_uri']} experiment {store['experiment_id']}")
    runs = search_runs(uri, experiment["experiment_id"], f"tags.`mlflow.parentRunId` = '{store['sweep_run_id']}'")
    for cell in cells:
        cell_runs = [run for run in runs if entries(run, "tags").get("cell") == cell]
        recorded = read_json(results / "sweep" / cell / "mlflow_run.json")["run_id"]
        if [(r["info"]["run_id"], r["info"]["status"]) for r in cell_runs] != [(recorded, "FINISHED")]:
            found.append(f"{cell}: runs {[(r['info']['run_id'], r['info']['status']) for r in cell_runs]}, mlflow_run.json {recorded}")
    if (results / "mlflow.db").exists():
        found.append(f"{results / 'mlflow.db'} exists: the jobs did not all track to the server")
    counted = entries(get(uri, "runs/get", run_id=store["sweep_run_id"])["run"], "tags").get("lpvkit.cells")
    if counted != str(len(cells)):
        found.append(f"the sweep run counts {counted} cells, the sweep has {len(cells)}")
    summary = (f"{len(cells)} cells, one FINISHED run each, under sweep run {store['sweep_run_id']} of experiment "
               f"{experiment['name']!r} (id {experiment['experiment_id']}) on {uri}")
    return found, summary


def main(argv: list[str]) -> int:
    uri, results, *configfiles = argv
    config = load_config(*configfiles)  # config/config.yaml, the overlays, the defaults: what the run saw
    found, summary = problems(uri, Path(results), config)
    print("\n".join(found) if found else summary, file=sys.stderr if found else sys.stdout)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
