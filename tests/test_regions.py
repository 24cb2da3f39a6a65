"""Tests of lpvkit.regions against independent references (brute force, analytic values, textbook algorithms)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize, nnls
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from lpvkit.regions import (
    Box,
    aligned_box,
    build_region,
    conservatism,
    convex_hull_volume,
    ellipsoid_axes_box,
    hypercube,
    minimum_enclosing_ball,
    minimum_volume_box,
    minimum_volume_ellipsoid,
    pca_axes_box,
    transform_affine,
)
from lpvkit.regions.calipers import min_area_rectangle


def anisotropic_cloud(rng: np.random.Generator, n_samples: int, scales: list[float]) -> np.ndarray:
    """Gaussian cloud with the given axis scales, randomly rotated and shifted."""
    n = len(scales)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return rng.standard_normal((n_samples, n)) * scales @ q.T + rng.standard_normal(n)


def brute_force_rectangle(points: np.ndarray, step_deg: float = 0.1) -> float:
    """Smallest bounding-rectangle area over rotations on a 0.1° grid (independent 2-D reference)."""
    angles = np.deg2rad(np.arange(0.0, 90.0, step_deg))
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    v = np.column_stack([-np.sin(angles), np.cos(angles)])
    return float(np.min(np.ptp(points @ u.T, axis=0) * np.ptp(points @ v.T, axis=0)))


def brute_force_box_3d(points: np.ndarray, n_rotations: int = 20000, n_refine: int = 6) -> float:
    """Smallest box volume over uniformly random rotations, then Nelder–Mead on the rotation vector."""
    rotations = Rotation.random(n_rotations, random_state=7).as_matrix()
    projected = np.einsum("pi,kij->kpj", points, rotations)
    volumes = np.prod(projected.max(axis=1) - projected.min(axis=1), axis=1)

    def volume(rotvec: np.ndarray) -> float:
        return float(np.prod(np.ptp(points @ Rotation.from_rotvec(rotvec).as_matrix(), axis=0)))

    best = np.argsort(volumes)[:n_refine]
    starts = Rotation.from_matrix(rotations[best]).as_rotvec()
    options = {"xatol": 1e-10, "fatol": 1e-14, "maxiter": 3000}
    return min(minimize(volume, start, method="Nelder-Mead", options=options).fun for start in starts)


def circumsphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Sphere through the rows of `points` with its center in their affine hull (reference formula)."""
    origin, spans = points[0], points[1:] - points[0]
    gram = spans @ spans.T
    coeffs = np.linalg.solve(gram, 0.5 * np.diag(gram))
    center = origin + coeffs @ spans
    return center, float(np.linalg.norm(points[0] - center))


def brute_force_ball(points: np.ndarray) -> float:
    """Smallest sphere through 2..n+1 of the points that encloses them all (exhaustive reference)."""
    n = points.shape[1]
    best = np.inf
    for k in range(2, n + 2):
        for subset in itertools.combinations(range(points.shape[0]), k):
            try:
                center, radius = circumsphere(points[list(subset)])
            except np.linalg.LinAlgError:
                continue
            if radius < best and np.all(np.linalg.norm(points - center, axis=1) <= radius * (1 + 1e-12)):
                best = radius
    return best


def textbook_khachiyan(points: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Plain Khachiyan MVEE (Todd's formulation, no away steps, no updates) stopped at max M <= (1+eps)(n+1)."""
    m, n = points.shape
    q = np.hstack([points, np.ones((m, 1))])
    u = np.full(m, 1.0 / m)
    for _ in range(200000):
        vals = np.einsum("ij,ij->i", q @ np.linalg.inv(q.T @ (q * u[:, None])), q)
        j = int(np.argmax(vals))
        if vals[j] <= (n + 1.0) * (1.0 + eps):
            break
        step = (vals[j] - n - 1.0) / ((n + 1.0) * (vals[j] - 1.0))
        u *= 1.0 - step
        u[j] += step
    center = u @ points
    scatter = (points - center).T @ ((points - center) * u[:, None])
    return center, np.linalg.inv(scatter) / n


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.zeros(10), "2-D array"),
        (np.zeros((3, 4, 2)), "2-D array"),
        (np.array([[0.0, 1.0], [np.nan, 2.0], [1.0, 1.0], [2.0, 0.0]]), "NaN or inf"),
        (np.array([[0.0, 1.0], [np.inf, 2.0], [1.0, 1.0], [2.0, 0.0]]), "NaN or inf"),
        (np.zeros((2, 2)), "at least n\\+1=3"),
    ],
)
def test_bad_input_is_refused(bad: np.ndarray, message: str) -> None:
    for method in ("hypercube", "min-volume", "mvee-axes"):
        with pytest.raises(ValueError, match=message):
            build_region(bad, method)
    with pytest.raises(ValueError, match=message):
        minimum_enclosing_ball(bad)
    with pytest.raises(ValueError, match=message):
        minimum_volume_ellipsoid(bad)
    with pytest.raises(ValueError, match=message):
        convex_hull_volume(bad)


