#!/usr/bin/env bash
# Placement benchmark (docs/BENCHMARKS.md, "Placement"): sample and place 1,000,000 spheres
# (β = 3.3, λ = 50, φ0 = 0.1) as `powerjam generate` does, five times, with peak memory.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
for i in 1 2 3 4 5; do
    /usr/bin/time -f "peak RSS %M KiB, wall %e s" target/release/powerjam bench place \
        --dim 3 --beta 3.3 --lambda 50 --n 1000000 --phi0 0.1 --seed "$i"
done
target/release/powerjam bench place --dim 2 --beta 2.5 --lambda 200 --n 1000000 --phi0 0.1
