"""numba's compiled lpvkit functions are kept per module and import-closure digest, outside the checkout (`lpvkit.numba_cache`)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import lpvkit.rk4
from lpvkit import numba_cache
from lpvkit.provenance import SOURCE, code_digest

PROBE = """
import json, lpvkit.rk4 as r
r.rk4_scratch(3)
s = r.rk4_scratch.stats
print(json.dumps({"path": s.cache_path, "hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values())}))
"""


def test_module_names_and_folders() -> None:
    assert numba_cache.module_name(lpvkit.rk4.__file__) == "lpvkit.rk4"
    assert numba_cache.module_name(SOURCE / "evaluation" / "__init__.py") == "lpvkit.evaluation"
    assert numba_cache.module_name(__file__) is None  # a test file: numba's own locators
    folder = numba_cache.cache_folder(lpvkit.rk4.__file__)
    assert folder.name == f"lpvkit.rk4-{code_digest('lpvkit.rk4')}" and folder.parent.name == numba_cache.FOLDER
    assert lpvkit.rk4.rk4_scratch.stats.cache_path == str(folder)  # the locator numba chose


def _probe(checkout: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(checkout), "LPVKIT_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True, timeout=300)
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.slow  # two interpreters on a copied checkout, one compiling: `make test` runs it, `make test-fast` does not
def test_another_checkout_of_the_same_code_loads_it_and_an_edit_in_the_import_closure_compiles_again(tmp_path) -> None:
    """Checkout b finds what a compiled (cache hit, nothing in its own __pycache__); an edit of rk4 compiles anew in
    another folder; an edit of a module rk4 does not import changes nothing."""
    cache = tmp_path / "cache"
    a, b = tmp_path / "a", tmp_path / "b"
    for checkout in (a, b):
        shutil.copytree(SOURCE, checkout / "lpvkit", ignore=shutil.ignore_patterns("__pycache__"))
    first = _probe(a, cache)
    assert first["misses"] == 1 and first["hits"] == 0 and Path(first["path"]).parent == cache / numba_cache.FOLDER
    second = _probe(b, cache)
    assert second == {**first, "hits": 1, "misses": 0}
    assert not list((b / "lpvkit").rglob("*.nbi"))  # nothing compiled into the checkout
    with open(b / "lpvkit" / "plots" / "style.py", "a") as stream:  # not in rk4's import closure
        stream.write("\n# an edit elsewhere\n")
    assert _probe(b, cache) == second
    with open(b / "lpvkit" / "rk4.py", "a") as stream:
        stream.write("\n# an edit of the module\n")
    edited = _probe(b, cache)
    assert edited["misses"] == 1 and edited["hits"] == 0 and edited["path"] != first["path"]
