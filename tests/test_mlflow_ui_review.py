"""The MLflow UI as a reviewer sees it, in headless Chromium (scripts/mlflow_screenshots.py) on the shared smoke run.

`make ui-check` runs it (CI does, after `make test`, which leaves it out: marker `browser`); run any other way it
is skipped when no Chromium is installed (apt-get install -y chromium), and under `make ui-check` it fails instead
(LPVKIT_REQUIRE_CHROMIUM=1). The script starts `mlflow ui` over
the smoke store and checks that the experiment opens on its runs table (not the GenAI page), that the
review view lists every cell run by name with the key metric columns, and that its chart view draws
the comparison charts; it writes the two screenshots here into a temporary folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from itertools import product
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT

pytestmark = [pytest.mark.slow, pytest.mark.workflow, pytest.mark.browser]
SCRIPT = ROOT / "scripts" / "mlflow_screenshots.py"
sys.path.insert(0, str(SCRIPT.parent))
from mlflow_screenshots import find_chromium  # noqa: E402

CHROMIUM = find_chromium(None)
REQUIRED = os.environ.get("LPVKIT_REQUIRE_CHROMIUM") == "1"  # make ui-check: no browser is a failure, not a skip
NO_BROWSER = "no Chromium on PATH (apt-get install -y chromium): the UI check needs a browser"


@pytest.mark.skipif(CHROMIUM is None and not REQUIRED, reason=NO_BROWSER)
def test_reviewer_sees_the_cells_with_key_columns_and_the_comparison_charts(smoke_run, tmp_path):
    from PIL import Image

    assert CHROMIUM is not None, NO_BROWSER
    results, configfile = smoke_run
    sweep = yaml.safe_load(Path(configfile).read_text())["sweep"]
    cells = [f"{m}/{k}/n{n}" for m, k, n in product(sweep["methods"], sweep["normalizations"], sweep["n"])]
    command = [sys.executable, str(SCRIPT), "--store", str(results / "mlflow" / "experiment.json"), "--output", str(tmp_path),
               "--json", "--max-cells", str(len(cells))]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    found = json.loads(result.stdout)
    assert found["landing_is_runs"] and found["runs_table"]["cells"] == len(cells)
    assert found["sweep_row_hidden"]  # the cells are listed flat, not under a collapsed parent row
    assert len(found["charts"]) == 7 and found["charts_drawn"] >= 3  # 4 key metrics against n, parallel coordinates, 2 loss curves
    for name in ("mlflow_runs.png", "mlflow_compare.png"):
        with Image.open(tmp_path / name) as image:
            gray = np.asarray(image.convert("L").resize((64, 64)))
            assert image.size[0] >= 1600 and len(np.unique(gray)) > 20  # not blank
