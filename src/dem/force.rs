//! The paper's contact force and the virial, as LAMMPS `pair_style gran/hooke` computes them
//! with `k_t = 0`, `μ = 0`.
//!
//! For overlapping particles (`|r_ij| < R_i + R_j`, strictly), with `r_ij = r_i − r_j`:
//!
//! ```text
//! F_ij = r_ij · [ k_n (R_i + R_j − r)/r − M_eff γ_n (v_ij · r_ij)/r² ],   M_eff = M_i M_j/(M_i + M_j)
//! ```
//!
//! which is `k_n δ n − M_eff γ_n v_n` of the paper. `limit_damping` drops the pair force when the
//! damping would make it attractive. The expressions follow `PairGranHooke::compute`, except that
//! `1/r`, `1/r²` and `M_eff` come from a single division (LAMMPS takes three): the two engines
//! then differ by rounding and by the order in which pair forces are summed (≈ 1e-15 relative,
//! see the parity tests). The tangential terms LAMMPS still evaluates vanish identically without
//! friction and are not computed, and there are no torques.
//!
//! The virial is tallied per pair, `W_αβ = Σ r_ij,α F_ij,β` in LAMMPS's component order
//! (xx, yy, zz, xy, xz, yz), so `P = W / V` is `compute pressure NULL virial`.
//!
//! Parallel runs split the rows of the half list into contiguous chunks of equal pair counts; each
//! chunk accumulates into its own force buffer and the buffers are added in chunk order, so a run
//! is bitwise reproducible for a given thread count.

use rayon::prelude::*;

use crate::cell::Vector;
use crate::neighbor::NeighborList;

/// One particle as the pair kernel reads it: position, velocity, radius and mass side by side, so
/// that a neighbor costs one cache line (3d).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[repr(C, align(64))]
pub struct Particle<const D: usize> {
    pub x: Vector<D>,
    pub v: Vector<D>,
    pub radius: f64,
    pub mass: f64,
}

/// The contact law's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    pub kn: f64,
    pub gamma_n: f64,
    pub limit_damping: bool,
}

/// What a force evaluation returns besides the forces.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceSums {
    /// Pair virial, LAMMPS order xx, yy, zz, xy, xz, yz (2d: zz, xz, yz stay 0).
    pub virial: [f64; 6],
    /// Number of overlapping pairs (only with statistics on).
    pub contacts: usize,
    /// Largest overlap as a fraction of the smaller diameter (only with statistics on).
    pub max_overlap: f64,
    /// Elastic energy `Σ ½ k_n δ²` of the contacts (only with statistics on): the potential
    /// whose force is the paper's elastic term, minimised by [`crate::dem::minimize`].
    pub energy: f64,
}

impl ForceSums {
    fn add(&mut self, o: &ForceSums) {
        for k in 0..6 {
            self.virial[k] += o.virial[k];
        }
        self.contacts += o.contacts;
        self.max_overlap = self.max_overlap.max(o.max_overlap);
        self.energy += o.energy;
    }
}

/// Scratch memory reused between steps (per-chunk force buffers and row splits).
#[derive(Debug, Default)]
pub struct ForceScratch<const D: usize> {
    buffers: Vec<Vec<Vector<D>>>,
    splits: Vec<usize>,
    split_for: (usize, usize, usize),
}

impl<const D: usize> ForceScratch<D> {
    /// Forgets the row split (call after a neighbor-list rebuild).
    pub fn invalidate(&mut self) {
        self.split_for = (usize::MAX, 0, 0);
    }
}

