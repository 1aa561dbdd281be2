#!/usr/bin/env bash
# The minimiser's adaptive Verlet skin against a fixed one: scripts/bench_minimizer.sh with
# COMPARE=skin (see there). Usage: scripts/bench_skin.sh [WORKDIR]
exec env COMPARE=skin "$(dirname "$0")/bench_minimizer.sh" "$@"