def test_unknown_method_names_allowed_values() -> None:
    with pytest.raises(ValueError, match="allowed: 'hypercube', 'min-volume', 'mvee-axes'"):
        build_region(np.random.default_rng(0).standard_normal((20, 2)), "ball")


def test_box_validation() -> None:
    with pytest.raises(ValueError, match="orthonormal"):
        Box(center=np.zeros(2), rotation=np.array([[1.0, 0.1], [0.0, 1.0]]), lower=-np.ones(2), upper=np.ones(2))
    with pytest.raises(ValueError, match="lower bounds"):
        Box(center=np.zeros(2), rotation=np.eye(2), lower=np.ones(2), upper=-np.ones(2))
    with pytest.raises(ValueError, match="shapes disagree"):
        Box(center=np.zeros(2), rotation=np.eye(3), lower=-np.ones(2), upper=np.ones(2))
    big = Box(center=np.zeros(17), rotation=np.eye(17), lower=-np.ones(17), upper=np.ones(17))
    with pytest.raises(ValueError, match="refuses n > 16"):
        big.vertices()


# --------------------------------------------------------------------------- box coordinates


def test_box_coordinate_round_trip_and_vertices() -> None:
    """Round trips to 1e-12; vertices sit at the bounds; volume equals |det Q_eff| 2^n."""
    rng = np.random.default_rng(1)
    theta = anisotropic_cloud(rng, 500, [3.0, 1.0, 0.5, 0.2])
    box = minimum_volume_box(theta)
    assert np.all(box.contains(theta))
    for normalized in (False, True):
        coords = box.to_box_coordinates(theta, normalized=normalized)
        np.testing.assert_allclose(box.from_box_coordinates(coords, normalized=normalized), theta, atol=1e-12)
    s = box.to_box_coordinates(theta, normalized=True)
    assert np.all(np.abs(s) <= 1.0 + 1e-12)
    np.testing.assert_allclose(box.to_box_coordinates(theta[0]), box.to_box_coordinates(theta[:1])[0])
    corners = box.vertices()
    assert corners.shape == (16, 4)
    t_corners = box.to_box_coordinates(corners)
    assert np.all(np.isclose(t_corners, box.lower, atol=1e-12) | np.isclose(t_corners, box.upper, atol=1e-12))
    assert len({tuple(row) for row in np.round(t_corners, 9)}) == 16
    q_eff, c_eff = box.affine_map()
    assert box.volume == pytest.approx(abs(np.linalg.det(q_eff)) * 2**4, rel=1e-12)
    np.testing.assert_allclose(c_eff, corners.mean(axis=0), atol=1e-12)
    assert not box.contains(c_eff + 10.0 * box.widths.max() * box.rotation[:, 0])


def test_box_general_bounds_and_flat_box() -> None:
    """A box with lower != -upper maps its corner (s = -1) to center + Q lower; flat boxes refuse normalizing."""
    rotation = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    lower, upper = np.array([0.0, -1.0, 2.0]), np.array([2.0, 3.0, 2.5])
    box = Box(center=np.array([1.0, 2.0, 3.0]), rotation=rotation, lower=lower, upper=upper)
    corner = box.from_box_coordinates(-np.ones(3), normalized=True)
    np.testing.assert_allclose(corner, box.center + rotation @ lower)
    assert box.volume == pytest.approx(2.0 * 4.0 * 0.5)
    flat = Box(center=np.zeros(2), rotation=np.eye(2), lower=np.array([-1.0, 0.0]), upper=np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="zero width"):
        flat.to_box_coordinates(np.zeros((1, 2)), normalized=True)


