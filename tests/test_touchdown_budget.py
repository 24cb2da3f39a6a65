"""The first-order touchdown budget against flights of the perturbed model, and the `touchdown-budget` command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpvkit.evaluation.cli import main as evaluation_main
from lpvkit.evaluation.flight import Flight, FlightInputs, flight_stops
from lpvkit.evaluation.touchdown_budget import touchdown_budget
from lpvkit.systems import gprv

DT = 0.05  # s: RK4 at 20 Hz in Python, the reference and its perturbed copies as rows of one array
BRAKES = (0.25, 0.05)  # a steady right turn: the Jacobians change along the flight


class BiasedModel:
    """f̂ = f + c: the exact model with a constant error c in ẋ, what a reduced model's bias looks like."""

    def __init__(self, system, bias: np.ndarray) -> None:
        self.system, self.bias = system, np.asarray(bias, dtype=np.float64)

    def derivative(self, x, u):
        return self.system.f(x, u) + self.bias


def fly_rows(system, x0: np.ndarray, u: np.ndarray, biases: np.ndarray):
    """RK4 of ẋ = f(x, u) + c_j for each row j from x0 to h = 0: the states (steps, rows, n_x), each row's first step
    below ground, and its touchdown time [s] and state (interpolated linearly in h over that step)."""
    stops = flight_stops(system)
    rows = biases.shape[0]
    x = np.tile(x0, (rows, 1))
    uu = np.tile(u, (rows, 1))
    f = lambda z: system.f(z, uu) + biases  # noqa: E731
    height = lambda z: np.linalg.norm(z[:, stops.position], axis=1) - stops.radius  # noqa: E731
    path, landed = [x.copy()], np.full(rows, -1)
    touchdown, touchdown_t = np.empty_like(x), np.empty(rows)
    while (landed < 0).any():
        k1 = f(x)
        k2 = f(x + 0.5 * DT * k1)
        k3 = f(x + 0.5 * DT * k2)
        k4 = f(x + DT * k3)
        new = x + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        down = (landed < 0) & (height(new) <= 0)
        a, b = height(x[down]), height(new[down])
        touchdown[down] = x[down] + (a / (a - b))[:, None] * (new[down] - x[down])
        touchdown_t[down] = (len(path) - 1 + a / (a - b)) * DT
        landed[down] = len(path)
        x = new
        path.append(x.copy())
        assert len(path) < 1e5
    return np.array(path), landed, touchdown_t, touchdown


@pytest.fixture(scope="module")
def glide():
    """The GPRV from its trim at 400 m into a steady turn, 110 s to the ground: the reference flight and its inputs."""
    system = gprv.system()
    trim = gprv.trim(system, 400.0)
    u = np.array(BRAKES)
    path, landed, touchdown_t, touchdown = fly_rows(system, trim.x, u, np.zeros((1, system.n_x)))
    k = landed[0]  # path[k] is the first state below ground; the reference's last row is the touchdown between
    t = np.append(DT * np.arange(k), touchdown_t[0])
    reference = Flight(t, np.vstack([path[:k, 0], touchdown[:1]]), "landed", k, 0.0)
    inputs = FlightInputs(trim.x.copy(), np.tile(u, (k + 10, 1)), DT, k, "turn from 400 m")
    return system, reference, inputs


