"""The sweep cell contract (lpvkit.cells): names, folders, stems, vocabularies, wildcards, cell.json."""

from __future__ import annotations

import re

import pytest
from snakemake.io import expand

from lpvkit.cells import (
    CELL_JSON,
    CellKey,
    is_dnn,
    is_pca,
    map_name,
    map_names,
    methods,
    read_cell_json,
    sweep_keys,
    wildcard_constraints,
    write_cell_json,
)
from lpvkit.reduction import NORMALIZATION_KINDS, PCA_METHODS
from lpvkit.reduction.dnn.protocol import PROTOCOLS


def test_a_key_has_one_name_folder_and_stem(tmp_path):
    key = CellKey("pca-ls", "minmax", 3)
    assert key.name == "pca-ls/minmax/n3" and key.stem == "pca-ls-minmax-n3"
    assert key.folder(tmp_path / "sweep") == tmp_path / "sweep" / "pca-ls" / "minmax" / "n3"
    assert CellKey.parse(key.name) == CellKey.from_folder(key.folder(tmp_path)) == CellKey.from_stem(key.stem) == key
    assert CellKey.from_stem("dnn-fast-es-std-n10") == CellKey("dnn-fast-es", "std", 10)
    assert CellKey.from_stem("pi_train") is None and CellKey.from_stem("validation-0000") is None


@pytest.mark.parametrize(("name", "message"), [
    ("pca/std/3", "not of the form"),
    ("pca/zscore/n3", "unknown normalization 'zscore'"),
    ("lasso/std/n3", "unknown reduction method 'lasso'"),
    ("dnn-slow/std/n1", "unknown reduction method 'dnn-slow'"),
    ("pca/std/n0", "n must be >= 1"),
])
def test_a_bad_name_is_refused_with_the_reason(name, message):
    with pytest.raises(ValueError, match=message):
        CellKey.parse(name)


def test_the_vocabularies_are_the_libraries():
    assert methods() == (*PCA_METHODS, "dnn", *(f"dnn-{p}" for p in PROTOCOLS))
    assert all(is_pca(m) != is_dnn(m) for m in methods())
    assert {CellKey.parse(f"{m}/{k}/n2").normalization for m in methods() for k in NORMALIZATION_KINDS} == set(NORMALIZATION_KINDS)


def test_cells_share_a_map_only_where_the_method_keeps_another_ones_map():
    """pca-ls keeps PCA's map (its boxes are PCA's), each *-ls its base's; every other method, each DNN preset too, has its own."""
    from lpvkit.reduction.pca_methods import PCA_REGISTRY

    assert map_name("pca-ls") == map_name("pca") == "pca"
    assert CellKey("pca-ls", "std", 3).map_key == CellKey("pca", "std", 3).map_key == CellKey("pca", "std", 3)
    assert all(map_name(m) == m for m in methods() if m not in PCA_REGISTRY or PCA_REGISTRY[m].shares_map_of is None)
    assert set(map_names()) == set(methods()) - {"pca-ls", "pca-ls-ga", "pca-xdot-ls", "pca-xdot-ls-ga", "pca-td-ls", "pca-tdkbt-ls-ga"}
    assert map_name("pca-xdot-ls") == "pca-xdot" and map_name("pca-ls-ga") == "pca-ga" and map_name("pca-tdkbt-ls-ga") == "pca-tdkb-ls-ga"
    assert CellKey("dnn", "minmax", 2).map_key == CellKey("dnn", "minmax", 2)


def test_sweep_keys_are_in_snakemakes_expand_order():
    methods_, norms, ns = ["pca", "dnn-fast", "pca-ls"], ["minmax", "std"], [10, 2, 3]
    assert [k.name for k in sweep_keys(methods_, norms, ns)] == expand("{m}/{k}/n{n}", m=methods_, k=norms, n=ns)


def test_wildcard_constraints_match_exactly_the_cells_of_their_methods():
    pattern = "{method}/{norm}/n{n}"

    def matches(constraints, name):
        regex = pattern.format(**{w: f"(?:{c})" for w, c in constraints.items()})
        return re.fullmatch(regex, name) is not None

    pca = wildcard_constraints(PCA_METHODS)
    assert matches(pca, "pca/std/n3") and matches(pca, "pca-ls/minmax/n10")
    assert not matches(pca, "dnn/std/n3") and not matches(pca, "pca/zscore/n3") and not matches(pca, "pca/std/nx")
    anything = wildcard_constraints()
    assert all(matches(anything, f"{m}/{k}/n1") for m in methods() for k in NORMALIZATION_KINDS)


def test_cell_json_is_written_whole_and_a_missing_one_names_the_rebuild(tmp_path):
    folder = CellKey("pca", "std", 2).folder(tmp_path / "sweep")
    with pytest.raises(FileNotFoundError, match=rf"the cell pca/std/n2 is not complete; rebuild it with snakemake --cores 2 -R .*{CELL_JSON}"):
        read_cell_json(folder)
    write_cell_json(folder, {"name": "pca/std/n2", "n": 2})
    assert read_cell_json(folder) == {"name": "pca/std/n2", "n": 2}
    assert sorted(p.name for p in folder.iterdir()) == [CELL_JSON]  # no temporary file left beside it
