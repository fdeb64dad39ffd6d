#!/usr/bin/env python3
"""Which reference set a recorded frame is nearest to (Chamfer distance), with NumPy only:
independent of the project's own shape-quality code.

    nearest_shape.py FRAME.json SCALE_M NAME=REFS.npy [NAME=REFS.npy ...]

FRAME.json holds the frame's positions ([[x, y, z], ...], show frame: x east, y north, z up,
metres); REFS.npy a [K, N, 3] float32 array of reference shapes in the model frame (y up), as
`generator dataset` writes it. The frame is taken back to the model frame (divided by SCALE_M),
and every cloud is centred on its bounding box and scaled to a half-extent of 1, so the
comparison is of shape alone. Prints JSON: for each NAME, the smallest Chamfer distance (mean
squared nearest-neighbour distance, both ways) to any of its references, and `nearest`.
"""

import json
import sys

import numpy as np


def normalise(p):
    lo, hi = p.min(axis=0), p.max(axis=0)
    half = float((hi - lo).max()) / 2
    return (p - (lo + hi) / 2) / max(half, 1e-9)


def chamfer(a, b):
    d = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)
    return float(d.min(axis=1).mean() + d.min(axis=0).mean())


def main():
    frame = np.asarray(json.load(open(sys.argv[1])), dtype=np.float64)
    scale = float(sys.argv[2])
    # Show frame (x, y north, z up) → model frame (x, y up, z = -north).
    model = np.stack([frame[:, 0], frame[:, 2], -frame[:, 1]], axis=1) / scale
    model = normalise(model)
    out = {}
    for arg in sys.argv[3:]:
        name, path = arg.split("=", 1)
        refs = np.load(path)
        out[name] = min(chamfer(model, normalise(r.astype(np.float64))) for r in refs)
    out["nearest"] = min((k for k in out), key=lambda k: out[k])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
