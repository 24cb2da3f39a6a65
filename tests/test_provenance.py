"""The code digest of a workflow stage (lpvkit.provenance): what it covers, and that it changes exactly with that code."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lpvkit import provenance

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def copied_source(tmp_path, monkeypatch) -> Path:
    """A copy of src/lpvkit that the digest reads instead of the real one."""
    copy = tmp_path / "lpvkit"
    shutil.copytree(provenance.SOURCE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(provenance, "SOURCE", copy)
    provenance.module_imports.cache_clear()
    provenance.lazy_exports.cache_clear()
    yield copy
    provenance.module_imports.cache_clear()
    provenance.lazy_exports.cache_clear()


def test_the_closure_follows_module_level_function_level_and_relative_imports():
    closure = provenance.import_closure("lpvkit.reduction.cli")
    # module level, function level, lazy exports (lpvkit.reduction.PCAReducer) and module names in strings
    assert {"lpvkit.reduction.cli", "lpvkit.reduction.pca", "lpvkit.reduction.pca_methods", "lpvkit.data.pi"} <= closure
    assert "lpvkit.reduction.dnn.scheduling_map" in closure  # scheduling_map.MAP_MODULES: a saved DNN map is loaded by name
    assert {"lpvkit", "lpvkit.reduction"} <= closure  # the packages' __init__ run too
    assert not any(m.startswith(("lpvkit.regions", "lpvkit.plots", "lpvkit.tracking")) for m in closure)  # boxes: another stage
    assert {"lpvkit.regions", "lpvkit.regions.scheduling", "lpvkit.regions.oriented_box"} <= provenance.import_closure("lpvkit.regions.cli")
    tracking = provenance.import_closure("lpvkit.tracking.cli")
    assert {"lpvkit.tracking.cell", "lpvkit.tracking.retry", "lpvkit.tracking.models"} <= tracking  # relative imports
    with pytest.raises(ValueError, match="no lpvkit module 'lpvkit.nothing'"):
        provenance.module_imports("lpvkit.nothing")


def test_the_digest_changes_with_the_stages_code_and_only_with_it(copied_source):
    before = {stage: provenance.code_digest(stage) for stage in ("lpvkit.reduction.cli", "lpvkit.simulation.cli")}
    assert all(len(d) == provenance.DIGEST_LENGTH for d in before.values())
    pca = copied_source / "reduction" / "pca.py"
    pca.write_text(pca.read_text() + "\n# a change in the PCA reducer\n")
    provenance.module_imports.cache_clear()
    provenance.lazy_exports.cache_clear()
    after = {stage: provenance.code_digest(stage) for stage in before}
    assert after["lpvkit.reduction.cli"] != before["lpvkit.reduction.cli"]
    assert after["lpvkit.simulation.cli"] == before["lpvkit.simulation.cli"]  # descents do not run the PCA code


def test_the_digest_is_the_same_in_every_process():
    """Snakemake compares the param across runs: it must not depend on the process (hash seeds, dict order)."""
    here = provenance.code_digest("lpvkit.evaluation.cli")
    command = [sys.executable, "-c", "from lpvkit.provenance import code_digest; print(code_digest('lpvkit.evaluation.cli'))"]
    for seed in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        assert subprocess.run(command, capture_output=True, text=True, check=True, env=env, cwd=ROOT).stdout.strip() == here


def test_every_rule_passes_the_digest_of_the_code_it_runs():
    text = "\n".join(path.read_text() for path in (ROOT / "workflow" / "rules").glob("*.smk"))
    rules = len(re.findall(r"(?m)^rule \w+:$", text))
    assert rules == 34 and len(re.findall(r'(?m)^        code=code_digest\("lpvkit\.', text)) == rules and "LPVKIT_VERSION" not in text
    assert text.count("\n    benchmark:\n") == rules


STAGE_MODULES = ("lpvkit.embedding.cli", "lpvkit.simulation.cli", "lpvkit.data.cli", "lpvkit.reduction.cli",
                 "lpvkit.reduction.dnn.cli", "lpvkit.regions.cli", "lpvkit.evaluation.cli", "lpvkit.plots.cli",
                 "lpvkit.tracking.cli", "lpvkit.control.cli", "lpvkit.control.landings", "lpvkit.evaluation.wind_cli")


@pytest.mark.parametrize("stage", STAGE_MODULES)
def test_the_closure_holds_every_module_an_import_really_loads(stage):
    """The static closure against Python itself: what importing the stage module loads, in a fresh interpreter."""
    script = f"import sys, {stage}; print(' '.join(m for m in sys.modules if m == 'lpvkit' or m.startswith('lpvkit.')))"
    loaded = set(subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, cwd=ROOT).stdout.split())
    assert stage in loaded and loaded <= provenance.import_closure(stage), loaded - provenance.import_closure(stage)


def import_cycles() -> list[list[str]]:
    """Every cycle of the import statements of src/lpvkit (module level, in functions and under TYPE_CHECKING alike)."""
    import pkgutil

    import lpvkit

    modules = ["lpvkit", *(m.name for m in pkgutil.walk_packages(lpvkit.__path__, "lpvkit."))]
    graph = {m: sorted(provenance.module_imports(m, names_in_strings=False)) for m in modules}
    cycles, state = [], {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for target in graph.get(module, ()):
            if state.get(target) == "open":
                cycles.append([*path[path.index(target):], target])
            elif target not in state:
                visit(target, [*path, target])
        state[module] = "done"

    for module in modules:
        if module not in state:
            visit(module, [module])
    return cycles


def test_no_import_cycle_in_src():
    """dnn ↔ dnn_train (now dnn.estimator and dnn.engine), systems.base ↔ codegen, systems.base ↔ validation,
    systems ↔ gprv and systems.base ↔ embedding (System.embedding() and the embedding's annotations) were
    cycles once. Imports for annotations only (``if TYPE_CHECKING:``) never run and do not count."""
    assert import_cycles() == []
