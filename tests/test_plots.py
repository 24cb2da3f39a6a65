"""The paper's figures: drawn from synthetic records (any subset of methods) and from the smoke workflow."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pytest
import yaml

from lpvkit.plots.errors import error_figure
from lpvkit.plots.fitness import fitness_figure, load_cells
from lpvkit.plots.flights import Track, flights_figure
from lpvkit.plots.regions import panel_from_cell, regions_figure
from lpvkit.plots.singular_values import Spectrum, singular_values_figure
from lpvkit.plots.style import COLUMN_WIDTH_IN, DPI, save_figure

RADIUS = 6_371_000.0


def assert_png(path, height_in: float | None = None) -> None:
    """A non-blank PNG, 3.5 in wide at 300 dpi (and ``height_in`` high when given)."""
    image = mpimg.imread(path)
    assert image.shape[1] == round(COLUMN_WIDTH_IN * DPI)
    if height_in is not None:
        assert image.shape[0] == round(height_in * DPI)
    assert image[..., :3].std() > 0.01  # something is drawn


def assert_pdf(path) -> None:
    """A PDF file with content."""
    data = path.read_bytes()
    assert data.startswith(b"%PDF") and len(data) > 2000


def metrics(method: str, norm: str, n: int, scale: float) -> dict:
    """A synthetic metrics.json record."""
    return {"method": method, "normalization": norm, "n": n, "n_samples": 1000, "max_e_pi": scale / n, "rms_e_pi": 3 * scale / n,
            "max_e_xdot": 2 * scale / n, "rms_e_xdot": 5 * scale / n}


@pytest.mark.slow
@pytest.mark.parametrize("methods", [("pca",), ("pca", "dnn", "pca-ls")])
def test_error_figures_draw_whatever_methods_exist(tmp_path, methods):
    records = [metrics(m, norm, n, k + 1.0) for k, m in enumerate(methods) for norm in ("std", "minmax") for n in (1, 2, 3)]
    for measure in ("pi", "xdot"):
        paths = save_figure(error_figure(records, measure), tmp_path / f"errors_{measure}")
        assert [p.suffix for p in paths] == [".png", ".pdf"]
        assert_png(paths[0], 3.2)
        assert_pdf(paths[1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["errors_pi.pdf", "errors_pi.png", "errors_xdot.pdf", "errors_xdot.png"]


def test_singular_values_figure(tmp_path):
    spectra = {norm: Spectrum(norm, np.r_[np.logspace(0, -8, 40), np.full(29, 1e-17), 0.0], 40, 1e-12) for norm in ("std", "minmax")}
    png, _ = save_figure(singular_values_figure(spectra), tmp_path / "sv")
    assert_png(png, 2.3)


def test_flight_figure_with_a_diverged_flight(tmp_path):
    t = np.linspace(0, 100, 1001)
    x = np.zeros((t.size, 12))
    x[:, 0], x[:, 2], x[:, 5], x[:, 6] = 10 * t, RADIUS + 300 - 3 * t, 0.01 * t, 12.0
    good = x.copy()
    good[:, 1] += 0.5
    reference = Track("nonlinear", t, x, "landed")
    flights = [Track("n = 3", t, good, "landed", t, np.full(t.size, 0.5)),
               Track("n = 5", t[:300], x[:300] * 1.0001, "blow-up", t[:300], np.linspace(0, 400, 300))]
    png, pdf = save_figure(flights_figure(reference, flights, RADIUS, "pca, minmax"), tmp_path / "flights")
    assert_png(png, 4.4)
    assert_pdf(pdf)


def test_the_layout_is_solved_once_for_every_format_and_the_png_is_the_one_a_png_alone_gives(tmp_path, monkeypatch):
    """save_figure solves the constrained layout for its first format and keeps it for the next (~0.5 s a figure)."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    def figure():
        spectra = {norm: Spectrum(norm, np.r_[np.logspace(0, -8, 40), np.full(29, 1e-17), 0.0], 40, 1e-12) for norm in ("std", "minmax")}
        return singular_values_figure(spectra)

    solved = []
    execute = ConstrainedLayoutEngine.execute
    monkeypatch.setattr(ConstrainedLayoutEngine, "execute", lambda engine, fig: solved.append(fig) or execute(engine, fig))
    png, pdf = save_figure(figure(), tmp_path / "both")
    assert len(solved) == 1
    assert_png(png, 2.3)
    assert_pdf(pdf)
    alone, = save_figure(figure(), tmp_path / "alone", formats=("png",))
    assert png.read_bytes() == alone.read_bytes()


@pytest.mark.slow
def test_regions_figure_computes_ball_and_box_without_regions_json(tmp_path):
    theta = np.random.default_rng(0).normal(size=(500, 3)) * [3.0, 1.0, 0.5]
    panels = [panel_from_cell("PCA", theta, None), panel_from_cell("DNN", theta[:, ::-1], tmp_path / "absent.json")]
    assert np.all(np.linalg.norm(theta - panels[0].center, axis=1) <= panels[0].radius * (1 + 1e-9))
    assert np.all(panels[0].box.contains(theta, tol=1e-9))
    png, _ = save_figure(regions_figure(panels), tmp_path / "regions")
    assert_png(png, 2.1)