@pytest.mark.parametrize("normalized", [True, False])
def test_transform_affine_equivalence(normalized: bool) -> None:
    """M0 + Σ θ̂_i M_i equals M0' + Σ s_i M'_i at corresponding points (1e-10 relative)."""
    rng = np.random.default_rng(2)
    n, rows, cols = 3, 4, 5
    theta = anisotropic_cloud(rng, 300, [2.0, 1.0, 0.3])
    box = minimum_volume_box(theta)
    m0 = rng.standard_normal((rows, cols))
    m = rng.standard_normal((n, rows, cols))
    m0_new, m_new = transform_affine(m0, m, box, normalized=normalized)
    assert m0_new.shape == (rows, cols) and m_new.shape == (n, rows, cols)
    s = rng.uniform(-1.0, 1.0, size=(50, n)) if normalized else rng.standard_normal((50, n))
    points = box.from_box_coordinates(s, normalized=normalized)
    original = m0 + np.einsum("ki,irc->krc", points, m)
    transformed = m0_new + np.einsum("ki,irc->krc", s, m_new)
    np.testing.assert_allclose(transformed, original, rtol=1e-10, atol=1e-10)
    with pytest.raises(ValueError, match="M must have shape"):
        transform_affine(m0, m[:2], box)


# --------------------------------------------------------------------------- boxes


