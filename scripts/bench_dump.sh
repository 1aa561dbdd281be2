#!/usr/bin/env bash
# Dump reading benchmark (docs/BENCHMARKS.md, "Dump reading").
#
# LAMMPS writes a 1,000,000-atom triclinic `dump custom` (id type x y z) twice: in its default
# %g format and at %.16g, the precision the decks dump at (`dump_modify format float %.16g`).
# powerjam reads each on all cores (rayon's pool: both cores of the reference box) and on one
# thread (RAYON_NUM_THREADS=1), then the %g file's gzip version, reporting MB/s of text and
# peak memory against the arrays of one frame. pandas.read_csv (default and correctly rounded
# `float_precision="round_trip"`) and OVITO's Python module read the same files in the same
# run, for the ratios.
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
write_dump all custom dump.g id type x y z
write_dump all custom dump.16g id type x y z modify format float %.16g
DECK
(cd "$WORK" && "$LMP" -in in.gen -log none -screen none)
gzip -6 -k "$WORK/dump.g"
ls -l "$WORK"/dump.g "$WORK"/dump.16g "$WORK"/dump.g.gz
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"

echo "== powerjam"
for f in g 16g; do
  "$PJ" bench dump "$WORK/dump.$f" --repeat "$REPEAT" --json > "$WORK/pj.$f.json"
  RAYON_NUM_THREADS=1 "$PJ" bench dump "$WORK/dump.$f" --repeat "$REPEAT" --json > "$WORK/pj1.$f.json"
done
"$PJ" bench dump "$WORK/dump.g.gz" --repeat "$REPEAT" --json > "$WORK/pjgz.json"
/usr/bin/time -v "$PJ" bench dump "$WORK/dump.16g" --repeat 1 2> "$WORK/time.txt" >/dev/null
grep -E "Maximum resident" "$WORK/time.txt"

echo "== peers"
if [ -x "$PY" ]; then
  "$PY" -c "import pandas" 2>/dev/null || "$PY" -m pip install --quiet pandas || true
  "$PY" -c "import ovito" 2>/dev/null || "$PY" -m pip install --quiet ovito || true
fi
cat > "$WORK/peers.py" <<'PYEOF'
import json, os, sys, time, warnings
path = sys.argv[1]
repeat = int(sys.argv[2])
size = os.path.getsize(path)
out = {}
def best_of(f):
    best = 1e30
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return {"seconds": best, "mb_per_s": size / best / 1e6}
try:
    import pandas as pd
    warnings.simplefilter("ignore")  # float_precision is deprecated in pandas 3 but still honoured
    for label, fp in [("pandas", None), ("pandas round_trip", "round_trip")]:
        def read():
            df = pd.read_csv(path, skiprows=9, sep=" ", header=None,
                             names=["id", "type", "x", "y", "z"], engine="c",
                             float_precision=fp)
            assert len(df) > 0
        out[label] = {**best_of(read), "version": pd.__version__}
except Exception as e:  # a missing peer is reported, not fatal
    out["pandas"] = {"skipped": repr(e)}
try:
    import ovito
    from ovito.io import import_file
    def read():
        assert import_file(path).compute().particles.count > 0
    out["ovito"] = {**best_of(read), "version": ovito.version_string}
except Exception as e:
    out["ovito"] = {"skipped": repr(e)}
print(json.dumps(out))
PYEOF
for f in g 16g; do
  if [ -x "$PY" ]; then
    "$PY" "$WORK/peers.py" "$WORK/dump.$f" "$REPEAT" > "$WORK/peers.$f.json"
  else
    echo '{"pandas": {"skipped": "no .venv"}, "ovito": {"skipped": "no .venv"}}' > "$WORK/peers.$f.json"
  fi
done

python3 - "$WORK" <<'PYEOF'
import json, sys, os
w = sys.argv[1]
load = lambda n: json.load(open(os.path.join(w, n)))
for f, label in [("g", "%g"), ("16g", "%.16g")]:
    pj, pj1, peers = load(f"pj.{f}.json"), load(f"pj1.{f}.json"), load(f"peers.{f}.json")
    print(f"-- {label}: {pj['text_bytes']/1e6:.1f} MB")
    print(f"powerjam, all cores: {pj['mb_per_s']:.0f} MB/s wall ({pj['mb_per_cpu_s']:.0f} MB per CPU s)")
    print(f"powerjam, one thread: {pj1['mb_per_s']:.0f} MB/s wall ({pj1['mb_per_cpu_s']:.0f} MB per CPU s)")
    for name, r in peers.items():
        if "skipped" in r:
            print(f"{name}: skipped ({r['skipped']})")
        else:
            print(f"{name} {r['version']}: {r['mb_per_s']:.0f} MB/s; powerjam (all cores) is "
                  f"{pj['mb_per_s']/r['mb_per_s']:.2f}x, one thread {pj1['mb_per_s']/r['mb_per_s']:.2f}x")
gz = load("pjgz.json")
print(f"-- powerjam gzip (%g): {gz['mb_per_s']:.0f} MB/s of text wall ({gz['file_bytes']/1e6:.1f} MB compressed)")
pj = load("pj.16g.json")
print(f"peak memory (%.16g, all cores): {pj['peak_rss_bytes']/1e6:.1f} MB = {pj['peak_over_frame_arrays']:.2f} x "
      f"the {pj['frame_array_bytes']/1e6:.1f} MB of one frame's arrays")
PYEOF
