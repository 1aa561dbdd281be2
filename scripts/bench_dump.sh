#!/usr/bin/env bash
# Dump reading benchmark (docs/BENCHMARKS.md, "Dump reading").
#
# LAMMPS writes a 1,000,000-atom triclinic `dump custom` (id type x y z, LAMMPS's default %g
# format); powerjam reads it, then its gzip version, on one thread (plus the inflating thread
# for .gz), reporting MB/s of text and peak memory against the arrays of one frame. OVITO's
# Python module and pandas.read_csv read the same file in the same run, for the ratios.
#
#   scripts/bench_dump.sh            # N=1000000
#   N=200000 scripts/bench_dump.sh   # smaller
#
# Needs: lmp (LAMMPS) on PATH, python3 venv at .venv (pandas and ovito are installed into it
# when missing; a peer that cannot be installed is reported as skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
N=${N:-1000000}
REPEAT=${REPEAT:-5}
LMP=${LMP:-lmp}
PY=${PY:-.venv/bin/python}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

cargo build --release --quiet
PJ=$PWD/target/release/powerjam

cat > "$WORK/in.gen" <<DECK
units lj
atom_style atomic
region box prism -20 80 5 105 10 110 12 -6 9
create_box 3 box
create_atoms 1 random $N 4242 NULL
mass * 1.0
set group all type/fraction 2 0.3 99
write_dump all custom dump.big id type x y z
DECK
(cd "$WORK" && "$LMP" -in in.gen -log none -screen none)
gzip -6 -k "$WORK/dump.big"
ls -l "$WORK"/dump.big "$WORK"/dump.big.gz

echo "== powerjam (one thread)"
"$PJ" bench dump "$WORK/dump.big" --repeat "$REPEAT" --json > "$WORK/pj.json"
"$PJ" bench dump "$WORK/dump.big.gz" --repeat "$REPEAT" --json > "$WORK/pjgz.json"
/usr/bin/time -v "$PJ" bench dump "$WORK/dump.big" --repeat 1 2> "$WORK/time.txt" >/dev/null
grep -E "Maximum resident" "$WORK/time.txt"

echo "== peers"
if [ -x "$PY" ]; then
  "$PY" -c "import pandas" 2>/dev/null || "$PY" -m pip install --quiet pandas || true
  "$PY" -c "import ovito" 2>/dev/null || "$PY" -m pip install --quiet ovito || true
fi
cat > "$WORK/peers.py" <<'PYEOF'
import json, os, sys, time
path = sys.argv[1]
repeat = int(sys.argv[2])
size = os.path.getsize(path)
out = {}
try:
    import pandas as pd
    best = 1e30
    for _ in range(repeat):
        t = time.perf_counter()
        df = pd.read_csv(path, skiprows=9, sep=" ", header=None,
                         names=["id", "type", "x", "y", "z"], engine="c")
        best = min(best, time.perf_counter() - t)
        assert len(df) > 0
    out["pandas"] = {"seconds": best, "mb_per_s": size / best / 1e6, "version": pd.__version__}
except Exception as e:  # a missing peer is reported, not fatal
    out["pandas"] = {"skipped": repr(e)}
try:
    import ovito
    from ovito.io import import_file
    best = 1e30
    for _ in range(repeat):
        t = time.perf_counter()
        data = import_file(path).compute()
        best = min(best, time.perf_counter() - t)
        assert data.particles.count > 0
    out["ovito"] = {"seconds": best, "mb_per_s": size / best / 1e6, "version": ovito.version_string}
except Exception as e:
    out["ovito"] = {"skipped": repr(e)}
print(json.dumps(out))
PYEOF
if [ -x "$PY" ]; then
  "$PY" "$WORK/peers.py" "$WORK/dump.big" "$REPEAT" > "$WORK/peers.json"
else
  echo '{"pandas": {"skipped": "no .venv"}, "ovito": {"skipped": "no .venv"}}' > "$WORK/peers.json"
fi

python3 - "$WORK/pj.json" "$WORK/pjgz.json" "$WORK/peers.json" <<'PYEOF'
import json, sys
pj, gz, peers = (json.load(open(p)) for p in sys.argv[1:4])
print(f"powerjam plain: {pj['mb_per_s']:.0f} MB/s wall, {pj['mb_per_cpu_s']:.0f} MB per CPU s "
      f"({pj['text_bytes']/1e6:.1f} MB, best of {pj['best_seconds']:.3f} s)")
print(f"powerjam gzip:  {gz['mb_per_s']:.0f} MB/s of text wall ({gz['file_bytes']/1e6:.1f} MB compressed)")
print(f"peak memory: {pj['peak_rss_bytes']/1e6:.1f} MB = {pj['peak_over_frame_arrays']:.2f} x "
      f"the {pj['frame_array_bytes']/1e6:.1f} MB of one frame's arrays")
for name, r in peers.items():
    if "skipped" in r:
        print(f"{name}: skipped ({r['skipped']})")
    else:
        print(f"{name} {r['version']}: {r['mb_per_s']:.0f} MB/s; powerjam is "
              f"{pj['mb_per_s']/r['mb_per_s']:.1f}x faster (gzip: {gz['mb_per_s']/r['mb_per_s']:.1f}x)")
PYEOF
