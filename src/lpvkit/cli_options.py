"""Command-line options that several ``lpvkit`` commands share, defined once (light: no NumPy at import)."""

from __future__ import annotations

import argparse

from lpvkit.embedding import ROUTES
from lpvkit.systems import REGISTRY


def add_embedding_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--system`` and ``--route``: which system's embedding a command works on.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.

    Returns
    -------
    None
    """
    parser.add_argument("--system", default="gprv", choices=sorted(REGISTRY), help="system name (default: gprv)")
    parser.add_argument("--route", default="physical", metavar="ROUTE",
                        help=f"factorization route: {', '.join(ROUTES)} or one the system declares, e.g. the GPRV's "
                        "gravity-attitude (default: physical)")


def add_pi_options(parser: argparse.ArgumentParser) -> None:
    """Add the required ``--pi-train`` and ``--pi-validation``: the Π tables a command reads.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.

    Returns
    -------
    None
    """
    parser.add_argument("--pi-train", required=True, help="training Π table (Parquet)")
    parser.add_argument("--pi-validation", required=True, help="validation Π table (Parquet)")


def add_config_option(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--config``: the workflow config overlay(s) a command reads, as ``snakemake --configfile`` takes them.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    what : str
        What the command takes from the config, for the help.

    Returns
    -------
    None
        The option's value is a list of files (default empty: config/config.yaml alone), for
        `lpvkit.configuration.load_config`.
    """
    parser.add_argument("--config", nargs="*", default=[], metavar="FILE",
                        help=f"workflow config overlay(s), merged over config/config.yaml as snakemake --configfile does: {what}")


def add_log_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--log``: a long job's log file, its progress lines also on the terminal (`lpvkit.progress`).

    With ``--log`` the command runs inside `lpvkit.progress.job_log` (`lpvkit.cli.run_command`): everything it
    writes goes to the file, its one-line error too, and the command's `Progress` lines also reach the
    terminal it was started from (``args.terminal``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.

    Returns
    -------
    None
    """
    parser.add_argument("--log", default=None, metavar="FILE",
                        help="write everything to FILE, and progress lines (rate, ETA; every 30 s) also to the terminal")
