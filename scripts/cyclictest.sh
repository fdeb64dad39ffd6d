#!/usr/bin/env bash
# The machine's wake-up floor: cyclictest (Debian rt-tests, installed when missing) at an
# interval, SCHED_FIFO 80 and mlockall, as the realtime navigator runs; prints the wake-up
# lateness p50, p99 and max (µs) from its histogram, on one line.
#
#   bash scripts/cyclictest.sh INTERVAL_US LOOPS
set -euo pipefail
interval=$1
loops=$2
if ! command -v cyclictest > /dev/null; then
  echo "installing rt-tests (cyclictest)" >&2
  apt-get update -qq > /dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests > /dev/null
fi
cyclictest --mlockall --priority=80 --interval="$interval" --loops="$loops" \
  --histogram=20000 --quiet 2> /dev/null | python3 -c '
import sys
counts = {}
for line in sys.stdin:
    if line.startswith("#") or not line.strip():
        continue
    parts = line.split()
    if len(parts) >= 2 and parts[0].isdigit():
        counts[int(parts[0])] = counts.get(int(parts[0]), 0) + int(parts[1])
total = sum(counts.values())
def q(p):
    seen = 0
    for us in sorted(counts):
        seen += counts[us]
        if seen >= p * total:
            return us
    return max(counts)
print(q(0.5), q(0.99), max(k for k, v in counts.items() if v))
'
