#!/usr/bin/env python3
"""The real-show limits of a realtime recording, measured from its positions alone.

Reads /swarm/points and /swarm/metrics with the PyPI `mcap` reader (not the project's code),
takes each episode's formation frames (neither transition nor hold frames) at the times they
were recorded (a realtime recording's log times are its ticks, one control period apart), and
measures every drone's horizontal and vertical speed (first differences) and acceleration
(second differences over the frames' own spacing). Prints the largest and the 99.9th
percentile of each against the limits `monitor export` checks (docs/formats.md §6) and exits 1
when a largest value breaks one.

    .venv/bin/python scripts/realtime-limits.py out/show/show.mcap [--skip-s 1] [--json]

Positions travel as f32: 100 m from the origin one is resolved to 7.6e-6 m, which two 20 ms
differences turn into 0.02 m/s² of acceleration, so a value within that resolution of its
limit counts as at it (`--tolerance`, the resolution of the frames measured).

--skip-s leaves out the first seconds of each episode: X_T has pairs closer than κ, and ORCA
separates them at its speed limit in the first ticks (a real show takes off to a clear frame
instead, `monitor export --takeoff`).
"""

import argparse
import base64
import json
import sys

import numpy as np
from mcap.reader import make_reader

LIMITS = {"speed_xy": 10.0, "speed_z": 2.0, "accel": 4.0}


def frames(path):
    """Per episode: [(log time s, positions N×3)] of its formation frames, in order."""
    episodes = {}
    pending = {}
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(topics=["/swarm/points", "/swarm/metrics"]):
            body = json.loads(msg.data)
            if channel.topic == "/swarm/points":
                data = base64.b64decode(body["data"])
                stride = body["point_stride"]
                pts = np.frombuffer(data, dtype=np.uint8).reshape(-1, stride)
                xyz = pts[:, :12].copy().view("<f4").reshape(-1, 3).astype(np.float64)
                pending[msg.log_time] = xyz
            else:
                xyz = pending.pop(msg.log_time, None)
                if xyz is None or body["transition"] or body["hold"]:
                    continue
                episodes.setdefault(body["episode"], []).append((msg.log_time / 1e9, xyz))
    return episodes


def resolution(x, dt):
    """The acceleration (m/s²) that one f32 quantum of the farthest coordinate makes over two
    differences of `dt`."""
    return float(np.spacing(np.float32(np.abs(x).max()))) * 2 / dt**2


def measure(ep, skip_s):
    t0 = ep[0][0]
    ep = [(t, x) for t, x in ep if t - t0 >= skip_s]
    t = np.array([e[0] for e in ep])
    x = np.stack([e[1] for e in ep])  # F × N × 3
    dt = np.diff(t)[:, None]
    v = np.diff(x, axis=0) / dt[:, :, None]  # (F-1) × N × 3
    vxy = np.hypot(v[..., 0], v[..., 1])
    vz = np.abs(v[..., 2])
    tm = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v, axis=0) / np.diff(tm)[:, None, None]
    an = np.linalg.norm(a, axis=-1)
    out = {}
    step = float(np.median(dt))
    res = {
        "speed_xy": resolution(x, step) * step,
        "speed_z": resolution(x, step) * step,
        "accel": resolution(x, step),
    }
    for name, arr in [("speed_xy", vxy), ("speed_z", vz), ("accel", an)]:
        limit = LIMITS[name] + res[name]
        out[name] = {
            "max": float(arr.max()),
            "p999": float(np.quantile(arr, 0.999)),
            "p99": float(np.quantile(arr, 0.99)),
            "limit": LIMITS[name],
            "resolution": res[name],
            "ok": bool(arr.max() <= limit),
            "over_share": float((arr > limit).mean()),
        }
    out["frames"] = len(ep)
    out["seconds"] = float(t[-1] - t[0])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("recording")
    ap.add_argument("--skip-s", type=float, default=0.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    eps = frames(a.recording)
    if not eps:
        print(f"{a.recording}: no formation frames", file=sys.stderr)
        return 2
    report = {str(e): measure(f, a.skip_s) for e, f in sorted(eps.items())}
    ok = all(m[k]["ok"] for m in report.values() for k in LIMITS)
    if a.json:
        print(json.dumps({"ok": ok, "episodes": report}, indent=2))
    else:
        for e, m in report.items():
            print(f"episode {e}: {m['frames']} frames over {m['seconds']:.1f} s (first {a.skip_s} s left out)")
            for k in LIMITS:
                r = m[k]
                flag = "ok " if r["ok"] else "OVER"
                print(f"  {flag} {k:9} max {r['max']:7.3f}  p99.9 {r['p999']:7.3f}  p99 {r['p99']:7.3f}  limit {r['limit']} (+{r['resolution']:.3f} resolution)  ({100 * r['over_share']:.4f} % of samples over)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
