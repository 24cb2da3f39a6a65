"""The code digest of a workflow stage (lpvkit.provenance): what it covers, and that it changes exactly with that code."""

from __future__ import annotations

import json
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


def test_the_digests_are_kept_per_source_tree_and_a_kept_one_is_what_the_source_gives(copied_source, monkeypatch):
    """The cache saves the import scan of every Snakemake process: a warm call parses nothing, its digest equals
    the computed one, any edit of any file gives a new tree key (a kept digest is never stale), and a cache that
    cannot be read or written changes nothing."""
    stages = ("lpvkit.reduction.cli", "lpvkit.plots.cli")
    computed = {stage: provenance.code_digest(stage) for stage in stages}
    cache = copied_source / provenance.CACHE_FILE
    kept = json.loads(cache.read_text())
    assert kept == {"tree": provenance.source_tree_digest(), "digests": computed}

    def no_scan(name):
        raise AssertionError(f"{name} was computed again")

    with monkeypatch.context() as patched:  # warm: read from the cache, in this process and in a new one
        patched.setattr(provenance, "_closure_digest", no_scan)
        assert {stage: provenance.code_digest(stage) for stage in stages} == computed
    # the copy holds the files of src/lpvkit: another process, reading those, finds the same key
    script = "from lpvkit import provenance; print(provenance.source_tree_digest())"
    assert subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                          cwd=ROOT).stdout.strip() == kept["tree"]

    figure = copied_source / "plots" / "errors.py"  # outside the reduction stage's closure: its digest stays
    figure.write_text(figure.read_text() + "\n# a change in a figure\n")
    assert provenance.source_tree_digest() != kept["tree"]
    provenance.module_imports.cache_clear()
    original, calls = provenance._closure_digest, []
    with monkeypatch.context() as patched:
        patched.setattr(provenance, "_closure_digest", lambda name: calls.append(name) or original(name))
        assert provenance.code_digest("lpvkit.reduction.cli") == computed["lpvkit.reduction.cli"]
        assert provenance.code_digest("lpvkit.plots.cli") != computed["lpvkit.plots.cli"]
    assert calls == list(stages)  # both computed again under the new key
    assert json.loads(cache.read_text())["tree"] == provenance.source_tree_digest()

    cache.write_text("{not json")  # a corrupt cache is ignored and written again
    assert provenance.code_digest("lpvkit.plots.cli") != computed["lpvkit.plots.cli"]
    assert json.loads(cache.read_text())["digests"] == {"lpvkit.plots.cli": provenance.code_digest("lpvkit.plots.cli")}
    shutil.rmtree(cache.parent)
    cache.parent.write_text("")  # no folder can be made for the cache (a file in its place): digests as before
    assert provenance.code_digest("lpvkit.reduction.cli") == computed["lpvkit.reduction.cli"]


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
