#!/usr/bin/env bash
# Calibration of `powerjam fit` on random Cantor dusts and Lévy dusts of known dimension:
# bias and ±1σ/±2σ coverage of the default window fit and of --auto, the tables
# docs/figures/fit_calibration*.json and the charts docs/figures/fit_calibration_{window,auto}.png.
# Usage: scripts/fit_calibration.sh [REALISATIONS per fixture, default 50]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --example fit_calibration -- "${1:-50}" docs/figures
