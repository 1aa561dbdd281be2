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
//! A listed pair overlaps or not: in a dense packing that is close to a coin toss, and a
//! mispredicted branch per pair then costs more than the force itself. So the pair loop has two
//! forms with the same arithmetic in the same order (bitwise the same forces): one branches on the
//! overlap, the other first keeps the overlapping pairs of a block of neighbors without a branch
//! and then computes their forces. Which is faster depends on the state, so the two are timed
//! against each other now and then during a run and the faster is used (`LoopChoice`).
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
    choice: LoopChoice,
}

impl<const D: usize> ForceScratch<D> {
    /// Forgets the row split (call after a neighbor-list rebuild).
    pub fn invalidate(&mut self) {
        self.split_for = (usize::MAX, 0, 0);
    }
}

/// Chooses between the two pair loops by timing them. They give the same forces to the last bit,
/// so the choice moves only the wall time. Which is faster depends on the state, not on anything
/// cheap to read from it: on the 20,000-particle packings of docs/BENCHMARKS.md ("Two passes
/// over a row") the two-pass loop is 17–20 % faster in the dense 3d packing, 4–7 % slower in the
/// same packing mid-compression at the same fraction of overlapping pairs, and 5–20 % slower in
/// 2d. A jam passes through both kinds of state, so the choice is renewed every [`RETUNE`]
/// evaluations after [`TRIALS`] timed evaluations of each loop, alternating, the faster by its
/// best time kept.
#[derive(Debug, Default)]
struct LoopChoice {
    /// Evaluations since the last renewal began.
    since: u32,
    /// Best time of each loop (branching, two-pass) in the current trials, in seconds.
    best: [f64; 2],
    two_pass: bool,
}

/// Timed evaluations of each loop per renewal.
const TRIALS: u32 = 4;

/// Evaluations between renewals of the choice.
const RETUNE: u32 = 2000;

impl LoopChoice {
    /// Whether the next evaluation takes the two-pass loop.
    fn next(&mut self) -> bool {
        if self.since == 0 {
            self.best = [f64::INFINITY; 2];
        }
        match self.trial() {
            Some(two_pass) => two_pass,
            None => self.two_pass,
        }
    }

    /// The loop the current evaluation tries, where it is one of the timed trials.
    fn trial(&self) -> Option<bool> {
        (self.since < 2 * TRIALS).then_some(self.since % 2 == 1)
    }

    /// Records the time of the evaluation [`LoopChoice::next`] chose the loop for.
    fn done(&mut self, seconds: f64) {
        if let Some(two_pass) = self.trial() {
            let b = &mut self.best[two_pass as usize];
            *b = b.min(seconds);
            if self.since == 2 * TRIALS - 1 {
                self.two_pass = self.best[1] < self.best[0];
            }
        }
        self.since = (self.since + 1) % RETUNE;
    }
}

/// Neighbors screened per pass of the two-pass pair loop.
const BLOCK: usize = 64;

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
    let two_pass = scratch.choice.next();
    let clock = std::time::Instant::now();
    let kernel = |a: usize, b: usize, buf: &mut [Vector<D>]| match (two_pass, stats) {
        (false, false) => rows::<D, false, false>(law, p, start, nbr, codes, shifts, a, b, buf),
        (false, true) => rows::<D, true, false>(law, p, start, nbr, codes, shifts, a, b, buf),
        (true, false) => rows::<D, false, true>(law, p, start, nbr, codes, shifts, a, b, buf),
        (true, true) => rows::<D, true, true>(law, p, start, nbr, codes, shifts, a, b, buf),
    };
    let sums = if chunks == 1 {
        f.iter_mut().for_each(|v| *v = Vector::<D>::zeros());
        kernel(0, n, f)
    } else {
        chunked(f, scratch, chunks, nbr.len(), start, kernel)
    };
    scratch.choice.done(clock.elapsed().as_secs_f64());
    sums
}

