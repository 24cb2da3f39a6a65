"""DNN reduction: training speed of the batched trainer beside the naive per-model loop, and protocol accuracy.

Run: python benchmarks/train_dnn.py [--threads 2] [--steps 300] [--naive-steps 300]
         [--protocol-rows 50000] [--protocol-cells 3] [--protocols paper fast]

Data: the real Π tables when results/data/pi_train.parquet and pi_validation.parquet exist, else
GPRV descents simulated here (RK4 at 20 Hz from the 5.5 km trim, random brake programmes: symmetric
brake, turns and straight segments, rate-limited) with Γ = emb.gamma on the sampled states.

Speed: the 20 sweep cells (n = 1..10 × {std, minmax}) train as one stack for --steps steps of the
paper protocol (batch 128), and one cell (n = 5) trains the textbook way (torch.nn.Linear layers,
autograd, torch.optim.Adam with weight_decay = 2λ on the weights, one thread) for --naive-steps steps,
alternating in the same run,
best of --repeat rounds. Both are projected to the full paper sweep (200 epochs of --sweep-rows rows, 20
cells; the naive cells run --threads at a time) and set beside the FLOP-bound time at the dense-matmul
roofline (float32 4096² torch.mm at --threads threads, best of 3 in every round, best round kept).

The stack is timed with each --backward precision of the products between hidden layers in its backward pass
(protocol setting `backward_precision`: float32, and bfloat16 where the CPU has native bfloat16 dot products,
what "auto" then picks); where bfloat16 is timed, its 4096² torch.mm rate is printed beside the float32 roofline, against which
the FLOP bound and the "× bound" column are measured either way.

Protocols: each of --protocols trains the cells n ∈ --protocol-cells × {std, minmax} on a seeded
subsample of --protocol-rows training rows, in full (all epochs), once per --backward precision; printed
are its wall time and the eq.-11 validation loss on the whole validation set, with PCA's on the same rows
beside it (the paper's numbers must not move: within 0.2 % of float32's).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch

from lpvkit.reduction import PCAReducer
from lpvkit.reduction.dnn.engine import cpu_has_native_bf16, resolve_threads, train_flop_per_sample, train_stack
from lpvkit.reduction.dnn.estimator import DNNReducer, fit_many
from lpvkit.reduction.dnn.forward import features
from lpvkit.reduction.dnn.protocol import BACKWARD_PRECISIONS, cell_seed, resolve_protocol
from lpvkit.reduction.dnn.training_data import fit_input_normalizer, loss_layout
from lpvkit.reduction.dnn.weights import ModelSpec
from lpvkit.reduction.normalization import Normalizer
from lpvkit.systems import gprv

PI_DIR = Path("results/data")


def simulate(system, trim, n_descents: int, rows: int, seed: int, dt: float = 0.05):
    """Simulate descents in parallel (RK4) from the trim with random brake programmes; return ([x u], ids)."""
    rng = np.random.default_rng(seed)
    x = np.tile(trim.x, (n_descents, 1))
    x[:, 0:2] = rng.uniform(-3e3, 3e3, (n_descents, 2))
    x[:, 5] = rng.uniform(-np.pi, np.pi, n_descents)
    u = np.zeros((n_descents, 2))
    target = np.zeros((n_descents, 2))
    segment_end = np.zeros(n_descents)
    wind = np.zeros((n_descents, 3))
    radius = system.parameters["earth_radius"].value
    states, inputs, ids = [], [], []
    t, alive = 0.0, np.ones(n_descents, dtype=bool)
    while alive.any() and t < 3000.0:
        new = t >= segment_end
        if new.any():
            m = int(new.sum())
            symmetric = np.where(rng.random(m) < 0.3, rng.uniform(0.0, 0.4, m), 0.0)
            turn = np.where(rng.random(m) < 0.35, 0.0, rng.choice([-1.0, 1.0], m) * rng.uniform(0.1, 0.5, m))
            target[new] = np.clip(np.column_stack([symmetric + np.maximum(turn, 0), symmetric + np.maximum(-turn, 0)]), 0, 1)
            segment_end[new] = t + rng.uniform(5.0, 40.0, m)
        u = u + np.clip(target - u, -0.3 * dt, 0.3 * dt)
        k1 = system.f(x, u, wind)
        k2 = system.f(x + 0.5 * dt * k1, u, wind)
        k3 = system.f(x + 0.5 * dt * k2, u, wind)
        k4 = system.f(x + dt * k3, u, wind)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        alive &= np.linalg.norm(x[:, :3], axis=1) > radius
        states.append(x[alive])
        inputs.append(u[alive])
        ids.append(np.flatnonzero(alive))
    X = np.hstack([np.vstack(states), np.vstack(inputs)])
    descent = np.concatenate(ids)
    pick = np.sort(rng.choice(X.shape[0], min(rows, X.shape[0]), replace=False))
    return X[pick], descent[pick]


def load_data(args, system, embedding):
    """Return (X, Γ, descent, X_val, Γ_val, source) from the Π tables or a fresh simulation."""
    train, validation = PI_DIR / "pi_train.parquet", PI_DIR / "pi_validation.parquet"
    if train.is_file() and validation.is_file():
        from lpvkit.reduction.dnn.cli import load_split

        X, G, d = load_split(train, system, embedding.names, True)
        Xv, Gv, _ = load_split(validation, system, embedding.names, False)
        return X, G, d, Xv, Gv, f"Π tables in {PI_DIR}"
    trim = gprv.trim(system, 5500.0)
    X, d = simulate(system, trim, args.descents, args.rows, args.seed)
    Xv, _ = simulate(system, trim, max(args.descents // 4, 2), args.rows // 4, args.seed + 1)
    gamma = lambda A: embedding.gamma(A[:, :12], A[:, 12:])  # noqa: E731
    return X, gamma(X), d, Xv, gamma(Xv), f"simulated: {args.descents} + {max(args.descents // 4, 2)} descents, RK4 20 Hz"


def roofline(threads: int, dtype: torch.dtype = torch.float32) -> float:
    """Return the dense-matmul rate (GFLOP/s) of torch.mm on 4096² in `dtype` at `threads` threads, best of 3."""
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    a, b = torch.randn(4096, 4096, dtype=dtype), torch.randn(4096, 4096, dtype=dtype)
    c = torch.empty(4096, 4096, dtype=dtype)
    torch.mm(a, b, out=c)
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        torch.mm(a, b, out=c)
        best = min(best, time.perf_counter() - start)
    torch.set_num_threads(previous)
    return 2 * 4096**3 / best / 1e9


def normalized_tables(X, G, kinds):
    """Return per-normalization (Z, Γ̄) tables as the trainer sees them."""
    F = features(X)
    out = []
    for kind in kinds:
        c, s = fit_input_normalizer(F, kind)
        out.append(((F - c) * s, Normalizer(kind).fit(G).transform(G)))
    return out


class NaiveNetwork(torch.nn.Module):
    """What a first implementation looks like: torch.nn.Linear layers, a bypass Linear, a Linear decoder."""

    def __init__(self, n_features: int, hidden: tuple[int, ...], n: int, n_out: int) -> None:
        super().__init__()
        widths = [n_features, *hidden]
        self.hidden = torch.nn.ModuleList(torch.nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.out = torch.nn.Linear(widths[-1], n)
        self.bypass = torch.nn.Linear(n_features, n, bias=False)
        self.decoder = torch.nn.Linear(n, n_out)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        h = z
        for layer in self.hidden:
            h = torch.tanh(layer(h))
        return self.decoder(self.out(h) + self.bypass(z))


def naive_rate(Z: np.ndarray, Y: np.ndarray, protocol, steps: int, seed: int) -> float:
    """Steps/s of the textbook loop for one cell (n = 5): nn.Linear model, autograd, Adam(weight_decay=2λ) on weights."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    model = NaiveNetwork(Z.shape[1], protocol.hidden, 5, Y.shape[1])
    weights = [p for name, p in model.named_parameters() if name.endswith("weight")]
    biases = [p for name, p in model.named_parameters() if name.endswith("bias")]
    opt = torch.optim.Adam([{"params": weights, "weight_decay": 2 * protocol.l2}, {"params": biases}], lr=protocol.lr)
    Zt, Yt = torch.as_tensor(Z, dtype=torch.float32), torch.as_tensor(Y, dtype=torch.float32)
    perm = torch.randperm(Z.shape[0], generator=torch.Generator().manual_seed(seed))
    B = protocol.batch_size
    start = time.perf_counter()
    for k in range(steps):
        idx = perm[(k * B) % (Z.shape[0] - B) :][:B]
        loss = (model(Zt[idx]) - Yt[idx]).square().sum(dim=1).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    seconds = time.perf_counter() - start
    torch.set_num_threads(previous)
    return steps / seconds


