"""The PCA sweep cells of the smoke workflow: files, exactness at full rank, box coordinates, vertices."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lpvkit
from conftest import run_snakemake
from lpvkit.cli import main
from lpvkit.data.pi import read_pi
from lpvkit.systems import gprv

pytestmark = pytest.mark.workflow


def _cells(results, config):
    import yaml

    sweep = yaml.safe_load(config.read_text())["sweep"]
    return [results / "sweep" / m / norm / f"n{n}" for m in sweep["methods"] if m != "dnn" for norm in sweep["normalizations"] for n in sweep["n"]]


def test_every_cell_is_complete_and_a_rerun_does_nothing(smoke_run):
    results, config = smoke_run
    for cell in _cells(results, config):
        names = {p.name for p in cell.iterdir()}
        assert {"cell.json", "model.mat", "model.npz", "regions.json", "regions.mat", "regions.npz", "metrics.json"} <= names, cell
        assert not any(name.endswith(".tmp") for name in names)
        summary = json.loads((cell / "cell.json").read_text())
        assert summary["n_theta"] == 69 and 0 < summary["numerical_rank"] <= 69
        assert summary["regions"]["min-volume"]["volume"] <= summary["regions"]["hypercube"]["volume"] * (1 + 1e-9)
    again = run_snakemake(config, "-n")
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr


def test_box_coordinate_model_and_vertices_match_the_model(smoke_run):
    results, _ = smoke_run
    cell = results / "sweep" / "pca" / "minmax" / "n3"
    model = lpvkit.load_model(cell)
    system = gprv.system()
    validation = read_pi(results / "data" / "pi_validation.parquet", system)
    x, u = validation.signals(system)
    theta = model.schedule(x, u)
    A, B = model.matrices(theta)
    regions = np.load(cell / "regions.npz")
    for key in ("hypercube", "min_volume", "mvee_axes"):
        center, rotation, lower, upper = (regions[f"{key}.{f}"] for f in ("center", "rotation", "lower", "upper"))
        s = ((theta - center) @ rotation - (lower + upper) / 2) / ((upper - lower) / 2)
        assert np.all(np.abs(s) <= 1 + 1e-9)  # every validation point lies in the box
        M_box = regions[f"{key}.M0_box"] + np.einsum("ni,ijk->njk", s, regions[f"{key}.M_box"])
        np.testing.assert_allclose(M_box, np.concatenate([A, B], axis=2), rtol=1e-9, atol=1e-9 * np.abs(M_box).max())
        vertex_M, signs = regions[f"{key}.vertex_M"], regions[f"{key}.vertex_signs"]
        assert vertex_M.shape == (8, 12, 14) and signs.shape == (8, 3)
        corner = center + rotation @ ((lower + upper) / 2 + signs[5] * (upper - lower) / 2)
        A_c, B_c = model.matrices(corner[None, :])
        np.testing.assert_allclose(vertex_M[5], np.concatenate([A_c[0], B_c[0]], axis=1), rtol=1e-9, atol=1e-9 * np.abs(vertex_M[5]).max())


def test_full_rank_pca_adds_no_error_on_validation_descents(smoke_run, tmp_path):
    """With n_θ̂ = numerical rank, Γ̂ = Γ and Â x + B̂ u = f on the separate validation descents."""
    results, _ = smoke_run
    rank = json.loads((results / "sweep" / "pca" / "minmax" / "n1" / "cell.json").read_text())["numerical_rank"]
    cell = tmp_path / "rank"
    args = ["reduce-pca", "--pi-train", str(results / "data" / "pi_train.parquet"), "--pi-validation",
            str(results / "data" / "pi_validation.parquet"), "--n", str(rank), "--output", str(cell)]
    assert main(args) == 0
    model = lpvkit.load_model(cell)
    system = gprv.system()
    validation = read_pi(results / "data" / "pi_validation.parquet", system)
    x, u = validation.signals(system)
    gamma = validation.gamma()
    gamma_hat = model.gamma_hat(model.schedule(x, u))
    scale = np.abs(gamma).max(axis=0)
    assert np.max(np.abs(gamma_hat - gamma) / scale) < 1e-8
    f = system.f(x, u)
    assert np.max(np.abs(model.derivative(x, u) - f) / np.abs(f).max(axis=0)) < 1e-8


def test_bad_n_is_rejected(smoke_run, tmp_path):
    results, _ = smoke_run
    args = ["reduce-pca", "--pi-train", str(results / "data" / "pi_train.parquet"), "--pi-validation",
            str(results / "data" / "pi_validation.parquet"), "--n", "70", "--output", str(tmp_path / "c")]
    assert main(args) == 2
    assert not (tmp_path / "c").exists()
