#!/usr/bin/env bash
# Structure-factor benchmark (docs/BENCHMARKS.md, "Structure factor"):
#   1. 1,000,000 particles in 3d and 4,000,000 in 2d at the number density of a jammed power-law
#      packing (Table 1: β = 3.3, λ = 100, φ = 0.857 in 3d; β = 2.5, λ = 200, φ = 0.95 in 2d),
#      q from 2π/L to 10, NUFFT at 1e-6: wall time, CPU time and peak memory (/usr/bin/time -v);
#   2. N = 100,000 in 3d: the same vectors by the exact direct sum and by NUFFT (ratio, error);
#   3. the speed–accuracy chart docs/figures/sq_speed_accuracy.png;
#   4. peers on one cubic configuration: freud's StaticStructureFactorDirect and dynasor
#      (PyPI packages, installed into the project venv .venv when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
PJ=target/release/powerjam
export POWERJAM_NO_PROGRESS=1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

timed() {
    /usr/bin/time -v -o "$tmp/time.txt" "$@"
    grep -E "Elapsed \(wall|User time|System time|Maximum resident" "$tmp/time.txt" | sed 's/^\s*/    /'
}

echo "== 1. NUFFT at 1e-6, q from 2π/L to 10 (three runs each)"
for i in 1 2 3; do timed "$PJ" bench sq --dim 3 -n 1000000 --tol 1e-6 --qmax 10 --seed "$i"; done
for i in 1 2 3; do timed "$PJ" bench sq --dim 2 -n 4000000 --tol 1e-6 --qmax 10 --seed "$i"; done

echo "== 2. direct vs NUFFT on the same vectors, N = 100,000 (3d, q ≤ 10)"
timed "$PJ" bench sq --dim 3 -n 100000 --tol 1e-6 --qmax 10 --compare-direct

echo "== 3. speed–accuracy chart"
"$PJ" bench sq --dim 3 -n 20000 --qmax 2 --chart docs/figures/sq_speed_accuracy.png

echo "== 4. peers: freud and dynasor on N = 100,000 (3d cube, q ≤ 2)"
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
if ! .venv/bin/python -c "import freud, dynasor" 2>/dev/null; then
    .venv/bin/python -m pip install -q freud-analysis dynasor
fi
"$PJ" bench sq --dim 3 -n 100000 --qmax 2 --export "$tmp/peers"
.venv/bin/python scripts/sq_peers.py "$tmp/peers" --freud-k 4000 2>/dev/null
