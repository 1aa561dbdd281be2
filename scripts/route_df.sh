#!/usr/bin/env bash
# Does the route to the jammed state set d_f? The same packing jammed three ways, d_f of all
# particles and of the non-rattlers over the paper's window 1.5·2π/λ ≤ q ≤ 1:
#   minimize           the minimiser from the dilute file (what `reproduce` jams with);
#   minimize + cages   that state after SWEEPS_CAGES sweeps of `powerjam cages` (the rattlers
#                      uniform over their cages, the backbone frozen);
#   dynamics S + minimize
#                      the paper's damped dynamics (surface masses, which keep the large λ
#                      stable; RATE_MAX caps the compression rate: at λ = 300 the default 10⁻³
#                      crushes small disks even so) for S steps from the dilute file, then the
#                      minimiser.
# If the dynamics moves d_f toward the cage-sampled value, the minimiser's rattler arrangement is
# a route bias and the cage stage should stand for the row; if it stays with the minimiser, not.
# Usage: scripts/route_df.sh   (env: DIM, BETA, LAMBDA, NBIG, SEEDS, STEPS, RATE_MAX,
#   SWEEPS_CAGES, THREADS, POWERJAM_BIN). Defaults: the 2d question of docs/REPRODUCTION.md,
#   β = 2.1, λ = 300, one large disk, seeds 1 2, dynamics of 450000 and 1450000 steps
#   (docs/REPRODUCTION.md ran SEEDS="1 2 3 4", and DIM=2 BETA=2.3 LAMBDA=200 NBIG=1).
# Appends to docs/results/route_df_${DIM}d_beta${BETA}_lambda${LAMBDA}.csv; a row already there is
# skipped, and the dynamics of the longer run resumes from the shorter one's checkpoint, so a
# killed run restarts where it stopped.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
DIM=${DIM:-2}
BETA=${BETA:-2.1}
LAMBDA=${LAMBDA:-300}
NBIG=${NBIG:-1}
SEEDS=${SEEDS:-"1 2"}
STEPS=${STEPS:-"450000 1450000"}
SWEEPS_CAGES=${SWEEPS_CAGES:-2000}
THREADS=${THREADS:-1}
RATE_MAX=${RATE_MAX:-3e-4}
CSV=docs/results/route_df_${DIM}d_beta${BETA}_lambda${LAMBDA}.csv
W=target/route_df/${DIM}d-b${BETA}-l${LAMBDA}-nbig${NBIG}
mkdir -p docs/results "$W"
[ -f "$CSV" ] || echo "seed,n,route,dynamics_steps,evaluations,rho,rho_nr,phi_r,d_f,d_f_err,d_f_nr,d_f_nr_err,rms_displacement" > "$CSV"
export POWERJAM_NO_PROGRESS=1

json() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))$2)" "$1"; }

# One CSV row for the state FILE: rattlers, S(q) of all particles and of the non-rattlers, the
# fits over the paper's window.
row() {
  local seed=$1 route=$2 steps=$3 evals=$4 file=$5 rms=$6 tag=$7
  "$P" rattlers "$file" --json > "$W/$tag.rattlers.json"
  "$P" sq "$file" --bins-per-decade 20 -o "$W/$tag.sq.csv" > /dev/null
  "$P" fit "$W/$tag.sq.csv" --lambda "$LAMBDA" --json > "$W/$tag.fit.json"
  "$P" sq "$file" --exclude-rattlers --bins-per-decade 20 -o "$W/$tag.sq_nr.csv" > /dev/null
  "$P" fit "$W/$tag.sq_nr.csv" --lambda "$LAMBDA" --json > "$W/$tag.fit_nr.json"
  local n
  n=$(json "$W/$tag.rattlers.json" "['n']")
  echo "$seed,$n,$route,$steps,$evals,$(json "$W/$tag.rattlers.json" "['rho']"),$(json "$W/$tag.rattlers.json" "['rho_nr']"),$(json "$W/$tag.rattlers.json" "['phi_r']"),$(json "$W/$tag.fit.json" "['d_f']"),$(json "$W/$tag.fit.json" "['uncertainty']"),$(json "$W/$tag.fit_nr.json" "['d_f']"),$(json "$W/$tag.fit_nr.json" "['uncertainty']"),$rms" >> "$CSV"
  echo "seed $seed $route: d_f $(json "$W/$tag.fit.json" "['d_f']")" >&2
}
have() { grep -q "^$1,[^,]*,$2,$3," "$CSV"; }

for seed in $SEEDS; do
  s=$W/seed$seed
  mkdir -p "$s"
  [ -f "$s/initial.data" ] || "$P" generate --dim "$DIM" --beta "$BETA" --lambda "$LAMBDA" \
      --n-big "$NBIG" --phi0 0.3 --seed "$seed" -o "$s/initial.data" > /dev/null
  if ! have "$seed" minimize 0; then
    [ -f "$s/min/final.data" ] || "$P" jam "$s/initial.data" --protocol minimize --threads "$THREADS" -o "$s/min" > /dev/null
    row "$seed" minimize 0 "$(json "$s/min/summary.json" "['evaluations']")" "$s/min/final.data" 0 "s$seed-min"
  fi
  if ! have "$seed" "minimize + cages" 0; then
    [ -f "$s/cages.data" ] || "$P" cages "$s/min/final.data" --sweeps "$SWEEPS_CAGES" -o "$s/cages.data" --report "$s/cages.json" > /dev/null
    row "$seed" "minimize + cages" 0 "$(json "$s/min/summary.json" "['evaluations']")" "$s/cages.data" \
        "$(json "$s/cages.json" "['rms_displacement']")" "s$seed-cages"
  fi
  for steps in $STEPS; do
    have "$seed" "dynamics + minimize" "$steps" && continue
    if [ ! -f "$s/dyn-$steps.data" ]; then
      if [ -f "$s/dyn/checkpoint.bin" ]; then
        "$P" jam "$s/initial.data" --resume --max-steps "$steps" --threads "$THREADS" -o "$s/dyn" > /dev/null
      else
        "$P" jam "$s/initial.data" --masses surface --rate-max "$RATE_MAX" --max-steps "$steps" --threads "$THREADS" -o "$s/dyn" > /dev/null
      fi
      cp "$s/dyn/final.data" "$s/dyn-$steps.data"
    fi
    [ -f "$s/dynmin-$steps/final.data" ] || "$P" jam "$s/dyn-$steps.data" --protocol minimize --threads "$THREADS" -o "$s/dynmin-$steps" > /dev/null
    row "$seed" "dynamics + minimize" "$steps" "$(json "$s/dynmin-$steps/summary.json" "['evaluations']")" \
        "$s/dynmin-$steps/final.data" 0 "s$seed-dyn$steps"
  done
done
