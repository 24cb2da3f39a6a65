"""Where numba keeps lpvkit's compiled functions: one folder per module and digest of its import closure.

numba caches a ``cache=True`` function in the ``__pycache__`` beside its source file, stamped with the
SHA-256 of that file alone. So every new checkout (a CI clone, a worktree, a copy) compiles every kernel
again (about 50 s of the smoke run on 2 cores), and a change in another module whose functions it calls or
inlines goes unseen (numba checks only the function's own file). `SourceClosureLocator` keeps them instead
in ``<lpvkit cache>/numba/<module>-<digest>/``, the digest being `lpvkit.provenance.code_digest` of the
module: its source and that of every lpvkit module it imports. The same code in any checkout finds the same
compiled functions; a change anywhere in the module's import closure gives another folder, so stale
compiled code is never loaded. numba's own stamp (the file's SHA-256) is still checked inside the folder.

Files outside the package (the generated kernels, which are named by their content; a user's own code)
keep numba's locators. A module that defines cached functions imports this one before its decorators run
(`install` is idempotent); an unwritable cache folder falls back to numba's locators too. The folders of
older code stay until removed: deleting ``<lpvkit cache>/numba`` while no lpvkit process runs only costs
the next run its compilation. A numba whose cache implementation has no ``CacheImpl._locator_classes`` list
(other releases name it otherwise) keeps its own locators.
"""

from __future__ import annotations

import functools
from pathlib import Path

from numba.core import caching

from lpvkit.provenance import SOURCE, code_digest
from lpvkit.user_cache import cache_dir

FOLDER = "numba"  # under cache_dir()


def module_name(source_file: str | Path) -> str | None:
    """The dotted name of the lpvkit module in ``source_file``, or None for a file outside the package."""
    try:
        relative = Path(source_file).resolve().relative_to(SOURCE)
    except ValueError:
        return None
    if relative.suffix != ".py":
        return None
    parts = relative.with_suffix("").parts
    return ".".join(("lpvkit", *(parts[:-1] if parts[-1] == "__init__" else parts)))


@functools.cache
def cache_folder(source_file: str | Path) -> Path | None:
    """``<lpvkit cache>/numba/<module>-<code_digest>``: where the compiled functions of ``source_file`` are kept (None outside lpvkit).

    Computed once per file and process: the digest of the code this process imported.
    """
    name = module_name(source_file)
    return None if name is None else cache_dir() / FOLDER / f"{name}-{code_digest(name)}"


class SourceClosureLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba cache locator of lpvkit's functions: `cache_folder` of their file (numba's stamp: the file's SHA-256)."""

    def __init__(self, py_func, py_file) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(cache_folder(py_file))

    def get_cache_path(self) -> str:
        """The folder the function's index and compiled code are kept in."""
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        """The locator of a function in an lpvkit module with a writable cache folder; None otherwise (numba's next locator)."""
        if module_name(py_file) is None:
            return None
        return super().from_function(py_func, py_file)


def install() -> None:
    """Put `SourceClosureLocator` first among numba's cache locators (once per process; numba's own where it has no list)."""
    locators = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
    if isinstance(locators, list) and SourceClosureLocator not in locators:
        locators.insert(0, SourceClosureLocator)


install()
