#!/usr/bin/env bash
# Shape quality in realtime against lockstep: the README airplane at seeds 2000–2015, each
# flown in lockstep and in realtime (the default 100 s formation), their final shapes measured
# against the 607 procedural test airplanes by an independent NumPy COV/MMD
# (scripts/finals-quality.py). A second lockstep set (seeds 3000–3015) gives the noise of 16
# samples. About 30 minutes (the realtime shows); each recording is removed once its final
# shape is read.
#
#   bash scripts/realtime-quality.sh [--out DIR] [--seeds N]
set -euo pipefail
cd "$(dirname "$0")/.."
out=out/realtime-quality
n=16
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --seeds) n="$2"; shift ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
mkdir -p "$out"
cargo build --release --bins 2>&1 | tail -1 >&2
bin=target/release
[ -f "$out/ref.npy" ] || "$bin/generator" dataset --category airplane --split test --out "$out/ref.npy" > /dev/null
final() { # RUN_DIR → RUN_DIR.npy (the last frame), then drop the recording
  "$bin/monitor" frames "$1/show.mcap" --ticks last --out "$1.npy" > /dev/null
  rm -f "$1/show.mcap"
}
for ((i = 0; i < n; i++)); do
  for seed in $((2000 + i)) $((3000 + i)); do
    d="$out/lockstep-$seed"
    [ -f "$d.npy" ] || { "$bin/generator" show --category airplane --seed "$seed" --out "$d" --json > "$d.json" 2> /dev/null; final "$d"; }
  done
  d="$out/realtime-$((2000 + i))"
  if [ ! -f "$d.npy" ]; then
    echo "realtime seed $((2000 + i)) ($((i + 1)) of $n)" >&2
    "$bin/generator" show --category airplane --seed $((2000 + i)) --realtime \
      --set realtime.priority=80 --out "$d" --json > "$d.json" 2> /dev/null || true
    final "$d"
  fi
done
.venv/bin/python scripts/finals-quality.py --reference "$out/ref.npy" \
  --set lockstep $(ls "$out"/lockstep-2*.npy) \
  --set lockstep-b $(ls "$out"/lockstep-3*.npy) \
  --set realtime $(ls "$out"/realtime-*.npy) | tee "$out/quality.txt"
python3 - "$out" <<'PY'
import glob, json, sys
out = sys.argv[1]
rows = []
for path in sorted(glob.glob(f"{out}/realtime-*.json")):
    s = json.load(open(path))
    r = s["realtime"]
    rows.append((s["fin_pct"], r["missed_deadlines"], r["hover_ticks"], s["ok"]))
print(f"realtime shows: {len(rows)}, FIN > 0 in {sum(1 for r in rows if r[0] > 0)}, "
      f"missed deadlines {sum(r[1] for r in rows)}, hover ticks {sum(r[2] for r in rows)}, "
      f"failed {sum(1 for r in rows if not r[3])}")
PY
