#!/usr/bin/env bash
# The minimiser's force tolerance traded against its cost: jams K generated realisations (seeds
# 1..K) of one system with `jam --protocol minimize --tol-f T` for each T of TOLS, and charts the
# force evaluations to the halt and how far ρ, ρ_NR, φ_R and Z_NR stand from the tightest
# tolerance's state of the same seed (paired differences: one seed follows one path until the
# looser halt, so the difference is what the last stretch of the minimisation still changes).
# Usage: scripts/halt_tolerance.sh DIM [K] [WORKDIR]     (env: TOLS, POWERJAM_BIN)
#   DIM 3: β = 3.3, λ = 10, one particle above 0.95λ (N ≈ 1,600), as scripts/fast_jam_proof.sh
#   DIM 2: β = 2.5, λ = 32, one particle above 0.95λ (N ≈ 2,300)
# Writes docs/results/halt_tolerance_DIM.csv (one row per run), docs/results/
# halt_tolerance_DIM_summary.csv (means and standard errors per tolerance) and the charts
# docs/figures/halt_tolerance_DIM_{cost,error}.png. Resumable: a run whose summary.json exists
# is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
DIM=${1:?usage: scripts/halt_tolerance.sh DIM [K] [WORKDIR]}
K=${2:-6}
case $DIM in
  3) GEN="--dim 3 --beta 3.3 --lambda 10 --n-big 1 --phi0 0.3" ;;
  2) GEN="--dim 2 --beta 2.5 --lambda 32 --n-big 1 --phi0 0.3" ;;
  *) echo "DIM must be 2 or 3" >&2; exit 2 ;;
esac
# loosest first; the last is the reference
TOLS=${TOLS:-"1 0.1 0.01 0.001 0.0001"}
W=${3:-target/halt_tolerance/$DIM}
mkdir -p "$W" docs/results docs/figures
export POWERJAM_NO_PROGRESS=1
for seed in $(seq 1 "$K"); do
  [ -f "$W/gen-$seed.data" ] || "$P" generate $GEN --seed "$seed" -o "$W/gen-$seed.data" > /dev/null
  for t in $TOLS; do
    out=$W/tol$t-$seed
    if [ ! -f "$out/summary.json" ]; then
      part=$W/part-tol$t-$seed
      rm -rf "$part"
      if "$P" jam "$W/gen-$seed.data" --protocol minimize --tol-f "$t" --threads 1 -o "$part" \
          > "$W/tol$t-$seed.log" 2>&1; then
        rm -rf "$out"; mv "$part" "$out"
        echo "tol-f $t seed $seed: $(grep -o '"evaluations": [0-9]*' "$out/summary.json")" >&2
      else
        echo "tol-f $t seed $seed failed: see $W/tol$t-$seed.log" >&2
        continue
      fi
    fi
    [ -f "$out/rattlers.json" ] || "$P" rattlers "$out/final.data" --json > "$out/rattlers.json"
  done
done
python3 - "$W" "$DIM" "$TOLS" <<'PY'
import csv, json, math, os, sys
w, dim, tols = sys.argv[1], sys.argv[2], sys.argv[3].split()
ref = tols[-1]
runs = {}
for t in tols:
    for name in os.listdir(w):
        if not name.startswith(f'tol{t}-') or not os.path.isdir(os.path.join(w, name)):
            continue
        seed = int(name.rsplit('-', 1)[1])
        d = os.path.join(w, name)
        try:
            s = json.load(open(os.path.join(d, 'summary.json')))
            r = json.load(open(os.path.join(d, 'rattlers.json')))
        except (OSError, ValueError):
            continue
        runs[(t, seed)] = dict(tol_f=float(t), seed=seed, halted=s['halted'],
                               evaluations=s['evaluations'], wall_s=s['wall_seconds'],
                               residual=s['residual'], rho=r['rho'], rho_nr=r['rho_nr'],
                               phi_r=r['phi_r'], z_nr=r['z_nr'])
keys = ['rho', 'rho_nr', 'phi_r', 'z_nr']
with open(f'docs/results/halt_tolerance_{dim}.csv', 'w', newline='') as f:
    c = csv.DictWriter(f, fieldnames=['tol_f', 'seed', 'halted', 'evaluations', 'wall_s',
                                      'residual'] + keys)
    c.writeheader()
    for k in sorted(runs, key=lambda k: (-float(k[0]), k[1])):
        c.writerow(runs[k])
def mean_se(v):
    m = sum(v) / len(v)
    se = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1) / len(v)) if len(v) > 1 else float('nan')
    return m, se
rows = []
for t in tols:
    seeds = sorted(s for (u, s) in runs if u == t and (ref, s) in runs)
    if not seeds:
        continue
    row = {'tol_f': float(t), 'seeds': len(seeds)}
    row['evaluations'], row['evaluations_se'] = mean_se([runs[(t, s)]['evaluations'] for s in seeds])
    row['wall_s'], _ = mean_se([runs[(t, s)]['wall_s'] for s in seeds])
    for k in keys:
        row[k], row[k + '_se'] = mean_se([runs[(t, s)][k] for s in seeds])
        d = [abs(runs[(t, s)][k] - runs[(ref, s)][k]) for s in seeds]
        row['abs_d_' + k], _ = mean_se(d)
    rows.append(row)
fields = ['tol_f', 'seeds', 'evaluations', 'evaluations_se', 'wall_s'] + \
    [x for k in keys for x in (k, k + '_se')] + ['abs_d_' + k for k in keys]
with open(f'docs/results/halt_tolerance_{dim}_summary.csv', 'w', newline='') as f:
    c = csv.DictWriter(f, fieldnames=fields)
    c.writeheader(); c.writerows(rows)
# the charts' tables: cost against tolerance; paired distance from the reference (the reference
# itself is left out: its distance is zero)
with open(os.path.join(w, 'cost.csv'), 'w', newline='') as f:
    c = csv.writer(f); c.writerow(['tol_f', 'evaluations'])
    for r in rows: c.writerow([r['tol_f'], r['evaluations']])
with open(os.path.join(w, 'error.csv'), 'w', newline='') as f:
    c = csv.writer(f); c.writerow(['tol_f'] + [f'|Δ{k}|' for k in ['ρ', 'ρ_NR', 'φ_R', 'Z_NR']])
    for r in rows:
        if r['tol_f'] != float(ref):
            c.writerow([r['tol_f']] + [max(r['abs_d_' + k], 1e-12) for k in keys])
PY
name=$( [ "$DIM" = 2 ] && echo "2d, β = 2.5, λ = 32" || echo "3d, β = 3.3, λ = 10" )
"$P" plot series "$W/cost.csv" --x tol_f --log-x --log-y --title "minimize: cost of the force tolerance ($name)" \
  --y-label "force evaluations to the halt (mean over seeds)" -o docs/figures/halt_tolerance_${DIM}_cost.png
"$P" plot series "$W/error.csv" --x tol_f --log-x --log-y --together \
  --title "minimize: distance from the tightest tolerance's state ($name)" \
  --y-label "mean |paired difference|" -o docs/figures/halt_tolerance_${DIM}_error.png
