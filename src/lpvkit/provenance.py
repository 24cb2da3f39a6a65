"""Which lpvkit code a workflow stage runs, as a digest that changes exactly when that code changes.

Snakemake reruns a job whose params changed (the ``params`` rerun trigger, on by default), but it cannot
see a change in the Python package a shell rule calls. Each rule therefore passes ``code=`` the
`code_digest` of the command-line module it runs: SHA-256 over the source of that module and of every
lpvkit module it imports, directly or through other lpvkit modules, at module level or inside a function
(imports are read from the source with `ast`, lazy exports and module names in strings included;
nothing is imported), with the ``__init__`` of every package on the way (Python runs those too). Editing the PCA reducer reruns the PCA cells and what
depends on them; editing a figure does not rerun a descent.

Reading the imports of every module costs a second or two, in every Snakemake process (each dry run, each
run): the digests are therefore kept in ``__pycache__/code-digests.json`` under the package, keyed by the
digest of the whole lpvkit source tree (every ``.py`` file's path and bytes), on which they depend alone.
Any change to any source file gives another key, so a stale digest is never read; a cache that cannot be
read or written is ignored.
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

PACKAGE = "lpvkit"
SOURCE = Path(__file__).resolve().parent
DIGEST_LENGTH = 16
CACHE_FILE = Path("__pycache__", "code-digests.json")  # under SOURCE


def module_path(name: str) -> Path | None:
    """The source file of an lpvkit module or package, or None if there is none."""
    if name != PACKAGE and not name.startswith(f"{PACKAGE}."):
        return None
    relative = Path(*name.split(".")[1:])
    for candidate in (SOURCE / relative / "__init__.py", (SOURCE / relative).with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def _packages(name: str) -> list[str]:
    """The packages above a module, outermost first (each one's __init__ runs on import)."""
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _lazy_getattr(tree: ast.Module) -> ast.FunctionDef | None:
    """A package's module-level ``def __getattr__`` (PEP 562 lazy attributes), if it has one."""
    return next((n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "__getattr__"), None)


@functools.cache
def lazy_exports(package: str) -> dict[str, str]:
    """name → module of a package's lazy exports: its ``_EXPORTS`` dict literal, and the names its
    ``__getattr__`` imports (``from m import name``)."""
    path = module_path(package)
    if path is None or path.name != "__init__.py":
        return {}
    tree = ast.parse(path.read_text(), str(path))
    exports: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "_EXPORTS" for t in node.targets):
            exports.update({name: f"{package}.{module}" for name, module in ast.literal_eval(node.value).items()})
    getattr_function = _lazy_getattr(tree)
    for node in ast.walk(getattr_function) if getattr_function else ():
        if isinstance(node, ast.ImportFrom) and not node.level and node.module:
            for alias in node.names:
                exports[alias.name] = lazy_exports(node.module).get(alias.name, node.module)
    return exports