/// The pair loop split into `chunks` contiguous row ranges of about equal pair counts, each into
/// its own force buffer, the buffers then added in chunk order.
fn chunked<const D: usize>(
    f: &mut [Vector<D>],
    scratch: &mut ForceScratch<D>,
    chunks: usize,
    pairs: usize,
    start: &[u32],
    kernel: impl Fn(usize, usize, &mut [Vector<D>]) -> ForceSums + Sync,
) -> ForceSums {
    let n = f.len();
    let key = (n, pairs, chunks);
    if scratch.split_for != key {
        scratch.splits.clear();
        scratch.splits.push(0);
        let total = pairs.max(1);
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
                kernel(splits[c], splits[c + 1], buf)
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
/// rows' particles and for every neighbor they touch). `TWO_PASS` screens each block of a row's
/// neighbors for overlaps before computing forces; the forces are the same either way.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn rows<const D: usize, const STATS: bool, const TWO_PASS: bool>(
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
    let mut pair = PairSums::<D>::new(law);
    let mut hits = [(0u32, 0.0f64, Vector::<D>::zeros()); BLOCK];
    for i in a..b {
        let pi = &p[i];
        let mut fi = Vector::<D>::zeros();
        let (k0, k1) = (start[i] as usize, start[i + 1] as usize);
        if TWO_PASS {
            let mut k = k0;
            while k < k1 {
                let end = (k + BLOCK).min(k1);
                let mut m = 0;
                for kk in k..end {
                    let j = nbr[kk];
                    let (rsq, del, overlap) =
                        separation(pi, &p[j as usize], &shifts[codes[kk] as usize]);
                    hits[m] = (j, rsq, del);
                    m += overlap as usize;
                }
                for &(j, rsq, del) in &hits[..m] {
                    pair.contact::<STATS>(
                        pi,
                        &p[j as usize],
                        rsq,
                        del,
                        &mut fi,
                        &mut f[j as usize],
                    );
                }
                k = end;
            }
        } else {
            for k in k0..k1 {
                let j = nbr[k] as usize;
                let (rsq, del, overlap) = separation(pi, &p[j], &shifts[codes[k] as usize]);
                if overlap {
                    pair.contact::<STATS>(pi, &p[j], rsq, del, &mut fi, &mut f[j]);
                }
            }
        }
        f[i] += fi;
    }
    pair.sums()
}

/// `|r_ij|²`, `r_ij` to the ghost image of j (shifted as LAMMPS's forward communication does),
/// and whether the two overlap.
#[inline(always)]
fn separation<const D: usize>(
    pi: &Particle<D>,
    pj: &Particle<D>,
    shift: &Vector<D>,
) -> (f64, Vector<D>, bool) {
    let del = pi.x - (pj.x + shift);
    let mut rsq = del[0] * del[0];
    for c in 1..D {
        rsq += del[c] * del[c];
    }
    let radsum = pi.radius + pj.radius;
    (rsq, del, rsq < radsum * radsum)
}

/// The sums one pair loop accumulates, and the force of one overlapping pair.
struct PairSums<const D: usize> {
    kn: f64,
    gamma_n: f64,
    limit: bool,
    w: [f64; 6],
    contacts: usize,
    max_overlap: f64,
    energy: f64,
}

impl<const D: usize> PairSums<D> {
    fn new(law: &ContactLaw) -> Self {
        PairSums {
            kn: law.kn,
            gamma_n: law.gamma_n,
            limit: law.limit_damping,
            w: [0.0; 6],
            contacts: 0,
            max_overlap: 0.0,
            energy: 0.0,
        }
    }

    /// Adds the force of the overlapping pair (i, j) to `fi` and its reaction to `fj`.
    #[inline(always)]
    fn contact<const STATS: bool>(
        &mut self,
        pi: &Particle<D>,
        pj: &Particle<D>,
        rsq: f64,
        del: Vector<D>,
        fi: &mut Vector<D>,
        fj: &mut Vector<D>,
    ) {
        let radsum = pi.radius + pj.radius;
        let r = rsq.sqrt();
        let vr = pi.v - pj.v;
        let mut vnnr = vr[0] * del[0];
        for c in 1..D {
            vnnr += vr[c] * del[c];
        }
        // one division for 1/r and M_eff/r: q = 1/((m_i + m_j) r)
        let (mi, mj) = (pi.mass, pj.mass);
        let q = 1.0 / ((mi + mj) * r);
        let rinv = (mi + mj) * q;
        let meff_rinv = mi * mj * q;
        let damp = meff_rinv * self.gamma_n * vnnr * rinv;
        let mut ccel = self.kn * (radsum - r) * rinv - damp;
        if self.limit && ccel < 0.0 {
            ccel = 0.0;
        }
        let fv = del * ccel;
        *fi += fv;
        *fj -= fv;
        let w = &mut self.w;
        w[0] += del[0] * fv[0];
        w[1] += del[1] * fv[1];
        w[3] += del[0] * fv[1];
        if D == 3 {
            w[2] += del[2] * fv[2];
            w[4] += del[0] * fv[2];
            w[5] += del[1] * fv[2];
        }
        if STATS {
            self.contacts += 1;
            self.energy += 0.5 * self.kn * (radsum - r) * (radsum - r);
            let ov = (radsum - r) / (2.0 * pi.radius.min(pj.radius));
            self.max_overlap = self.max_overlap.max(ov);
        }
    }

    fn sums(self) -> ForceSums {
        ForceSums {
            virial: self.w,
            contacts: self.contacts,
            max_overlap: self.max_overlap,
            energy: self.energy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;
    use crate::dem::domain::Domain;
    use crate::neighbor::NeighborSettings;
    use rand::{Rng, SeedableRng};

    /// A dense, moving, tilted packing of broad sizes: many listed pairs overlap, some do not.
    fn packing<const D: usize>(seed: u64) -> (Cell<D>, Vec<Particle<D>>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let tilts: Vec<f64> = if D == 2 {
            vec![1.5]
        } else {
            vec![1.5, -0.7, 0.9]
        };
        let cell = Cell::<D>::new(Vector::<D>::zeros(), Vector::<D>::repeat(12.0), &tilts).unwrap();
        let p = (0..if D == 2 { 300 } else { 900 })
            .map(|_| {
                let d: f64 = rng.random_range(1.0..4.0);
                Particle {
                    x: cell.to_cartesian(&Vector::<D>::from_fn(|_, _| rng.random_range(0.0..1.0))),
                    v: Vector::<D>::from_fn(|_, _| rng.random_range(-0.1..0.1)),
                    radius: 0.5 * d,
                    mass: d * d,
                }
            })
            .collect();
        (cell, p)
    }

    fn forces<const D: usize, const TWO_PASS: bool>(
        cell: &Cell<D>,
        p: &[Particle<D>],
    ) -> (Vec<Vector<D>>, ForceSums) {
        let law = ContactLaw {
            kn: 1.0,
            gamma_n: 0.5,
            limit_damping: true,
        };
        let x: Vec<Vector<D>> = p.iter().map(|q| q.x).collect();
        let d: Vec<f64> = p.iter().map(|q| 2.0 * q.radius).collect();
        let list = NeighborList::build(cell, &x, &d, NeighborSettings::default()).unwrap();
        let codes = list.image_codes().unwrap().to_vec();
        let dom = Domain::from_cell(cell);
        let shifts: Vec<Vector<D>> = (0..NeighborList::<D>::image_code_count())
            .map(|c| dom.shift(&list.image_code(c as u8)))
            .collect();
        let (start, nbr) = list.raw();
        // rows longer than a block, so the screening crosses block boundaries
        assert!(start.windows(2).any(|w| (w[1] - w[0]) as usize > BLOCK));
        let mut f = vec![Vector::<D>::zeros(); p.len()];
        let sums =
            rows::<D, true, TWO_PASS>(&law, p, start, nbr, &codes, &shifts, 0, p.len(), &mut f);
        (f, sums)
    }

    fn both_forms_agree<const D: usize>() {
        let (cell, p) = packing::<D>(3);
        let (f1, s1) = forces::<D, false>(&cell, &p);
        let (f2, s2) = forces::<D, true>(&cell, &p);
        assert!(
            s1.contacts > 200,
            "{} contacts: the packing is not dense",
            s1.contacts
        );
        // the same arithmetic in the same order: equal to the last bit
        assert_eq!(f1, f2);
        assert_eq!(s1, s2);
        // and the forces of a closed system add up to zero
        let net = f1.iter().fold(Vector::<D>::zeros(), |a, b| a + b);
        let scale = f1.iter().map(|v| v.norm()).fold(0.0, f64::max);
        assert!(
            net.norm() < 1e-12 * scale * p.len() as f64,
            "net force {net:?}"
        );
    }

    #[test]
    fn the_faster_loop_is_kept_until_the_next_trials() {
        let mut c = LoopChoice::default();
        // trials alternate, starting with the branching loop; the two-pass one is faster here
        for k in 0..2 * TRIALS {
            let two_pass = c.next();
            assert_eq!(c.trial(), Some(two_pass));
            assert_eq!(two_pass, k % 2 == 1);
            c.done(if two_pass { 1.0 } else { 1.2 + k as f64 });
        }
        for _ in 2 * TRIALS..RETUNE {
            assert!(c.next());
            assert_eq!(c.trial(), None);
            c.done(9.0);
        }
        // the state changed: the next trials find the branching loop faster and switch
        for _ in 0..2 * TRIALS {
            let two_pass = c.next();
            assert_eq!(c.trial(), Some(two_pass));
            c.done(if two_pass { 2.0 } else { 1.0 });
        }
        assert!(!c.next());
        assert_eq!(c.trial(), None);
    }

    #[test]
    fn the_two_pair_loops_give_the_same_forces_2d() {
        both_forms_agree::<2>();
    }

    #[test]
    fn the_two_pair_loops_give_the_same_forces_3d() {
        both_forms_agree::<3>();
    }
}
