"""lpvkit: from a nonlinear flight-dynamics model to a reduced LPV model fit for controller synthesis."""

__all__ = ["__version__", "load_model"]


def __getattr__(name: str):
    """Lazy ``lpvkit.__version__`` and ``lpvkit.load_model``: importing lpvkit stays light (no package metadata
    read, no scipy, scikit-learn or torch), which every ``lpvkit`` job's start, served or not, goes through."""
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("lpvkit")
        except PackageNotFoundError:  # running from a source tree without installation
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    if name == "load_model":
        from lpvkit.reduction import load_model

        return load_model
    raise AttributeError(f"module 'lpvkit' has no attribute {name!r}")
