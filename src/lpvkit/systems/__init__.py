"""Nonlinear systems, one module each, and a registry to look them up by name.

The declarative types of `lpvkit.systems.base` are imported lazily (PEP 562), so that naming the systems
(the command line's choices) does not import SymPy.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from lpvkit.systems.base import System

_EXPORTS = {"Auxiliary": "auxiliary", "Factorization": "base", "OperatingRegion": "base", "Parameter": "base", "Signal": "base",
            "SymbolicModel": "base", "System": "base"}


def _gprv() -> System:
    from lpvkit.systems import gprv

    return gprv.system()


def _robot_arm() -> System:
    from lpvkit.systems import robot_arm

    return robot_arm.system()


REGISTRY: dict[str, Callable[[], System]] = {"gprv": _gprv, "robot_arm": _robot_arm}


def get_system(name: str) -> System:
    """Return the system registered under ``name`` (default parameters).

    Parameters
    ----------
    name : str
        A key of `REGISTRY`, e.g. "gprv" or "robot_arm".

    Returns
    -------
    System
        A new system object with its default parameters.

    Raises
    ------
    ValueError
        If `name` is not registered; the message lists the available names.
    """
    try:
        return REGISTRY[name]()
    except KeyError:
        raise ValueError(f"unknown system {name!r}; available: {sorted(REGISTRY)}") from None


__all__ = ["REGISTRY", *_EXPORTS, "get_system"]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"lpvkit.systems.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lpvkit.systems' has no attribute {name!r}")
