"""Block PCA (`lpvkit.reduction.block_pca`) and its method pca-tdkb-ls-ga.

Checked: the merged eigenvalue order is the best block-confined subspace (brute force over every allocation and
against a direct least-squares reconstruction), the allocation rule, the GPRV's blocks (the rows of the states in
m and rad), and that the method's map moves only the kinematic components when only the heading moves.
"""

from __future__ import annotations

import numpy as np
import pytest

from lpvkit.cells import map_name
from lpvkit.reduction.block_pca import DYNAMIC_MINIMUM, allocation, block_pca, block_spectra, entry_blocks, merged_counts
from lpvkit.reduction.pca_methods import GRAVITY_ATTITUDE, PCA_REGISTRY, fit_cell


def reconstruction_error(Z: np.ndarray, U: np.ndarray) -> float:
    """‖Z − Z U Uᵀ‖_F² with U's columns orthonormalized by least squares (an independent projection)."""
    coef, *_ = np.linalg.lstsq(U, Z.T, rcond=None)
    return float(np.sum((Z.T - U @ coef) ** 2))


def correlated(seed: int, n_rows: int = 400, sizes: tuple[int, int] = (4, 5)) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Centred rows whose two blocks of columns each have a few strong directions and correlate across blocks."""
    rng = np.random.default_rng(seed)
    latent = rng.normal(size=(n_rows, 3)) * np.array([5.0, 2.0, 1.0])
    Z = np.hstack([latent @ rng.normal(size=(3, sizes[0])), latent @ rng.normal(size=(3, sizes[1]))])
    Z += 0.1 * rng.normal(size=Z.shape)
    Z -= Z.mean(axis=0)
    order = rng.permutation(sum(sizes))  # the blocks interleaved among Γ's columns
    Z = Z[:, np.argsort(order)]
    kinematic = np.sort(order[: sizes[0]])
    return Z, (kinematic, np.setdiff1d(np.arange(sum(sizes)), kinematic))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_merged_order_is_the_best_block_confined_subspace(seed) -> None:
    """For every n, the merged counts' components reconstruct Z at least as well as every other allocation's (brute
    force, least-squares projection; 1e-9 relative), and the error equals the sum of the blocks' left-out eigenvalues."""
    Z, blocks = correlated(seed)
    spectra = block_spectra(Z.T @ Z, blocks)
    for n in range(1, Z.shape[1] + 1):
        best = merged_counts(spectra, n)
        U, counts = block_pca(Z.T @ Z, blocks, n, dynamic_minimum=0)
        assert counts == best and U.shape == (Z.shape[1], n)
        np.testing.assert_allclose(U.T @ U, np.eye(n), atol=1e-12)
        error = reconstruction_error(Z, U)
        left_out = sum(values[k:].sum() for (values, _), k in zip(spectra, counts))
        assert error == pytest.approx(left_out, rel=1e-9, abs=1e-9 * np.sum(Z**2))
        for k in range(max(0, n - blocks[1].size), min(n, blocks[0].size) + 1):
            other = np.zeros((Z.shape[1], 0))
            for (values, vectors), block, count in zip(spectra, blocks, (k, n - k)):
                columns = np.zeros((Z.shape[1], count))
                columns[block] = vectors[:, :count]
                other = np.hstack([other, columns])
            assert error <= reconstruction_error(Z, other) * (1 + 1e-9) + 1e-12 * np.sum(Z**2)


def test_each_component_lies_in_one_block_in_eigenvalue_order() -> None:
    """Every column of U is zero on one block, and the columns' weighted variances ‖Z u‖² fall."""
    Z, blocks = correlated(3)
    U, counts = block_pca(Z.T @ Z, blocks, 6)
    in_kinematic = np.abs(U[blocks[1]]).max(axis=0) == 0
    in_dynamic = np.abs(U[blocks[0]]).max(axis=0) == 0
    assert np.all(in_kinematic ^ in_dynamic)
    assert (in_kinematic.sum(), in_dynamic.sum()) == counts
    variance = np.sum((Z @ U) ** 2, axis=0)
    assert np.all(np.diff(variance) <= 1e-9 * variance[0])


