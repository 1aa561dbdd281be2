#!/usr/bin/env bash
# Cage sampling against its cost: d_f of all particles after K sweeps of `powerjam cages` (the
# rattlers sampled over their cages, the backbone frozen), each K from the same jammed state, with
# the wall time of the sampling. K = 0 is the jammed state as the minimiser left it.
# Usage: scripts/cage_sampling.sh [STATE...]   each STATE is NAME:FILE:LAMBDA
#   (env: SWEEPS, SKIN (default: the command's, 4 σ or what the cell holds), SEED,
#   POWERJAM_BIN). Without STATE: the 3d β = 2.75, λ = 100 packing of
#   scripts/cell_size_df.sh (one large sphere, seed 1; that script makes it when it is missing).
# Appends to docs/results/cage_sampling.csv (resumable: a NAME,K row already there is skipped) and
# draws docs/results/cage_sampling.png (d_f against K, one line per state).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
SWEEPS=${SWEEPS:-"0 100 300 1000 3000"}
SKIN=${SKIN:-}
SEED=${SEED:-1}
if [ $# -eq 0 ]; then
  f=target/cell_size_df/b2.75-l100/nbig1/jam/final.data
  [ -f "$f" ] || NBIG=1 scripts/cell_size_df.sh
  set -- "b2.75-l100-seed1-minimize:$f:100"
fi
CSV=docs/results/cage_sampling.csv
mkdir -p docs/results target/cage_sampling
[ -f "$CSV" ] || echo "state,lambda,n,rattlers,sweeps,skin,wall_s,rms_displacement,acceptance,d_f,d_f_err,q_min,q_max" > "$CSV"
export POWERJAM_NO_PROGRESS=1
for spec in "$@"; do
  IFS=: read -r name file lambda <<< "$spec"
  w=target/cage_sampling/$name
  mkdir -p "$w"
  for k in $SWEEPS; do
    grep -q "^$name,[^,]*,[^,]*,[^,]*,$k," "$CSV" && continue
    if [ "$k" = 0 ]; then
      state=$file; wall=0; rms=0; acc=; skin=
    else
      state=$w/cages-$k.data
      t0=$(date +%s.%N)
      "$P" cages "$file" --sweeps "$k" ${SKIN:+--skin "$SKIN"} --seed "$SEED" -o "$state" --report "$w/cages-$k.json" > /dev/null
      wall=$(echo "$(date +%s.%N) - $t0" | bc)
      rms=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['rms_displacement'])" "$w/cages-$k.json")
      acc=$(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['accepted']/max(r['trials'],1))" "$w/cages-$k.json")
      skin=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['skin'])" "$w/cages-$k.json")
    fi
    "$P" sq "$state" --bins-per-decade 20 -o "$w/sq-$k.csv" > /dev/null
    "$P" fit "$w/sq-$k.csv" --lambda "$lambda" --json > "$w/fit-$k.json"
    n=$(sed -n 's/^\([0-9]*\) atoms$/\1/p' "$state" | head -1)
    ratt=$("$P" rattlers "$file" --json | python3 -c "import json,sys; r=json.load(sys.stdin); print(r['rattlers'])")
    python3 - "$w/fit-$k.json" "$name" "$lambda" "$n" "$ratt" "$k" "$skin" "$wall" "$rms" "$acc" >> "$CSV" <<'PY'
import json, sys
f = json.load(open(sys.argv[1]))
print(",".join(sys.argv[2:11] + [str(f[k]) for k in ("d_f", "uncertainty", "q_min", "q_max")]))
PY
    echo "$name K=$k: d_f $(grep -o '"d_f": [0-9.-]*' "$w/fit-$k.json") (${wall}s)" >&2
  done
done
# one column of d_f per state against the sweep count, for the chart
python3 - "$CSV" target/cage_sampling/wide.csv <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
states = sorted({r["state"] for r in rows})
ks = sorted({int(r["sweeps"]) for r in rows})
with open(sys.argv[2], "w", newline="") as fh:
    w = csv.writer(fh)
    w.writerow(["sweeps"] + [f"d_f {s}" for s in states])
    for k in ks:
        line = [k]
        for s in states:
            v = [r["d_f"] for r in rows if r["state"] == s and int(r["sweeps"]) == k]
            line.append(v[-1] if v else "")
        w.writerow(line)
PY
"$P" plot series target/cage_sampling/wide.csv --x sweeps --together --y-label d_f \
    --title "d_f after K sweeps of cage sampling" -o docs/results/cage_sampling.png
