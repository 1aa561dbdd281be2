#!/usr/bin/env bash
# Does the 3d d_f depend on the cell? One (β, λ) jammed with more and more large particles
# (generate --n-big K: N and the cell grow with K at fixed λ), each state's S(q) of all
# particles fitted over the paper's window 1.5·2π/λ ≤ q ≤ 1, as `reproduce` does. Our 3d d_f
# fall short of Table 1's in cells of 2.3–2.6 λσ holding one large sphere, where the paper's are
# 5.4–9.2 λσ wide (docs/REPRODUCTION.md); this separates the cell from the other causes.
# Usage: scripts/cell_size_df.sh [WORKDIR]   (env: BETA, LAMBDA, NBIG, SEED, THREADS, POWERJAM_BIN)
# Writes docs/results/cell_size_df.csv (one row per K). Resumable: a K whose fit exists is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
BETA=${BETA:-2.75}
LAMBDA=${LAMBDA:-100}
NBIG=${NBIG:-"1 2 4"}
SEED=${SEED:-1}
THREADS=${THREADS:-1}
W=${1:-target/cell_size_df/b$BETA-l$LAMBDA}
mkdir -p "$W" docs/results
export POWERJAM_NO_PROGRESS=1
for k in $NBIG; do
  d=$W/nbig$k
  mkdir -p "$d"
  [ -f "$d/fit.json" ] && continue
  [ -f "$d/initial.data" ] || "$P" generate --dim 3 --beta "$BETA" --lambda "$LAMBDA" --n-big "$k" \
      --phi0 0.3 --seed "$SEED" -o "$d/initial.data" > /dev/null
  [ -f "$d/jam/summary.json" ] || "$P" jam "$d/initial.data" --protocol minimize --threads "$THREADS" \
      --resume -o "$d/jam" > "$d/jam.log" 2>&1
  "$P" rattlers "$d/jam/final.data" --json > "$d/rattlers.json"
  "$P" sq "$d/jam/final.data" --bins-per-decade 20 -o "$d/sq_all.csv" > /dev/null
  "$P" fit "$d/sq_all.csv" --lambda "$LAMBDA" --json > "$d/fit.part" && mv "$d/fit.part" "$d/fit.json"
  echo "n_big $k: $(grep -o '"d_f": [0-9.]*' "$d/fit.json")" >&2
done
python3 - "$W" "$BETA" "$LAMBDA" <<'PY'
import csv, json, os, sys
w, beta, lam = sys.argv[1], sys.argv[2], float(sys.argv[3])
rows = []
for name in sorted(os.listdir(w), key=lambda s: int(s[4:]) if s[4:].isdigit() else 0):
    d = os.path.join(w, name)
    if not name.startswith('nbig') or not os.path.isfile(os.path.join(d, 'fit.json')):
        continue
    s = json.load(open(os.path.join(d, 'jam/summary.json')))
    r = json.load(open(os.path.join(d, 'rattlers.json')))
    f = json.load(open(os.path.join(d, 'fit.json')))
    # the cell's edge: the cube root of its volume (restricted triclinic: Lx·Ly·Lz)
    vol = 1.0
    with open(os.path.join(d, 'jam/final.data')) as fh:
        for line in fh:
            t = line.split()
            if len(t) == 4 and t[2][1:] == 'lo' and t[3][1:] == 'hi':
                vol *= float(t[1]) - float(t[0])
            if t and t[0] == 'Atoms':
                break
    rows.append(dict(beta=beta, lam=lam, n_big=int(name[4:]), n=r['n'],
                     L_over_lambda_sigma=vol ** (1 / 3) / lam, rho=r['rho'], rho_nr=r['rho_nr'],
                     phi_r=r['phi_r'], evaluations=s['evaluations'], d_f=f['d_f'],
                     d_f_err=f['uncertainty'], q_min=f['q_min'], q_max=f['q_max']))
with open('docs/results/cell_size_df.csv', 'w', newline='') as fh:
    c = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ['n_big'])
    c.writeheader(); c.writerows(rows)
for r in rows:
    print(r)
PY
