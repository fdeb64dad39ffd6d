#!/usr/bin/env bash
# The soak (docs/architecture.md, "Soak"): a long realtime show in transition mode, the bundled
# model's categories in turn, then a long lockstep show of a large swarm. Every --sample-s
# seconds the resident memory (VmRSS) of each process is sampled; at the end each process's
# memory slope is fitted (least squares, after the first tenth of the show, which holds the
# model's and the recorder's warm-up), and the summaries give dropped frames and missed
# deadlines. The recording is checked by the independent PyPI reader, and its size per minute
# is reported.
#
#   bash scripts/soak.sh [--seconds S] [--drones N] [--lockstep-seconds S]
#                        [--lockstep-drones N] [--sample-s S] [--max-missed N]
#                        [--bin DIR] [--out DIR]
#
# Defaults: 3600 s of realtime at 2048 drones, 600 s of lockstep at 10 000 drones, samples
# every 10 s, release binaries (built first), out/soak. --lockstep-seconds 0 skips the
# lockstep show. Each show is stopped by SIGTERM at its time (the recording is finalised as on
# Ctrl-C). Writes DIR/soak.md and DIR/soak.json (with the samples in DIR/<show>/rss.csv) and
# exits 1 when a goal is missed: a slope of 1 MB/h or more in any process (judged on shows of
# 10 minutes or more; a shorter one, as CI's 60-second soak, is dominated by warm-up), a
# dropped frame, more than --max-missed missed deadlines (default 0), or a recording the
# reader refuses.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=3600
drones=2048
lock_seconds=600
lock_drones=10000
sample=10
max_missed=0
bin=""
out=out/soak
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift ;;
    --drones) drones="$2"; shift ;;
    --lockstep-seconds) lock_seconds="$2"; shift ;;
    --lockstep-drones) lock_drones="$2"; shift ;;
    --sample-s) sample="$2"; shift ;;
    --max-missed) max_missed="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    --out) out="$2"; shift ;;
    -h|--help) sed -n 2,23p "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
if [ -z "$bin" ]; then
  cargo build --release --bins 2>&1 | tail -1 >&2
  bin=target/release
fi
py=.venv/bin/python
[ -x "$py" ] || py=python3
mkdir -p "$out"

# The child processes of $1 (from /proc, so no procps is needed).
children_of() {
  local stat pid comm state ppid rest
  for stat in /proc/[0-9]*/stat; do
    { read -r pid comm state ppid rest <"$stat"; } 2>/dev/null || continue
    [ "$ppid" = "$1" ] && echo "$pid"
  done
  return 0
}

# Samples the launcher's child processes' VmRSS every $sample s while the launcher runs.
sample_rss() {
  local launcher=$1 csv=$2 t0
  t0=$(date +%s.%N)
  echo "t_s,process,pid,rss_kib" >"$csv"
  while kill -0 "$launcher" 2>/dev/null; do
    local now
    now=$(date +%s.%N)
    for pid in $(children_of "$launcher"); do
      local name rss
      name=$(cat "/proc/$pid/comm" 2>/dev/null || true)
      rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
      [ -n "$name" ] && [ -n "$rss" ] &&
        echo "$(awk -v a="$now" -v b="$t0" 'BEGIN {printf "%.1f", a - b}'),$name,$pid,$rss" >>"$csv"
    done
    sleep "$sample"
  done
}

# One show: runs `generator show` with the given arguments into $out/$name, samples it, and
# stops it with SIGTERM after $2 seconds.
soak_show() {
  local name=$1 secs=$2
  shift 2
  local dir="$out/$name"
  rm -rf "$dir"
  mkdir -p "$dir"
  echo "soak: $name for ${secs} s: generator show $*" >&2
  "$bin/generator" show --json --out "$dir" --no-live "$@" >"$dir/summary.json" 2>"$dir/show.log" &
  local launcher=$!
  sample_rss "$launcher" "$dir/rss.csv" &
  local sampler=$!
  local waited=0
  while [ "$waited" -lt "$secs" ] && kill -0 "$launcher" 2>/dev/null; do
    sleep 1
    waited=$((waited + 1))
  done
  kill -TERM "$launcher" 2>/dev/null || true
  wait "$launcher" || true
  wait "$sampler" || true
  echo "$waited" >"$dir/seconds"
}

soak_show realtime "$seconds" --realtime --transition --episodes 100000 \
  --category airplane,car,chair,table,guitar --drones "$drones" --duration 60
if [ "$lock_seconds" -gt 0 ]; then
  soak_show lockstep "$lock_seconds" --episodes 100000 --category airplane,chair \
    --drones "$lock_drones"
fi

"$py" - "$out" "$sample" "$max_missed" <<'EOF'
import json, os, subprocess, sys

