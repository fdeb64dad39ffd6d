#!/usr/bin/env bash
# The machine's floor beside a show's latency: cyclictest at the control interval
# (scripts/cyclictest.sh), the project's IPC round-trip bench (a state frame over iceoryx2 with
# event-driven wake-ups, and iceoryx2's own busy-spin floor), and the stages `monitor latency`
# measures on two shows of the README's airplane at 2048 drones (lockstep, and realtime for
# --seconds at --hz), printed side by side with the goals' ratios: each IPC stage's p99 against
# the tick, and sense to act against IPC + field + IPC.
#
#   bash scripts/latency-baseline.sh [--seconds 30] [--hz 50] [--drones 2048] [--out DIR]
#
# About 3 minutes at the defaults. Writes DIR/baseline.md (the table), DIR/ipc.json and
# DIR/latency/ (`monitor latency` of both shows). Needs root for SCHED_FIFO and mlockall.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=30
hz=50
drones=2048
out=out/latency-baseline
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift ;;
    --hz) hz="$2"; shift ;;
    --drones) drones="$2"; shift ;;
    --out) out="$2"; shift ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
mkdir -p "$out"
out="$(cd "$out" && pwd)"
cargo build --release --bins 2>&1 | tail -1 >&2
bin=target/release
interval=$((1000000 / hz))

echo "cyclictest at ${interval} µs, $((seconds * hz)) loops" >&2
read -r c_p50 c_p99 c_max < <(bash scripts/cyclictest.sh "$interval" $((seconds * hz)))

echo "IPC round trip bench" >&2
IPC_BENCH_JSON="$out/ipc.json" cargo bench -q -p genswarms-common --bench ipc_roundtrip \
  > "$out/ipc.txt" 2> /dev/null

echo "lockstep show, $drones drones" >&2
"$bin/generator" show --category airplane --drones "$drones" --out "$out/lockstep" --json \
  > "$out/lockstep.json" 2> "$out/lockstep.log"
echo "realtime show, $drones drones, $seconds s at $hz Hz" >&2
"$bin/generator" show --category airplane --drones "$drones" --realtime --rate "$hz" \
  --duration "$seconds" --set realtime.priority=80 --set realtime.lock_memory=true \
  --out "$out/realtime" --json > "$out/realtime.json" 2> "$out/realtime.log"
"$bin/monitor" latency "$out/lockstep/show.mcap" "$out/realtime/show.mcap" \
  --out "$out/latency" > /dev/null

python3 - "$out" "$c_p50" "$c_p99" "$c_max" "$interval" <<'PY' | tee "$out/baseline.md"
import json, sys
out, c50, c99, cmax, interval = sys.argv[1], *map(float, sys.argv[2:6])
ipc = json.load(open(f"{out}/ipc.json"))
lat = json.load(open(f"{out}/latency/latency.json"))["recordings"]
def st(rec, name):
    return next((s for s in rec["stages"] if s["name"] == name), None)
def cell(s):
    return "—" if s is None else f'{s["p50_us"]:.1f} / {s["p99_us"]:.1f} / {s["max_us"]:.1f}'
print("| what | p50 / p99 / max µs |")
print("|---|---|")
print(f"| cyclictest wake-up lateness at {interval:.0f} µs (SCHED_FIFO 80) | {c50:.0f} / {c99:.0f} / {cmax:.0f} |")
s = ipc["spin_round_trip"]
print(f'| iceoryx2 busy-spin round trip, 8 bytes (one way ≈ half) | {s["p50_us"]:.2f} / {s["p99_us"]:.2f} / {s["max_us"]:.1f} |')
for e in ipc["event_round_trip"]:
    print(f'| our event-driven round trip, state frame of {e["drones"]} drones | {e["p50_us"]:.1f} / {e["p99_us"]:.1f} / {e["max_us"]:.1f} |')
for rec in lat:
    mode = rec["mode"]
    for name in ["ipc.state_to_generator", "ipc.field_to_navigator", "navigator.field_wait", "ipc.state_to_monitor", "generator.field", "navigator.step", "sense_to_act", "navigator.field_age", "navigator.wake_late"]:
        s = st(rec, name)
        if s is not None:
            print(f"| {mode} show, {rec['drones']} drones: `{name}` | {cell(s)} |")
print()
for rec in lat:
    period = st(rec, "navigator.period")
    tick = period["p50_us"] if period else float("nan")
    print(f"{rec['mode']}: tick (navigator.period p50) {tick:.0f} µs")
    for name in ["ipc.state_to_generator", "ipc.field_to_navigator", "ipc.state_to_monitor"]:
        s = st(rec, name)
        if s is not None:
            print(f"  {name} p99 = {100 * s['p99_us'] / tick:.2f} % of the tick (goal < 1 %)")
    parts = [st(rec, n) for n in ["ipc.state_to_generator", "generator.field", "generator.publish", "ipc.field_to_navigator"]]
    s2a = st(rec, "sense_to_act")
    if all(parts) and s2a:
        total = sum(p["p50_us"] for p in parts)
        print(f"  sense_to_act p50 {s2a['p50_us']:.1f} µs vs IPC + field + publish + IPC p50s {total:.1f} µs ({s2a['p50_us'] / total:.3f}×)")
spin_one_way = ipc["spin_round_trip"]["p50_us"] / 2
small = ipc["event_round_trip"][0]
print(f"event-driven wake-ups: a 1-drone round trip {small['p50_us']:.1f} µs median, "
      f"{small['p50_us'] / ipc['spin_round_trip']['p50_us']:.0f}× the busy-spin round trip "
      f"({spin_one_way:.2f} µs one way)")
PY
