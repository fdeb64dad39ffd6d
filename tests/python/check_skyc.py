#!/usr/bin/env python3
"""Independent check of a `monitor export` against the recording it came from.

Reads the recording's drone positions with the PyPI `mcap` reader, the `.skyc` and the Blender
CSV archive with the standard library's zipfile/json/base64 (docs/formats.md §3, §4), and
measures the show on its own: keypoint positions against the recording (scaled and lifted as
export.json says, each part of a show of several shapes against its own recording in the drone
order export.json lists; with a take-off, the keypoints before the recorded show start on the
ground, with a hold each formation is held still, a recorded transition plays the navigator's
recorded flight, and with a landing the ones after it end there), keypoint times (the segments'
durations export.json lists, the recorded show at one period), control lists, the light programs' opcodes and colours, the speeds and
accelerations along the cubic Bézier segments, sampled densely, and with --crazyswarm every
polynomial piece. Prints a JSON report:

    {"drones": 2048, "keypoints": 101, "max_position_error_m": 0.0004, "speed_xy": 2.0, ...,
     "errors": []}

Exit code 0 when nothing is wrong, 1 otherwise, 2 on bad usage.
"""

import argparse
import base64
import csv
import functools
import io
import json
import sys
import tomllib
import zipfile

import numpy as np
from mcap.reader import make_reader

# Light opcodes: (fixed argument bytes, whether a varuint duration/timestamp follows).
OPCODES = {
    1: (0, False), 2: (0, True), 3: (0, True), 4: (3, True), 5: (1, True), 6: (0, True),
    7: (0, True), 8: (3, True), 9: (1, True), 10: (0, True), 11: (0, True), 12: (1, False),
    13: (0, False), 20: (1, False), 21: (1, False),
}


@functools.lru_cache(maxsize=None)
def decoded(path):
    """Every recorded cloud of `path` with its (episode, kind), and the show config; read once
    per file, however many parts and flights come from it."""
    with open(path, "rb") as f:
        meta = next(m for m in make_reader(f).iter_metadata() if m.name == "genswarms")
        config = tomllib.loads(meta.metadata["config_toml"])
    clouds, ticks = [], []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(
                topics=["/swarm/points", "/swarm/metrics"], log_time_order=False):
            doc = json.loads(message.data)
            if channel.topic == "/swarm/points":
                data = np.frombuffer(base64.b64decode(doc["data"]), dtype=np.uint8)
                stride = doc["point_stride"]
                rows = data.reshape(-1, stride)[:, :12].copy().view("<f4").reshape(-1, 3)
                clouds.append(rows.astype(np.float64))
            else:
                kind = ("flight" if doc.get("transition", False) else
                        "hold" if doc.get("hold", False) else "frame")
                ticks.append((doc["episode"], kind))
    return list(zip(clouds, ticks)), config


def recorded_frames(path, episode, flight=False):
    """Positions of every frame of `episode`, in recording order, and the show config; with
    `flight`, of transition mode's recorded flight into it instead."""
    clouds, config = decoded(str(path))
    # Transition mode's flights into an episode and its held final frames are not part of its
    # frames.
    wanted = "flight" if flight else "frame"
    frames = [cloud for cloud, (ep, kind) in clouds if ep == episode and kind == wanted]
    return np.stack(frames) if frames else np.zeros((0, 0, 3)), config


def varuint(code, at):
    value, shift = 0, 0
    while True:
        byte = code[at]
        at += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, at


def light_ops(code):
    """Number of opcodes before END; raises on a malformed program."""
    at, ops = 0, 0
    while True:
        op = code[at]
        at += 1
        if op == 0:
            return ops
        fixed, has_varuint = OPCODES[op]
        at += fixed
        if has_varuint:
            _, at = varuint(code, at)
        ops += 1