def sweep_specs(seed: int) -> list[ModelSpec]:
    """The 20 sweep cells (n = 1..10 × {std, minmax}; table 0 is std, 1 minmax) with their cell seeds."""
    return [ModelSpec(n, k, cell_seed(seed, kind, n)) for k, kind in enumerate(("std", "minmax")) for n in range(1, 11)]


def speed(args, X, G, threads: int) -> None:
    """Print steps/s and GFLOP/s of the 20-cell stack and the naive loop, and the projected sweep times."""
    protocol = resolve_protocol("paper")
    tables = normalized_tables(X, G, ("std", "minmax"))
    specs = sweep_specs(args.seed)
    n_features, n_out = tables[0][0].shape[1], tables[0][1].shape[1]
    sweep_steps = protocol.epochs * -(-args.sweep_rows // protocol.batch_size)
    sweep_flop = sum(train_flop_per_sample(n_features, protocol.hidden, s.n, n_out) for s in specs) * protocol.epochs * args.sweep_rows
    naive_flop = train_flop_per_sample(n_features, protocol.hidden, 5, n_out) * protocol.batch_size
    peak = peak_bf16 = 0.0
    timed_bf16 = "bfloat16" in args.backward  # its roofline only then: emulated, and slow, without native bfloat16
    configs = [(f"batched, 20 cells, {threads} worker(s) × 1 thread, {precision}", threads, precision)
               for precision in args.backward]
    if args.compare_intra_op and threads > 1:
        configs += [(f"batched, 20 cells, 1 worker × {threads} threads, {precision}", 1, precision)
                    for precision in args.backward]
    best: dict[str, tuple[float, float]] = {}
    for _ in range(args.repeat):
        peak = max(peak, roofline(threads))
        if timed_bf16:
            peak_bf16 = max(peak_bf16, roofline(threads, torch.bfloat16))
        for name, workers, precision in configs:  # alternated: the machine's speed drifts between rounds
            info = train_stack(specs, tables, np.arange(X.shape[0]), protocol.replace(backward_precision=precision),
                               threads=threads, workers=workers, max_steps=args.steps)[0].info
            rate, gflops = info["group_steps_per_s"], info["group_gflop_per_s"]
            if rate > best.get(name, (0.0, 0.0))[0]:
                best[name] = (rate, gflops)
        rate = naive_rate(*tables[0], protocol, args.naive_steps, args.seed)
        if rate > best.get("naive", (0.0, 0.0))[0]:
            best["naive"] = (rate, naive_flop * rate / 1e9)
    bound = sweep_flop / peak / 1e9
    print(f"\nspeed: paper protocol (batch {protocol.batch_size}), {threads} thread(s), {X.shape[0]} rows in memory, best of {args.repeat}")
    bf16 = f"bfloat16: {peak_bf16:.1f} GFLOP/s; " if timed_bf16 else ""
    print(f"dense-matmul roofline (torch.mm 4096², float32, {threads} thread(s)): {peak:.1f} GFLOP/s "
          f"({bf16}native bfloat16 dot products: {'yes' if cpu_has_native_bf16() else 'no'})")
    print(f"full sweep: 20 cells × 200 epochs × {args.sweep_rows} rows = {sweep_steps} steps per cell, {sweep_flop:.3g} FLOP")
    print(f"FLOP-bound sweep time at the roofline: {bound / 60:.1f} min")
    print(f"{'':54s}{'steps/s':>9s}{'GFLOP/s':>9s}{'% roof':>8s}{'sweep [min]':>13s}{'× bound':>9s}")
    for name, _, _ in configs:
        rate, gflops = best[name]
        seconds = sweep_steps / rate
        print(f"{name:54s}{rate:9.1f}{gflops:9.1f}{100 * gflops / peak:7.1f}%{seconds / 60:13.1f}{seconds / bound:9.2f}")
    rate, gflops = best["naive"]
    seconds = 20 * sweep_steps / rate / threads
    name = f"naive loop, 1 cell (n=5), 1 thread, {threads} at once"
    print(f"{name:54s}{rate:9.1f}{gflops:9.1f}{100 * gflops * threads / peak:7.1f}%{seconds / 60:13.1f}{seconds / bound:9.2f}")
    print(f"(a stack step advances all 20 cells; a naive step one cell, projected as {threads} cells trained at once, one per thread;")
    print(f" one naive cell alone: {sweep_steps / rate / 60:.1f} min)")


def protocols(args, X, G, d, Xv, Gv, system, embedding) -> None:
    """Train each protocol on the same rows and print time and validation loss per cell beside PCA's."""
    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 7]))
    rows = np.sort(rng.choice(X.shape[0], min(args.protocol_rows, X.shape[0]), replace=False))
    Xp, Gp, dp = X[rows], G[rows], d[rows]
    cells = [(norm, n) for norm in ("std", "minmax") for n in args.protocol_cells]
    print(f"\nprotocols: {Xp.shape[0]} training rows ({np.unique(dp).size} descents), {Xv.shape[0]} validation rows")
    print("validation loss = each protocol's own data term: eq. 11 on normalized Γ (mean over rows of the squared norm over "
          "the 69 entries), or the ẋ loss of the xdot presets")
    header = "".join(f"{f'{norm}/n{n}':>13s}" for norm, n in cells)
    print(f"{'':22s}{'time [s]':>10s}{'epochs':>8s}{header}")
    pca = []
    for norm, n in cells:
        p = PCAReducer(n, norm).fit(Gp)
        Gb = p.normalizer_.transform(Gv)
        pca.append(np.mean(np.sum((p.normalizer_.transform(p.inverse_transform(p.transform(Gv))) - Gb) ** 2, axis=1)))
    print(f"{'pca':22s}{'':>10s}{'':>8s}" + "".join(f"{v:13.5g}" for v in pca))
    for name in args.protocols:
        losses = {}
        for precision in args.backward:
            protocol = resolve_protocol(name, backward_precision=precision)
            reducers = [DNNReducer(n, norm, protocol, cell_seed(args.seed, norm, n), args.seed, threads=args.threads)
                        for norm, n in cells]
            start = time.perf_counter()
            fit_many(reducers, Xp, Gp, groups=dp, names=embedding.names, X_val=Xv, Gamma_val=Gv,
                     layout=loss_layout(embedding, system, protocol))
            seconds = time.perf_counter() - start
            losses[precision] = np.array([r.loss(Xv, Gv) for r in reducers])
            epochs = max(r.training_info_["epochs_run"] for r in reducers)
            print(f"{f'{name}, {precision}':22s}{seconds:10.1f}{epochs:8d}" + "".join(f"{v:13.5g}" for v in losses[precision]),
                  flush=True)
        if "float32" in losses:
            for precision in (p for p in losses if p != "float32"):
                change = 100 * (losses[precision] / losses["float32"] - 1)
                print(f"{f'  {precision} vs float32':22s}{'':>18s}" + "".join(f"{v:+12.3f}%" for v in change))