def test_hypercube_is_min_max() -> None:
    rng = np.random.default_rng(3)
    theta = rng.standard_normal((1000, 5)) * [1, 2, 3, 4, 5]
    box = hypercube(theta)
    np.testing.assert_allclose(box.rotation, np.eye(5))
    np.testing.assert_allclose(box.center + box.lower, theta.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(box.center + box.upper, theta.max(axis=0), atol=1e-12)
    assert box.kind == "hypercube"


@pytest.mark.parametrize("seed", range(4))
def test_min_area_rectangle_matches_brute_force(seed: int) -> None:
    """Exact calipers ≤ 0.1°-grid brute force (1e-12 slack) and within 0.1 % of it."""
    rng = np.random.default_rng(10 + seed)
    theta = anisotropic_cloud(rng, 2000, [3.0, 0.7]) if seed % 2 else rng.uniform(-1, 1, (300, 2)) ** 3
    hull_points = theta[ConvexHull(theta).vertices]
    reference = brute_force_rectangle(hull_points)
    area = minimum_volume_box(theta).volume
    assert area <= reference * (1 + 1e-12)
    assert area >= reference * (1 - 1e-3)


def numpy_min_area_rectangle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The former implementation of `min_area_rectangle` (Qhull's hull, vectorized calipers): the reference the
    compiled one is held to."""
    verts = points[ConvexHull(points).vertices]
    h = verts.shape[0]
    edges = np.roll(verts, -1, axis=0) - verts
    units = edges / np.hypot(edges[:, 0], edges[:, 1])[:, None]
    normals = np.column_stack([-units[:, 1], units[:, 0]])
    angles = np.unwrap(np.arctan2(edges[:, 1], edges[:, 0]))
    widths = []
    for quarter in range(4):
        wrapped = angles[0] + np.mod(angles + quarter * (np.pi / 2.0) + np.pi / 2.0 - angles[0], 2.0 * np.pi)
        base = np.searchsorted(angles, wrapped, side="left") % h
        direction, sign = (units if quarter % 2 == 0 else normals), (1.0 if quarter < 2 else -1.0)
        widths.append(np.max([sign * np.einsum("ij,ij->i", verts[(base + o) % h], direction) for o in (-1, 0, 1)], axis=0))
    areas = (widths[0] + widths[2]) * (widths[1] + widths[3])
    k = int(np.argmin(areas))
    return np.column_stack([units[k], normals[k]]), float(areas[k])


def planar_clouds() -> list[np.ndarray]:
    """Planar clouds where a hull-based calipers can go wrong: sides of collinear points (a clipped cloud), vertices
    that coincide but for rounding (a 3-D hull seen along its own edges, a box along its axes: 120 views, of which
    a kernel that kept such pairs as edges got 3 wrong), repeated points, a rotated rectangle."""
    rng = np.random.default_rng(21)
    clouds = [anisotropic_cloud(rng, 500, [3.0, 0.7]), np.clip(rng.standard_normal((800, 2)) * [2.0, 1.0], -1.5, 1.2)]
    rotation = Rotation.from_euler("zyx", [20, 10, 5], degrees=True).as_matrix()
    solid = np.clip(rng.standard_normal((2000, 3)) * [2.0, 1.0, 0.5], -1.5, 1.5) @ rotation
    verts = solid[ConvexHull(solid).vertices]
    hull = ConvexHull(verts)
    for a, b in hull.simplices[:6, :2]:
        normal = (verts[b] - verts[a]) / np.linalg.norm(verts[b] - verts[a])
        basis = np.linalg.svd(normal[None, :])[2][1:].T
        clouds.append(verts @ basis)  # the edge (a, b) end-on: its two vertices coincide to rounding
    corners = np.array(list(itertools.product((-1.5, 1.5), (-1.0, 1.0), (-0.25, 0.25))))
    for frame in Rotation.random(40, random_state=8).as_matrix():  # a box along each of its axes: 4 pairs of corners
        for axis in range(3):
            clouds.append(corners @ frame.T @ np.linalg.svd(frame[:, axis][None, :])[2][1:].T)
    rectangle = rng.uniform([-2.0, -0.5], [2.0, 0.5], (300, 2)) @ Rotation.from_euler("z", 33.0, degrees=True).as_matrix()[:2, :2].T
    clouds.append(np.vstack([rectangle, rectangle[:50]]))
    return clouds


def test_compiled_calipers_follow_the_numpy_rectangle_and_their_frame_gives_their_area() -> None:
    """On every planar cloud, the compiled calipers' area equals the NumPy implementation's to 1e-9 relative, and the
    rectangle of the frame they return (the points' extents along its columns) has that area: a missed support
    vertex or an edge of two coinciding vertices (no direction) would report an area smaller than its frame's."""
    for points in planar_clouds():
        frame, area = min_area_rectangle(points)
        _, reference = numpy_min_area_rectangle(points)
        assert area == pytest.approx(reference, rel=1e-9)
        np.testing.assert_allclose(frame.T @ frame, np.eye(2), atol=1e-12)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-12)
        assert float(np.prod(np.ptp(points @ frame, axis=0))) == pytest.approx(area, rel=1e-9)


def test_min_area_rectangle_known_rectangle() -> None:
    """Points filling a rotated 4 × 1 rectangle (corners included) give area 4 to 1e-9."""
    rng = np.random.default_rng(4)
    corners = np.array([[-2.0, -0.5], [2.0, -0.5], [2.0, 0.5], [-2.0, 0.5]])
    local = np.vstack([corners, rng.uniform([-2, -0.5], [2, 0.5], (1000, 2))])
    rotation = Rotation.from_euler("z", 17.3, degrees=True).as_matrix()[:2, :2]
    box = minimum_volume_box(local @ rotation.T + [5.0, -1.0])
    assert box.volume == pytest.approx(4.0, rel=1e-9)
    assert abs(abs(box.rotation[:, np.argmax(box.widths)] @ rotation[:, 0]) - 1.0) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
def test_min_volume_box_3d_matches_brute_force(seed: int) -> None:
    """3-D box within 1 % of a random-rotation grid plus Nelder–Mead; never above the PCA or axis boxes."""
    rng = np.random.default_rng(20 + seed)
    theta = anisotropic_cloud(rng, 300, [3.0, 1.5, 0.5])
    box = minimum_volume_box(theta)
    reference = brute_force_box_3d(theta[ConvexHull(theta).vertices])
    assert box.volume <= reference * 1.01
    assert box.volume >= reference * 0.99
    assert box.volume <= pca_axes_box(theta).volume * (1 + 1e-12)
    assert box.volume <= hypercube(theta).volume * (1 + 1e-12)
    assert box.volume <= ellipsoid_axes_box(theta).volume * (1 + 1e-12)
    assert np.all(box.contains(theta))


def test_min_volume_box_3d_known_box() -> None:
    """Uniform points in a rotated 3 × 2 × 0.5 box (corners included): volume 3 to 1e-6, axes recovered."""
    rng = np.random.default_rng(5)
    half = np.array([1.5, 1.0, 0.25])
    corners = np.array(list(itertools.product(*[(-h, h) for h in half])))
    local = np.vstack([corners, rng.uniform(-half, half, (3000, 3))])
    rotation = Rotation.from_euler("zyx", [40.0, 25.0, -60.0], degrees=True).as_matrix()
    theta = local @ rotation.T + [1.0, 2.0, 3.0]
    box = minimum_volume_box(theta)
    assert box.volume == pytest.approx(3.0, rel=1e-6)
    alignment = np.abs(box.rotation.T @ rotation)
    np.testing.assert_allclose(np.sort(alignment.max(axis=0)), 1.0, atol=1e-6)
    np.testing.assert_allclose(box.center, [1.0, 2.0, 3.0], atol=1e-6)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_min_volume_box_never_worse_than_simple_boxes(n: int) -> None:
    rng = np.random.default_rng(30 + n)
    theta = anisotropic_cloud(rng, 2000, list(np.linspace(3.0, 0.3, n)))
    box = minimum_volume_box(theta)
    assert box.kind == "min-volume"
    assert np.all(box.contains(theta))
    assert box.volume <= pca_axes_box(theta).volume * (1 + 1e-12)
    assert box.volume <= hypercube(theta).volume * (1 + 1e-12)
    assert np.linalg.det(box.rotation) == pytest.approx(1.0, abs=1e-9)
    if n > 3:
        assert box.volume <= ellipsoid_axes_box(theta).volume * (1 + 1e-12)


def test_flat_cloud() -> None:
    """A planar cloud in 3-D has a zero-volume min box; its MVEE and hull volume are refused with advice."""
    rng = np.random.default_rng(6)
    plane = rng.standard_normal((200, 2)) @ np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -1.0]])
    assert minimum_volume_box(plane).volume == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="flat"):
        minimum_volume_ellipsoid(plane)
    with pytest.raises(ValueError, match="remove the redundant"):
        convex_hull_volume(plane)