def light_colour(code):
    """The colour a light program shows at show time t (ms), as a function: SET_* hold a colour,
    FADE_TO_* fade linearly from the current one, SLEEP holds, END holds the last colour (the
    opcodes the port writes and the plain ones around them; loops and WAIT_UNTIL raise)."""
    spans, at, frame, current = [], 0, 0, (0, 0, 0)
    targets = {5: 1, 6: 0, 7: 0, 9: 1, 10: 0, 11: 0}       # arguments before the duration
    while True:
        op = code[at]
        at += 1
        if op == 0:
            break
        if op in (4, 8):
            colour = tuple(code[at:at + 3])
            at += 3
        elif op in targets:
            g = code[at] if targets[op] else (0 if op in (6, 10) else 255)
            at += targets[op]
            colour = (g, g, g)
        elif op in (1, 20, 21):
            at += OPCODES[op][0]
            continue
        elif op == 2:
            colour = current
        else:
            raise ValueError(f"light opcode {op} is not evaluated by this check")
        duration, at = varuint(code, at)
        start = current if op in (8, 9, 10, 11) else colour
        spans.append((frame, frame + duration, np.array(start, float), np.array(colour, float)))
        frame, current = frame + duration, colour

    def at_time(t_ms):
        f = t_ms / 20.0
        for a, b, c0, c1 in spans:
            if f < b:
                return c0 + (c1 - c0) * (max(f, a) - a) / (b - a) if b > a else c1
        return np.array(current, float)
    return at_time


def bezier_extremes(p0, c1, c2, p3, h, samples=256):
    """Largest horizontal speed, climb, descent (m/s) and acceleration (m/s²) over segments
    given as [segment, axis] arrays, of durations h [segment] (s)."""
    u = np.linspace(0.0, 1.0, samples)[None, :, None]      # [1, sample, 1]
    h = h[:, None, None]                                   # [segment, 1, 1]
    d0, d1, d2 = [d[:, None, :] for d in (c1 - p0, c2 - c1, p3 - c2)]
    vel = 3 * ((1 - u) ** 2 * d0 + 2 * u * (1 - u) * d1 + u ** 2 * d2) / h
    acc = 6 * ((1 - u) * (d1 - d0) + u * (d2 - d1)) / h ** 2
    return (np.hypot(vel[..., 0], vel[..., 1]).max(), vel[..., 2].max(), (-vel[..., 2]).max(),
            np.linalg.norm(acc, axis=-1).max())


def check_crazyswarm(path, expected, durations, report, errors):
    """Evaluates every piece of every drone: its ends against the .skyc keypoints `expected`
    (and the next piece's start), speeds and accelerations at 256 points a piece."""
    z = zipfile.ZipFile(path)
    names = sorted(z.namelist())
    if len(names) != expected.shape[1]:
        errors.append(f"crazyswarm.zip has {len(names)} files for {expected.shape[1]} drones")
        return
    s = np.linspace(0.0, 1.0, 256)
    powers = np.arange(8)
    worst = {"speed_xy": 0.0, "speed_z_up": 0.0, "speed_z_down": 0.0, "accel": 0.0, "error_m": 0.0}
    for i, name in enumerate(names):
        rows = list(csv.reader(io.TextIOWrapper(z.open(name), "ascii")))
        if len(rows[0]) != 33 or rows[0][0] != "Duration" or rows[0][1] != "x^0":
            errors.append(f"{name}: header {rows[0][:3]}…")
            return
        pieces = np.array(rows[1:], dtype=float)
        if len(pieces) != len(expected) - 1 or np.abs(pieces[:, 0] - durations).max() > 1e-9:
            errors.append(f"{name}: {len(pieces)} pieces, durations {set(pieces[:, 0])}")
            return
        coef = pieces[:, 1:25].reshape(-1, 3, 8)           # [piece, axis, power]
        t = (s[None, :] * durations[:, None])[..., None]   # [piece, sample, 1]
        tp = t ** powers                                   # t^p
        dtp = powers * t ** np.maximum(powers - 1, 0)      # d/dt t^p
        ddtp = powers * (powers - 1) * t ** np.maximum(powers - 2, 0)
        pos = np.einsum("kap,ksp->ksa", coef, tp)          # [piece, sample, axis]
        vel = np.einsum("kap,ksp->ksa", coef, dtp)
        acc = np.einsum("kap,ksp->ksa", coef, ddtp)
        ends = np.concatenate([pos[:, 0], pos[-1:, -1]])   # p(0) of each piece, p(T) of the last
        joins = pos[:-1, -1] - pos[1:, 0]                  # each piece's end against the next's start
        err = max(np.linalg.norm(ends - expected[:, i], axis=1).max(),
                  np.linalg.norm(joins, axis=1).max(initial=0.0))
        worst["error_m"] = max(worst["error_m"], float(err))
        worst["speed_xy"] = max(worst["speed_xy"], float(np.hypot(vel[..., 0], vel[..., 1]).max()))
        worst["speed_z_up"] = max(worst["speed_z_up"], float(vel[..., 2].max()))
        worst["speed_z_down"] = max(worst["speed_z_down"], float((-vel[..., 2]).max()))
        worst["accel"] = max(worst["accel"], float(np.linalg.norm(acc, axis=-1).max()))
    report["crazyswarm"] = worst