@pytest.mark.parametrize("row, size", [("r_x", 2e-3), ("psi", 1e-4), ("u", 1e-2), ("q", 1e-2), ("r", 1e-3)])
def test_budget_predicts_the_touchdown_shift_of_a_biased_model(glide, row, size) -> None:
    """A constant error c in one row of ẋ (a position, the heading, the airspeed, the pitch and yaw rates): the
    budget's shift (checkpoints every 0.5 s) equals the touchdown shift of the biased model flown to the ground
    within 2 % + 1 cm (these biases move it 0.2-6.4 m; measured 0-0.9 % off), and the whole shift is that row's."""
    system, reference, inputs = glide
    i = system.state_names.index(row)
    bias = np.zeros(system.n_x)
    bias[i] = size
    budget = touchdown_budget(BiasedModel(system, bias), system, reference, inputs, spacing=0.5)
    *_, touchdown = fly_rows(system, inputs.x0, inputs.u[0], np.vstack([np.zeros(system.n_x), bias]))
    position = flight_stops(system).position
    flown = touchdown[1, position] - touchdown[0, position]
    assert 0.1 < np.linalg.norm(flown) < 20.0
    assert np.linalg.norm(budget.shift - flown) < 0.02 * np.linalg.norm(flown) + 0.01
    others = np.delete(budget.share_m, i)
    assert np.allclose(others, 0.0, atol=1e-9) and budget.share_m[i] == pytest.approx(budget.shift_m, rel=1e-12)
    assert budget.error_mean[i] == pytest.approx(size, rel=1e-9, abs=1e-15)


def test_budget_of_two_rows_adds_and_spacing_barely_matters(glide) -> None:
    """Two rows biased at once: the shares are those of each alone (the budget is linear in e); checkpoints every
    1 s against every 0.25 s move the prediction by under 2 % of the shares' sizes (measured 1.2 % for ψ̇ alone)."""
    system, reference, inputs = glide
    bias = np.zeros(system.n_x)
    bias[system.state_names.index("psi")], bias[system.state_names.index("u")] = 1e-4, 1e-2
    both = touchdown_budget(BiasedModel(system, bias), system, reference, inputs, spacing=0.25)
    coarse = touchdown_budget(BiasedModel(system, bias), system, reference, inputs, spacing=1.0)
    for name in ("psi", "u"):
        alone = np.where(np.array(system.state_names) == name, bias, 0.0)
        one = touchdown_budget(BiasedModel(system, alone), system, reference, inputs, spacing=0.25)
        j = system.state_names.index(name)
        np.testing.assert_allclose(both.shares[j], one.shares[j], rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(coarse.shift - both.shift) < 0.02 * both.share_m.sum()  # the two shares partly cancel
    assert coarse.spacing_s == pytest.approx(1.0) and both.touchdown_s == pytest.approx(reference.t[-1])


def test_budget_refuses_a_reference_that_did_not_land_and_a_bad_spacing(glide) -> None:
    system, reference, inputs = glide
    model = BiasedModel(system, np.zeros(system.n_x))
    unlanded = Flight(reference.t[:-1], reference.x[:-1], "time-up", reference.steps, 0.0)
    with pytest.raises(ValueError, match="not at touchdown"):
        touchdown_budget(model, system, unlanded, inputs)
    with pytest.raises(ValueError, match="spacing must be > 0"):
        touchdown_budget(model, system, reference, inputs, spacing=0.0)


@pytest.mark.workflow
def test_touchdown_budget_command_on_a_smoke_cell(smoke_run, tmp_path, capsys) -> None:
    """`lpvkit touchdown-budget` on a smoke cell and its reference: a table per descent beside the flown touchdown, and
    JSON with every row's share whose vector sum is the prediction."""
    results, _ = smoke_run
    cell = results / "sweep" / "pca" / "minmax" / "n3"
    reference = results / "flights" / "validation-0000" / "reference.npz"
    out = tmp_path / "budget.json"
    assert evaluation_main(["touchdown-budget", "--cell", str(cell), "--reference", str(reference), "--top", "4",
                            "--output", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "pca/minmax/n3" in printed and "first-order touchdown shift" in printed and "flown:" in printed
    record = json.loads(out.read_text())
    (descent,) = record["descents"]
    shares = np.array([r["share_vector_m"] for r in descent["rows"].values()])
    assert len(descent["rows"]) == 12 and np.isfinite(shares).all()
    np.testing.assert_allclose(shares.sum(axis=0), descent["predicted_shift_m"], rtol=1e-9, atol=1e-9)
    assert descent["flown"]["source"] == descent["source"]