# --------------------------------------------------------------------------- ellipsoid


@pytest.mark.parametrize("n", [2, 3, 5])
def test_mvee_recovers_known_ellipsoid(n: int) -> None:
    """Points on an ellipsoid's surface give back its center and semi-axes to < 1e-3 relative."""
    rng = np.random.default_rng(40 + n)
    rotation, _ = np.linalg.qr(rng.standard_normal((n, n)))
    semi_axes = np.linspace(3.0, 0.5, n)
    center = rng.standard_normal(n)
    directions = rng.standard_normal((4000, n))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    theta = center + (directions * semi_axes) @ rotation.T
    c, shape = minimum_volume_ellipsoid(theta)
    assert np.linalg.norm(c - center) / semi_axes.max() < 1e-3
    eigvals, eigvecs = np.linalg.eigh(shape)
    np.testing.assert_allclose(1.0 / np.sqrt(eigvals), semi_axes, rtol=1e-3)
    np.testing.assert_allclose(np.abs(np.sum(eigvecs * rotation, axis=0)), 1.0, atol=1e-3)


@pytest.mark.parametrize("n, n_samples", [(2, 300), (4, 20000), (7, 20000)])
def test_mvee_contains_points_and_is_certified_by_textbook(n: int, n_samples: int) -> None:
    """Every point inside (max level 1 ± 1e-12); log det E bracketed by plain Khachiyan at eps = 1e-3.

    Plain Khachiyan on a subset S, rescaled to contain all points, is feasible, so ours must be at
    least as small (1e-6 slack for our own tol); unscaled, its log det exceeds that of MVEE(S), hence
    of MVEE(all), by at most (n + 1) log(1 + eps).
    """
    eps = 1e-3
    rng = np.random.default_rng(50 + n)
    theta = anisotropic_cloud(rng, n_samples, list(np.linspace(2.0, 0.4, n)))
    center, shape = minimum_volume_ellipsoid(theta)
    centered = theta - center
    level = np.einsum("ij,jk,ik->i", centered, shape, centered)
    assert level.max() <= 1.0 + 1e-12
    assert level.max() >= 1.0 - 1e-12
    subset = theta[ConvexHull(theta).vertices] if n <= 4 else theta[np.argsort(level)[-1500:]]
    ref_center, ref_shape = textbook_khachiyan(subset, eps)
    ref_level = np.einsum("ij,jk,ik->i", theta - ref_center, ref_shape, theta - ref_center).max()
    ours = np.linalg.slogdet(shape)[1]
    assert ours >= np.linalg.slogdet(ref_shape / ref_level)[1] - 1e-6
    assert ours <= np.linalg.slogdet(ref_shape)[1] + (n + 1) * np.log1p(eps) + 1e-9


