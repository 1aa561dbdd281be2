#!/usr/bin/env bash
# Are the fast routes' jammed states the paper's? Jams K generated realisations (seeds 1..K) of
# one system with each route, then compares every fast route with the paper's protocol through
# `powerjam validate --compare` (ρ, ρ_NR, φ_R, Z_NR, residual; 2d: S(q) and d_f), whose report
# gives means, standard errors and a verdict per quantity.
#   routes: paper    — the paper's protocol (damped dynamics under the barostat, its masses)
#           masses   — the same dynamics with surface masses (generate --masses surface)
#           minimize — enthalpy minimisation (jam --protocol minimize)
#           hybrid   — the paper's dynamics to KE/N < 1e-8, then the minimiser (--protocol hybrid)
#           lammps   — the paper's protocol in Debian LAMMPS, on the first LAMMPS_SEEDS seeds
# Usage: scripts/fast_jam_proof.sh DIM [K] [WORKDIR]    (env: ROUTES, DT, POWERJAM_BIN)
#   DIM 3: β = 3.3, λ = 10, one particle above 0.95λ (N ≈ 1,600), Δt = 0.02 (the paper's);
#   DIM 2: β = 2.5, λ = 32, one particle above 0.95λ (N ≈ 2,300), Δt = 0.2 (ten times the
#          paper's, as the demo); DT=0.02 runs the paper's own step (about 3.7·10⁶ steps,
#          4 minutes a seed) into folders of its own (…/2-dt0.02);
#   DIM 3-beta2.5: β = 2.5, λ = 12, three particles above 0.95λ (N ≈ 1,500; one leaves the cell
#          too small for its largest particle), nearly all rattlers.
# Resumable: a run whose summary.json exists is skipped, so the script can be stopped and
# started again (also on another machine, with WORKDIR copied). Each run's summary is copied to
# docs/results/fast_jam/DIM/ so that finished runs can be committed as they land.
set -euo pipefail
cd "$(dirname "$0")/.."
# POWERJAM_BIN: a copy of the binary, so that a rebuild during a long series changes nothing
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
DIM=${1:?usage: scripts/fast_jam_proof.sh DIM [K] [WORKDIR]}
K=${2:-8}
case $DIM in
  3) GEN="--dim 3 --beta 3.3 --lambda 10 --n-big 1 --phi0 0.3"; DT=${DT:-0.02} ;;
  2) GEN="--dim 2 --beta 2.5 --lambda 32 --n-big 1 --phi0 0.3"; DT=${DT:-0.2} ;;
  # nearly all rattlers (φ_R ≈ 0.99 in Table 1): where the S(q) of all particles is the
  # arrangement of particles that carry no force
  3-beta2.5) GEN="--dim 3 --beta 2.5 --lambda 12 --n-big 3 --phi0 0.3"; DT=${DT:-0.02} ;;
  *) echo "DIM must be 2, 3 or 3-beta2.5" >&2; exit 2 ;;
esac
# the routes to run (default all); e.g. ROUTES="paper minimize"
ROUTES=" ${ROUTES:-minimize hybrid masses paper lammps} "
want() { [[ $ROUTES == *" $1 "* ]]; }
# a time step other than the default gets folders of its own
TAG=$DIM; [ "$DT" = "$( [ "$DIM" = 2 ] && echo 0.2 || echo 0.02 )" ] || TAG=$DIM-dt$DT
W=${3:-target/fast_jam_proof/$TAG}
R=docs/results/fast_jam/$TAG
mkdir -p "$W" "$R"
export POWERJAM_NO_PROGRESS=1
run() { # route seed args...
  local route=$1 seed=$2; shift 2
  local out=$W/$route-$seed
  if [ -f "$out/summary.json" ]; then return; fi
  local t0=$SECONDS
  local part=$W/part-$route-$seed
  "$P" jam "$@" -o "$part" --threads 1 > "$W/$route-$seed.log" 2>&1 || true
  if [ -f "$part/summary.json" ]; then
    rm -rf "$out"; mv "$part" "$out"
    cp "$out/summary.json" "$R/$route-$seed.json"
    echo "$route seed $seed: $((SECONDS - t0)) s" >&2
  else
    echo "$route seed $seed failed: see $W/$route-$seed.log" >&2
  fi
}
for seed in $(seq 1 "$K"); do
  for m in paper surface; do
    [ -f "$W/gen-$m-$seed.data" ] || "$P" generate $GEN --seed "$seed" --masses $m -o "$W/gen-$m-$seed.data" > /dev/null
  done
  want minimize && run minimize "$seed" "$W/gen-paper-$seed.data" --protocol minimize
  want hybrid && run hybrid "$seed" "$W/gen-paper-$seed.data" --protocol hybrid --dt $DT \
    --max-steps 20000000
  want masses && run masses "$seed" "$W/gen-surface-$seed.data" --dt $DT --max-steps 20000000
  want paper && run paper "$seed" "$W/gen-paper-$seed.data" --dt $DT --max-steps 20000000
  # the paper's protocol in Debian LAMMPS on the first LAMMPS_SEEDS seeds (default 3)
  if want lammps && [ "$seed" -le "${LAMMPS_SEEDS:-3}" ]; then
    run lammps "$seed" "$W/gen-paper-$seed.data" --engine lammps-2021 --dt $DT --max-steps 20000000
  fi
done
for route in masses minimize hybrid lammps; do
  if compgen -G "$W/paper-*/final.data" > /dev/null && compgen -G "$W/$route-*/final.data" > /dev/null; then
    "$P" validate --compare "$W/paper-*/final.data" "$W/$route-*/final.data" \
      -o "$W/compare-$route" --json > "$R/compare-$route.json" || true
    cp "$W/compare-$route/index.md" "$R/compare-$route.md" 2>/dev/null || true
  fi
done