def _is_type_checking(node: ast.AST) -> bool:
    """An ``if TYPE_CHECKING:`` block (imports for annotations only: they never run)."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk_pruned(tree: ast.Module, pruned: ast.AST | None) -> Iterator[ast.AST]:
    """Every node of `tree` (as `ast.walk`, in another order) but `pruned` and ``if TYPE_CHECKING:`` blocks,
    with everything under them."""
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if node is pruned or _is_type_checking(node):
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


@functools.cache
def module_imports(name: str, names_in_strings: bool = True) -> frozenset[str]:
    """The lpvkit modules `name` imports anywhere in its source.

    Counted, outside ``if TYPE_CHECKING:`` blocks (annotations only, never run): ``import m``; ``from p import x`` (p, and p.x where that is a module, or the module of p's lazy
    export x); relative imports, resolved; and every string literal that names an lpvkit module (what
    `importlib.import_module` loads, e.g. a registry of map kinds; left out with `names_in_strings`
    False, which gives the import statements alone). A package's ``__getattr__`` is not
    followed as a whole: each name imported from the package brings the module that name comes from.
    (Reaching a lazy export as an attribute, ``import p; p.x``, is not followed: lpvkit imports names.)
    """
    path = module_path(name)
    if path is None:
        raise ValueError(f"no lpvkit module {name!r} under {SOURCE}")
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    lazy = _lazy_getattr(tree) if path.name == "__init__.py" else None  # followed per name: lazy_exports
    found: set[str] = set()
    for node in _walk_pruned(tree, lazy):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            exports = lazy_exports(target)
            found.update(exports.get(alias.name, f"{target}.{alias.name}") for alias in node.names)
        elif (names_in_strings and isinstance(node, ast.Constant) and isinstance(node.value, str)
              and node.value.startswith(f"{PACKAGE}.")):
            found.add(node.value)
    return frozenset(m for m in found if m != name and module_path(m) is not None)


def import_closure(name: str) -> frozenset[str]:
    """`name`, every lpvkit module it reaches through imports, and the packages above each of them."""
    seen: set[str] = set()
    pending = [name]
    while pending:
        module = pending.pop()
        if module in seen:
            continue
        seen.add(module)
        pending.extend(module_imports(module))
        pending.extend(p for p in _packages(module) if module_path(p) is not None)
    return frozenset(seen)


def _closure_digest(name: str) -> str:
    """SHA-256 (DIGEST_LENGTH hex digits) of the source of `name`'s import closure, in module-name order."""
    digest = hashlib.sha256()
    for module in sorted(import_closure(name)):
        digest.update(module.encode() + b"\0" + module_path(module).read_bytes() + b"\0")
    return digest.hexdigest()[:DIGEST_LENGTH]


_TREE_DIGESTS: dict[tuple, str] = {}  # (path, mtime, size) of every source file → the tree's digest


def _source_files() -> list[tuple[str, str]]:
    """(path relative to SOURCE in POSIX form, absolute path) of every ``.py`` file under SOURCE, in path order."""
    files = []
    for folder, subfolders, names in os.walk(SOURCE):
        subfolders[:] = [name for name in subfolders if name != "__pycache__"]
        relative = os.path.relpath(folder, SOURCE).replace(os.sep, "/")
        files += [(name if relative == "." else f"{relative}/{name}", os.path.join(folder, name))
                  for name in names if name.endswith(".py")]
    return sorted(files)


def source_tree_digest() -> str:
    """SHA-256 of every ``.py`` file under SOURCE (relative path and bytes, in path order): what the digests
    of `code_digest` are a function of. The files are read again whenever one's size or mtime differs."""
    files = _source_files()
    stats = tuple((relative, stat.st_mtime_ns, stat.st_size) for relative, stat in ((r, os.stat(a)) for r, a in files))
    if stats not in _TREE_DIGESTS:
        digest = hashlib.sha256()
        for relative, path in files:
            digest.update(relative.encode() + b"\0" + Path(path).read_bytes() + b"\0")
        _TREE_DIGESTS[stats] = digest.hexdigest()
    return _TREE_DIGESTS[stats]


def _cached_digests(tree: str) -> dict[str, str]:
    """The digests kept for this source tree (empty when there are none, or the cache is unreadable)."""
    with contextlib.suppress(OSError, ValueError, TypeError, AttributeError):
        cache = json.loads((SOURCE / CACHE_FILE).read_text())
        if cache.get("tree") == tree:
            return {str(name): str(digest) for name, digest in cache["digests"].items()}
    return {}


def _keep_digests(tree: str, digests: dict[str, str]) -> None:
    """Write the cache atomically (a concurrent writer's names may be lost: they are computed again)."""
    from lpvkit.io import atomic_write

    with contextlib.suppress(OSError), atomic_write(SOURCE / CACHE_FILE) as stream:
        json.dump({"tree": tree, "digests": dict(sorted(digests.items()))}, stream)


def code_digest(name: str) -> str:
    """SHA-256 (DIGEST_LENGTH hex digits) of the source of `name`'s import closure, in module-name order.

    Read from the cache where this source tree's digest of `name` is kept, computed (and kept) otherwise.
    """
    tree = source_tree_digest()
    digests = _cached_digests(tree)
    if name not in digests:
        digests[name] = _closure_digest(name)
        _keep_digests(tree, digests)
    return digests[name]
