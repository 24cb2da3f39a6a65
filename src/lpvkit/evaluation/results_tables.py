"""The tables of docs/results.md from the sweep's cell folders: rank, conservatism, errors at chosen n_θ̂, fit to fly.

The full summary (results/summary.md) has 27 columns; the results page shows the few a reader compares,
rounded to three significant digits, so that `lpvkit results-tables` regenerates the page's tables.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from lpvkit.evaluation.summary import markdown_table
from lpvkit.regions.constructions import BOX_NAMES

ERROR_COLUMNS = (
    ("max e_Π", "max_e_pi"), ("RMS e_Π", "rms_e_pi"), ("max e_ẋ", "max_e_xdot"), ("RMS e_ẋ", "rms_e_xdot"),
    ("RMS e_ẋ/√N", "rms_e_xdot_per_sample"), ("conservatism (min-volume)", "conservatism_min-volume"),
)


def number(value: Any) -> str:
    """A value to three significant digits (whole numbers from 1000 to 99999); empty when missing or not finite."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if not isinstance(value, float):
        return str(value)
    return f"{value:.0f}" if 1e3 <= abs(value) < 1e5 else f"{value:.3g}"


def flight_text(row: dict[str, Any]) -> str:
    """'max position error [m] over compared time [s] (status)' of a flown cell, empty for cells not flown."""
    if row.get("flight_status") is None:
        return ""
    return f"{number(row['flight_position_error_max_m'])} over {number(row['flight_compared_until_s'])} ({row['flight_status']})"


def error_table(rows: Sequence[dict[str, Any]], n_values: Sequence[int]) -> str:
    """Errors, conservatism, flight and fit time of every cell whose n_θ̂ is in ``n_values``."""
    header = ["method", "norm", "n", *(title for title, _ in ERROR_COLUMNS), "flight: max position error [m] over [s]", "fit [s]"]
    lines = [
        [r["method"], r["normalization"], str(r["n"]), *(number(r.get(key)) for _, key in ERROR_COLUMNS), flight_text(r), number(r.get("fit_s"))]
        for r in rows
        if r["n"] in n_values
    ]
    return markdown_table(header, lines)


FITNESS_COLUMNS = (
    ("landed", None), ("shortest flight [s]", "flight_survival_min_s"), ("worst touchdown [m]", "flight_touchdown_distance_max_m"),
    ("max Δλ [1/s]", "eig_excess_max"), ("λ̂ at 5.5 km [1/s]", "trim_5500m_max_real_eig"),
    ("v̇ at 5.5 km [m/s²]", "trim_5500m_residual_m_s2"), ("v̇ at 500 m [m/s²]", "trim_500m_residual_m_s2"),
    ("RMS e_ẋ", "rms_e_xdot"), ("RMS e_Π", "rms_e_pi"), ("conservatism (min-volume)", "conservatism_min-volume"),
)


def fitness_table(rows: Sequence[dict[str, Any]]) -> str:
    """Whether each flown cell can fly: descents landed, shortest flight, worst touchdown, spurious eigenvalue, trim residuals, errors."""
    header = ["method", "norm", "n", *(title for title, _ in FITNESS_COLUMNS)]
    lines = []
    for r in rows:
        if r.get("flight_descents_flown") is None:
            continue
        landed = f"{r['flight_descents_landed']}/{r['flight_descents_flown']}"
        lines.append([r["method"], r["normalization"], str(r["n"]), landed,
                      *(number(r.get(key)) for _, key in FITNESS_COLUMNS[1:])])
    return markdown_table(header, lines)


def conservatism_table(rows: Sequence[dict[str, Any]], n: int) -> str:
    """Conservatism of every box construction for the cells at n_θ̂ = ``n``."""
    header = ["method", "norm", *BOX_NAMES]
    lines = [[r["method"], r["normalization"], *(number(r.get(f"conservatism_{b}")) for b in BOX_NAMES)] for r in rows if r["n"] == n]
    return markdown_table(header, lines)


def rank_table(rows: Sequence[dict[str, Any]]) -> str:
    """n_θ and the numerical rank of the normalized Π_train, per normalization (from the PCA cells)."""
    ranks: dict[str, tuple[str, str]] = {}
    for r in rows:
        if r.get("numerical_rank") is not None:
            ranks.setdefault(r["normalization"], (number(r.get("n_theta")), number(r["numerical_rank"])))
    return markdown_table(["normalization", "n_θ", "numerical rank of Π̄_N"], [[norm, *ranks[norm]] for norm in sorted(ranks)])


def grid_table(rows: Sequence[dict[str, Any]], column: str, n_values: Sequence[int] | None = None) -> str:
    """One summary column as a grid: a row per method × normalization (the sweep's order), a column per n_θ̂.

    Parameters
    ----------
    rows : sequence of dict
        Summary rows (`lpvkit.evaluation.summary.summary_rows`).
    column : str
        The summary column tabulated, e.g. "rms_e_pi_raw" or "flight_position_error_max_all_rad".
    n_values : sequence of int or None
        The n_θ̂ columns; None: every n of the rows.

    Returns
    -------
    str
        The markdown table; a cell without the value is "–".
    """
    if rows and not any(column in r for r in rows):
        known = sorted({c for r in rows for c in r})
        raise ValueError(f"no summary column {column!r}; the rows have: {', '.join(known)}")
    ns = sorted({r["n"] for r in rows}) if n_values is None else list(n_values)
    values = {(r["method"], r["normalization"], r["n"]): r.get(column) for r in rows}
    pairs = list(dict.fromkeys((r["method"], r["normalization"]) for r in rows))
    lines = [[method, norm, *(number(values.get((method, norm, n))) or "–" for n in ns)] for method, norm in pairs
             if any(values.get((method, norm, n)) is not None for n in ns)]
    return markdown_table(["method", "norm", *(f"n={n}" for n in ns)], lines)


def results_tables(rows: Sequence[dict[str, Any]], n_values: Sequence[int], regions_n: int) -> str:
    """The results page's three tables, each under a heading."""
    if not rows:
        raise ValueError("no sweep cells to tabulate")
    return (
        "### Rank\n\n" + rank_table(rows)
        + f"\n### Conservatism at n_θ̂ = {regions_n}\n\n" + conservatism_table(rows, regions_n)
        + f"\n### Errors at n_θ̂ ∈ {{{', '.join(map(str, n_values))}}}\n\n" + error_table(rows, n_values)
        + "\n### Fit to fly (the flown cells, every validation descent)\n\n" + fitness_table(rows)
    )
