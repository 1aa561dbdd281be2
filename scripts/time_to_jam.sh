#!/usr/bin/env bash
# Time to jam against system size and size ratio, for every route (speed against accuracy):
#   minimize  — jam --protocol minimize (enthalpy minimisation, native)
#   masses    — the paper's dynamics with surface masses (generate --masses surface, native)
#   paper     — the paper's protocol, native engine
#   lammps    — the paper's protocol in Debian LAMMPS (jam --engine lammps-2021, 1 rank)
# Series N:      2d β = 2.5, λ = 32 and 3d β = 3.3, λ = 10, growing the count of particles above
#                0.95λ (n_big) so that N spans 10³ to 10⁶;
# Series lambda: 2d β = 2.5 with one particle above 0.95λ, λ = 8 … 128.
# Every run is one thread, p_a = 10⁻⁴, the paper's tolerances, Δt = 0.02 (dynamics routes);
# a run has at most $BUDGET seconds (default 3600) and is recorded as not halted past it.
# Resumable: finished runs (summary.json or a timeout mark) are skipped. The table is
# docs/results/time_to_jam.csv; charts docs/figures/time_to_jam_{N2,N3,lambda}.png.
# Usage: scripts/time_to_jam.sh [WORKDIR]   (ROUTES="minimize paper" to choose routes,
#        NBIG2="1 3 10", NBIG3="1 3", LAMBDAS="8 16 32" to choose sizes; an empty list
#        skips its series)
set -euo pipefail
cd "$(dirname "$0")/.."
# POWERJAM_BIN: a copy of the binary, so that a rebuild during a long series changes nothing
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
W=${1:-target/time_to_jam}
ROUTES=${ROUTES-minimize masses paper lammps}
NBIG2=${NBIG2-1 3 10 30 100 300}
NBIG3=${NBIG3-1 3 10 30 100}
LAMBDAS=${LAMBDAS-8 16 32 64 128}
BUDGET=${BUDGET:-3600}
mkdir -p "$W" docs/results docs/figures
export POWERJAM_NO_PROGRESS=1 BUDGET

one() { # tag dim beta lambda nbig route
  local tag=$1 dim=$2 beta=$3 lambda=$4 nbig=$5 route=$6
  local base=$W/$tag-d$dim-b$beta-l$lambda-n$nbig
  local masses=paper; [ "$route" = masses ] && masses=surface
  [ -f "$base-$masses.data" ] || "$P" generate --dim "$dim" --beta "$beta" --lambda "$lambda" \
      --n-big "$nbig" --phi0 0.3 --seed 1 --masses $masses -o "$base-$masses.data" > /dev/null
  local out=$base-$route
  [ -f "$out/summary.json" ] || [ -f "$out.timeout" ] && return 0
  # a λ-series point that the N series already ran (same system, same seed) is not run twice
  local twin=$W/N-d$dim-b$beta-l$lambda-n$nbig-$route
  if [ "$tag" = lambda ] && { [ -f "$twin/summary.json" ] || [ -f "$twin.timeout" ]; }; then
    if [ -f "$twin.timeout" ]; then touch "$out.timeout"; else cp -r "$twin" "$out"; fi
    return 0
  fi
  local args=()
  case $route in
    minimize) args=(--protocol minimize) ;;
    masses|paper) args=(--max-steps 100000000) ;;
    lammps) args=(--engine lammps-2021 --max-steps 100000000) ;;
  esac
  rm -rf "$out.part"
  local t0=$SECONDS
  if timeout "$BUDGET" "$P" jam "$base-$masses.data" "${args[@]}" --threads 1 -o "$out.part" \
      > "$out.log" 2>&1 && [ -f "$out.part/summary.json" ]; then
    mv "$out.part" "$out"
    echo "$tag d$dim λ$lambda n_big $nbig $route: $((SECONDS - t0)) s" >&2
  else
    touch "$out.timeout"
    echo "$tag d$dim λ$lambda n_big $nbig $route: no halt within $BUDGET s" >&2
  fi
}