def test_fitness_figure_from_cell_folders(tmp_path):
    """Cells with and without flights (one not landed) and one folder without metrics: read, drawn at column width."""
    folders = []
    for method in ("pca", "pca-xdot-ls-ga"):
        for n in (3, 5, 10):
            folder = tmp_path / "sweep" / method / "minmax" / f"n{n}"
            folder.mkdir(parents=True)
            dynamics = {"descents": {"eig_excess_max": 0.2 / n if method == "pca" else 1e-4}}
            (folder / "metrics.json").write_text(json.dumps({"dynamics": dynamics}))
            landed = method != "pca" or n == 10
            flight = {"survival_min_s": 1330.0 if landed else 40.0 * n, "touchdown_distance_max_m": 300.0 / n if landed else None,
                      "descents": [{"reference_end_s": 1330.0}]}
            (folder / "flight.json").write_text(json.dumps(flight))
            folders.append(folder)
    (tmp_path / "sweep" / "dnn" / "minmax" / "n3").mkdir(parents=True)
    cells = load_cells([*folders, tmp_path / "sweep" / "dnn" / "minmax" / "n3"])
    assert len(cells) == 6 and {c["method"] for c in cells} == {"pca", "pca-xdot-ls-ga"}
    png, pdf = save_figure(fitness_figure(cells), tmp_path / "fitness")
    assert_png(png, 5.2)
    assert_pdf(pdf)


def test_smoke_workflow_figures(smoke_run):
    """Every figure of the smoke config exists in each of its formats: a non-blank PNG of paper column width, a PDF."""
    results, config = smoke_run
    settings = yaml.safe_load(config.read_text())
    sweep = settings["sweep"]
    stems = {"fig2_singular_values": 2.3, "fig3_errors_pi": 3.2, "fig3_errors_xdot": 3.2, "fig5_regions_minmax_n3": 2.1,
             "fig_fitness": 5.2}
    stems |= {f"fig4_flights_{m}_{norm}": 4.4 for m in sweep["methods"] for norm in sweep["normalizations"]}
    if len([m for m in settings["evaluation"]["regions_methods"] if m in sweep["methods"]]) == 1:
        stems["fig5_regions_minmax_n3"] = 3.2
    if settings["control"]["cells"]:
        stems["fig_landings"] = 2.8  # calm and wind panels
    formats = settings["evaluation"]["figure_formats"]
    assert "png" in formats
    for stem, height in stems.items():
        assert_png(results / "figures" / f"{stem}.png", height)
        if "pdf" in formats:
            assert_pdf(results / "figures" / f"{stem}.pdf")
        assert sorted(p.suffix for p in (results / "figures").glob(f"{stem}.*")) == sorted(f".{f}" for f in formats)
    leftovers = [p.name for p in (results / "figures").iterdir() if p.name.startswith(".")]
    assert not leftovers  # no temporary files from the atomic writes
    reference = json.loads((results / "flights" / "validation-0000" / "reference.json").read_text())
    assert reference["status"] == "landed"


def test_coinciding_error_curves_stay_visible_and_the_legend_is_out_of_the_data(tmp_path):
    """The DNN's curves equal PCA's: drawn beside them (shifted in n), named in the legend, which covers no panel."""
    from lpvkit.plots.errors import MAX_SHIFT, coinciding

    records = [metrics(m, norm, n, (5.0 if m == "pca-ls" else 1.0) * (2.0 if norm == "std" else 1.0))
               for m in ("pca", "dnn", "pca-ls") for norm in ("std", "minmax") for n in (1, 2, 3)]
    assert coinciding(records, "xdot") == {"dnn": "pca"}
    fig = error_figure(records, "xdot")
    fig.canvas.draw()
    lines = {}
    for line in fig.axes[0].get_lines():
        lines.setdefault(tuple(np.round(line.get_ydata(), 12)), []).append(np.asarray(line.get_xdata()))
    pca_dnn = [xs for xs in lines.values() if len(xs) == 2]  # same values: the pca and dnn curves of one normalization
    assert len(pca_dnn) == 2 and all(0 < abs(a - b).min() and abs(a - b).max() <= 2 * MAX_SHIFT for a, b in pca_dnn)
    legend = fig.legends[0]
    assert "dnn (= pca)" in [t.get_text() for t in legend.get_texts()]
    box = legend.get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
    png, _ = save_figure(fig, tmp_path / "errors")
    assert_png(png, 3.2)


@pytest.mark.slow
@pytest.mark.parametrize("scale", [1.0, 1 / 70])
def test_regions_figure_tick_labels_do_not_collide(scale):
    """At most three ticks per 3-D axis; no tick label or axis label overlaps another or leaves the figure."""
    theta = np.random.default_rng(1).normal(size=(500, 3)) * [300.0, 100.0, 50.0] * scale
    titles = ("PCA, minmax\nconservatism 0.55", "DNN, minmax\nconservatism 0.79")  # two lines, as the workflow's
    fig = regions_figure([panel_from_cell(titles[0], theta, None), panel_from_cell(titles[1], theta / 2, None)])
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()

    def shown(axis):  # the tick labels drawn: those inside the axis' view interval
        low, high = sorted(axis.get_view_interval())
        return [tick.label1 for tick in axis.get_major_ticks() if low <= tick.get_loc() <= high and tick.label1.get_text()]

    ax = fig.axes[0]  # the left panel (the right one's tick label extents are not reliable in mplot3d)
    axes3d = (ax.xaxis, ax.yaxis, ax.zaxis)
    assert all(2 <= len(shown(axis)) <= 3 for axis in axes3d)
    boxes = [t.get_window_extent(renderer) for axis in axes3d for t in shown(axis)]
    boxes += [a.label.get_window_extent(renderer) for a in axes3d]  # the axis labels too
    boxes += [a.title.get_window_extent(renderer) for a in fig.axes]  # and both titles
    overlapping = [(i, j) for i in range(len(boxes)) for j in range(i) if boxes[i].overlaps(boxes[j])]
    assert not overlapping, [(boxes[i], boxes[j]) for i, j in overlapping]
    width, height = fig.canvas.get_width_height()
    assert all(b.x0 >= 0 and b.y0 >= 0 and b.x1 <= width and b.y1 <= height for b in boxes)  # nothing cut off
