#!/usr/bin/env python3
"""An independent simulated fleet for the fleet link's tests, with the PyPI `pymavlink`
package: drones that answer a realtime show's setpoints with their positions.

    mavlink_sim_fleet.py --port P --ports N --out report.json
        [--system-id-base 1] [--drones-per-port 250] [--tau 0.3] [--loss 0.01]
        [--rate 50] [--seconds 120] [--quiet-s 3] [--silence I --silence-after S]
        [--hostile] [--seed 1]

It listens on 127.0.0.1 ports P .. P+N-1 for SET_POSITION_TARGET_LOCAL_NED. A drone appears
where its first setpoint puts it, then tracks its setpoints with a first-order lag: each step
of 1/rate s it heads for `v_sp + (p_sp - p) / tau`, its velocity changing by at most 4 m/s^2
and held to 10 m/s horizontally and 2 m/s vertically (the real-show limits). Every step it
reports LOCAL_POSITION_NED (from its own system id, component 1) to the address the
setpoints came from. `--loss` drops that share of the setpoints and of the reports at random.
`--silence I` stops drone I's reports `--silence-after` s after the first setpoint. With
`--hostile`, one second in, each port also sends bytes that are no MAVLink, a report from a
system id of no drone, and a heartbeat. It stops `--quiet-s` after the last setpoint, or after
--seconds, and writes --out: per drone the largest distance between its reported and its
commanded position over the show, and its last position (local NED).
"""

import argparse
import json
import math
import random
import select
import socket
import time

from pymavlink.dialects.v20 import common as mavlink2


class Drone:
    def __init__(self, sysid):
        self.sysid = sysid
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.p = None
        self.v = [0.0, 0.0, 0.0]
        self.sp = None
        self.vsp = [0.0, 0.0, 0.0]
        self.max_error = 0.0

    def step(self, dt, tau):
        if self.p is None:
            return
        want = [self.vsp[d] + (self.sp[d] - self.p[d]) / tau for d in range(3)]
        dv = [want[d] - self.v[d] for d in range(3)]
        n = math.sqrt(sum(x * x for x in dv))
        if n > 4.0 * dt:
            dv = [x * 4.0 * dt / n for x in dv]
        v = [self.v[d] + dv[d] for d in range(3)]
        h = math.hypot(v[0], v[1])
        if h > 10.0:
            v[0], v[1] = v[0] * 10.0 / h, v[1] * 10.0 / h
        v[2] = max(-2.0, min(2.0, v[2]))
        self.v = v
        self.p = [self.p[d] + v[d] * dt for d in range(3)]
        err = math.sqrt(sum((self.p[d] - self.sp[d]) ** 2 for d in range(3)))
        self.max_error = max(self.max_error, err)


def main():
    a = argparse.ArgumentParser()
    a.add_argument("--port", type=int, required=True)
    a.add_argument("--ports", type=int, default=1)
    a.add_argument("--out", required=True)
    a.add_argument("--system-id-base", type=int, default=1)
    a.add_argument("--drones-per-port", type=int, default=250)
    a.add_argument("--tau", type=float, default=0.3)
    a.add_argument("--loss", type=float, default=0.0)
    a.add_argument("--rate", type=float, default=50.0)
    a.add_argument("--seconds", type=float, default=120)
    a.add_argument("--quiet-s", type=float, default=3)
    a.add_argument("--silence", type=int)
    a.add_argument("--silence-after", type=float, default=2.0)
    a.add_argument("--hostile", action="store_true")
    a.add_argument("--seed", type=int, default=1)
    a = a.parse_args()
    rng = random.Random(a.seed)

    socks, parsers, controller = [], [], [None] * a.ports
    for k in range(a.ports):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        s.bind(("127.0.0.1", a.port + k))
        s.setblocking(False)
        socks.append(s)
        p = mavlink2.MAVLink(None)
        p.robust_parsing = True
        parsers.append(p)
    drones = {}
    dt = 1.0 / a.rate
    start = time.monotonic()
    first = last = None
    hostile_sent = False
    next_step = time.monotonic()
    while time.monotonic() - start < a.seconds:
        if last is not None and time.monotonic() - last > a.quiet_s:
            break
        ready, _, _ = select.select(socks, [], [], max(0.0, next_step - time.monotonic()))
        for s in ready:
            k = socks.index(s)
            while True:
                try:
                    data, addr = s.recvfrom(65536)
                except BlockingIOError:
                    break
                controller[k] = addr
                for msg in parsers[k].parse_buffer(data) or []:
                    if msg.get_type() != "SET_POSITION_TARGET_LOCAL_NED" or rng.random() < a.loss:
                        continue
                    i = k * a.drones_per_port + msg.target_system - a.system_id_base
                    d = drones.setdefault(i, Drone(msg.target_system))
                    d.sp = [msg.x, msg.y, msg.z]
                    d.vsp = [msg.vx, msg.vy, msg.vz]
                    if d.p is None:
                        d.p = list(d.sp)
                    last = time.monotonic()
                    if first is None:
                        first = last
        if time.monotonic() < next_step:
            continue
        next_step += dt
        now = time.monotonic()
        t_ms = int((now - start) * 1000)
        out = [[] for _ in socks]
        for i, d in drones.items():
            d.step(dt, a.tau)
            silenced = a.silence == i and first is not None and now - first > a.silence_after
            if silenced or rng.random() < a.loss:
                continue
            k = i // a.drones_per_port
            m = d.mav.local_position_ned_encode(t_ms, *d.p, *d.v)
            out[k].append(m.pack(d.mav))
        for k, frames in enumerate(out):
            if controller[k] is None:
                continue
            for off in range(0, len(frames), 30):  # 30 reports of 40 bytes a datagram
                socks[k].sendto(b"".join(frames[off:off + 30]), controller[k])
        if a.hostile and not hostile_sent and first is not None and now - first > 1.0:
            hostile_sent = True
            for k, s in enumerate(socks):
                if controller[k] is None:
                    continue
                s.sendto(b"\xfd\x09not mavlink at all" + bytes(range(40)), controller[k])
                stranger = mavlink2.MAVLink(None, srcSystem=251, srcComponent=1)
                s.sendto(stranger.local_position_ned_encode(0, 1e6, 0, 0, 0, 0, 0).pack(stranger), controller[k])
                hb = mavlink2.MAVLink(None, srcSystem=a.system_id_base, srcComponent=1)
                s.sendto(hb.heartbeat_encode(2, 12, 0, 0, 4).pack(hb), controller[k])
    json.dump({
        "drones": {str(i): {"max_error_m": d.max_error, "last_ned": d.p} for i, d in drones.items()},
    }, open(a.out, "w"))


if __name__ == "__main__":
    main()