def check(skyc_path, blender_path, mcap_path, export_path, crazyswarm_path=None):
    summary = json.load(open(export_path))
    errors = []
    # Each recorded part (the first from `mcap_path`, the others from the recordings export.json
    # names), scaled, lifted and in physical drone order. Its frames `first..=last` are the
    # keypoints from its `keypoint` on; with a hold, frame `last` again follows (the still
    # segment). With a take-off, the keypoints before the first part's fly up from the
    # ground grid; between parts, a transition flies from one shape to the next; with a
    # landing, the last keypoints fly down to the ground.
    parts = []
    for p, part in enumerate(summary["parts"]):
        frames, config = recorded_frames(mcap_path if p == 0 else part["recording"],
                                         part["episode"])
        factor = summary["scale_m"] / config["metrics"]["scale_m"]
        recorded = frames * factor + np.array([0.0, 0.0, summary["altitude_offset_m"]])
        if part["order"] is not None:
            if sorted(part["order"]) != list(range(recorded.shape[1])):
                errors.append(f"part {p}: its drone order is not a permutation")
                return {"errors": errors}
            recorded = recorded[:, part["order"]]
        first, last = part["frames"]
        parts.append({"recorded": recorded, "first": first, "last": last, "count": len(frames),
                      "at": part["keypoint"], "shown": last - first + 1, "hold": part["hold"]})
    # A recorded transition plays the navigator's flight into the next part, from the last frame
    # of the part it leaves to the first of the next, in the drone order of both.
    flights = []
    transition_phases = [ph for ph in summary["phases"] if ph["name"] == "transition"]
    for p, (t, phase) in enumerate(zip(summary["transitions"], transition_phases)):
        if t["source"] != "recorded":
            continue
        part = summary["parts"][p + 1]
        frames, config = recorded_frames(part["recording"], part["episode"], flight=True)
        factor = summary["scale_m"] / config["metrics"]["scale_m"]
        flight = frames * factor + np.array([0.0, 0.0, summary["altitude_offset_m"]])
        if part["order"] is not None:
            flight = flight[:, part["order"]]
        if part["order"] != summary["parts"][p]["order"] or \
                parts[p]["last"] + 1 != parts[p]["count"] or parts[p + 1]["first"]:
            errors.append(f"transition {p + 1} is recorded, but does not join the last frame "
                          f"of part {p} to the first of part {p + 1} drone for drone")
        whole = np.concatenate([parts[p]["recorded"][-1:], flight, parts[p + 1]["recorded"][:1]])
        a, b = phase["keypoints"]
        if b - a + 1 != len(whole) or t["keypoints"] != len(whole):
            errors.append(f"transition {p + 1}: keypoints {a}..{b} for a recorded flight of "
                          f"{len(flight)} frames")
        else:
            flights.append((a, whole))
    takeoff, landing = summary.get("takeoff"), summary.get("landing")
    recorded = parts[0]["recorded"]
    if takeoff and (takeoff["keypoints"] - 1 != parts[0]["at"] or
                    takeoff["replaced_frames"] != parts[0]["first"]):
        errors.append(f"the take-off {takeoff} does not end where the first part starts")
    end = parts[-1]["at"] + parts[-1]["shown"] - 1 + (1 if parts[-1]["hold"] else 0)
    keypoints = end + 1 + (landing["keypoints"] - 1 if landing else 0)
    # The phases follow one another, each starting where the one before ends.
    at = 0
    for phase in summary["phases"]:
        if phase["keypoints"][0] != at:
            errors.append(f"phase {phase['label']} starts at keypoint {phase['keypoints'][0]}, "
                          f"not {at}")
        at = phase["keypoints"][1]
    if at != keypoints - 1:
        errors.append(f"the phases end at keypoint {at}, not {keypoints - 1}")
    # Segment durations (s), as export.json lists them; the phases' shortest and longest must
    # bound their segments, and the recorded show plays at one pace.
    durations = np.array(summary["profile"]["segment_ms"], dtype=float) / 1000.0
    if len(durations) != keypoints - 1 or (durations <= 0).any():
        errors.append(f"{len(durations)} segment durations for {keypoints} keypoints")
        return report
    for phase in summary["phases"]:
        a, b = phase["keypoints"]
        lo, hi = phase["segment_ms"]
        h = 1000 * durations[a:b]
        if abs(h.min() - lo) > 0.5 or abs(h.max() - hi) > 0.5 or \
                (phase["pace"] == "even" and lo != hi):
            errors.append(f"phase {phase} does not match its segments {h.min()}–{h.max()} ms")
    expected_times = np.concatenate([[0.0], np.cumsum(durations)])

    z = zipfile.ZipFile(skyc_path)
    show = json.loads(z.read("show.json"))
    if show.get("version") != 1:
        errors.append(f"show.json version {show.get('version')}")

    def resolve(block):
        if isinstance(block, dict) and "$ref" in block:
            name = block["$ref"].removeprefix("./").removesuffix("#")
            return json.loads(z.read(name))
        return block

    drones = show["swarm"]["drones"]
    report = {"drones": len(drones), "keypoints": None, "max_position_error_m": 0.0,
              "speed_xy": 0.0, "speed_z_up": 0.0, "speed_z_down": 0.0, "accel": 0.0,
              "ground_spacing_m": None, "light_ops": None, "hold_still_m": None,
              "validation": show["settings"]["validation"], "errors": errors}
    if len(drones) != recorded.shape[1]:
        errors.append(f"{len(drones)} drones, the recording has {recorded.shape[1]}")
        return report
    played = np.zeros((keypoints, len(drones), 3))
    programs = []
    for i, drone in enumerate(drones):
        traj = resolve(drone["settings"]["trajectory"])
        points = traj["points"]
        report["keypoints"] = len(points)
        if len(points) != keypoints:
            errors.append(f"drone {i}: {len(points)} keypoints, not {keypoints}")
            return report
        if traj.get("version") != 1 or points[0][2]:
            errors.append(f"drone {i}: version or first control list wrong")
        pos = np.array([p[1] for p in points])
        played[:, i] = pos
        for part in parts:
            a, rec = part["at"], part["recorded"]
            err = np.linalg.norm(pos[a:a + part["shown"]] - rec[part["first"]:part["last"] + 1, i],
                                 axis=1).max()
            report["max_position_error_m"] = max(report["max_position_error_m"], float(err))
        for a, whole in flights:
            err = np.linalg.norm(pos[a:a + len(whole)] - whole[:, i], axis=1).max()
            report["max_position_error_m"] = max(report["max_position_error_m"], float(err))
        times = np.array([p[0] for p in points])
        if np.abs(times - expected_times).max() > 1e-6:
            errors.append(f"drone {i}: keypoint times are not the segments' durations")
        controls = [p[2] for p in points[1:]]
        if any(len(c) != 2 for c in controls):
            errors.append(f"drone {i}: a segment without two control points")
            break
        c = np.array(controls, dtype=float)                # [segment, 2, axis]
        for part in (q for q in parts if q["hold"]):
            # The still segment, from the part's last recorded keypoint to the next: both
            # ends and both control points on the recorded formation.
            k = part["at"] + part["shown"]
            ends = np.vstack([pos[k - 1:k + 1], c[k - 1]])
            moved = np.linalg.norm(ends - part["recorded"][part["last"], i], axis=1).max()
            report["hold_still_m"] = max(report["hold_still_m"] or 0.0, float(moved))
        e = bezier_extremes(pos[:-1], c[:, 0], c[:, 1], pos[1:], durations)
        for key, v in zip(("speed_xy", "speed_z_up", "speed_z_down", "accel"), e):
            report[key] = max(report[key], float(v))
        lights = resolve(drone["settings"]["lights"])
        code = base64.b64decode(lights["data"])
        report["light_ops"] = light_ops(code)
        programs.append(light_colour(code))
    segments = show["meta"]["segments"]
    for phase in summary["phases"]:
        a, b = phase["keypoints"]
        span = segments.get(phase["label"])
        if span is None or abs(span[0] - expected_times[a]) > 1e-3 or \
                abs(span[1] - expected_times[b]) > 1e-3:
            errors.append(f"meta.segments {segments} do not match the phase {phase}")
    if abs(expected_times[-1] - summary["duration_s"]) > 1e-3:
        errors.append(f"the keypoints last {expected_times[-1]} s, not {summary['duration_s']}")
    spacing = []
    for flight, at, what in ((takeoff, 0, "start"), (landing, -1, "end")):
        if flight:
            ground = played[at]
            if np.abs(ground[:, 2]).max() > 1e-3:
                errors.append(f"the show does not {what} on the ground (z = 0)")
            gap = np.linalg.norm(ground[:, None] - ground[None], axis=-1)
            np.fill_diagonal(gap, np.inf)
            spacing.append(float(gap.min()))
    if spacing:
        report["ground_spacing_m"] = min(spacing)
    if report["hold_still_m"] is not None and report["hold_still_m"] > 1e-3:
        errors.append(f"the hold moves {report['hold_still_m']} m off the formation")
    report["lowest_m"] = float(played[..., 2].min())

    b = zipfile.ZipFile(blender_path)
    names = sorted(b.namelist())
    if len(names) != len(drones):
        errors.append(f"blender.zip has {len(names)} files for {len(drones)} drones")
    # Every drone's Blender colours against its .skyc light program at the keypoint times.
    report["max_light_error"] = 0.0
    for i, name in enumerate(names[:len(programs)]):
        table = np.loadtxt(io.TextIOWrapper(b.open(name), "ascii"), delimiter=",", skiprows=1,
                           ndmin=2)
        lit = np.array([programs[i](t) for t in table[:, 0]])
        err = float(np.abs(table[:, 4:7] - lit).max())
        report["max_light_error"] = max(report["max_light_error"], err)
    if report["max_light_error"] > 3.0:
        errors.append(f"blender.zip colours are {report['max_light_error']} from the light programs")
    # How many colours the final formation shows, where the last recorded show ends.
    last_show = [ph for ph in summary["phases"] if ph["name"] == "show"][-1]
    show_end_ms = 1000 * expected_times[last_show["keypoints"][1]]
    report["colours"] = len({tuple(p(show_end_ms)) for p in programs})
    rows = list(csv.reader(io.TextIOWrapper(b.open("drone_0001.csv"), "ascii")))
    if rows[0][0] != "Time_msec" or len(rows) != keypoints + 1:
        errors.append(f"drone_0001.csv: header {rows[0]}, {len(rows) - 1} rows")
    final_row = rows[-1]
    t_ms = int(final_row[0])
    xyz = np.array([float(c) for c in final_row[1:4]])
    if abs(t_ms - 1000 * expected_times[-1]) > 0.5 or np.linalg.norm(xyz - played[-1, 0]) > 1e-3:
        errors.append(f"drone_0001.csv: last row {final_row}")
    if crazyswarm_path:
        check_crazyswarm(crazyswarm_path, played, durations, report, errors)
    return report


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("skyc")
    parser.add_argument("blender")
    parser.add_argument("mcap")
    parser.add_argument("export_json")
    parser.add_argument("--crazyswarm", help="crazyswarm.zip, when the export wrote one")
    args = parser.parse_args()
    try:
        report = check(args.skyc, args.blender, args.mcap, args.export_json, args.crazyswarm)
    except Exception as e:  # a malformed archive or recording
        report = {"errors": [f"{type(e).__name__}: {e}"]}
    print(json.dumps(report))
    sys.exit(1 if report["errors"] else 0)


if __name__ == "__main__":
    main()