for nbig in $NBIG2; do for r in $ROUTES; do one N 2 2.5 32 "$nbig" "$r"; done; done
for nbig in $NBIG3; do for r in $ROUTES; do one N 3 3.3 10 "$nbig" "$r"; done; done
for l in $LAMBDAS; do for r in $ROUTES; do one lambda 2 2.5 "$l" 1 "$r"; done; done

# the table, then one wide table per chart (a column per route, nan where a run is missing)
python3 - "$W" <<'PY'
import csv, glob, json, os, re, sys
w = sys.argv[1]
rows = []
for d in sorted(glob.glob(os.path.join(w, '*-*-*-*-*-*'))):
    m = re.match(r'(N|lambda)-d(\d)-b([\d.]+)-l([\d.]+)-n(\d+)-(\w+)(\.timeout)?$', os.path.basename(d))
    if not m:
        continue
    tag, dim, beta, lam, nbig, route, to = m.groups()
    s = {}
    if not to:
        try:
            s = json.load(open(os.path.join(d, 'summary.json')))
        except OSError:
            continue
    data = glob.glob(os.path.join(w, f'{tag}-d{dim}-b{beta}-l{lam}-n{nbig}-paper.data'))
    n = s.get('particles')
    if n is None and data:
        for line in open(data[0]):
            if line.strip().endswith('atoms'):
                n = int(line.split()[0]); break
    rows.append(dict(series=tag, dim=dim, beta=beta, lam=lam, n_big=nbig, n=n, route=route,
                     halted=bool(s.get('halted')), work=s.get('evaluations') or s.get('steps'),
                     wall_s=s.get('wall_seconds'), rho=s.get('rho')))
with open('docs/results/time_to_jam.csv', 'w', newline='') as f:
    c = csv.DictWriter(f, fieldnames=['series', 'dim', 'beta', 'lam', 'n_big', 'n', 'route',
                                      'halted', 'work', 'wall_s', 'rho'])
    c.writeheader(); c.writerows(rows)
routes = ['minimize', 'masses', 'paper', 'lammps']
budget = float(os.environ.get('BUDGET', '3600'))
for name, sel, key in [('N2', lambda r: r['series'] == 'N' and r['dim'] == '2', 'n'),
                       ('N3', lambda r: r['series'] == 'N' and r['dim'] == '3', 'n'),
                       ('lambda', lambda r: r['series'] == 'lambda', 'lam')]:
    pts = {}
    for r in filter(sel, rows):
        if r['n'] is None:
            continue
        x = float(r[key]) if key == 'lam' else int(r['n'])
        # a run that did not halt within the budget is drawn at the budget, as its own series:
        # its time to jam is longer than that
        pts.setdefault(x, {})[r['route']] = (r['wall_s'], True) if r['halted'] else (budget, False)
    if not pts:
        continue
    stopped = [r for r in routes if any(p.get(r, (0, True))[1] is False for p in pts.values())]
    with open(os.path.join(w, f'{name}.csv'), 'w', newline='') as f:
        c = csv.writer(f)
        c.writerow([key] + [f'{r}' for r in routes] + [f'{r} (no halt within {budget:g} s)' for r in stopped])
        for x in sorted(pts):
            p = pts[x]
            halted = [p[r][0] if r in p and p[r][1] else 'nan' for r in routes]
            late = [p[r][0] if r in p and not p[r][1] else 'nan' for r in stopped]
            c.writerow([x] + halted + late)
PY
for name in N2 N3 lambda; do
  case $name in
    N2) x=n; t="time to jam against N: 2d, β = 2.5, λ = 32 (one thread)" ;;
    N3) x=n; t="time to jam against N: 3d, β = 3.3, λ = 10 (one thread)" ;;
    lambda) x=lam; t="time to jam against λ: 2d, β = 2.5, one disk above 0.95λ (one thread)" ;;
  esac
  [ -f "$W/$name.csv" ] && "$P" plot series "$W/$name.csv" --x $x --log-x --log-y --together \
      --title "$t" --y-label "wall time to the halt (s)" -o docs/figures/time_to_jam_$name.png
done
cp "$W"/N2.csv "$W"/N3.csv "$W"/lambda.csv docs/results/ 2>/dev/null || true
for f in N2 N3 lambda; do [ -f docs/results/$f.csv ] && mv docs/results/$f.csv docs/results/time_to_jam_$f.csv; done
