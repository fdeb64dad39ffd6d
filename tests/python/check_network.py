#!/usr/bin/env python3
"""Independent check of the bundled Gen-Swarms network: the latent flow and the velocity field
written again in NumPy (float64) from docs/method.md §2 alone, with the model folder's weights read
straight from its safetensors file, against what the generator computed.

Usage: check_network.py CASE_DIR MODEL_DIR

CASE_DIR holds what the Rust test wrote: case.json (category, scale_m, times), w.npy (the base
latent, [256]), z.npy (the generator's z = F⁻¹(w | c), [256]), positions.npy (the drones, show
frame, metres, [M, 3]) and fields.npy (the generator's field at each time, show frame, m per
unit of flow time, [T, M, 3]). Prints a JSON report; exits 1 when a value is off.
"""

import json
import struct
import sys
import tomllib
from pathlib import Path

import numpy as np


def read_safetensors(path):
    """Every tensor of a safetensors file as float64 (the format: an 8-byte little-endian
    header length, a JSON header of dtype, shape and byte offsets, then the raw data)."""
    raw = Path(path).read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    data = raw[8 + n :]
    dtypes = {"F16": np.float16, "F32": np.float32, "F64": np.float64}
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        start, end = info["data_offsets"]
        a = np.frombuffer(data[start:end], dtype=np.dtype(dtypes[info["dtype"]]).newbyteorder("<"))
        out[name] = a.reshape(info["shape"]).astype(np.float64)
    return out


def linear(tensors, prefix, x):
    """burn's Linear: x · W + b, with W stored [d_in, d_out]."""
    y = x @ tensors[prefix + ".weight"]
    bias = tensors.get(prefix + ".bias")
    return y if bias is None else y + bias


def flow_inverse(tensors, layers, w, one_hot):
    """w → z through the affine couplings (§2.5), layers 13 → 0; layer l is swapped iff l is
    even; scale = sigmoid(s + 2); the conditioner also sees the category's one-hot."""
    u = w.copy()
    half = u.shape[0] // 2
    for l in reversed(range(layers)):
        a, b = u[:half], u[half:]
        cond = b if l % 2 == 0 else a
        h = np.concatenate([cond, one_hot])
        for i in range(3):
            h = linear(tensors, f"flow.layers.{l}.net.{i}", h)
            if i < 2:
                h = np.maximum(h, 0.0)
        s, m = h[:half], h[half:]
        scale = 1.0 / (1.0 + np.exp(-(s + 2.0)))
        if l % 2 == 0:
            u = np.concatenate([(a - m) / scale, b])
        else:
            u = np.concatenate([a, (b - m) / scale])
    return u


def velocity(tensors, x, t, z, residual):
    """v(x, t, z): six ConcatSquashLinear layers (§2.1, §2.3) under the context
    [e(t), z], e(t) = [sin πt, …, sin 4πt, cos πt, …, cos 4πt], ReLU between, residual."""
    k = np.arange(1, 5) * np.pi * t
    ctx = np.concatenate([np.sin(k), np.cos(k), z])
    h = x
    for i in range(6):
        p = f"velocity.layers.{i}"
        gate = 1.0 / (1.0 + np.exp(-linear(tensors, p + ".gate", ctx)))
        h = linear(tensors, p + ".layer", h) * gate + ctx @ tensors[p + ".hyper_bias.weight"]
        if i < 5:
            h = np.maximum(h, 0.0)
    return x + h if residual else h


def main():
    case_dir, model_dir = Path(sys.argv[1]), Path(sys.argv[2])
    case = json.loads((case_dir / "case.json").read_text())
    config = tomllib.loads((model_dir / "model.toml").read_text())
    tensors = read_safetensors(model_dir / "model.safetensors")
    w = np.load(case_dir / "w.npy").astype(np.float64)
    z_rust = np.load(case_dir / "z.npy").astype(np.float64)
    show = np.load(case_dir / "positions.npy").astype(np.float64)
    fields = np.load(case_dir / "fields.npy").astype(np.float64)
    s = case["scale_m"]
    one_hot = np.zeros(len(config["categories"]))
    one_hot[config["categories"].index(case["category"])] = 1.0

    z = flow_inverse(tensors, config["flow_layers"], w, one_hot)
    z_err = float(np.max(np.abs(z - z_rust)) / max(1.0, np.max(np.abs(z))))
    # docs/formats.md §1: (x, y, z)_show = s · (x, −z, y)_model.
    x = np.stack([show[:, 0], show[:, 2], -show[:, 1]], axis=1) / s
    field_errs = []
    for t, got in zip(case["times"], fields):
        v = velocity(tensors, x, t, z, config["residual"])
        want = s * np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
        field_errs.append(float(np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want)))))
    report = {
        "drones": int(show.shape[0]),
        "z_rel_err": z_err,
        "z_norm": float(np.linalg.norm(z)),
        "field_rel_err": field_errs,
        "tolerance": case["tolerance"],
    }
    report["ok"] = z_err <= case["tolerance"] and max(field_errs) <= case["tolerance"]
    print(json.dumps(report))
    sys.exit(0 if report["ok"] else 1)


if __name__ == "__main__":
    main()