def test_the_allocation_keeps_the_dynamics_three_and_the_kinematics_one() -> None:
    """allocation: the merged counts where they leave the dynamics ≥ min(3, n − 1); else the dynamics raised to that;
    the kinematics keep one where n ≥ 2; each block at most its size; n outside 1..n_Π is a one-line error."""
    assert DYNAMIC_MINIMUM == 3
    sizes = (20, 40)
    assert allocation((7, 3), 10, sizes) == (7, 3)  # as merged
    assert allocation((3, 2), 5, sizes) == (2, 3)  # the GPRV at n = 5: two for the heading, three for the dynamics
    assert allocation((4, 2), 6, sizes) == (3, 3)
    assert allocation((3, 0), 3, sizes) == (1, 2)  # n − 1 = 2 for the dynamics, one kinematic left
    assert allocation((0, 3), 3, sizes) == (0, 3)  # more dynamics than the minimum stays
    assert allocation((1, 0), 1, sizes) == (1, 0)  # n = 1: min(3, 0) = 0
    assert allocation((5, 0), 5, (20, 2)) == (3, 2)  # the dynamic block has only 2 entries
    with pytest.raises(ValueError, match="n must be in 1..60"):
        allocation((0, 0), 61, sizes)


def test_the_gprv_blocks_are_the_rows_of_position_and_attitude(gprv_system) -> None:
    """On the gravity-attitude route: the kinematic entries are those of rows 0–5 (r in m, η in rad), the rest rows 6–11."""
    embedding = gprv_system.embedding(GRAVITY_ATTITUDE)
    kinematic, dynamic = entry_blocks(embedding, gprv_system)
    rows = np.array([entry.row for entry in embedding.entries])
    np.testing.assert_array_equal(np.sort(np.concatenate([kinematic, dynamic])), np.arange(rows.size))
    assert set(rows[kinematic]) <= set(range(6)) and set(rows[dynamic]) <= set(range(6, 12))
    assert kinematic.size and dynamic.size


def test_pca_tdkb_ls_ga_moves_only_its_kinematic_components_with_the_heading(gprv_table) -> None:
    """pca-tdkb-ls-ga (its own map, on the gravity-attitude route): each component lies in one block, counts as
    `allocation`, and a change of heading ψ alone (every other state and input fixed) moves the θ̂ of its dynamic
    components 10⁸ times less than the kinematic ones, where every component of pca-tdk-ls and pca-xdot-ls-ga moves."""
    system, _, table = gprv_table
    entry = PCA_REGISTRY["pca-tdkb-ls-ga"]
    assert entry.route == GRAVITY_ATTITUDE and entry.shares_map_of is None and map_name("pca-tdkb-ls-ga") == "pca-tdkb-ls-ga"
    model, reducer = fit_cell("pca-tdkb-ls-ga", system, table, 5, "minmax")
    assert model.method == "pca-tdkb-ls-ga" and model.n_theta_hat == 5
    embedding = system.embedding(GRAVITY_ATTITUDE)
    kinematic, dynamic = entry_blocks(embedding, system)
    U = reducer.components_
    in_kinematic = np.abs(U[dynamic]).max(axis=0) == 0
    assert np.all(in_kinematic ^ (np.abs(U[kinematic]).max(axis=0) == 0)) and in_kinematic.sum() == 2
    x, u = table.signals(system)
    turned = x.copy()
    turned[:, 5] += 0.7  # ψ
    change = np.abs(model.schedule(turned, u) - model.schedule(x, u)).max(axis=0)
    # the dynamic rows keep six gravity entries in r of ~1e-6 /s² that turn with ψ (measured: 1.7e-4 against 1.1e5)
    assert change[~in_kinematic].max() <= 1e-8 * change[in_kinematic].min()
    for plain_method in ("pca-tdk-ls", "pca-xdot-ls-ga"):
        plain, _ = fit_cell(plain_method, system, table, 5, "minmax")
        plain_change = np.abs(plain.schedule(turned, u) - plain.schedule(x, u)).max(axis=0)
        assert np.all(plain_change >= 1e-3 * np.abs(plain.schedule(x, u)).max())  # measured ≥ 2e-3