def build_parser() -> argparse.ArgumentParser:
    """The command line (its defaults are the data and seed that benchmarks/train_dnn_processes.py reuses)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=None, help="threads (default: $OMP_NUM_THREADS or torch's)")
    parser.add_argument("--steps", type=int, default=300, help="stack steps timed")
    parser.add_argument("--naive-steps", type=int, default=300, help="naive-loop steps timed")
    parser.add_argument("--rows", type=int, default=200_000, help="simulated training rows (validation: a quarter)")
    parser.add_argument("--descents", type=int, default=40, help="simulated training descents")
    parser.add_argument("--sweep-rows", type=int, default=500_000, help="training rows of the projected full sweep (paper: 5e5)")
    parser.add_argument("--protocol-rows", type=int, default=50_000, help="training rows of the protocol comparison")
    parser.add_argument("--protocol-cells", type=int, nargs="+", default=[3], help="n of the compared cells (std and minmax)")
    parser.add_argument("--protocols", nargs="+", default=["paper", "fast"], help="protocol presets to compare")
    parser.add_argument("--repeat", type=int, default=2, help="timing rounds (best kept: the machine may be shared)")
    parser.add_argument("--backward", nargs="+", choices=[p for p in BACKWARD_PRECISIONS if p != "auto"],
                        default=["float32", "bfloat16"] if cpu_has_native_bf16() else ["float32"],
                        help="backward precisions timed and compared (default: float32, and bfloat16 on a CPU with native "
                        "bfloat16 dot products)")
    parser.add_argument("--compare-intra-op", action="store_true", help="also time one stack with intra-op threads")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--skip-protocols", action="store_true")
    parser.add_argument("--seed", type=int, default=20261213)
    return parser


def main() -> None:
    args = build_parser().parse_args()
    threads = resolve_threads(args.threads)
    args.threads = threads
    system = gprv.system()
    embedding = system.embedding()
    start = time.perf_counter()
    X, G, d, Xv, Gv, source = load_data(args, system, embedding)
    print(f"data: {source}; {X.shape[0]} training rows, {Xv.shape[0]} validation rows ({time.perf_counter() - start:.1f} s)")
    print(f"torch {torch.__version__}, {threads} thread(s), OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
          f"cuda {'yes' if torch.cuda.is_available() else 'no'}")
    if not args.skip_speed:
        speed(args, X, G, threads)
    if not args.skip_protocols:
        protocols(args, X, G, d, Xv, Gv, system, embedding)


if __name__ == "__main__":
    main()
