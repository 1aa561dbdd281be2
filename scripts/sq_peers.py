#!/usr/bin/env python3
"""Peer programs for the S(q) benchmark, on the configuration that
`powerjam bench sq --export DIR` writes (a cubic 3d cell, LAMMPS dump):

* freud's StaticStructureFactorDirect (float32 direct sums over an isotropic sample of the
  octant k >= 0 of the reciprocal lattice), binned linearly like our `ours_linear.csv`;
* dynasor's compute_static_structure_factors on exactly the wave vectors of `vectors.csv`,
  whose S we computed with the exact direct sum.

Prints one JSON object: timings, speed ratios against our runs (same machine, same run) and
the agreement of the values.  Usage: sq_peers.py DIR [--freud-k N]
"""
import argparse
import json
import time

import numpy as np


def read_dump(path):
    with open(path) as f:
        lines = f.readlines()
    n = int(lines[3])
    lo_hi = [tuple(map(float, lines[5 + a].split()[:2])) for a in range(3)]
    cols = lines[8].split()[2:]
    data = np.loadtxt(lines[9 : 9 + n])
    xyz = data[:, [cols.index(c) for c in ("x", "y", "z")]]
    return xyz, lo_hi


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--freud-k", type=int, default=4000,
                    help="k points freud samples (0 = all; slow: it sums in float32 over each)")
    args = ap.parse_args()
    d = args.dir
    meta = json.load(open(f"{d}/ours.json"))
    xyz, lo_hi = read_dump(f"{d}/config.dump")
    n = len(xyz)
    L = lo_hi[0][1] - lo_hi[0][0]
    qmax = meta["q_max"]
    bins = meta["bins"]
    out = {"n": n, "box_length": L, "q_max": qmax}

    # ---- freud ----
    import freud

    box = freud.box.Box.cube(L)
    pts = (xyz - np.array([lo for lo, _ in lo_hi]) - L / 2).astype(np.float32)
    sf = freud.diffraction.StaticStructureFactorDirect(
        bins=bins, k_max=qmax, k_min=0, num_sampled_k_points=args.freud_k)
    t = time.perf_counter()
    sf.compute((box, pts))
    t_freud = time.perf_counter() - t
    edges = np.asarray(sf.bin_edges)
    s_freud = np.asarray(sf.S_k)
    ours = np.genfromtxt(f"{d}/ours_linear.csv", delimiter=",", names=True)
    # freud 3.4's k_points property is broken (its C++ getter is missing), so the sample size
    # per bin is estimated: the octant holds a quarter of our half-space vectors, and above
    # its pruning radius freud keeps a uniform radial density of the requested k points.
    oct_counts = np.zeros(bins)
    for i in range(bins):
        m = (ours["q_lo"] >= edges[i] - 1e-5) & (ours["q_hi"] <= edges[i + 1] + 1e-5)
        oct_counts[i] = ours["count"][m].sum() / 4
    nk = int(oct_counts.sum()) if args.freud_k == 0 else args.freud_k
    counts = np.minimum(oct_counts, nk / bins) if args.freud_k else oct_counts
    z = []
    rel = []
    for i in range(bins):
        lo, hi = edges[i], edges[i + 1]
        m = (ours["q_lo"] >= lo - 1e-5) & (ours["q_hi"] <= hi + 1e-5)
        if not m.any() or counts[i] < 20 or not np.isfinite(s_freud[i]):
            continue
        s_o = ours["S"][m][0]
        se_o = ours["S_err"][m][0]
        # S per vector is exponentially distributed: freud's bin mean has error ≈ S/√count
        se_f = s_o / np.sqrt(counts[i])
        z.append((s_freud[i] - s_o) / np.hypot(se_o, se_f))
        rel.append(abs(s_freud[i] / s_o - 1))
    rate_freud = n * nk / t_freud
    rate_direct = n * meta["direct_sample_vectors"] / meta["direct_sample_s"]
    rate_nufft = n * meta["nufft_vectors"] / meta["nufft_linear_s"]
    out["freud"] = {
        "version": freud.__version__,
        "k_points": int(nk),
        "seconds": t_freud,
        "phases_per_s": rate_freud,
        "our_direct_speedup_per_phase": rate_direct / rate_freud,
        "our_nufft_speedup_per_vector": rate_nufft / rate_freud,
        "bins_compared": len(z),
        "max_abs_z": float(np.max(np.abs(z))) if z else None,
        "median_rel_diff": float(np.median(rel)) if rel else None,
    }

    # ---- dynasor ----
    import dynasor

    v = np.genfromtxt(f"{d}/vectors.csv", delimiter=",", names=True)
    q = np.stack([v["qx"], v["qy"], v["qz"]], axis=1)
    # the dump holds the frame twice (dynasor reads two frames to check the cell); use one
    traj = dynasor.Trajectory(f"{d}/config.dump", trajectory_format="lammps_internal",
                              length_unit="Angstrom", time_unit="fs", frame_stop=1)
    t = time.perf_counter()
    sample = dynasor.compute_static_structure_factors(traj, q, logging_interval=0)
    t_dyn = time.perf_counter() - t
    s_dyn = np.asarray(sample.Sq).reshape(-1)
    s_ours = v["S"]
    err = np.abs(s_dyn - s_ours) / np.maximum(s_ours, 1.0)
    out["dynasor"] = {
        "version": dynasor.__version__,
        "vectors": len(q),
        "seconds": t_dyn,
        "phases_per_s": n * len(q) / t_dyn,
        "our_direct_seconds_same_vectors": meta["direct_sample_s"],
        "our_direct_speedup": t_dyn / meta["direct_sample_s"],
        "our_nufft_speedup_per_vector": rate_nufft / (n * len(q) / t_dyn),
        "max_rel_diff_vs_our_direct": float(err.max()),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
