#!/usr/bin/env bash
# The paper's Fig. 5 test: is S(q) the same in frames whose packing fraction is within 1 % of
# the jammed one? Jams one 3d β = 3.3 packing with the paper's protocol (damped dynamics under
# the barostat, its masses and Δt), dumping the trajectory, then computes S(q) of the jammed
# frame, of three earlier frames with ρ ≥ 0.99 ρ_J (spread over that range) and of the jammed
# frame without rattlers, and draws them on one chart.
#   The minimiser (the route of `powerjam reproduce`) has no trajectory to dump, so this uses
#   the paper's own route on a system small enough for it: λ = 10 instead of the paper's 50
#   (whose N is out of this machine's reach for the dynamics).
# Usage: scripts/frames_near_jamming.sh [WORKDIR]    (env: N_BIG, SEED, EVERY, POWERJAM_BIN)
# Resumable: the jam continues from its checkpoint and finished tables are kept.
# Writes docs/reproduction/frames/: frames.csv (frame, step, ρ, ρ/ρ_J, which), sq_*.csv and
# sq_frames.png.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${POWERJAM_BIN:-}" ]; then cargo build --release --quiet; fi
P=${POWERJAM_BIN:-$PWD/target/release/powerjam}
W=${1:-target/frames_near_jamming}
R=docs/reproduction/frames
N_BIG=${N_BIG:-2}
SEED=${SEED:-1}
EVERY=${EVERY:-20000}
mkdir -p "$W" "$R"
export POWERJAM_NO_PROGRESS=${POWERJAM_NO_PROGRESS:-1}
[ -f "$W/init.data" ] || "$P" generate --dim 3 --beta 3.3 --lambda 10 --n-big "$N_BIG" \
  --phi0 0.3 --seed "$SEED" -o "$W/init.data"
if [ ! -f "$W/jam/summary.json" ]; then
  # the thermo table and the dump share their steps, so each frame's ρ is read from the table
  resume=(); [ -f "$W/jam/checkpoint.bin" ] && resume=(--resume)
  "$P" jam "$W/init.data" --threads 1 --dump-every "$EVERY" --thermo-every "$EVERY" \
    --max-steps 20000000 -o "$W/jam" "${resume[@]}"
fi
# frames: the jammed one and three spread over ρ ≥ 0.99 ρ_J (the thermo rows at dump steps)
python3 - "$W/jam" "$R/frames.csv" "$EVERY" <<'EOF'
import csv, json, sys
jam, out, every = sys.argv[1], sys.argv[2], int(sys.argv[3])
summary = json.load(open(f"{jam}/summary.json"))
if not summary["halted"]:
    sys.exit(f"{jam}: the jam did not reach its halt; continue it (the script resumes)")
rho_j = summary["rho"]
# the packing fraction is the thermo table's v_phi (LAMMPS's name in the decks)
rows = [r for r in csv.DictReader(open(f"{jam}/thermo.csv")) if int(r["Step"]) % every == 0]
steps = [int(r["Step"]) for r in rows]
near = [(k, s, float(r["v_phi"])) for k, (s, r) in enumerate(zip(steps, rows))
        if float(r["v_phi"]) >= 0.99 * rho_j]
if len(near) < 4:
    sys.exit(f"only {len(near)} dumped frames within 1 % of ρ_J = {rho_j}: lower EVERY")
# three earlier frames spread over the last 1 %: those nearest 1 %, 0.5 % and 0.2 % below ρ_J
picks = []
for below in (0.01, 0.005, 0.002):
    pick = min(near, key=lambda f: abs(f[2] / rho_j - (1 - below)))
    if pick not in picks:
        picks.append(pick)
with open(out, "w", newline="") as f:
    w = csv.writer(f, lineterminator="\n")
    w.writerow(["frame", "step", "rho", "rho_over_rho_j", "which"])
    for k, s, rho in picks:
        w.writerow([k, s, rho, rho / rho_j, "approach"])
    w.writerow([-1, "final", rho_j, 1.0, "jammed"])
EOF
labels=(); files=()
while IFS=, read -r frame step rho ratio which; do
  [ "$frame" = frame ] && continue
  if [ "$which" = jammed ]; then
    src=$W/jam/final.dump; name=jammed; frame_arg=()
    label=$(printf 'jammed, ρ = %.4f' "$rho")
  else
    src=$W/jam/traj.dump; name=step$step; frame_arg=(--frame "$frame")
    label=$(printf 'step %s, ρ = %.4f (%.2f %% below)' "$step" "$rho" \
      "$(python3 -c "print(100*(1-$ratio))")")
  fi
  [ -f "$R/sq_$name.csv" ] || "$P" sq "$src" "${frame_arg[@]}" --bins-per-decade 20 \
    -o "$R/sq_$name.csv"
  files+=("$R/sq_$name.csv"); labels+=(--label "$label")
done < "$R/frames.csv"
# the jammed frame without its rattlers (the paper's "NR" curve)
[ -f "$W/rattlers.dump" ] || "$P" rattlers "$W/jam/final.dump" -o "$W/rattlers.dump" \
  --stats "$R/rattlers.json" > /dev/null
[ -f "$R/sq_jammed_nr.csv" ] || "$P" sq "$W/rattlers.dump" --exclude-rattlers \
  --bins-per-decade 20 -o "$R/sq_jammed_nr.csv"
files+=("$R/sq_jammed_nr.csv"); labels+=(--label "jammed, non-rattlers (NR)")
"$P" plot sq "${files[@]}" "${labels[@]}" --no-fit \
  --title "S(q) within 1 % of jamming: 3d β = 3.3, λ = 10" -o "$R/sq_frames.png"
# each curve against the jammed one: the rms of ln(S/S_jammed) over the bins below q = 1 (the
# plateau and the power law) and around the first peaks (1 < q < 10), beside the jammed curve's
# own relative error below q = 1
python3 - "$R" "${files[@]}" <<'EOF'
import csv, math, sys
out, files = sys.argv[1], sys.argv[2:]
# bins are matched by their upper edge (log-spaced on a fixed grid); their mean |q| moves with
# the cell from frame to frame
def load(f):
    return {f"{float(r['q_hi']):.6e}": (float(r["S"]), float(r["S_err"]) if r["S_err"] else None)
            for r in csv.DictReader(open(f))}
ref = load(f"{out}/sq_jammed.csv")
with open(f"{out}/frames_compare.csv", "w", newline="") as fh:
    w = csv.writer(fh, lineterminator="\n")
    w.writerow(["table", "rms_ln_ratio_q_below_1", "rms_ln_ratio_q_1_to_10",
                "jammed_rel_err_q_below_1"])
    for f in files:
        cur = load(f)
        lo, hi, err = [], [], []
        for q, (s0, e0) in ref.items():
            if q not in cur or s0 <= 0 or cur[q][0] <= 0:
                continue
            d = math.log(cur[q][0] / s0) ** 2
            (lo if float(q) < 1 else hi).append(d)
            if float(q) < 1 and e0:
                err.append((e0 / s0) ** 2)
        rms = lambda v: math.sqrt(sum(v) / len(v)) if v else float("nan")
        w.writerow([f.split("/")[-1], f"{rms(lo):.4f}", f"{rms(hi):.4f}", f"{rms(err):.4f}"])
EOF
cat "$R/frames.csv" "$R/frames_compare.csv"