def numpy_away_step_khachiyan(points: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, int]:
    """The same iterations as `ellipsoid._khachiyan` in NumPy array operations (its form before it was compiled).

    Khachiyan with Todd–Yildirim away steps and Sherman–Morrison updates of X⁻¹ and of every M_i, with a
    fresh inverse every `_REFRESH_EVERY` iterations: the reference the compiled loop must follow step for step.
    """
    from lpvkit.regions.ellipsoid import _REFRESH_EVERY

    m, n = points.shape
    d = n + 1
    lifted = np.hstack([points, np.ones((m, 1))])
    u = np.full(m, 1.0 / m)
    x_inv = m_vals = None
    iterations = 0
    for iterations in range(max_iter):
        if iterations % _REFRESH_EVERY == 0 or x_inv is None:
            x_inv = np.linalg.inv((lifted * u[:, None]).T @ lifted)
            m_vals = np.einsum("ij,ij->i", lifted @ x_inv, lifted)
        j = int(np.argmax(m_vals))
        masked = np.where(u > 0.0, m_vals, np.inf)
        k = int(np.argmin(masked))
        eps_plus, eps_minus = m_vals[j] / d - 1.0, 1.0 - masked[k] / d
        if max(eps_plus, eps_minus) <= tol:
            break
        dropped = False
        if eps_plus >= eps_minus:
            idx, m_idx = j, m_vals[j]
            tau = (m_idx - d) / (d * (m_idx - 1.0))
        else:
            idx, m_idx = k, m_vals[k]
            drop = -u[k] / (1.0 - u[k])
            tau = (m_idx - d) / (d * (m_idx - 1.0)) if m_idx > 1.0 + 1e-12 else drop
            dropped = tau <= drop
            tau = max(tau, drop)
        denom = (1.0 - tau) + tau * m_idx
        u *= 1.0 - tau
        u[idx] = 0.0 if dropped else u[idx] + tau
        if denom <= 1e-12:
            x_inv = None
            continue
        w = x_inv @ lifted[idx]
        v = lifted @ w
        m_vals = (m_vals - tau * v * v / denom) / (1.0 - tau)
        x_inv = (x_inv - tau * np.outer(w, w) / denom) / (1.0 - tau)
    return u, iterations


@pytest.mark.parametrize("n, n_samples, max_iter", [(3, 1500, 1000), (5, 800, 200000)])
def test_compiled_khachiyan_follows_the_numpy_iterations(n: int, n_samples: int, max_iter: int) -> None:
    """The compiled loop takes the NumPy reference's steps: the same iteration count, the weights to 1e-9.

    A uniform cube sample (many near-active points, so away steps drop some to 0 and the cap of 1,000 is
    reached) and a 5-D Gaussian cloud run to convergence at tol 1e-7.
    """
    from lpvkit.regions.ellipsoid import _khachiyan

    rng = np.random.default_rng(60 + n)
    points = rng.uniform(-1.0, 1.0, (n_samples, n)) if n == 3 else anisotropic_cloud(rng, n_samples, [2.0, 1.5, 1.0, 0.7, 0.4])
    u_ref, it_ref = numpy_away_step_khachiyan(points, 1e-7, max_iter)
    u, iterations = _khachiyan(points, 1e-7, None, max_iter)
    assert iterations == it_ref
    assert (u_ref == 0.0).sum() > 0 and np.array_equal(u == 0.0, u_ref == 0.0)  # the same points dropped
    np.testing.assert_allclose(u, u_ref, rtol=1e-9, atol=1e-12)
    assert (iterations == max_iter - 1) == (n == 3)  # the cube case runs to the cap, the Gaussian one converges


def test_mvee_hull_and_all_points_paths_agree() -> None:
    rng = np.random.default_rng(7)
    theta = anisotropic_cloud(rng, 30000, [2.0, 1.0, 0.5])
    c_hull, e_hull = minimum_volume_ellipsoid(theta, use_hull=True)
    c_all, e_all = minimum_volume_ellipsoid(theta, use_hull=False)
    np.testing.assert_allclose(c_hull, c_all, atol=1e-4)
    np.testing.assert_allclose(e_hull, e_all, rtol=1e-4, atol=1e-4 * np.abs(e_all).max())


