"""The regions stage: boxes built once per scheduling map and shared by its cells, stored exactly, and a
change of the box constructions reruns the regions without refitting or retraining any cell."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from conftest import job_counts, run_snakemake, smoke_config
from lpvkit.cells import CellKey, sweep_keys
from lpvkit.data.pi import read_pi
from lpvkit.reduction import PCAReducer, load_model
from lpvkit.regions import build_boxes, in_box_coordinates, read_boxes, scheduling_regions, transform_affine, write_boxes
from lpvkit.systems import gprv

BOX_FIELDS = ("center", "rotation", "lower", "upper")


@pytest.mark.slow
def test_boxes_round_trip_bit_for_bit_and_give_the_regions_built_in_one_step(tmp_path):
    """write_boxes/read_boxes keep every float (JSON's shortest round-trip form), and the two-step regions
    (build_boxes, then in_box_coordinates) equal scheduling_regions on the same θ̂ exactly."""
    rng = np.random.default_rng(3)
    theta = rng.standard_normal((4000, 3)) @ np.array([[2.0, 0.3, 0.0], [0.0, 0.5, 0.1], [0.0, 0.0, 0.05]])
    M0, M = rng.standard_normal((4, 6)), rng.standard_normal((3, 4, 6))
    built = build_boxes(theta, seed=7)
    back = read_boxes(write_boxes(tmp_path / "boxes.json", built, {"test": True}))
    assert back.conservatism == built.conservatism and back.conservatism_note == built.conservatism_note
    assert back.hull_volume == built.hull_volume and back.ball_radius == built.ball_radius and back.n_points == 4000
    np.testing.assert_array_equal(back.ball_center, built.ball_center)
    for method, box in built.boxes.items():
        assert back.boxes[method].kind == box.kind
        for field in BOX_FIELDS:
            np.testing.assert_array_equal(getattr(back.boxes[method], field), getattr(box, field), err_msg=f"{method}.{field}")
    one_step = scheduling_regions(theta, M0, M, seed=7)
    two_step = in_box_coordinates(back, M0, M)
    for method, region in one_step.regions.items():
        np.testing.assert_array_equal(two_step.regions[method].M0_box, region.M0_box)
        np.testing.assert_array_equal(two_step.regions[method].M_box, region.M_box)
        # The region's model is the model itself in the box's normalized coordinates s ∈ [-1, 1]^n.
        reference_M0, reference_M = transform_affine(M0, M, region.box, normalized=True)
        np.testing.assert_array_equal(region.M0_box, reference_M0)
        np.testing.assert_array_equal(region.M_box, reference_M)


def _settings(config):
    return yaml.safe_load(config.read_text())


def test_cells_of_one_scheduling_map_share_its_boxes(smoke_run):
    """pca and pca-ls at the same (norm, n) take one boxes.json, built on θ̂ of every Π row by PCA's map (the
    exact transform of an independent PCAReducer fit), and each cell's regions.npz holds those boxes with its
    own matrices in them; every DNN cell has boxes of its own."""
    results, config = smoke_run
    sweep = _settings(config)["sweep"]
    keys = _keys(_settings(config))
    maps = sorted({key.map_key.name for key in keys})
    built = sorted(str(p.parent.relative_to(results / "regions")) for p in (results / "regions").rglob("boxes.json"))
    assert built == maps and len(maps) < len(keys)  # one boxes job per map, fewer than cells
    benchmarks = sorted(p.stem for p in (results / "benchmarks" / "boxes").glob("*.tsv"))
    assert benchmarks == sorted(CellKey.parse(name).stem for name in maps)

    system = gprv.system()
    tables = [read_pi(results / "data" / f"pi_{split}.parquet", system) for split in ("train", "validation")]
    key = CellKey("pca", "minmax", max(sweep["n"]))
    reducer = PCAReducer(n_components=key.n, normalization=key.normalization).fit(tables[0].gamma())
    theta = np.vstack([reducer.transform(t.gamma()) for t in tables])
    boxes = read_boxes(results / "regions" / "pca" / key.normalization / f"n{key.n}" / "boxes.json")
    assert boxes.n_points == theta.shape[0]
    for box in boxes.boxes.values():  # every θ̂ row lies in every box (to round-off of the box coordinates)
        s = box.to_box_coordinates(theta, normalized=True)
        assert np.abs(s).max() <= 1.0 + 1e-9

    for method in ("pca", "pca-ls"):
        folder = results / "sweep" / method / key.normalization / f"n{key.n}"
        model = load_model(folder)
        cell = json.loads((folder / "cell.json").read_text())
        assert cell["boxes"].endswith(f"regions/pca/{key.normalization}/n{key.n}/boxes.json")
        assert {m: r["conservatism"] for m, r in cell["regions"].items()} == boxes.conservatism
        with np.load(folder / "regions.npz") as regions:
            for name, box in boxes.boxes.items():
                stem = name.replace("-", "_")
                for field in BOX_FIELDS:
                    np.testing.assert_array_equal(regions[f"{stem}.{field}"], getattr(box, field))
                M0_box, M_box = transform_affine(model.M0, model.M, box, normalized=True)
                np.testing.assert_array_equal(regions[f"{stem}.M0_box"], M0_box)
                np.testing.assert_array_equal(regions[f"{stem}.M_box"], M_box)
    pca, pca_ls = (load_model(results / "sweep" / m / key.normalization / f"n{key.n}") for m in ("pca", "pca-ls"))
    assert not np.array_equal(pca.M, pca_ls.M)  # the same boxes, other matrices: the LS re-fit


@pytest.mark.workflow
def test_a_new_box_construction_reruns_the_regions_and_no_reduction(tmp_path):
    """Changing sweep.regions reruns the boxes (once per map) and every cell's regions; no descent, Π table,
    reduce_pca, train_dnn or DNN stack job. A workflow of its own: Snakemake compares the params it recorded."""
    sweep = {"methods": ["pca", "pca-ls", "dnn"], "normalizations": ["minmax"], "n": [1, 2], "regions": ["hypercube", "min-volume"],
             "vertices": False}
    configfile = smoke_config(tmp_path, sweep=sweep)
    settings = yaml.safe_load(configfile.read_text())
    cells = [str(key.folder(tmp_path / "results" / "sweep") / "cell.json") for key in _keys(settings)]
    first = run_snakemake(configfile, *cells)
    assert first.returncode == 0, first.stderr[-3000:]
    settings["sweep"]["regions"] = ["hypercube"]
    configfile.write_text(yaml.safe_dump(settings, sort_keys=False))
    plan = run_snakemake(configfile, *cells, extra=("-n",))
    assert plan.returncode == 0, plan.stderr[-3000:]
    jobs = job_counts(plan.stdout + plan.stderr)
    assert jobs == {"boxes": 4, "regions": 6}, jobs  # maps pca/minmax/n1, n2 and dnn/minmax/n1, n2; six cells


def _keys(settings):
    sweep = settings["sweep"]
    return sweep_keys(sweep["methods"], sweep["normalizations"], sweep["n"])

