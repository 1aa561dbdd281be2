#!/usr/bin/env bash
# The minimiser's adaptive Verlet skin against a fixed one: each system is jammed to the halt
# with `jam --protocol minimize --threads 1`, once with the skin held at --skin (--skin-max 0.3)
# and once with the default ceiling, the two alternating, ROUNDS times. Per run it prints the
# force evaluations, list builds, the minimiser's time split and the wall per evaluation (the
# evaluation counts of two runs differ as their paths do, so the cost per evaluation is the
# figure to compare). Systems: the reproduction's 3d β = 2.5 λ = 200 (N = 35,353, 99.6 %
# rattlers), 3d β = 2.75 λ = 100 (N = 33,661), and seeds 1-3 of 3d β = 3.3 λ = 10 (N = 1,586)
# and 2d β = 2.5 λ = 32 (N = 2,251), whose backbones hold most particles.
# Usage: scripts/bench_skin.sh [WORKDIR]   (env: ROUNDS, SYSTEMS, POWERJAM_BIN)
# Writes WORKDIR/bench_skin.csv and copies it to docs/results/. Resumable: a run whose summary.json exists is not repeated.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
W=${1:-target/bench_skin}
ROUNDS=${ROUNDS:-1}
SYSTEMS=${SYSTEMS:-"b25l200 b275l100 b33l10-1 b33l10-2 b33l10-3 2d-1 2d-2 2d-3"}
mkdir -p "$W"
export POWERJAM_NO_PROGRESS=1
gen() {
  case $1 in
    b25l200) echo "--dim 3 --beta 2.5 --lambda 200 --n-big 1 --seed 1" ;;
    b275l100) echo "--dim 3 --beta 2.75 --lambda 100 --n-big 1 --seed 1" ;;
    b33l10-*) echo "--dim 3 --beta 3.3 --lambda 10 --n-big 1 --seed ${1#b33l10-}" ;;
    2d-*) echo "--dim 2 --beta 2.5 --lambda 32 --n-big 1 --seed ${1#2d-}" ;;
    *) echo "unknown system $1" >&2; exit 2 ;;
  esac
}
for s in $SYSTEMS; do
  # shellcheck disable=SC2046
  [ -f "$W/$s.data" ] || "$P" generate $(gen "$s") --phi0 0.3 -o "$W/$s.data" > /dev/null
  for r in $(seq 1 "$ROUNDS"); do
    for mode in fixed adaptive; do
      out=$W/$s-$mode-$r
      [ -f "$out/summary.json" ] && continue
      if [ "$mode" = fixed ]; then cap=0.3; else cap=3; fi
      rm -rf "$out.part"
      "$P" jam "$W/$s.data" --protocol minimize --threads 1 --skin-max "$cap" -o "$out.part" \
        > "$out.log" 2>&1
      mv "$out.part" "$out"
    done
  done
done
python3 - "$W" "$SYSTEMS" "$ROUNDS" <<'PY'
import csv, json, os, sys
w, systems, rounds = sys.argv[1], sys.argv[2].split(), int(sys.argv[3])
rows = []
for s in systems:
    for r in range(1, rounds + 1):
        for mode in ('fixed', 'adaptive'):
            p = os.path.join(w, f'{s}-{mode}-{r}', 'summary.json')
            if not os.path.isfile(p):
                continue
            d = json.load(open(p))
            t = d['minimize_timing']
            e = d['evaluations']
            rows.append(dict(system=s, round=r, skin=mode, n=d['particles'], evaluations=e,
                             builds=d['neighbor_builds'], rho=round(d['rho'], 5),
                             force_s=round(t['force'], 2), neighbor_s=round(t['neighbor'], 2),
                             lbfgs_s=round(t['lbfgs'], 2), other_s=round(t['other'], 2),
                             wall_s=round(d['wall_seconds'], 2),
                             ms_per_evaluation=round(1e3 * d['wall_seconds'] / e, 3)))
out = os.path.join(w, 'bench_skin.csv')
with open(out, 'w', newline='') as f:
    wr = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
    wr.writeheader()
    wr.writerows(rows)
for x in rows:
    print(' '.join(f'{k}={v}' for k, v in x.items()))
print(f'wrote {out}')
PY
mkdir -p docs/results && cp "$W/bench_skin.csv" docs/results/bench_skin.csv