def test_the_gprv_trim_family_is_steady_at_every_altitude_brake_setting_and_heading(gprv_table) -> None:
    """System.trim_family: 96 rows (6 altitudes × 4 brake settings × 4 headings), each at rest in φ̇, θ̇, v̇, ω̇
    (|f| ≤ 1e-10, exact f), and a heading turns only ṙ's horizontal part (its length the same at every heading, 1e-9)."""
    from lpvkit.systems.gprv import TRIM_FAMILY_ALTITUDES_M, TRIM_FAMILY_BRAKES, TRIM_FAMILY_HEADINGS_RAD

    system = gprv_table[0]
    x, u = system.trim_family(system)
    assert x.shape == (96, 12) and u.shape == (96, 2)
    f = system.f(x, u)
    assert np.abs(f[:, [3, 4, *range(6, 12)]]).max() <= 1e-10
    np.testing.assert_allclose(np.sort(np.unique(np.round(x[:, 5], 12))), TRIM_FAMILY_HEADINGS_RAD, atol=1e-12)
    assert {tuple(row) for row in u} == set(TRIM_FAMILY_BRAKES)
    heights = x[:, 2] - system.parameters["earth_radius"].value
    np.testing.assert_allclose(np.unique(np.round(heights, 6)), sorted(TRIM_FAMILY_ALTITUDES_M), atol=1e-6)
    horizontal = np.hypot(f[:, 0], f[:, 1]).reshape(-1, len(TRIM_FAMILY_HEADINGS_RAD))
    np.testing.assert_allclose(horizontal, horizontal[:, :1].repeat(horizontal.shape[1], axis=1), rtol=1e-9)


def test_pca_tdkbt_ls_ga_keeps_the_block_map_and_holds_the_trims(gprv_table) -> None:
    """pca-tdkbt-ls-ga: pca-tdkb-ls-ga's map (the same components, its boxes shared), M̂ re-fitted with the trim family
    weighted in: the objective it minimizes (training ẋ residual + the trims' weighted residual) is no larger than
    pca-tdkb-ls-ga's (1e-9 relative), and its squared ẋ error at the trims is ≥ 10× smaller (measured 27× at n = 5 on this table)."""
    from lpvkit.reduction.pca_methods import TRIM_WEIGHT

    system, _, table = gprv_table
    entry = PCA_REGISTRY["pca-tdkbt-ls-ga"]
    assert entry.route == GRAVITY_ATTITUDE and map_name("pca-tdkbt-ls-ga") == "pca-tdkb-ls-ga"
    held, held_reducer = fit_cell("pca-tdkbt-ls-ga", system, table, 5, "minmax")
    plain, plain_reducer = fit_cell("pca-tdkb-ls-ga", system, table, 5, "minmax")
    assert held.method == "pca-tdkbt-ls-ga"
    np.testing.assert_array_equal(held_reducer.components_, plain_reducer.components_)
    x, u = table.signals(system)
    trim_x, trim_u = system.trim_family(system)
    trim_weight = TRIM_WEIGHT**2 * x.shape[0] / trim_x.shape[0]

    def objective(model) -> tuple[float, float]:
        data = np.sum((model.derivative(x, u) - system.f(x, u)) ** 2)
        trims = np.sum((model.derivative(trim_x, trim_u) - system.f(trim_x, trim_u)) ** 2)
        return data + trim_weight * trims, trims

    (held_total, held_trims), (plain_total, plain_trims) = objective(held), objective(plain)
    assert held_total <= plain_total * (1 + 1e-9)
    assert held_trims <= plain_trims / 10  # measured: 27× smaller on this 400-row table
