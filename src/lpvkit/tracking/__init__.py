"""MLflow tracking of the sweep: one experiment, a parent "sweep" run, and one run per sweep cell.

Modules, one job each:

- `store`: the tracking URI (env ``MLFLOW_TRACKING_URI`` wins over the config), and the one init step
  that creates the store, the experiment and the parent run (`experiment.json`);
- `retry`: bounded retries of the MLflow calls that another process can make fail for a moment (a lost
  check-then-insert race, a busy database), `RetryingClient`;
- `dataset`: the digest of the Π tables a sweep was fitted and evaluated on (`dataset.json`), and their
  dataset rows in the store, created once by one writer;
- `settings`: the config values that shape one cell (what the Snakemake rule passes as params);
- `record`: a cell folder read into tags, params, metrics, step curves and artifacts (no MLflow);
- `models`: the cell's model as an MLflow model (PCA: pyfunc; DNN: the torch encoder, `encoder`);
- `review`: what makes the experiment readable in the UI: its kind, descriptions, the git commit, the
  review view (a saved view of the runs table and its comparison charts), tables that replace themselves;
- `cell`: logging one cell as a run that replaces the cell's previous run;
- `sweep`: the parent run's artifacts (summary table, figures, config);
- `compare`: the comparison table back from MLflow (`lpvkit compare`);
- `cli`: ``lpvkit track-init``, ``track-dataset``, ``track-cell``, ``track-sweep``, ``compare``.

Importing this package sets ``MLFLOW_DISABLE_TELEMETRY=true`` (unless already set): the machines that
run the workflow are offline. Only the modules that talk to MLflow import it, and only when called.
"""

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