out, sample, max_missed = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
JUDGED_FROM_S = 600
checker = os.path.join("tests", "python", "check_mcap.py")
result, lines, ok = {}, [], True

def slope_bytes_per_s(points):
    """Least-squares slope of (t_s, rss_kib) after the first tenth of the show, in bytes/s."""
    if len(points) < 3:
        return None
    t_end = points[-1][0]
    kept = [p for p in points if p[0] >= 0.1 * t_end] or points
    if len(kept) < 3:
        kept = points
    n = len(kept)
    mt = sum(t for t, _ in kept) / n
    mr = sum(r for _, r in kept) / n
    var = sum((t - mt) ** 2 for t, _ in kept)
    if var == 0:
        return None
    return sum((t - mt) * (r - mr) for t, r in kept) / var * 1024

for show in ("realtime", "lockstep"):
    d = os.path.join(out, show)
    if not os.path.isdir(d):
        continue
    r = {"seconds": int(open(os.path.join(d, "seconds")).read())}
    series = {}
    for row in open(os.path.join(d, "rss.csv")).read().splitlines()[1:]:
        t, name, _pid, rss = row.split(",")
        series.setdefault(name, []).append((float(t), float(rss)))
    r["processes"] = {}
    judged = r["seconds"] >= JUDGED_FROM_S
    r["slope_judged"] = judged
    for name, pts in sorted(series.items()):
        b = slope_bytes_per_s(pts)
        s = None if b is None else b * 3600 / 1e6
        r["processes"][name] = {
            "samples": len(pts),
            "rss_first_mib": round(pts[0][1] / 1024, 1),
            "rss_last_mib": round(pts[-1][1] / 1024, 1),
            "rss_max_mib": round(max(p[1] for p in pts) / 1024, 1),
            "slope_mb_per_h": None if s is None else round(s, 3),
            "slope_bytes_per_s": None if b is None else round(b, 1),
        }
        if judged and s is not None and s >= 1.0:
            ok = False
    def load(f):
        try:
            return json.load(open(os.path.join(d, f)))
        except (OSError, ValueError):
            return {}
    mon, nav = load("monitor.json"), load("navigator.json")
    r["episodes"] = len(mon.get("episodes", []))
    r["dropped_frames"] = mon.get("dropped_frames")
    r["finalised"] = mon.get("finalised")
    rt = nav.get("realtime") or {}
    r["missed_deadlines"] = rt.get("missed_deadlines")
    r["control_ticks"] = rt.get("control_ticks")
    r["refused"] = nav.get("refused", {})
    if r["dropped_frames"] != 0 or r["finalised"] is not True:
        ok = False
    if show == "realtime" and (r["missed_deadlines"] is None or r["missed_deadlines"] > max_missed):
        ok = False
    mcap = os.path.join(d, "show.mcap")
    size = os.path.getsize(mcap) if os.path.exists(mcap) else 0
    r["recording_mb"] = round(size / 1e6, 1)
    r["recording_mb_per_min"] = round(size / 1e6 / max(r["seconds"], 1) * 60, 2)
    check = subprocess.run([sys.executable, checker, mcap], capture_output=True, text=True)
    r["reader_ok"] = check.returncode == 0
    if not r["reader_ok"]:
        ok = False
        r["reader_said"] = (check.stdout + check.stderr)[-2000:]
    result[show] = r
    lines.append(f"## {show}: {r['seconds']} s, {r['episodes']} episodes")
    lines.append("")
    lines.append("| process | samples | RSS first (MiB) | last | max | slope (MB/h) |")
    lines.append("|---|---|---|---|---|---|")
    for name, p in r["processes"].items():
        lines.append(f"| {name} | {p['samples']} | {p['rss_first_mib']} | {p['rss_last_mib']} | "
                     f"{p['rss_max_mib']} | {p['slope_mb_per_h']} |")
    if not judged:
        lines.append("")
        lines.append(f"(slopes not judged: {r['seconds']} s is under {JUDGED_FROM_S} s, mostly warm-up)")
    lines.append("")
    lines.append(f"dropped frames {r['dropped_frames']}, missed deadlines {r['missed_deadlines']} "
                 f"of {r['control_ticks']} ticks, recording {r['recording_mb']} MB "
                 f"({r['recording_mb_per_min']} MB/min), PyPI reader "
                 f"{'OK' if r['reader_ok'] else 'refused it'}, finalised {r['finalised']}")
    lines.append("")

result["ok"] = ok
lines.append(f"**{'all goals met' if ok else 'a goal was missed'}** (slope < 1 MB/h per process, "
             "0 dropped frames, 0 missed deadlines, the recording readable)")
open(os.path.join(out, "soak.md"), "w").write("\n".join(lines) + "\n")
json.dump(result, open(os.path.join(out, "soak.json"), "w"), indent=2)
print("\n".join(lines))
sys.exit(0 if ok else 1)
EOF
