#!/usr/bin/env python3
"""An independent MAVLink receiver for the fleet link's tests, with the PyPI `pymavlink`
package (its generated MAVLink 2 common dialect, CRCs checked).

    mavlink_receiver.py --port P --ports N --out received.json
        [--system-id-base 1] [--drones-per-port 250] [--seconds 120] [--quiet-s 3]

It listens on 127.0.0.1 ports P .. P+N-1, keeps every datagram as it comes (decoding waits
until the end, so it keeps up with a show), and stops `--quiet-s` after the last datagram
once something came, or after --seconds. Then it decodes each port's byte stream and writes
--out: per drone (index = port offset × drones-per-port + system id − base) its setpoints in
order ([x, y, z, vx, vy, vz, type_mask] in local NED), the frames and target components
seen, heartbeats per port, and the bytes pymavlink could not decode.
"""

import argparse
import json
import select
import socket
import time

from pymavlink.dialects.v20 import common as mavlink2


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--ports", type=int, default=1)
    p.add_argument("--out", required=True)
    p.add_argument("--system-id-base", type=int, default=1)
    p.add_argument("--drones-per-port", type=int, default=250)
    p.add_argument("--seconds", type=float, default=120)
    p.add_argument("--quiet-s", type=float, default=3)
    a = p.parse_args()

    socks = []
    for k in range(a.ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16 << 20)
        s.bind(("127.0.0.1", a.port + k))
        s.setblocking(False)
        socks.append(s)
    raw = [[] for _ in socks]
    deadline = time.monotonic() + a.seconds
    last = None
    while time.monotonic() < deadline:
        if last is not None and time.monotonic() - last > a.quiet_s:
            break
        ready, _, _ = select.select(socks, [], [], 0.1)
        for s in ready:
            k = socks.index(s)
            while True:
                try:
                    raw[k].append(s.recv(65536))
                except BlockingIOError:
                    break
                last = time.monotonic()

    drones, frames, components, heartbeats, bad, datagrams = {}, set(), set(), [], 0, 0
    for k, datas in enumerate(raw):
        mav = mavlink2.MAVLink(None)
        mav.robust_parsing = True
        beats = 0
        for data in datas:
            datagrams += 1
            for msg in mav.parse_buffer(data) or []:
                kind = msg.get_type()
                if kind == "BAD_DATA":
                    bad += len(msg.data)
                elif kind == "HEARTBEAT":
                    beats += 1
                elif kind == "SET_POSITION_TARGET_LOCAL_NED":
                    i = k * a.drones_per_port + msg.target_system - a.system_id_base
                    drones.setdefault(str(i), []).append(
                        [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.type_mask])
                    frames.add(msg.coordinate_frame)
                    components.add(msg.target_component)
        heartbeats.append(beats)
    json.dump({
        "datagrams": datagrams,
        "drones": drones,
        "frames": sorted(frames),
        "components": sorted(components),
        "heartbeats": heartbeats,
        "bad_bytes": bad,
    }, open(a.out, "w"))


if __name__ == "__main__":
    main()
