"""lpvkit's cache folder in the user's home: generated kernels, numba's compiled functions, the empty MLflow store."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """``$LPVKIT_CACHE_DIR``, else ``~/.cache/lpvkit`` (a folder in the temporary directory when that cannot be made)."""
    root = Path(os.environ.get("LPVKIT_CACHE_DIR", Path.home() / ".cache" / "lpvkit"))
    try:
        root.mkdir(parents=True, exist_ok=True)
        return root
    except OSError:
        fallback = Path(tempfile.gettempdir()) / "lpvkit-cache"
        fallback.mkdir(parents=True, exist_ok=True)
        return fallback
