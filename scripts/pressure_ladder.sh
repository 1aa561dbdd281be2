#!/usr/bin/env bash
# Jamming at p_a = 1e-4 directly, against a ladder of pressures: jam the dilute file at the
# ladder's first pressure, then each state at the next one, down to p_a (the compress-then-
# decompress of O'Hern et al. 2003). A higher pressure is further from the marginal state, so
# its minimisation is better conditioned; the question is whether the ladder's total
# evaluations beat the direct jam's, and whether it ends in the same states.
# Usage: scripts/pressure_ladder.sh DIM [K] [WORKDIR]     (env: LADDERS, POWERJAM_BIN)
#   DIM 3: β = 3.3, λ = 10, one particle above 0.95λ (N ≈ 1,600), as scripts/halt_tolerance.sh
#   DIM 2: β = 2.5, λ = 32, one particle above 0.95λ (N ≈ 2,300)
#   LADDERS: space-separated ladders, pressures joined by commas, each ending at 1e-4
#            (default "1e-4 1e-3,1e-4 1e-2,1e-3,1e-4"; the first is the direct jam)
# Writes docs/results/pressure_ladder_DIM.csv: per seed and ladder, the evaluations summed over
# its stages and the final state's ρ, ρ_NR, φ_R and Z_NR (`powerjam rattlers`). Resumable: a
# stage whose summary.json exists is not run again.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
DIM=${1:?usage: scripts/pressure_ladder.sh DIM [K] [WORKDIR]}
K=${2:-4}
case $DIM in
  3) GEN="--dim 3 --beta 3.3 --lambda 10 --n-big 1 --phi0 0.3" ;;
  2) GEN="--dim 2 --beta 2.5 --lambda 32 --n-big 1 --phi0 0.3" ;;
  *) echo "DIM must be 2 or 3" >&2; exit 2 ;;
esac
LADDERS=${LADDERS:-"1e-4 1e-3,1e-4 1e-2,1e-3,1e-4"}
W=${3:-target/pressure_ladder/$DIM}
mkdir -p "$W" docs/results
export POWERJAM_NO_PROGRESS=1
csv=docs/results/pressure_ladder_$DIM.csv
tmp=$(mktemp "$csv.XXXX")
echo "seed,ladder,evaluations,halted,rho,rho_nr,phi_r,z_nr" > "$tmp"
for seed in $(seq 1 "$K"); do
  [ -f "$W/gen-$seed.data" ] || "$P" generate $GEN --seed "$seed" -o "$W/gen-$seed.data" > /dev/null
  for ladder in $LADDERS; do
    input=$W/gen-$seed.data
    name=""
    total=0
    for p in ${ladder//,/ }; do
      name="$name-$p"
      out=$W/s$seed$name
      if [ ! -f "$out/summary.json" ]; then
        rm -rf "$out.part"
        "$P" jam "$input" --protocol minimize --pressure "$p" --threads 1 -o "$out.part" \
          > "$out.log" 2>&1 || { echo "seed $seed ladder $ladder: stage $p failed, see $out.log" >&2; exit 1; }
        rm -rf "$out"; mv "$out.part" "$out"
      fi
      e=$(grep -o '"evaluations": [0-9]*' "$out/summary.json" | grep -o '[0-9]*$')
      total=$((total + e))
      input=$out/final.data
    done
    halted=$(grep -o '"halted": [a-z]*' "$out/summary.json" | grep -o '[a-z]*$')
    [ -f "$out/rattlers.json" ] || "$P" rattlers "$out/final.data" --json > "$out/rattlers.json"
    python3 - "$out/rattlers.json" "$seed" "$ladder" "$total" "$halted" >> "$tmp" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
seed, ladder, total, halted = sys.argv[2:]
print(f'{seed},"{ladder}",{total},{halted},{r["rho"]:.6f},{r["rho_nr"]:.6f},{r["phi_r"]:.5f},{r["z_nr"]:.4f}')
PY
    echo "seed $seed ladder $ladder: $total evaluations" >&2
  done
done
mv "$tmp" "$csv"
python3 - "$csv" <<'PY'
import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
ladders = list(dict.fromkeys(r['ladder'] for r in rows))
direct = {r['seed']: r for r in rows if r['ladder'] == ladders[0]}
def ms(xs):
    m = sum(xs) / len(xs)
    se = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1) / len(xs)) if len(xs) > 1 else float('nan')
    return m, se
print('ladder | evaluations | paired Δρ | Δρ_NR | Δφ_R | ΔZ_NR (mean ± s.e. over seeds, against the direct jam)')
for l in ladders:
    sub = [r for r in rows if r['ladder'] == l]
    ev = ms([float(r['evaluations']) for r in sub])
    d = {k: ms([float(r[k]) - float(direct[r['seed']][k]) for r in sub]) for k in ['rho', 'rho_nr', 'phi_r', 'z_nr']}
    print(f"{l} | {ev[0]:.0f} ± {ev[1]:.0f} | " + ' | '.join(f"{d[k][0]:+.4f} ± {d[k][1]:.4f}" for k in d))
PY