def test_a_boxes_job_computes_its_samples_hull_and_mvee_once_and_gets_the_same_boxes(monkeypatch) -> None:
    """min-volume (n = 3: on the hull, and the MVEE among its frames), mvee-axes and the ball start from the same
    sample's hull vertices and MVEE: Qhull and Khachiyan run once for all, and each box is the one a fresh computation
    gives; another cloud, or another tolerance, is computed afresh."""
    from lpvkit.regions import ellipsoid, hull

    rng = np.random.default_rng(3)
    theta = anisotropic_cloud(rng, 4000, [2.0, 1.0, 0.5])
    methods = ("min-volume", "mvee-axes")
    fresh = {}
    for method in methods:
        ellipsoid.WEIGHTS_MEMO.clear()  # each computed afresh
        hull.VERTICES_MEMO.clear()
        fresh[method] = build_region(theta, method)
    monkeypatch.setattr(ellipsoid, "WEIGHTS_MEMO", type(ellipsoid.WEIGHTS_MEMO)())
    monkeypatch.setattr(hull, "VERTICES_MEMO", type(hull.VERTICES_MEMO)())
    solved, hulls = [], []
    solve, qhull = ellipsoid._mvee_weights, hull._hull_vertices
    monkeypatch.setattr(ellipsoid, "_mvee_weights", lambda *args: solved.append(args[0].shape) or solve(*args))
    monkeypatch.setattr(hull, "_hull_vertices", lambda points: hulls.append(points.shape) or qhull(points))
    boxes = {method: build_region(theta, method) for method in methods}
    minimum_enclosing_ball(theta)
    assert len(solved) == 1 and len(hulls) == 1
    for method, box in boxes.items():
        for field in ("rotation", "lower", "upper"):
            np.testing.assert_array_equal(getattr(box, field), getattr(fresh[method], field))
    copy = hull.hull_vertices(theta)
    copy[:] = 0.0  # a copy: the kept vertices are not the caller's to change
    assert np.array_equal(hull.hull_vertices(theta), qhull(theta)) and len(hulls) == 1
    minimum_volume_ellipsoid(theta[:3000])
    minimum_volume_ellipsoid(theta, tol=1e-5)
    assert len(solved) == 3 and len(hulls) == 2


# --------------------------------------------------------------------------- ball


@pytest.mark.parametrize("n, n_samples", [(2, 25), (3, 12)])
def test_ball_matches_brute_force(n: int, n_samples: int) -> None:
    """Radius equals the exhaustive circle/sphere search to 1e-9 relative; all points inside."""
    rng = np.random.default_rng(60 + n)
    for trial in range(3):
        theta = rng.standard_normal((n_samples, n)) * rng.uniform(0.2, 3.0, n)
        center, radius = minimum_enclosing_ball(theta)
        assert radius == pytest.approx(brute_force_ball(theta), rel=1e-9)
        assert np.all(np.linalg.norm(theta - center, axis=1) <= radius * (1 + 1e-12))


@pytest.mark.parametrize("n", [6, 10])
def test_ball_optimality_in_high_dimension(n: int) -> None:
    """KKT check: the center is a convex combination of points on the sphere (residual < 1e-8 r)."""
    rng = np.random.default_rng(70 + n)
    theta = rng.uniform(-1, 1, (3000, n)) * np.linspace(2.0, 0.5, n)
    center, radius = minimum_enclosing_ball(theta)
    dist = np.linalg.norm(theta - center, axis=1)
    assert dist.max() == pytest.approx(radius, rel=1e-14)
    support = theta[dist >= radius * (1 - 1e-7)]
    system = np.vstack([support.T, 1e3 * np.ones(support.shape[0])])
    _, residual = nnls(system, np.concatenate([center, [1e3]]))
    assert residual < 1e-8 * radius


def test_ball_hull_path_matches_all_points() -> None:
    rng = np.random.default_rng(8)
    theta = rng.standard_normal((50000, 3))
    c_hull, r_hull = minimum_enclosing_ball(theta, use_hull=True)
    c_all, r_all = minimum_enclosing_ball(theta, use_hull=False)
    assert r_hull == pytest.approx(r_all, rel=1e-12)
    np.testing.assert_allclose(c_hull, c_all, atol=1e-9)


# --------------------------------------------------------------------------- hull volume and conservatism


@pytest.mark.slow
def test_conservatism_uniform_box_is_small() -> None:
    """Points filling a rotated box: hull volume within 1 % of the box's, min-volume box conservatism < 1 %."""
    rng = np.random.default_rng(9)
    half = np.array([2.0, 1.0, 0.5])
    rotation = Rotation.from_euler("xyz", [10.0, 50.0, 80.0], degrees=True).as_matrix()
    theta = rng.uniform(-half, half, (100000, 3)) @ rotation.T
    true_volume = float(np.prod(2 * half))
    hull = convex_hull_volume(theta)
    assert not hull.subsampled and hull.n_used == theta.shape[0]
    assert 0.99 * true_volume <= hull.volume <= true_volume
    box = minimum_volume_box(theta)
    assert box.volume <= true_volume * (1 + 1e-9)
    assert 0.0 <= conservatism(box, theta, hull=hull) < 0.01
    assert conservatism(hypercube(theta), theta, hull=hull) > 1.0


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_conservatism_simplex_is_analytic(n: int) -> None:
    """Points in the unit simplex (vertices included): axis box conservatism n! - 1 to 1e-9 relative."""
    rng = np.random.default_rng(80 + n)
    weights = rng.dirichlet(np.ones(n + 1), size=2000)
    vertices = np.vstack([np.zeros(n), np.eye(n)])
    theta = np.vstack([vertices, weights @ vertices])
    assert convex_hull_volume(theta).volume == pytest.approx(1.0 / math.factorial(n), rel=1e-9)
    assert conservatism(hypercube(theta), theta) == pytest.approx(math.factorial(n) - 1.0, rel=1e-9)


