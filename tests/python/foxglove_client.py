#!/usr/bin/env python3
"""An independent Foxglove WebSocket client, written from the protocol's published
specification (github.com/foxglove/ws-protocol, docs/spec.md: subprotocol
`foxglove.websocket.v1`, which the Foxglove SDK serves under its newer, otherwise identical
name `foxglove.sdk.v1`) with the PyPI `websockets` package, for the live view's tests.

    foxglove_client.py ws://127.0.0.1:PORT --out received.json
        [--topic /swarm/points] [--seconds 30] [--cue '{"category": "chair"}' --cue-after 2]
        [--stall]

It connects (retrying until the server is up), reads `serverInfo` and `advertise`, subscribes
to --topic, and records every message it receives on it: the log time and, for a
`foxglove.PointCloud`, the positions (x, y, z at offsets 0, 4, 8). With --cue it advertises
`/swarm/cue` as a client channel and publishes the cue once. It stops when the server closes
the connection or after --seconds, then writes --out: the frames (log time → positions), the
status messages it was sent, and the channels advertised. With --stall it subscribes and then
never reads again (a stuck client), until --seconds pass.
"""

import argparse
import asyncio
import base64
import json
import struct
import sys
import time

import websockets

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
# Binary opcodes (server → client, client → server).
MESSAGE_DATA = 0x01
CLIENT_MESSAGE_DATA = 0x01


def positions(doc):
    stride = doc["point_stride"]
    data = base64.b64decode(doc["data"])
    return [list(struct.unpack_from("<3f", data, i)) for i in range(0, len(data), stride)]


async def connect(url, deadline):
    while True:
        try:
            return await websockets.connect(
                url, subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=2
            )
        except (OSError, websockets.exceptions.InvalidHandshake, asyncio.TimeoutError):
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)


async def run(args):
    deadline = time.monotonic() + args.seconds
    ws = await connect(args.url, deadline)
    assert ws.subprotocol in SUBPROTOCOLS, ws.subprotocol
    channels, frames, statuses, server_info = {}, {}, [], None
    subscribed = False
    cue_sent = False
    cue_at = time.monotonic() + args.cue_after
    try:
        while time.monotonic() < deadline:
            if args.cue and not cue_sent and time.monotonic() >= cue_at:
                await ws.send(json.dumps({
                    "op": "advertise",
                    "channels": [{"id": 1, "topic": "/swarm/cue", "encoding": "json",
                                  "schemaName": "genswarms.Cue"}],
                }))
                payload = args.cue.encode()
                await ws.send(struct.pack("<BI", CLIENT_MESSAGE_DATA, 1) + payload)
                cue_sent = True
            if args.stall and subscribed:
                await asyncio.sleep(0.2)  # never read again
                continue
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=0.2)
            except asyncio.TimeoutError:
                continue
            if isinstance(msg, str):
                doc = json.loads(msg)
                op = doc.get("op")
                if op == "serverInfo":
                    server_info = doc
                elif op == "advertise":
                    for c in doc["channels"]:
                        channels[c["topic"]] = c
                    if args.topic in channels and not subscribed:
                        await ws.send(json.dumps({
                            "op": "subscribe",
                            "subscriptions": [{"id": 7, "channelId": channels[args.topic]["id"]}],
                        }))
                        subscribed = True
                elif op == "status":
                    statuses.append({"level": doc["level"], "message": doc["message"]})
            else:
                if msg[0] != MESSAGE_DATA:
                    continue
                sub, log_time = struct.unpack_from("<IQ", msg, 1)
                if sub != 7:
                    continue
                doc = json.loads(msg[13:])
                frames[str(log_time)] = doc  # decoded after the show, to keep up with it
    except websockets.exceptions.ConnectionClosed:
        pass
    finally:
        await ws.close()
    frames = {t: positions(d) if "point_stride" in d else d for t, d in frames.items()}
    out = {
        "server_info": server_info,
        "channels": {t: {k: c[k] for k in ("topic", "encoding", "schemaName")} for t, c in channels.items()},
        "frames": frames,
        "statuses": statuses,
        "cue_sent": cue_sent,
    }
    with open(args.out, "w") as f:
        json.dump(out, f)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("url")
    p.add_argument("--out", required=True)
    p.add_argument("--topic", default="/swarm/points")
    p.add_argument("--seconds", type=float, default=60)
    p.add_argument("--cue")
    p.add_argument("--cue-after", type=float, default=2.0)
    p.add_argument("--stall", action="store_true")
    asyncio.run(run(p.parse_args()))


if __name__ == "__main__":
    sys.exit(main())
