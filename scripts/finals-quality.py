#!/usr/bin/env python3
"""COV and MMD (docs/method.md §8.1–8.3) of final shapes against references, in NumPy.

An independent implementation (not the project's Rust metrics), for comparing sets of show
finals written by `monitor frames RUN.mcap --ticks last` (show frame, metres):

    .venv/bin/python scripts/finals-quality.py --reference ref.npy --scale 33.333 \
        --set lockstep a.npy b.npy … --set realtime c.npy d.npy … [--json]

Each file holds one or more [F, N, 3] clouds in the show frame; they are mapped to the model
frame (÷ scale, axes (x, −z, y) → (x, y, z)_model), then, as the references (model units,
`generator dataset`), normalised to their bounding box and ×100 before the squared Chamfer
distance (both one-sided means summed). COV: the share of references that are some sample's
nearest; MMD: the mean over references of the nearest sample's distance.
"""

import argparse
import json
import sys

import numpy as np


def to_model(show, scale):
    x, y, z = show[..., 0], show[..., 1], show[..., 2]
    return np.stack([x, z, -y], axis=-1) / scale


def bbox(cloud):
    lo, hi = cloud.min(0), cloud.max(0)
    centre = 0.5 * (lo + hi)
    half = max(float((hi - lo).max()), 1e-12) * 0.5
    return ((cloud - centre) / half * 100.0).astype(np.float32)


def chamfer_rows(sample, refs):
    """Squared Chamfer distance of one sample to every reference."""
    s2 = (sample * sample).sum(1)
    out = np.empty(len(refs))
    for k, r in enumerate(refs):
        d = s2[:, None] + (r * r).sum(1)[None, :] - 2.0 * sample @ r.T
        np.maximum(d, 0.0, out=d)
        out[k] = d.min(1).mean() + d.min(0).mean()
    return out


def quality(samples, refs):
    m = np.stack([chamfer_rows(s, refs) for s in samples])  # [G, R]
    nearest = m.argmin(1)
    return {
        "samples": len(samples),
        "cov": len(set(nearest.tolist())) / len(refs),
        "mmd": float(m.min(0).mean()),
        "mmd_smp": float(m.min(1).mean()),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reference", required=True)
    ap.add_argument("--scale", type=float, default=100.0 / 3.0)
    ap.add_argument("--set", nargs="+", action="append", metavar=("NAME", "FILE"), required=True)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    refs = [bbox(c) for c in np.load(a.reference).astype(np.float64)]
    out = {}
    for name, *files in a.set:
        samples = []
        for f in files:
            for c in np.load(f):
                samples.append(bbox(to_model(c.astype(np.float64), a.scale)))
        out[name] = quality(samples, refs)
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        for name, q in out.items():
            print(f"{name:12} {q['samples']:3} samples  COV {q['cov']:.4f}  MMD {q['mmd']:.2f}  MMD-smp {q['mmd_smp']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
