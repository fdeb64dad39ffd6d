#!/usr/bin/env python3
"""The velocity field of the bundled model in PyTorch against genswarms' own (`generator/benches/
velocity.rs`), on this machine, at the bench's sizes and inputs.

The PyTorch network is written from docs/method.md §2 (not from the reference code), with the
bundled weights read from models/default/model.safetensors, in two forms:
- "direct": each ConcatSquashLinear as written, (W h + b) ⊙ sigmoid(W_g c + b_g) + W_h c, the
  way a PyTorch implementation (the Python reference's) computes it;
- "folded": the gate folded into the weights, as genswarms does it, the best this library gets.
Both run in float32 under torch.inference_mode() with as many threads as the Rust bench uses
(all cores), and are checked against the NumPy float64 network of tests/python/check_network.py.

Each round times, per size, genswarms' field (the Rust bench with `--field-only --sizes M`) and
then the two PyTorch forms, back to back, so that a noisy machine slows the three alike; a ratio
is the median over the rounds of each round's ratio. Each timing runs in a process of its own,
with nothing else of the script running: PyTorch's idle OpenMP threads, left in the parent,
slowed the Rust bench's threads by up to 2× (8.5 ms standalone, 9.2–18.4 ms beside them). PyTorch is not a
project dependency: run this from a virtual environment that has torch and numpy.

Usage: python scripts/bench-vs-pytorch.py [--rounds N] [--sizes A,B] [--rust-bench PATH]
                                          [--json FILE]
  (PATH: the bench binary, `cargo bench -p genswarms-generator --bench velocity --no-run`
  prints it; default: the newest target/release/deps/velocity-*)
"""

import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "python"))
from check_network import read_safetensors, velocity as numpy_velocity  # noqa: E402

SIZES = [2048, 10_000, 100_000]


def reps(m):
    return 5 if m >= 100_000 else 15 if m >= 10_000 else 150


def bench_points(m):
    """The Rust bench's inputs: ((i·7919) mod 1000) / 500 − 1 for the 3·M coordinates."""
    i = np.arange(3 * m, dtype=np.int64)
    return (((i * 7919) % 1000) / 500.0 - 1.0).astype(np.float32).reshape(m, 3)


class Field(torch.nn.Module):
    def __init__(self, tensors, layers, folded):
        super().__init__()
        self.folded = folded
        t = lambda name: torch.tensor(tensors[name], dtype=torch.float32)  # noqa: E731
        self.w = [t(f"velocity.layers.{i}.layer.weight") for i in range(layers)]
        self.b = [t(f"velocity.layers.{i}.layer.bias") for i in range(layers)]
        self.gw = [t(f"velocity.layers.{i}.gate.weight") for i in range(layers)]
        self.gb = [t(f"velocity.layers.{i}.gate.bias") for i in range(layers)]
        self.hw = [t(f"velocity.layers.{i}.hyper_bias.weight") for i in range(layers)]

    def forward(self, x, t, z):
        k = torch.arange(1, 5, dtype=torch.float32) * torch.pi * t
        ctx = torch.cat([torch.sin(k), torch.cos(k), z])
        h = x
        last = len(self.w) - 1
        for i in range(len(self.w)):
            gate = torch.sigmoid(ctx @ self.gw[i] + self.gb[i])
            shift = ctx @ self.hw[i]
            if self.folded:
                h = torch.addmm(self.b[i] * gate + shift, h, self.w[i] * gate)
            else:
                h = (h @ self.w[i] + self.b[i]) * gate + shift
            if i < last:
                h = torch.relu(h)
        return x + h


def time_torch(net, x, t, z, n):
    with torch.inference_mode():
        net(x, t, z)
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            net(x, t, z)
            out.append(time.perf_counter() - t0)
    return statistics.median(out)


def rust_field_ms(binary, m):
    """genswarms' field at M drones: one run of the Rust bench with --field-only."""
    out = subprocess.run(
        [binary, "--bench", "--field-only", "--sizes", str(m)],
        capture_output=True, text=True, check=True,
    ).stdout
    (line,) = [l for l in out.splitlines() if l.startswith("field ")]
    return float(line.split()[2])


def load():
    model_dir = ROOT / "models" / "default"
    config = tomllib.loads((model_dir / "model.toml").read_text())
    tensors = read_safetensors(model_dir / "model.safetensors")
    return config, tensors


def worker(form, m):
    """One PyTorch timing in this process: prints the median ms."""
    torch.set_num_threads(os.cpu_count())
    config, tensors = load()
    net = Field(tensors, len(config["velocity_widths"]) + 1, form == "folded")
    x = torch.from_numpy(bench_points(m))
    print(1e3 * time_torch(net, x, 0.5, torch.zeros(config["latent_dim"]), reps(m)))


def torch_ms(form, m):
    out = subprocess.run([sys.executable, __file__, "--worker", form, str(m)],
                         capture_output=True, text=True, check=True).stdout
    return float(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rust-bench")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--sizes", type=lambda v: [int(x) for x in v.split(",")], default=SIZES)
    ap.add_argument("--json")
    ap.add_argument("--worker", nargs=2, metavar=("FORM", "M"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker[0], int(args.worker[1]))
        return
    binary = args.rust_bench or max(
        (p for p in glob.glob(str(ROOT / "target/release/deps/velocity-*")) if not p.endswith(".d")),
        key=os.path.getmtime,
    )
    threads = os.cpu_count()
    torch.set_num_threads(threads)
    config, tensors = load()
    layers = len(config["velocity_widths"]) + 1
    nets = {form: Field(tensors, layers, form == "folded") for form in ("direct", "folded")}
    z = torch.zeros(config["latent_dim"])
    t = 0.5

    # Both forms compute the spec's network.
    x = bench_points(2048)
    want = numpy_velocity(tensors, x.astype(np.float64), t, np.zeros(config["latent_dim"]), True)
    for form, net in nets.items():
        with torch.inference_mode():
            got = net(torch.from_numpy(x), t, z).numpy()
        err = float(np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want))))
        assert err < 1e-5, f"PyTorch {form} differs from the NumPy network by {err}"

    forms = ["genswarms", "direct", "folded"]
    runs = {m: {f: [] for f in forms} for m in args.sizes}
    for r in range(args.rounds):
        for m in args.sizes:
            print(f"round {r + 1}/{args.rounds}, {m} drones…", file=sys.stderr)
            runs[m]["genswarms"].append(rust_field_ms(binary, m))
            for form in nets:
                runs[m][form].append(torch_ms(form, m))

    def ratio(m, form):
        return statistics.median(p / g for p, g in zip(runs[m][form], runs[m]["genswarms"]))

    rows = []
    print(f"PyTorch {torch.__version__}, {threads} threads; medians of {args.rounds} rounds")
    print("| drones | genswarms ms | PyTorch direct ms | PyTorch ÷ genswarms | PyTorch folded ms "
          "| PyTorch ÷ genswarms |")
    print("|---:|---:|---:|---:|---:|---:|")
    for m in args.sizes:
        med = {f: statistics.median(runs[m][f]) for f in forms}
        rows.append({"drones": m, "median_ms": med, "runs_ms": runs[m],
                     "ratio_direct": ratio(m, "direct"), "ratio_folded": ratio(m, "folded")})
        print(f"| {m} | {med['genswarms']:.2f} | {med['direct']:.2f} | {ratio(m, 'direct'):.2f}× "
              f"| {med['folded']:.2f} | {ratio(m, 'folded'):.2f}× |")
    if args.json:
        Path(args.json).write_text(json.dumps({"torch": torch.__version__, "threads": threads,
                                               "rounds": args.rounds, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
