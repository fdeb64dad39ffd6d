#!/usr/bin/env bash
# Regenerates every generated block of docs/results.md, its JSON in docs/results/<block>/ and
# the figures in docs/figures/results/, by running the page's five `generator tables` commands
# through the real pipeline. Run it after the bundled model or the navigator changes.
#
#   bash scripts/regenerate-results.sh                   # ~3 h on 2 cores at paper widths
#   SAMPLES=2 DOC=/tmp/page/results.md bash scripts/regenerate-results.sh   # a one-minute dry run
#
# Settings (environment):
#   SAMPLES=607          samples per method (the paper's 607; a small number for a quick check)
#   JOBS=2               1: one evaluation at a time; 2: two lanes (Table 1 and the radius
#                        ablation; Table 2 and the two other ablations)
#   RUNS=runs/results    where the evaluations write (the recordings: ~5.5 GB per method)
#   DOC=docs/results.md  the document to update (its JSON goes to <DOC without .md>/<block>/)
#   FIGURES=<DOC's folder>/figures/results   where Table 1's figures are copied (the names
#                        already there; none when the folder does not exist)
#   BIN=target/release   where generator, navigator and monitor are (a copy lets you rebuild
#                        while the script runs)
#   KEEP_RECORDINGS=1    keep the MCAP recordings (by default deleted once an evaluation's
#                        report is written; everything the page uses is kept)
#
# Every evaluation resumes at its first unfinished part, so after an interruption run the
# script again. It stops at the first evaluation that fails and says which.
set -euo pipefail
cd "$(dirname "$0")/.."

SAMPLES=${SAMPLES:-607}
JOBS=${JOBS:-2}
RUNS=${RUNS:-runs/results}
DOC=${DOC:-docs/results.md}
FIGURES=${FIGURES:-$(dirname "$DOC")/figures/results}
BIN=${BIN:-target/release}

if [[ ! -x $BIN/generator || ! -x $BIN/navigator || ! -x $BIN/monitor ]]; then
    echo "error: $BIN/{generator,navigator,monitor} missing; run: cargo build --release --bins" >&2
    exit 2
fi
if [[ ! -f $DOC ]]; then
    echo "error: $DOC not found" >&2
    exit 2
fi
if [[ $JOBS != 1 && $JOBS != 2 ]]; then
    echo "error: JOBS must be 1 or 2, not '$JOBS'" >&2
    exit 2
fi
mkdir -p "$RUNS"

# One evaluation: `eval NAME ARGS...` writes $RUNS/NAME/ and logs to $RUNS/NAME.log.
eval_block() {
    local name=$1
    shift
    local out=$RUNS/$name
    echo "[$(date +%T)] $name: started (log: $out.log)"
    if ! "$BIN/generator" eval --samples "$SAMPLES" --out "$out" --doc "$DOC" "$@" >"$out.log" 2>&1; then
        echo "[$(date +%T)] $name: FAILED, see $out.log" >&2
        return 1
    fi
    if [[ -z ${KEEP_RECORDINGS:-} ]]; then
        find "$out" -name '*.mcap' -delete
    fi
    echo "[$(date +%T)] $name: done"
}

table1() {
    eval_block table1
    # The figures the page shows, refreshed from this run by name.
    local fig
    shopt -s nullglob
    for fig in "$FIGURES"/*.png; do
        local name
        name=$(basename "$fig")
        if [[ -f $RUNS/table1/report-table1/$name ]]; then
            cp "$RUNS/table1/report-table1/$name" "$fig"
        elif [[ -f $RUNS/table1/$name ]]; then
            cp "$RUNS/table1/$name" "$fig"
        else
            echo "warning: $name is on the page but not in this run's figures" >&2
        fi
    done
}

# The two lanes hold about the same work: Table 1 (four methods) and the radius ablation in one,
# Table 2 (five step counts) and the two other ablations in the other.
radius() {
    eval_block table1-radius --methods gen-swarms \
        --config docs/results/configs/orca-radius-kappa-half.toml --block table1-radius
}

steps_and_ablations() {
    eval_block table2 --table steps
    eval_block table1-fresh-noise --methods cfm-orca --orca-start fresh-noise --no-figures \
        --block table1-fresh-noise
    eval_block table1-rvo2-search --methods gen-swarms \
        --config docs/results/configs/orca-rvo2-search.toml --block table1-rvo2-search
}

start=$(date +%s)
if [[ $JOBS == 2 ]]; then
    { table1; radius; } &
    lane1=$!
    steps_and_ablations &
    lane2=$!
    status=0
    wait $lane1 || status=1
    wait $lane2 || status=1
    [[ $status == 0 ]] || exit 1
else
    table1
    radius
    steps_and_ablations
fi
echo "all blocks of $DOC regenerated in $(( ($(date +%s) - start) / 60 )) min;" \
    "now update the page's prose to the new numbers (git diff $DOC)"
