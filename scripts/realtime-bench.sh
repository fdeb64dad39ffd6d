#!/usr/bin/env bash
# The realtime goals, measured: 2048 drones at 50 Hz and 10 000 drones at 10 Hz, 60 s of show
# each, with the generator and the monitor beside the navigator on this machine; each with 1
# and 2 threads for the navigator's ORCA and the generator's field; and beside them the
# machine's own floor, cyclictest (scripts/cyclictest.sh) at the same interval and priority.
#
#   bash scripts/realtime-bench.sh [--quick] [--out DIR]
#
# --quick flies 15 s shows and 750 cyclictest loops. Prints one table (also written to
# DIR/bench.md, with every show's summary JSON beside it) and exits 1 when a goal is missed: a
# deadline missed, wake-up lateness p99 above twice cyclictest's, or fields below 20 Hz at 2048
# drones. Needs root for SCHED_FIFO and mlockall (the shows run at priority 80, as cyclictest
# does); without it the shows warn and run on the default scheduler.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=60
loops_50=3000
loops_10=600
out=out/realtime-bench
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) seconds=15; loops_50=750; loops_10=150 ;;
    --out) out="$2"; shift ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
mkdir -p "$out"

cargo build --release --bins 2>&1 | tail -1 >&2
bin=target/release
cyclic() { bash scripts/cyclictest.sh "$@"; }

# One realtime show; prints its summary's figures as a table row.
show() {
  local drones=$1 hz=$2 threads=$3 name="$1-$2hz-t$3"
  "$bin/generator" show --category airplane --drones "$drones" --realtime --rate "$hz" \
    --duration "$seconds" --set realtime.priority=80 --set realtime.lock_memory=true \
    --set navigator.threads="$threads" --set generator.threads="$threads" \
    --out "$out/$name" --json > "$out/$name.json" 2> "$out/$name.log" || true
  python3 - "$out/$name.json" "$drones" "$hz" "$threads" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
r = s["realtime"]
print(" | ".join(str(x) for x in [
    sys.argv[2], sys.argv[3], sys.argv[4], r["control_ticks"], r["missed_deadlines"],
    f'{r["field_hz"]:.1f}', f'{r["field_age_ms"]["p50"]:.1f} / {r["field_age_ms"]["p99"]:.1f} / {r["field_age_ms"]["max"]:.1f}',
    f'{r["wake_lateness_us"]["p50"]:.0f} / {r["wake_lateness_us"]["p99"]:.0f} / {r["wake_lateness_us"]["max"]:.0f}',
    r["hover_ticks"], s["dropped_frames"], s["fin_pct"], "ok" if s["ok"] else "FAILED",
]))
EOF
}

echo "cyclictest at 20 ms and 100 ms (SCHED_FIFO 80, mlockall), idle machine" >&2
read -r c50_p50 c50_p99 c50_max < <(cyclic 20000 "$loops_50")
read -r c10_p50 c10_p99 c10_max < <(cyclic 100000 "$loops_10")

{
  echo "| drones | Hz | threads | ticks | missed | field Hz | field age ms p50 / p99 / max | wake-up late µs p50 / p99 / max | hover ticks | dropped | FIN % | checks |"
  echo "|---:|---:|---:|---:|---:|---:|---|---|---:|---:|---:|---|"
  for threads in 2 1; do
    echo "flying 2048 drones at 50 Hz, $threads thread(s), $seconds s" >&2
    echo "| $(show 2048 50 "$threads") |"
    echo "flying 10000 drones at 10 Hz, $threads thread(s), $seconds s" >&2
    echo "| $(show 10000 10 "$threads") |"
  done
  echo
  echo "cyclictest on this machine (idle): at 20 ms p50 $c50_p50 / p99 $c50_p99 / max $c50_max µs; at 100 ms p50 $c10_p50 / p99 $c10_p99 / max $c10_max µs"
} | tee "$out/bench.md"

python3 - "$out" "$c50_p99" "$c10_p99" <<'EOF'
import glob, json, sys
out, c50, c10 = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
failed = []
for path in sorted(glob.glob(f"{out}/*hz-t*.json")):
    s = json.load(open(path))
    r = s["realtime"]
    floor = c50 if r["control_hz"] == 50 else c10
    if r["missed_deadlines"]:
        failed.append(f"{path}: {r['missed_deadlines']} missed deadlines")
    if r["wake_lateness_us"]["p99"] > 2 * floor:
        failed.append(f"{path}: wake-up p99 {r['wake_lateness_us']['p99']} µs > 2 × cyclictest's {floor}")
    if s["drones"] == 2048 and r["field_hz"] < 20:
        failed.append(f"{path}: fields at {r['field_hz']:.1f} Hz < 20")
for f in failed:
    print("goal missed:", f)
sys.exit(1 if failed else 0)
EOF
