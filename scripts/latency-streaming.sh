#!/usr/bin/env bash
# `monitor latency` on a large recording, against the speed of reading the file: the file read
# once with cat (to warm the page cache, then timed), then `monitor latency` timed while its
# resident memory is sampled every second; prints MB/s of both, their ratio, and the RSS over
# the run (flat: the reader holds one chunk).
#
#   bash scripts/latency-streaming.sh RUN.mcap [OUT_DIR]
#
# A 607-episode recording of Table 1's size: `generator show --category airplane --episodes
# 607 --out DIR` (2048 drones, 101 frames an episode, about 6.4 GB, 20 minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
mcap=$1
out=${2:-out/latency-streaming}
mkdir -p "$out"
cargo build --release --bins 2>&1 | tail -1 >&2
bytes=$(stat -c %s "$mcap")
cat "$mcap" > /dev/null
t0=$(date +%s.%N); cat "$mcap" > /dev/null; t1=$(date +%s.%N)
t1s=$(date +%s.%N)
target/release/monitor latency "$mcap" --out "$out" --no-figures --json > "$out/stdout.json" &
pid=$!
: > "$out/rss.txt"
# Anonymous memory (the heap) and file-backed pages (the recording mapped by the index reader,
# which the kernel may drop at any time) apart, every 50 ms.
while kill -0 "$pid" 2> /dev/null; do
  awk '/RssAnon/ {a=$2} /RssFile/ {f=$2} END {if (a != "") print a, f}' "/proc/$pid/status" 2> /dev/null >> "$out/rss.txt" || true
  sleep 0.05
done
wait "$pid" || true
t2=$(date +%s.%N)
python3 - "$bytes" "$t0" "$t1" "$t1s" "$t2" "$out/rss.txt" <<'PY'
import sys
size, t0, t1, t1s, t2 = int(sys.argv[1]), *map(float, sys.argv[2:6])
rows = [list(map(int, x.split())) for x in open(sys.argv[6]) if x.strip()]
cat_s, lat_s = t1 - t0, t2 - t1s
mb = size / 1e6
print(f"file {mb:.0f} MB: cat {cat_s:.2f} s ({mb / cat_s:.0f} MB/s), monitor latency {lat_s:.2f} s "
      f"({mb / lat_s:.0f} MB/s), {lat_s / cat_s:.2f}× the read")
for name, col in (("anonymous RSS", 0), ("file-backed RSS", 1)):
    v = sorted(r[col] / 1024 for r in rows if len(r) > col)
    if v:
        n = len(v)
        pick = lambda f: v[min(n - 1, int(f * n))]
        print(f"{name} MiB over the run ({n} samples): 50 % {pick(0.5):.0f}, 90 % {pick(0.9):.0f}, "
              f"max {v[-1]:.0f}")
PY
