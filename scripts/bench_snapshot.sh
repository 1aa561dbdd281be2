#!/usr/bin/env bash
# `powerjam plot snapshot` on a million jammed disks: wall time and peak memory of the whole
# command (reading, contacts and rattlers, rasterising or writing SVG, PNG encoding), for PNG,
# PNG with the contact network, PNG without rattlers (no contacts needed) and SVG; `powerjam info`
# on the same file is the cost of reading it alone. The peer, in the same run: matplotlib
# drawing the same disks to scale (EllipseCollection, log-D viridis) into a PNG of the same width
# (scripts/snapshot_peer.py; PEER_PY names a Python with matplotlib, default .venv/bin/python;
# skipped with a note when it has none).
#
# The packing: the demo's 2d scene (β = 2.5, λ = 32, 6,753 disks, jammed by the native engine
# with the demo's own commands; cached in $WORK), replicated REPS × REPS by
# `powerjam bench contacts run --replicate` (a periodic replica of a jammed cell is jammed:
# same contacts, same forces) — 972,432 disks for REPS = 12.
#
# Usage: scripts/bench_snapshot.sh   (WORK=target/bench-snapshot, REPS=12, WIDTH=2000,
#        PEER_PY=.venv/bin/python)
# Output: $WORK/summary.txt (the table recorded in docs/BENCHMARKS.md) and the pictures.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${WORK:-$ROOT/target/bench-snapshot}
REPS=${REPS:-12}
WIDTH=${WIDTH:-2000}
mkdir -p "$WORK"

cargo build --release --quiet
PJ=$ROOT/target/release/powerjam
export POWERJAM_NO_PROGRESS=1

# 1. the jammed 2d cell (cached): the demo's generate and jam commands
if [ ! -f "$WORK/jam/final.data" ]; then
    echo "jamming the demo's 2d scene (6,753 disks); a few minutes" >&2
    "$PJ" generate --dim 2 --beta 2.5 --lambda 32 --n-big 3 --phi0 0.45 --seed 3 \
        -o "$WORK/initial.data" > /dev/null
    "$PJ" jam "$WORK/initial.data" --dt 0.2 --pressure 1e-4 --tol-p 1e-2 --halt-ke backbone \
        --tol-ke 1e-9 --max-steps 600000 --skin 1 --thermo-every 3000 --threads 2 \
        -o "$WORK/jam" > /dev/null
fi

# 2. replicated to about a million disks
BIG=$WORK/big.data
if [ ! -f "$BIG" ]; then
    "$PJ" bench contacts run "$WORK/jam/final.data" --replicate "$REPS" --repeat 1 \
        --write-replicated "$BIG" > /dev/null
fi

# 3. the timings: one run each (the figures vary by a few per cent between runs)
run() {
    local label=$1
    shift
    /usr/bin/time -f "%e %M" -o "$WORK/time.txt" "$PJ" "$@" > "$WORK/out.txt" 2> "$WORK/err.txt" || {
        cat "$WORK/err.txt" >&2
        exit 1
    }
    read -r wall kb < "$WORK/time.txt"
    printf '%-34s %8.2f s %8.0f MB   %s\n' "$label" "$wall" "$((kb / 1024))" \
        "$(grep -h 'snapshot:' "$WORK/err.txt" | sed 's/^snapshot: //' | tr '\n' ' ')" \
        | tee -a "$WORK/summary.txt"
}
: > "$WORK/summary.txt"
"$PJ" info "$BIG" --json > "$WORK/info.json"
N=$(grep -m1 '"atoms"' "$WORK/info.json" | tr -dc '0-9')
{
    echo "plot snapshot, $N disks (demo 2d scene × $REPS²), --width $WIDTH, $(nproc) cores"
    echo "command                             wall       peak RSS  phases"
} | tee -a "$WORK/summary.txt"
run "info (reading only)" info "$BIG"
run "png, rattlers computed" plot snapshot "$BIG" --width "$WIDTH" -o "$WORK/big.png"
run "png, --no-rattlers" plot snapshot "$BIG" --width "$WIDTH" --no-rattlers -o "$WORK/big_plain.png"
run "png, --contacts" plot snapshot "$BIG" --width "$WIDTH" --contacts -o "$WORK/big_contacts.png"
run "svg, rattlers computed" plot snapshot "$BIG" --width "$WIDTH" -o "$WORK/big.svg"
PEER_PY=${PEER_PY:-$ROOT/.venv/bin/python}
if "$PEER_PY" -c "import matplotlib" 2> /dev/null; then
    /usr/bin/time -f "%e %M" -o "$WORK/time.txt" "$PEER_PY" scripts/snapshot_peer.py "$BIG" \
        "$WORK/peer_matplotlib.png" "$WIDTH" > "$WORK/peer.txt"
    read -r wall kb < "$WORK/time.txt"
    printf '%-34s %8.2f s %8.0f MB   %s\n' "peer: matplotlib, no rattlers" "$wall" \
        "$((kb / 1024))" "$(cat "$WORK/peer.txt")" | tee -a "$WORK/summary.txt"
else
    echo "peer skipped: $PEER_PY cannot import matplotlib (set PEER_PY)" | tee -a "$WORK/summary.txt"
fi
ls -l "$WORK"/big*.png "$WORK"/big.svg | awk '{ printf "%s %.1f MB\n", $NF, $5 / 1048576 }' \
    | tee -a "$WORK/summary.txt"
