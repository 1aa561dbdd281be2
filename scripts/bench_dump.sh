#!/usr/bin/env bash
# Dump reading benchmark (docs/BENCHMARKS.md, "Dump reading").
#
# LAMMPS writes a 1,000,000-atom triclinic `dump custom` (id type x y z) twice: in its default
# %g format and at %.16g, the precision the decks dump at (`dump_modify format float %.16g`).
# powerjam reads each on all cores (rayon's pool: both cores of the reference box) and on one
# thread (RAYON_NUM_THREADS=1), then the %g file's gzip version, reporting MB/s of text and
# peak memory against the arrays of one frame. pandas.read_csv (default and correctly rounded
# `float_precision="round_trip"`) and OVITO's Python module read the same files in the same
# run, for the ratios: in alternating rounds, each ratio taken within its round.
#
#   scripts/bench_dump.sh            # N=1000000
#   N=200000 scripts/bench_dump.sh   # smaller
#   ROUNDS=9 scripts/bench_dump.sh   # more rounds (default REPEAT=5)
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

echo "== powerjam and its peers, in alternating rounds"
"$PJ" bench dump "$WORK/dump.g.gz" --repeat "$REPEAT" --json > "$WORK/pjgz.json"
/usr/bin/time -v "$PJ" bench dump "$WORK/dump.16g" --repeat 1 --json 2> "$WORK/time.txt" > "$WORK/pjmem.json"
grep -E "Maximum resident" "$WORK/time.txt"
if [ -x "$PY" ]; then
  "$PY" -c "import pandas" 2>/dev/null || "$PY" -m pip install --quiet pandas || true
  "$PY" -c "import ovito" 2>/dev/null || "$PY" -m pip install --quiet ovito || true
else
  PY=python3
fi
# The machine's speed drifts by tens of percent over minutes, so each round measures every
# reader once (best of 3 passes) back to back and the ratios are taken within the round; the
# report gives their median and range over ROUNDS rounds.
"$PY" - "$PJ" "$WORK" "${ROUNDS:-$REPEAT}" <<'PYEOF'
import json, os, statistics, subprocess, sys, time, warnings
pj, work, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
def best_of(f, n=3):
    best = 1e30
    for _ in range(n):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best
def powerjam(path, threads):
    env = dict(os.environ)
    if threads:
        env["RAYON_NUM_THREADS"] = str(threads)
    out = subprocess.run([pj, "bench", "dump", path, "--repeat", "3", "--json"], env=env,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)["mb_per_s"]
peers = {}
try:
    import pandas as pd
    warnings.simplefilter("ignore")  # float_precision is deprecated in pandas 3 but still honoured
    for label, fp in [("pandas", None), ("pandas round_trip", "round_trip")]:
        def read(path, fp=fp):
            df = pd.read_csv(path, skiprows=9, sep=" ", header=None,
                             names=["id", "type", "x", "y", "z"], engine="c", float_precision=fp)
            assert len(df) > 0
        peers[label] = (read, pd.__version__)
except Exception as e:  # a missing peer is reported, not fatal
    print(f"pandas: skipped ({e!r})")
try:
    import ovito
    from ovito.io import import_file
    def read_ovito(path):
        assert import_file(path).compute().particles.count > 0
    peers["ovito"] = (read_ovito, ovito.version_string)
except Exception as e:
    print(f"ovito: skipped ({e!r})")
for f, label in [("g", "%g"), ("16g", "%.16g")]:
    path = os.path.join(work, f"dump.{f}")
    size = os.path.getsize(path)
    rows = {k: [] for k in ["powerjam, all cores", "powerjam, one thread", *peers]}
    for _ in range(rounds):
        rows["powerjam, all cores"].append(powerjam(path, None))
        rows["powerjam, one thread"].append(powerjam(path, 1))
        for name, (read, _) in peers.items():
            rows[name].append(size / best_of(lambda: read(path)) / 1e6)
    print(f"-- {label}: {size / 1e6:.1f} MB, {rounds} rounds (MB/s: median, min-max)")
    pj_all = rows["powerjam, all cores"]
    for name, v in rows.items():
        line = f"{name}: {statistics.median(v):.0f} ({min(v):.0f}-{max(v):.0f})"
        if name in peers:
            r = [a / b for a, b in zip(pj_all, v)]
            line += (f"; powerjam (all cores) / {name}, within each round: median "
                     f"{statistics.median(r):.2f}x ({min(r):.2f}-{max(r):.2f})")
        print(line)
gz = json.load(open(os.path.join(work, "pjgz.json")))
print(f"-- powerjam gzip (%g): {gz['mb_per_s']:.0f} MB/s of text wall "
      f"({gz['file_bytes'] / 1e6:.1f} MB compressed)")
m = json.load(open(os.path.join(work, "pjmem.json")))
print(f"peak memory (%.16g, all cores): {m['peak_rss_bytes'] / 1e6:.1f} MB = "
      f"{m['peak_over_frame_arrays']:.2f} x the {m['frame_array_bytes'] / 1e6:.1f} MB of one "
      f"frame's arrays")
PYEOF