def test_hull_volume_one_dimension_and_limits() -> None:
    rng = np.random.default_rng(11)
    line = rng.standard_normal((100, 1))
    assert convex_hull_volume(line).volume == pytest.approx(float(np.ptp(line)))
    assert float(convex_hull_volume(line)) == convex_hull_volume(line).volume
    with pytest.raises(ValueError, match="n <= 8"):
        convex_hull_volume(rng.standard_normal((100, 9)))
    with pytest.raises(ValueError, match="columns"):
        conservatism(hypercube(line), rng.standard_normal((100, 2)))


def test_hull_volume_subsamples_above_six_dimensions() -> None:
    """n = 7: a seeded subsample is used and reported; its hull is a lower bound of the full hull."""
    rng = np.random.default_rng(12)
    theta = rng.standard_normal((600, 7))
    sub = convex_hull_volume(theta, subsample=200, seed=3)
    assert sub.subsampled and sub.seed == 3 and 200 <= sub.n_used <= 214
    assert sub == convex_hull_volume(theta, subsample=200, seed=3)
    full = convex_hull_volume(theta, subsample=None)
    assert not full.subsampled and full.n_used == 600
    assert 0.0 < sub.volume <= full.volume * (1 + 1e-12)


# --------------------------------------------------------------------------- build_region


@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("method", ["hypercube", "min-volume", "mvee-axes"])
def test_build_region_contains_all_points(method: str, n: int) -> None:
    rng = np.random.default_rng(90 + n)
    theta = anisotropic_cloud(rng, 3000, list(np.linspace(2.0, 0.5, n)))
    box = build_region(theta, method)
    assert isinstance(box, Box) and box.kind == method and box.dim == n
    assert np.all(box.contains(theta))
    assert box.volume <= hypercube(theta).volume * (1 + 1e-12) or method == "mvee-axes"


def test_aligned_box_is_tight() -> None:
    rng = np.random.default_rng(13)
    theta = anisotropic_cloud(rng, 500, [1.0, 2.0])
    axes = Rotation.from_euler("z", 33, degrees=True).as_matrix()[:2, :2]
    box = aligned_box(theta, axes)
    t = box.to_box_coordinates(theta)
    np.testing.assert_allclose(t.min(axis=0), box.lower, atol=1e-12)
    np.testing.assert_allclose(t.max(axis=0), box.upper, atol=1e-12)


def test_conservatism_stops_at_the_configured_dimension() -> None:
    """conservatism_max_n = 2 leaves a 3-D cloud's boxes without conservatism (and says why); the default computes it."""
    from lpvkit.regions.scheduling import CONSERVATISM_MAX_DIM, build_boxes

    theta = np.random.default_rng(2).uniform(-1.0, 1.0, (500, 3))
    limited = build_boxes(theta, ("hypercube",), seed=1, conservatism_max_n=2)
    assert limited.conservatism == {"hypercube": None} and limited.hull_volume is None
    assert "sweep.conservatism_max_n" in limited.conservatism_note
    steps = []
    full = build_boxes(theta, ("hypercube",), seed=1, on_step=lambda *step: steps.append(step))
    assert steps == [(1, 3, "hull"), (2, 3, "hypercube"), (3, 3, "ball")]  # a job's progress: each step as it is done
    hull = ConvexHull(theta).volume
    assert full.conservatism["hypercube"] == pytest.approx((np.prod(np.ptp(theta, axis=0)) - hull) / hull, rel=1e-12)
    np.testing.assert_array_equal(limited.boxes["hypercube"].lower, full.boxes["hypercube"].lower)  # the boxes do not change
    with pytest.raises(ValueError, match="conservatism_max_n must be 0 to"):
        build_boxes(theta, ("hypercube",), conservatism_max_n=CONSERVATISM_MAX_DIM + 1)
