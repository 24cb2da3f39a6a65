"""Exact LPV embeddings: A(x, u, w), B_u, B_w, the scheduling entries Γ and the hypercube Θ.

The classes are imported lazily (PEP 562): the command line names the routes without importing SymPy.
"""

from importlib import import_module

# The factorization routes every system may have: its physical one, and the automatic FTC; a system adds
# its own alternatives (`System.routes`, e.g. the GPRV's "gravity-attitude").
ROUTES: tuple[str, ...] = ("physical", "ftc")

_EXPORTS = {"Embedding": "embedding", "Entry": "embedding", "ThetaBounds": "embedding"}

__all__ = ["ROUTES", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"lpvkit.embedding.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lpvkit.embedding' has no attribute {name!r}")
