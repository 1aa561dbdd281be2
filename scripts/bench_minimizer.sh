#!/usr/bin/env bash
# Two settings of the minimiser side by side: each system is jammed to the halt with
# `jam --protocol minimize --threads 1` once per setting, the two alternating, ROUNDS times. Per
# run it prints the force evaluations, list builds, ρ, the minimiser's time split and the wall
# per evaluation. COMPARE picks the pair:
#   skin  the adaptive Verlet skin against a fixed one (--skin-max 0.3 | 3): the evaluation
#         counts differ as the paths do, so the cost per evaluation is the figure to compare;
#   free  what the L-BFGS direction does with particles without contacts
#         (--free-particles move | hold | release): the evaluations to the halt are the figure.
# Systems (SYSTEMS): the reproduction's 3d β = 2.5 λ = 200 (N = 35,353, 99.6 % rattlers),
# 3d β = 2.75 λ = 100 (N = 33,661), 3d β = 3.3 λ = 32 (N = 23,123, 87 % rattlers), and seeds 1-3
# of 3d β = 3.3 λ = 10 (N = 1,586) and 2d β = 2.5 λ = 32 (N = 2,251), whose backbones hold most
# particles.
# Usage: scripts/bench_minimizer.sh [WORKDIR]   (env: COMPARE, ROUNDS, SYSTEMS, ONLY_MODES, TABLE_ONLY, POWERJAM_BIN)
# Writes WORKDIR/bench_$COMPARE.csv and copies it to docs/results/. Resumable: a run whose
# summary.json exists is not repeated. ONLY_MODES narrows the settings run (e.g. ONLY_MODES="move hold"); TABLE_ONLY=1 runs nothing
# and tabulates the runs there are.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
COMPARE=${COMPARE:-skin}
W=${1:-target/bench_$COMPARE}
ROUNDS=${ROUNDS:-1}
case $COMPARE in
  skin) MODES="fixed adaptive"; DEFAULT_SYSTEMS="b25l200 b275l100 b33l10-1 b33l10-2 b33l10-3 2d-1 2d-2 2d-3" ;;
  free) MODES="move hold release"; DEFAULT_SYSTEMS="b33l10-1 b33l10-2 b33l10-3 2d-1 2d-2 2d-3 b25l200 b33l32" ;;
  *) echo "COMPARE=$COMPARE: expected skin or free" >&2; exit 2 ;;
esac
SYSTEMS=${SYSTEMS:-$DEFAULT_SYSTEMS}
MODES=${ONLY_MODES:-$MODES}
mkdir -p "$W"
export POWERJAM_NO_PROGRESS=1
gen() {
  case $1 in
    b25l200) echo "--dim 3 --beta 2.5 --lambda 200 --n-big 1 --seed 1" ;;
    b275l100) echo "--dim 3 --beta 2.75 --lambda 100 --n-big 1 --seed 1" ;;
    b33l32) echo "--dim 3 --beta 3.3 --lambda 32 --n-big 1 --seed 1" ;;
    b33l10-*) echo "--dim 3 --beta 3.3 --lambda 10 --n-big 1 --seed ${1#b33l10-}" ;;
    2d-*) echo "--dim 2 --beta 2.5 --lambda 32 --n-big 1 --seed ${1#2d-}" ;;
    *) echo "unknown system $1" >&2; exit 2 ;;
  esac
}
option() {
  case $1 in
    fixed) echo "--skin-max 0.3" ;;
    adaptive) echo "--skin-max 3" ;;
    move|hold|release) echo "--free-particles $1" ;;
  esac
}
for s in $SYSTEMS; do
  [ -n "${TABLE_ONLY:-}" ] && break
  # shellcheck disable=SC2046
  [ -f "$W/$s.data" ] || "$P" generate $(gen "$s") --phi0 0.3 -o "$W/$s.data" > /dev/null
  for r in $(seq 1 "$ROUNDS"); do
    for mode in $MODES; do
      out=$W/$s-$mode-$r
      [ -f "$out/summary.json" ] && continue
      rm -rf "$out.part"
      # shellcheck disable=SC2046
      "$P" jam "$W/$s.data" --protocol minimize --threads 1 $(option "$mode") -o "$out.part" \
        > "$out.log" 2>&1
      mv "$out.part" "$out"
    done
  done
done
python3 - "$W" "$SYSTEMS" "$ROUNDS" "$COMPARE" "$MODES" <<'PY'
import csv, json, os, sys
w, systems, rounds, compare, modes = sys.argv[1], sys.argv[2].split(), int(sys.argv[3]), sys.argv[4], sys.argv[5].split()
rows = []
for s in systems:
    for r in range(1, rounds + 1):
        for mode in modes:
            p = os.path.join(w, f'{s}-{mode}-{r}', 'summary.json')
            if not os.path.isfile(p):
                continue
            d = json.load(open(p))
            t = d['minimize_timing']
            e = d['evaluations']
            rows.append({'system': s, 'round': r, compare: mode, 'n': d['particles'],
                         'halted': d['halted'], 'evaluations': e,
                         'builds': d['neighbor_builds'], 'rho': round(d['rho'], 5),
                         'force_s': round(t['force'], 2), 'neighbor_s': round(t['neighbor'], 2),
                         'lbfgs_s': round(t['lbfgs'], 2), 'other_s': round(t['other'], 2),
                         'wall_s': round(d['wall_seconds'], 2),
                         'ms_per_evaluation': round(1e3 * d['wall_seconds'] / e, 3)})
out = os.path.join(w, f'bench_{compare}.csv')
with open(out, 'w', newline='') as f:
    wr = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
    wr.writeheader()
    wr.writerows(rows)
for x in rows:
    print(' '.join(f'{k}={v}' for k, v in x.items()))
print(f'wrote {out}')
PY
mkdir -p docs/results && cp "$W/bench_$COMPARE.csv" "docs/results/bench_$COMPARE.csv"