/// Computes all pair forces into `f` (overwritten) and returns the virial. `shifts[code]` is the
/// current lattice shift of image code `code` of the list. `chunks` ≥ 1 splits the work.
#[allow(clippy::too_many_arguments)]
pub fn compute<const D: usize>(
    law: &ContactLaw,
    p: &[Particle<D>],
    list: &NeighborList<D>,
    codes: &[u8],
    shifts: &[Vector<D>],
    f: &mut [Vector<D>],
    scratch: &mut ForceScratch<D>,
    chunks: usize,
    stats: bool,
) -> ForceSums {
    let n = p.len();
    let (start, nbr) = list.raw();
    let chunks = chunks.max(1).min(n.max(1));
    if chunks == 1 {
        f.iter_mut().for_each(|v| *v = Vector::<D>::zeros());
        return if stats {
            rows::<D, true>(law, p, start, nbr, codes, shifts, 0, n, f)
        } else {
            rows::<D, false>(law, p, start, nbr, codes, shifts, 0, n, f)
        };
    }
    // contiguous row ranges of about equal pair counts
    let key = (n, nbr.len(), chunks);
    if scratch.split_for != key {
        scratch.splits.clear();
        scratch.splits.push(0);
        let total = nbr.len().max(1);
        let mut c = 1;
        for i in 0..n {
            if c < chunks && start[i] as usize * chunks >= c * total {
                scratch.splits.push(i);
                c += 1;
            }
        }
        while scratch.splits.len() < chunks {
            scratch.splits.push(n);
        }
        scratch.splits.push(n);
        scratch.split_for = key;
    }
    scratch.buffers.resize_with(chunks - 1, Vec::new);
    for b in scratch.buffers.iter_mut() {
        b.resize(n, Vector::<D>::zeros());
    }
    let sums: Vec<ForceSums> = {
        let splits = &scratch.splits;
        let mut bufs: Vec<&mut [Vector<D>]> = Vec::with_capacity(chunks);
        bufs.push(&mut *f);
        for b in scratch.buffers.iter_mut() {
            bufs.push(b.as_mut_slice());
        }
        bufs.into_par_iter()
            .enumerate()
            .map(|(c, buf)| {
                buf.iter_mut().for_each(|v| *v = Vector::<D>::zeros());
                let (a, b) = (splits[c], splits[c + 1]);
                if stats {
                    rows::<D, true>(law, p, start, nbr, codes, shifts, a, b, buf)
                } else {
                    rows::<D, false>(law, p, start, nbr, codes, shifts, a, b, buf)
                }
            })
            .collect()
    };
    reduce(f, scratch, chunks);
    let mut total = ForceSums::default();
    for s in &sums {
        total.add(s);
    }
    total
}

/// Adds the chunk buffers of the last pair loop into `f`, in chunk order.
fn reduce<const D: usize>(f: &mut [Vector<D>], scratch: &ForceScratch<D>, chunks: usize) {
    if chunks <= 1 {
        return;
    }
    let bufs = &scratch.buffers[..chunks - 1];
    f.par_chunks_mut(4096).enumerate().for_each(|(k, out)| {
        let off = k * 4096;
        let len = out.len();
        for b in bufs {
            for (o, v) in out.iter_mut().zip(&b[off..off + len]) {
                *o += *v;
            }
        }
    });
}

/// The pair loop over rows `a..b`, accumulating into `f` (which must start at zero for the
/// rows' particles and for every neighbor they touch).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn rows<const D: usize, const STATS: bool>(
    law: &ContactLaw,
    p: &[Particle<D>],
    start: &[u32],
    nbr: &[u32],
    codes: &[u8],
    shifts: &[Vector<D>],
    a: usize,
    b: usize,
    f: &mut [Vector<D>],
) -> ForceSums {
    let kn = law.kn;
    let gamman = law.gamma_n;
    let limit = law.limit_damping;
    let mut w = [0.0f64; 6];
    let mut contacts = 0usize;
    let mut max_overlap = 0.0f64;
    let mut energy = 0.0f64;
    for i in a..b {
        let pi = p[i];
        let xi = pi.x;
        let vi = pi.v;
        let radi = pi.radius;
        let mi = pi.mass;
        let mut fi = Vector::<D>::zeros();
        let (k0, k1) = (start[i] as usize, start[i + 1] as usize);
        for k in k0..k1 {
            let j = nbr[k] as usize;
            let pj = &p[j];
            // the ghost image of j, shifted as LAMMPS's forward communication does
            let xj = pj.x + shifts[codes[k] as usize];
            let del = xi - xj;
            let mut rsq = del[0] * del[0];
            for c in 1..D {
                rsq += del[c] * del[c];
            }
            let radsum = radi + pj.radius;
            if rsq < radsum * radsum {
                let r = rsq.sqrt();
                let vr = vi - pj.v;
                let mut vnnr = vr[0] * del[0];
                for c in 1..D {
                    vnnr += vr[c] * del[c];
                }
                // one division for 1/r and M_eff/r: q = 1/((m_i + m_j) r)
                let mj = pj.mass;
                let q = 1.0 / ((mi + mj) * r);
                let rinv = (mi + mj) * q;
                let meff_rinv = mi * mj * q;
                let damp = meff_rinv * gamman * vnnr * rinv;
                let mut ccel = kn * (radsum - r) * rinv - damp;
                if limit && ccel < 0.0 {
                    ccel = 0.0;
                }
                let fv = del * ccel;
                fi += fv;
                f[j] -= fv;
                w[0] += del[0] * fv[0];
                w[1] += del[1] * fv[1];
                w[3] += del[0] * fv[1];
                if D == 3 {
                    w[2] += del[2] * fv[2];
                    w[4] += del[0] * fv[2];
                    w[5] += del[1] * fv[2];
                }
                if STATS {
                    contacts += 1;
                    energy += 0.5 * kn * (radsum - r) * (radsum - r);
                    let ov = (radsum - r) / (2.0 * radi.min(pj.radius));
                    max_overlap = max_overlap.max(ov);
                }
            }
        }
        f[i] += fi;
    }
    ForceSums {
        virial: w,
        contacts,
        max_overlap,
        energy,
    }
}
