#!/usr/bin/env bash
# Native DEM engine vs Debian LAMMPS (lmp, 1 MPI rank, neighbor multi): same data file, same
# steps, same skin, fixed box (the reference setting of lammps::deck::fixed_box_deck: gran/hooke,
# nve/sphere, neighbor multi), interleaved in one process.
# Prepares three packings of N = 20,000 (3d λ = 10, β = 3.3, dense; 2d λ = 50, β = 2.5, agitated
# and dense) with the native engine, then times both engines, and draws the Δt chart.
# Usage: scripts/bench_dem.sh [WORKDIR]   (needs `lmp` on PATH; ~10 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
P=target/release/powerjam
W=${1:-target/bench_dem}
mkdir -p "$W" docs/figures
export POWERJAM_NO_PROGRESS=1

if [ ! -f "$W/b3/final.data" ]; then
  $P generate --dim 3 --beta 3.3 --lambda 10 --n 20000 --seed 7 --phi0 0.2 -o "$W/b3.data"
  $P jam "$W/b3.data" --rate-max 1e-2 --max-steps 15000 -o "$W/b3a"
  $P jam "$W/b3a/final.data" --pressure 1e-3 --rate-max 1e-2 --max-steps 25000 -o "$W/b3"
fi
# 2d: compressed with surface masses (with the paper's masses the λ = 50 disks crush the small
# ones at this rate and the engine stops with its overlap error); b2 is the agitated state
# (KE/N ≈ 2e-4, ρ ≈ 0.72), b2d the same run continued to a dense one (ρ ≈ 0.91, P ≈ p_a)
if [ ! -f "$W/b2/final.data" ]; then
  $P generate --dim 2 --beta 2.5 --lambda 50 --n 20000 --seed 8 --phi0 0.3 -o "$W/b2.data"
  $P jam "$W/b2.data" --masses surface --max-steps 32000 -o "$W/b2"
fi
if [ ! -f "$W/b2d/final.data" ]; then
  $P jam "$W/b2/final.data" --masses surface --max-steps 80000 -o "$W/b2d"
fi
for s in b3 b3a b2 b2d; do
  $P bench dem "$W/$s/final.data" --steps 2000 --threads 1,2 --lammps --repeat 2 --json > "$W/$s.bench.json"
  $P bench dem "$W/$s/final.data" --steps 2000 --threads 1,2 --lammps --repeat 1
done

if [ ! -f "$W/c2/final.data" ]; then
  $P generate --dim 2 --beta 2.5 --lambda 5 --n 400 --seed 9 --phi0 0.3 -o "$W/c2.data"
  $P jam "$W/c2.data" --pressure 1e-3 --max-steps 20000 -o "$W/c2"
fi
$P bench dem "$W/c2/final.data" --dt-chart docs/figures/dem_dt_chart.png
