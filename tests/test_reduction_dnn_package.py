"""The layout of lpvkit.reduction.dnn: one job per module, imports one way, numpydoc on the public API."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lpvkit import provenance

PACKAGE = Path(provenance.SOURCE) / "reduction" / "dnn"
MODULES = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__")
UNDOCUMENTED_ON_PURPOSE: set[str] = set()  # add a name only with its reason


def public_callables(tree: ast.Module, module: str):
    """(qualified name, function node, docstring that documents its parameters) of every public function and method."""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            yield f"{module}.{node.name}", node, ast.get_docstring(node) or ""
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            class_doc = ast.get_docstring(node) or ""
            fields = [s.target.id for s in node.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)]
            if any(isinstance(d, ast.Name) and d.id == "dataclass" or isinstance(d, ast.Call) and getattr(d.func, "id", "") == "dataclass"
                   for d in node.decorator_list):
                yield f"{module}.{node.name}", fields, class_doc
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and (not item.name.startswith("_") or item.name in ("__init__", "__call__")):
                    doc = ast.get_docstring(item) or ""
                    yield f"{module}.{node.name}.{item.name}", item, (class_doc + "\n" + doc) if item.name == "__init__" else doc


def parameter_names(node) -> list[str]:
    """The documented-to-be parameters of a function node (self and cls left out), or a dataclass's fields."""
    if isinstance(node, list):
        return node
    args = node.args
    names = [a.arg for a in [*args.posonlyargs, *args.args, *args.kwonlyargs]]
    names += [f"*{args.vararg.arg}"] if args.vararg else []
    names += [f"**{args.kwarg.arg}"] if args.kwarg else []
    return [n for n in names if n not in ("self", "cls")]


def documented(docstring: str) -> set[str]:
    """The names in the numpydoc ``Parameters`` section: lines ``name : type`` (or ``a, b : type``)."""
    match = re.search(r"^Parameters\n-{10,}\n(.*?)(?:^\w[^\n]*\n-{3,}\n|\Z)", docstring, re.S | re.M)
    if not match:
        return set()
    names = set()
    for line in match.group(1).splitlines():
        entry = re.match(r"^(\*{0,2}\w+(?:, \*{0,2}\w+)*) : \S", line)
        if entry:
            names.update(entry.group(1).split(", "))
    return names


@pytest.mark.parametrize("module", MODULES)
def test_every_module_says_its_job_and_documents_every_parameter(module):
    """Each module has a docstring; every parameter of a public function, method or class is in its
    numpydoc Parameters section as ``name : type`` (a class's constructor parameters in the class docstring)."""
    tree = ast.parse((PACKAGE / f"{module}.py").read_text())
    assert (ast.get_docstring(tree) or "").strip(), f"{module} has no module docstring"
    missing = {}
    for name, node, docstring in public_callables(tree, module):
        if name in UNDOCUMENTED_ON_PURPOSE:
            continue
        lacking = [p for p in parameter_names(node) if p not in documented(docstring)]
        if lacking:
            missing[name] = lacking
    assert missing == {}


def test_the_engine_does_not_import_the_estimator_and_the_package_is_light():
    """engine → estimator would close the old cycle; importing the package or its command loads no torch or sklearn."""
    closure = provenance.import_closure("lpvkit.reduction.dnn.engine")
    assert "lpvkit.reduction.dnn.estimator" not in closure and "lpvkit.reduction.dnn.cli" not in closure
    assert "lpvkit.reduction.dnn.estimator" not in provenance.import_closure("lpvkit.reduction.dnn.scheduling_map")
    code = ("import sys, lpvkit.reduction.dnn, lpvkit.reduction.dnn.cli, lpvkit.reduction.dnn.protocol; "
            "print(sorted(m for m in ('torch', 'sklearn', 'scipy') if m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"


def test_public_names_resolve_to_their_modules():
    """lpvkit.reduction's and lpvkit.reduction.dnn's lazy exports name the modules that define them."""
    import lpvkit.reduction as reduction
    import lpvkit.reduction.dnn as dnn

    for package in (reduction, dnn):
        for name, module in package._EXPORTS.items():
            value = getattr(package, name)
            if isinstance(value, type) or callable(value):
                assert value.__module__ == f"{package.__name__}.{module}", name
    assert reduction.DNNSchedulingMap.__module__ == "lpvkit.reduction.dnn.scheduling_map"
    assert reduction.DNNReducer is dnn.DNNReducer
