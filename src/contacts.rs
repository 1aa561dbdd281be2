//! Contacts, rattlers and packing statistics of a jammed packing.
//!
//! **Contacts.** Particles `i` and `j` touch when their overlap
//! `δᵢⱼ = (Dᵢ + Dⱼ)/2 − |rᵢⱼ|` exceeds a tolerance `tol` (default 0, strict: exactly touching
//! spheres carry no force under a Hookean law, and LAMMPS `compute rattlers/atom` uses the same
//! strict test `r² < (Rᵢ + Rⱼ)²`). `rᵢⱼ` is the minimum image in the triclinic cell. Candidate
//! pairs come from the size-aware [`crate::neighbor`] list with skin 0 (or `−tol` when a
//! negative tolerance asks for near-contacts), so building the network costs `O(N log λ)`; an
//! engine that already holds a valid Verlet list passes it instead
//! ([`ContactNetwork::from_neighbor_list`]).
//! Note that LAMMPS `compute contact/atom` counts `r ≤ Rᵢ + Rⱼ`, i.e. it also counts exactly
//! touching pairs; the two agree on any packing without pairs at `δ = 0` to round-off.
//!
//! **Rattlers.** A frictionless particle needs at least `d + 1` contacts with mechanically
//! stable particles to be held in place. Rattlers are found by iterating "fewer than `zmin`
//! contacts with non-rattlers" to its fixed point, which is the complement of the `zmin`-core of
//! the contact graph. LAMMPS `compute rattlers/atom` reaches it by Jacobi sweeps (each sweep
//! recounts all contacts among current non-rattlers), which needs as many sweeps as the longest
//! removal cascade; here a single worklist peel removes each particle once and decrements its
//! neighbours' live counts, in `O(N + contacts)`. The `k`-core is unique, so the result does not
//! depend on particle order. The peel also records in which Jacobi sweep each rattler would
//! have been flagged ([`Rattlers::sweeps`]), so one knows how many tries LAMMPS needs.
//!
//! **Hemisphere diagnostic (opt-in).** Counting is necessary, not sufficient: a particle whose
//! contact normals all lie in one closed hemisphere cannot balance purely repulsive forces
//! (Stiemke's alternative: positive forces with `Σ fₖ nₖ = 0` exist only if no `u ≠ 0` has
//! `u·nₖ ≥ 0` for all `k`). In 2d this is "largest angular gap between contacts ≥ π"; in 3d an
//! exact test reduces to 2d: if a closed hemisphere holds all normals, one with some normal
//! `nₐ` on its boundary does too, so for each `a` the normals projected on the plane `⊥ nₐ`
//! must fit a closed half-plane. [`Hemisphere`] reports how many non-rattlers pass the count but
//! fail this test.
//!
//! **Statistics** ([`PackingStats`]): `φ_R` (rattler number fraction), `ρ = Σ k_d Dᵈ / V` and
//! `ρ_NR` (non-rattlers only), the mean contact numbers `Z = 2N_c/N` and `Z_NR = 2N_c,NR/N_NR`,
//! the isostatic count `d(N_NR − 1) + 1` against the backbone's contacts `N_c,NR`, the rattler
//! fraction per diameter bin and the sensitivity of `φ_R` to the overlap tolerance.

use rayon::prelude::*;
use serde::Serialize;

use crate::cell::Vector;
use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;
use crate::psd::unit_diameter_volume;

/// The overlap tolerances of the sensitivity scan (σ units).
pub const DEFAULT_TOLERANCE_SCAN: [f64; 3] = [0.0, 1e-12, 1e-9];

/// The contact graph of a packing: every pair with overlap `δ > tol`, as a symmetric
/// adjacency in compressed rows plus the list of pairs with their overlaps.
#[derive(Clone, Debug)]
pub struct ContactNetwork {
    tol: f64,
    n: usize,
    /// Pairs `(i, j)` with `i < j`, each once.
    pairs: Vec<[u32; 2]>,
    /// Overlap `δ` of each pair.
    overlaps: Vec<f64>,
    start: Vec<u32>,
    adjacency: Vec<u32>,
}

impl ContactNetwork {
    /// Finds every contact of `packing` with overlap `δ > tol` (minimum image in its cell).
    pub fn compute<const D: usize>(packing: &Packing<D>, tol: f64) -> Result<Self> {
        if !tol.is_finite() {
            return Err(Error::Param(format!(
                "overlap tolerance {tol} is not a number; use 0 (strict, as LAMMPS) or a small \
                 value such as 1e-12"
            )));
        }
        let n = packing.len();
        if packing.diameters.len() != n {
            return Err(Error::Geometry(
                "packing has different numbers of positions and diameters".into(),
            ));
        }
        if let Some(i) = packing
            .diameters
            .iter()
            .position(|d| !(d.is_finite() && *d > 0.0))
        {
            return Err(Error::Geometry(format!(
                "particle id {} has diameter {}; diameters must be positive and finite",
                packing.ids.get(i).copied().unwrap_or(i as u64 + 1),
                packing.diameters[i]
            )));
        }
        if let Some(i) = packing
            .positions
            .iter()
            .position(|r| r.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::Geometry(format!(
                "particle id {} has a non-finite position",
                packing.ids.get(i).copied().unwrap_or(i as u64 + 1)
            )));
        }
        let settings = NeighborSettings {
            skin: (-tol).max(0.0),
            collection_ratio: 2.0,
        };
        let nl = NeighborList::build(
            &packing.cell,
            &packing.positions,
            &packing.diameters,
            settings,
        )?;
        Ok(Self::collect(packing, &nl, tol))
    }

    /// The contacts `δ > tol` among the pairs of an existing neighbor list (e.g. the DEM's
    /// Verlet list), without a new search. The list must still cover the packing: built with a
    /// skin of at least `−tol` and not yet in need of a rebuild for these positions and cell (a
    /// list with skin 0 must have been built for exactly these positions).
    pub fn from_neighbor_list<const D: usize>(
        packing: &Packing<D>,
        nl: &NeighborList<D>,
        tol: f64,
    ) -> Result<Self> {
        let n = packing.len();
        if nl.len() != n {
            return Err(Error::Param(format!(
                "the neighbor list has {} particles, the packing {n}",
                nl.len()
            )));
        }
        if !(tol.is_finite() && nl.settings().skin >= -tol) {
            return Err(Error::Param(format!(
                "a neighbor list with skin {} cannot hold every pair with δ > {tol}; build it \
                 with a skin of at least {}",
                nl.settings().skin,
                (-tol).max(0.0)
            )));
        }
        // a skin-0 list allows no motion at all (`needs_rebuild` is always true): it is taken
        // as built for these very positions
        if nl.settings().skin > 0.0 && nl.needs_rebuild(&packing.cell, &packing.positions) {
            return Err(Error::Param(
                "the particles moved too far since the neighbor list was built; rebuild it \
                 before counting contacts"
                    .into(),
            ));
        }
        Ok(Self::collect(packing, nl, tol))
    }

    /// Keeps the listed pairs with `δ > tol`.
    fn collect<const D: usize>(packing: &Packing<D>, nl: &NeighborList<D>, tol: f64) -> Self {
        let n = packing.len();
        let cell = &packing.cell;
        let pos = &packing.positions;
        let dia = &packing.diameters;
        // rows in parallel chunks; each keeps (i, j, δ) of its accepted candidates
        let chunk = 8192;
        let found: Vec<(Vec<[u32; 2]>, Vec<f64>)> = (0..n)
            .collect::<Vec<_>>()
            .par_chunks(chunk)
            .map(|rows| {
                let mut pairs = Vec::new();
                let mut ov = Vec::new();
                for &i in rows {
                    for &j in nl.of(i) {
                        let j = j as usize;
                        let reach = 0.5 * (dia[i] + dia[j]) - tol;
                        if reach <= 0.0 {
                            continue;
                        }
                        let dr = cell.minimum_image(&(pos[j] - pos[i]));
                        let r2 = dr.norm_squared();
                        if r2 < reach * reach {
                            let (a, b) = if i < j { (i, j) } else { (j, i) };
                            pairs.push([a as u32, b as u32]);
                            ov.push(0.5 * (dia[i] + dia[j]) - r2.sqrt());
                        }
                    }
                }
                (pairs, ov)
            })
            .collect();
        let total: usize = found.iter().map(|f| f.0.len()).sum();
        let mut pairs = Vec::with_capacity(total);
        let mut overlaps = Vec::with_capacity(total);
        for (p, o) in found {
            pairs.extend_from_slice(&p);
            overlaps.extend_from_slice(&o);
        }
        Self::assemble(n, tol, pairs, overlaps)
    }

    /// A network of `n` particles from contacts found elsewhere (e.g. an engine's own contact
    /// loop): each pair `[i, j]` once, `i ≠ j`, with its overlap; `tol` records the criterion.
    pub fn from_pairs(
        n: usize,
        tol: f64,
        pairs: Vec<[u32; 2]>,
        overlaps: Vec<f64>,
    ) -> Result<Self> {
        if pairs.len() != overlaps.len() {
            return Err(Error::Param(format!(
                "{} pairs but {} overlaps",
                pairs.len(),
                overlaps.len()
            )));
        }
        if let Some(p) = pairs
            .iter()
            .find(|p| p[0] == p[1] || p[0] as usize >= n || p[1] as usize >= n)
        {
            return Err(Error::Param(format!(
                "contact {p:?} is not a pair of distinct particles among {n}"
            )));
        }
        let pairs = pairs
            .into_iter()
            .map(|p| [p[0].min(p[1]), p[0].max(p[1])])
            .collect();
        Ok(Self::assemble(n, tol, pairs, overlaps))
    }

    /// Builds the network from a checked pair list (each pair once, any order).
    fn assemble(n: usize, tol: f64, pairs: Vec<[u32; 2]>, overlaps: Vec<f64>) -> Self {
        let mut start = vec![0u32; n + 1];
        for p in &pairs {
            start[p[0] as usize + 1] += 1;
            start[p[1] as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill: Vec<u32> = start[..n].to_vec();
        let mut adjacency = vec![0u32; 2 * pairs.len()];
        for p in &pairs {
            let (a, b) = (p[0] as usize, p[1] as usize);
            adjacency[fill[a] as usize] = p[1];
            fill[a] += 1;
            adjacency[fill[b] as usize] = p[0];
            fill[b] += 1;
        }
        ContactNetwork {
            tol,
            n,
            pairs,
            overlaps,
            start,
            adjacency,
        }
    }

    /// The same network keeping only contacts with `δ > tol` (`tol` at least the tolerance this
    /// one was built with), without a new neighbor search.
    pub fn with_tolerance(&self, tol: f64) -> Result<Self> {
        if !(tol.is_finite() && tol >= self.tol) {
            return Err(Error::Param(format!(
                "tolerance {tol} is below the {} this network was built with; rebuild it with \
                 ContactNetwork::compute",
                self.tol
            )));
        }
        let (pairs, overlaps): (Vec<[u32; 2]>, Vec<f64>) = self
            .pairs
            .iter()
            .zip(&self.overlaps)
            .filter(|(_, &d)| d > tol)
            .map(|(p, d)| (*p, *d))
            .unzip();
        Ok(Self::assemble(self.n, tol, pairs, overlaps))
    }

    /// The overlap tolerance: contacts have `δ > tol`.
    pub fn tol(&self) -> f64 {
        self.tol
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.n
    }
    /// True for an empty packing.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// Number of contacts `N_c` (each pair once).
    pub fn contact_count(&self) -> usize {
        self.pairs.len()
    }
    /// The contacts `(i, j)`, `i < j`, each once.
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }
    /// Overlap `δ` of each pair of [`ContactNetwork::pairs`].
    pub fn overlaps(&self) -> &[f64] {
        &self.overlaps
    }
    /// The particles touching `i`.
    #[inline]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.adjacency[self.start[i] as usize..self.start[i + 1] as usize]
    }
    /// Number of contacts of `i`.
    #[inline]
    pub fn degree(&self, i: usize) -> usize {
        (self.start[i + 1] - self.start[i]) as usize
    }
    /// Contact number of every particle (what LAMMPS `compute contact/atom` reports).
    pub fn degrees(&self) -> Vec<u32> {
        self.start.windows(2).map(|w| w[1] - w[0]).collect()
    }
}

/// Rattlers: particles outside the `zmin`-core of the contact graph.
#[derive(Clone, Debug)]
pub struct Rattlers {
    zmin: usize,
    flags: Vec<bool>,
    /// Jacobi sweep in which each rattler would be flagged (1-based); 0 for non-rattlers.
    sweep: Vec<u32>,
    /// Contacts of each particle with non-rattlers.
    backbone_degree: Vec<u32>,
    count: usize,
    backbone_contacts: usize,
    sweeps: u32,
}

impl Rattlers {
    /// Peels the network: repeatedly removes particles with fewer than `zmin` contacts among
    /// the particles not yet removed (`zmin = d + 1` for frictionless spheres).
    pub fn compute(network: &ContactNetwork, zmin: usize) -> Self {
        let n = network.len();
        let mut live: Vec<u32> = network.degrees();
        let z = zmin as u32;
        let mut removed = vec![false; n];
        let mut sweep = vec![0u32; n];
        let mut queue: Vec<u32> = Vec::new();
        for i in 0..n {
            if live[i] < z {
                removed[i] = true;
                sweep[i] = 1;
                queue.push(i as u32);
            }
        }
        // FIFO over a growing vector: sweeps come out in non-decreasing order, so a particle
        // whose live count first drops below zmin while its neighbour of sweep s is removed
        // would be flagged by LAMMPS in sweep s + 1.
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head] as usize;
            head += 1;
            for &j in network.neighbors(i) {
                let j = j as usize;
                if removed[j] {
                    continue;
                }
                live[j] -= 1;
                if live[j] < z {
                    removed[j] = true;
                    sweep[j] = sweep[i] + 1;
                    queue.push(j as u32);
                }
            }
        }
        let backbone_degree: Vec<u32> = (0..n)
            .map(|i| {
                network
                    .neighbors(i)
                    .iter()
                    .filter(|&&j| !removed[j as usize])
                    .count() as u32
            })
            .collect();
        let backbone_contacts = network
            .pairs()
            .iter()
            .filter(|p| !removed[p[0] as usize] && !removed[p[1] as usize])
            .count();
        let sweeps = sweep.iter().copied().max().unwrap_or(0);
        Rattlers {
            zmin,
            count: queue.len(),
            flags: removed,
            sweep,
            backbone_degree,
            backbone_contacts,
            sweeps,
        }
    }

    /// The threshold used.
    pub fn zmin(&self) -> usize {
        self.zmin
    }
    /// `true` for rattlers, per particle.
    pub fn flags(&self) -> &[bool] {
        &self.flags
    }
    /// Is particle `i` a rattler?
    pub fn is_rattler(&self, i: usize) -> bool {
        self.flags[i]
    }
    /// Number of rattlers.
    pub fn count(&self) -> usize {
        self.count
    }
    /// Number of non-rattlers `N_NR`.
    pub fn backbone_count(&self) -> usize {
        self.flags.len() - self.count
    }
    /// Contacts among non-rattlers `N_c,NR`.
    pub fn backbone_contacts(&self) -> usize {
        self.backbone_contacts
    }
    /// Contacts of each particle with non-rattlers (≥ zmin for every non-rattler).
    pub fn backbone_degrees(&self) -> &[u32] {
        &self.backbone_degree
    }
    /// The Jacobi sweep (LAMMPS "try") in which each rattler is flagged, 1-based; 0 for
    /// non-rattlers. After `k` sweeps LAMMPS has flagged exactly the particles with
    /// `1 ≤ sweep ≤ k`.
    pub fn sweep_of(&self) -> &[u32] {
        &self.sweep
    }
    /// Number of Jacobi sweeps that flag something: `compute rattlers/atom ... N` converges
    /// silently only with `N > sweeps()` (its last sweep must find no change).
    pub fn sweeps(&self) -> u32 {
        self.sweeps
    }
}

/// Rattler flags of `packing` (true = rattler) with contacts `δ > 0` and the threshold
/// `zmin` (`None` = `d + 1`).
pub fn rattler_flags<const D: usize>(p: &Packing<D>, zmin: Option<usize>) -> Result<Vec<bool>> {
    let net = ContactNetwork::compute(p, 0.0)?;
    Ok(Rattlers::compute(&net, zmin.unwrap_or(D + 1)).flags)
}

/// Hemisphere diagnostic of the non-rattlers.
#[derive(Clone, Debug, Serialize)]
pub struct Hemisphere {
    /// Non-rattlers checked.
    pub checked: usize,
    /// Non-rattlers whose contacts with other non-rattlers all lie in one closed hemisphere
    /// (they pass the count but cannot balance repulsive forces).
    pub failing: usize,
    /// Per-particle: true where the particle passes the count and fails the hemisphere test.
    #[serde(skip)]
    pub fails: Vec<bool>,
}

/// Angular slack under which contact normals on a hemisphere's boundary count as inside it.
const HEMISPHERE_EPS: f64 = 1e-12;

impl Hemisphere {
    /// Tests every non-rattler's contact normals towards other non-rattlers.
    pub fn compute<const D: usize>(
        packing: &Packing<D>,
        network: &ContactNetwork,
        rattlers: &Rattlers,
    ) -> Self {
        let n = packing.len();
        let cell = &packing.cell;
        let fails: Vec<bool> = (0..n)
            .into_par_iter()
            .map_init(Vec::new, |dirs: &mut Vec<Vector<D>>, i| {
                if rattlers.is_rattler(i) {
                    return false;
                }
                dirs.clear();
                for &j in network.neighbors(i) {
                    let j = j as usize;
                    if rattlers.is_rattler(j) {
                        continue;
                    }
                    let dr = cell.minimum_image(&(packing.positions[j] - packing.positions[i]));
                    let norm = dr.norm();
                    if norm > 0.0 {
                        dirs.push(dr / norm);
                    }
                }
                in_closed_hemisphere(dirs)
            })
            .collect();
        Hemisphere {
            checked: rattlers.backbone_count(),
            failing: fails.iter().filter(|&&f| f).count(),
            fails,
        }
    }
}

/// True when all unit vectors `dirs` lie in one closed hemisphere (a closed half-plane in 2d):
/// some `u ≠ 0` has `u · n ≥ 0` for every `n`. Fewer than `d + 1` directions always do.
pub fn in_closed_hemisphere<const D: usize>(dirs: &[Vector<D>]) -> bool {
    if dirs.len() <= D {
        return true;
    }
    match D {
        2 => {
            let mut angles: Vec<f64> = dirs.iter().map(|v| v[1].atan2(v[0])).collect();
            in_closed_half_plane(&mut angles)
        }
        3 => {
            let mut angles = Vec::with_capacity(dirs.len());
            for a in dirs {
                let na = [a[0], a[1], a[2]];
                let (e1, e2) = orthonormal_pair(na);
                angles.clear();
                for b in dirs {
                    let pb = [b[0], b[1], b[2]];
                    let (x, y) = (dot(pb, e1), dot(pb, e2));
                    // normals parallel to nₐ satisfy u·n = 0 for every u ⊥ nₐ
                    if x * x + y * y > 1e-24 {
                        angles.push(y.atan2(x));
                    }
                }
                if in_closed_half_plane(&mut angles) {
                    return true;
                }
            }
            false
        }
        _ => panic!("dimension {D} not supported"),
    }
}

/// True when directions at `angles` fit in a closed half-plane: the largest angular gap
/// between consecutive directions is at least π.
fn in_closed_half_plane(angles: &mut [f64]) -> bool {
    if angles.len() <= 1 {
        return true;
    }
    angles.sort_by(|a, b| a.total_cmp(b));
    let mut gap = 2.0 * std::f64::consts::PI - (angles[angles.len() - 1] - angles[0]);
    for w in angles.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    gap >= std::f64::consts::PI - HEMISPHERE_EPS
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Two unit vectors completing unit `n` to an orthonormal basis.
fn orthonormal_pair(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let t = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let d = dot(t, n);
    let mut e1 = [t[0] - d * n[0], t[1] - d * n[1], t[2] - d * n[2]];
    let l = dot(e1, e1).sqrt();
    e1 = [e1[0] / l, e1[1] / l, e1[2] / l];
    let e2 = [
        n[1] * e1[2] - n[2] * e1[1],
        n[2] * e1[0] - n[0] * e1[2],
        n[0] * e1[1] - n[1] * e1[0],
    ];
    (e1, e2)
}

/// Rattler fraction of one diameter bin.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SizeBin {
    /// Lower diameter edge (inclusive).
    pub d_lo: f64,
    /// Upper diameter edge (exclusive, inclusive for the last bin).
    pub d_hi: f64,
    pub particles: usize,
    pub rattlers: usize,
    /// `rattlers / particles` (NaN for an empty bin).
    pub rattler_fraction: f64,
}

/// Rattler fraction in `bins` logarithmically spaced diameter bins spanning the sample.
pub fn rattler_fraction_by_size(diameters: &[f64], flags: &[bool], bins: usize) -> Vec<SizeBin> {
    let bins = bins.max(1);
    let dmin = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let dmax = diameters.iter().cloned().fold(0.0, f64::max);
    if diameters.is_empty() {
        return Vec::new();
    }
    let span = (dmax / dmin).ln();
    let edge = |k: usize| {
        if k == bins {
            dmax
        } else {
            dmin * (span * k as f64 / bins as f64).exp()
        }
    };
    let mut rows: Vec<SizeBin> = (0..bins)
        .map(|k| SizeBin {
            d_lo: edge(k),
            d_hi: edge(k + 1),
            particles: 0,
            rattlers: 0,
            rattler_fraction: f64::NAN,
        })
        .collect();
    for (d, &r) in diameters.iter().zip(flags) {
        let k = if span > 0.0 {
            (((d / dmin).ln() / span * bins as f64) as usize).min(bins - 1)
        } else {
            0
        };
        rows[k].particles += 1;
        rows[k].rattlers += r as usize;
    }
    for row in &mut rows {
        if row.particles > 0 {
            row.rattler_fraction = row.rattlers as f64 / row.particles as f64;
        }
    }
    rows
}

/// `φ_R` and contact counts at one overlap tolerance.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ToleranceRow {
    pub tol: f64,
    pub contacts: usize,
    pub rattlers: usize,
    pub phi_r: f64,
    pub z_nr: f64,
}

/// Statistics of a packing's contact network and rattlers (the paper's Table 1 columns and the
/// isostaticity check).
#[derive(Clone, Debug, Serialize)]
pub struct PackingStats {
    pub dim: usize,
    /// Number of particles N.
    pub n: usize,
    /// Overlap tolerance of the contacts.
    pub tol: f64,
    /// Rattler threshold (d + 1 unless overridden).
    pub zmin: usize,
    pub rattlers: usize,
    /// Non-rattlers N_NR.
    pub non_rattlers: usize,
    /// Rattler number fraction φ_R.
    pub phi_r: f64,
    /// Packing (volume, area in 2d) fraction ρ = Σ k_d Dᵈ / V.
    pub rho: f64,
    /// ρ of the non-rattlers only.
    pub rho_nr: f64,
    /// Contacts N_c (all particles).
    pub contacts: usize,
    /// Contacts among non-rattlers N_c,NR.
    pub contacts_nr: usize,
    /// Mean contact number 2 N_c / N.
    pub z: f64,
    /// Mean contact number of the backbone 2 N_c,NR / N_NR (→ 2d at isostaticity).
    pub z_nr: f64,
    /// Isostatic count d (N_NR − 1) + 1 (0 without a backbone).
    pub isostatic_contacts: usize,
    /// N_c,NR − isostatic count (≥ 0 for a rigid, jammed backbone).
    pub excess_contacts: i64,
    /// Jacobi sweeps the LAMMPS iteration needs (it converges silently with more tries).
    pub peel_sweeps: u32,
    pub max_overlap: f64,
    pub mean_overlap: f64,
    pub size_bins: Vec<SizeBin>,
    pub tolerance_scan: Vec<ToleranceRow>,
    /// Present when the hemisphere diagnostic was requested.
    pub hemisphere: Option<Hemisphere>,
}

impl PackingStats {
    /// Statistics from a computed network and its rattlers. `size_bins` is the number of
    /// logarithmic diameter bins; `scan` lists extra tolerances (each at least the network's).
    pub fn compute<const D: usize>(
        packing: &Packing<D>,
        network: &ContactNetwork,
        rattlers: &Rattlers,
        size_bins: usize,
        scan: &[f64],
    ) -> Result<Self> {
        let n = packing.len();
        let k = unit_diameter_volume(D);
        let v = packing.cell.volume();
        let vol = |d: f64| k * d.powi(D as i32);
        let rho = packing.diameters.iter().map(|&d| vol(d)).sum::<f64>() / v;
        let rho_nr = packing
            .diameters
            .iter()
            .zip(rattlers.flags())
            .filter(|(_, &r)| !r)
            .map(|(&d, _)| vol(d))
            .sum::<f64>()
            / v;
        let nr = rattlers.backbone_count();
        let ncnr = rattlers.backbone_contacts();
        let iso = if nr > 0 { D * (nr - 1) + 1 } else { 0 };
        let ov = network.overlaps();
        let mut tolerance_scan = Vec::with_capacity(scan.len());
        for &t in scan {
            let net = if t == network.tol() {
                network.clone()
            } else {
                network.with_tolerance(t)?
            };
            let r = Rattlers::compute(&net, rattlers.zmin());
            tolerance_scan.push(ToleranceRow {
                tol: t,
                contacts: net.contact_count(),
                rattlers: r.count(),
                phi_r: ratio(r.count(), n),
                z_nr: 2.0 * ratio(r.backbone_contacts(), r.backbone_count()),
            });
        }
        Ok(PackingStats {
            dim: D,
            n,
            tol: network.tol(),
            zmin: rattlers.zmin(),
            rattlers: rattlers.count(),
            non_rattlers: nr,
            phi_r: ratio(rattlers.count(), n),
            rho,
            rho_nr,
            contacts: network.contact_count(),
            contacts_nr: ncnr,
            z: 2.0 * ratio(network.contact_count(), n),
            z_nr: 2.0 * ratio(ncnr, nr),
            isostatic_contacts: iso,
            excess_contacts: ncnr as i64 - iso as i64,
            peel_sweeps: rattlers.sweeps(),
            max_overlap: ov.iter().cloned().fold(f64::NAN, f64::max),
            mean_overlap: if ov.is_empty() {
                f64::NAN
            } else {
                ov.iter().sum::<f64>() / ov.len() as f64
            },
            size_bins: rattler_fraction_by_size(&packing.diameters, rattlers.flags(), size_bins),
            tolerance_scan,
            hemisphere: None,
        })
    }

    /// Human-readable summary (what `powerjam rattlers` prints).
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}d packing: N = {}, contacts δ > {:e}, rattler threshold zmin = {}",
            self.dim, self.n, self.tol, self.zmin
        );
        let _ = writeln!(
            s,
            "  rattlers        {:>10}   φ_R  = {:.6}",
            self.rattlers, self.phi_r
        );
        let _ = writeln!(
            s,
            "  non-rattlers    {:>10}   (found in {} Jacobi sweeps; LAMMPS needs ntries ≥ {})",
            self.non_rattlers,
            self.peel_sweeps,
            self.peel_sweeps + 1
        );
        let _ = writeln!(
            s,
            "  ρ = {:.6}   ρ_NR = {:.6}   (k_d Dᵈ / V)",
            self.rho, self.rho_nr
        );
        let _ = writeln!(
            s,
            "  contacts N_c = {}   Z = {:.4}   backbone N_c,NR = {}   Z_NR = {:.4} (2d = {})",
            self.contacts,
            self.z,
            self.contacts_nr,
            self.z_nr,
            2 * self.dim
        );
        let _ = writeln!(
            s,
            "  isostatic count d(N_NR − 1) + 1 = {}   excess N_c,NR − iso = {}",
            self.isostatic_contacts, self.excess_contacts
        );
        if self.excess_contacts < 0 && self.non_rattlers > 0 {
            let _ = writeln!(
                s,
                "  the backbone is hypostatic: it cannot be rigid, so the packing is not jammed \
                 yet (relax it further) or --tol is too strict"
            );
        }
        let _ = writeln!(
            s,
            "  overlaps: max {:.4e}, mean {:.4e}",
            self.max_overlap, self.mean_overlap
        );
        if let Some(h) = &self.hemisphere {
            let _ = writeln!(
                s,
                "  hemisphere test: {} of {} non-rattlers pass the count but have all backbone \
                 contacts in one closed hemisphere",
                h.failing, h.checked
            );
        }
        if !self.tolerance_scan.is_empty() {
            let _ = writeln!(s, "  sensitivity to the overlap tolerance:");
            let _ = writeln!(
                s,
                "  {:>10} {:>10} {:>10} {:>10} {:>8}",
                "tol", "contacts", "rattlers", "φ_R", "Z_NR"
            );
            for r in &self.tolerance_scan {
                let _ = writeln!(
                    s,
                    "  {:>10.0e} {:>10} {:>10} {:>10.6} {:>8.4}",
                    r.tol, r.contacts, r.rattlers, r.phi_r, r.z_nr
                );
            }
        }
        if !self.size_bins.is_empty() {
            let _ = writeln!(s, "  rattler fraction by diameter:");
            let _ = writeln!(
                s,
                "  {:>9} {:>9} {:>10} {:>10} {:>9}",
                "D_lo", "D_hi", "particles", "rattlers", "fraction"
            );
            for b in &self.size_bins {
                let _ = writeln!(
                    s,
                    "  {:>9.4} {:>9.4} {:>10} {:>10} {:>9.4}",
                    b.d_lo, b.d_hi, b.particles, b.rattlers, b.rattler_fraction
                );
            }
        }
        s
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;
    use rand::{Rng, SeedableRng};

    /// Brute-force contacts over explicit images.
    fn brute_contacts<const D: usize>(p: &Packing<D>, tol: f64) -> Vec<[u32; 2]> {
        let mut out = Vec::new();
        let shifts: Vec<[i32; D]> = (0..5usize.pow(D as u32))
            .map(|k| {
                let mut s = [0i32; D];
                let mut m = k;
                for v in s.iter_mut() {
                    *v = (m % 5) as i32 - 2;
                    m /= 5;
                }
                s
            })
            .collect();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let r = 0.5 * (p.diameters[i] + p.diameters[j]);
                let best = shifts
                    .iter()
                    .map(|s| (p.cell.unwrap(&p.positions[j], s) - p.positions[i]).norm())
                    .fold(f64::INFINITY, f64::min);
                if r - best > tol {
                    out.push([i as u32, j as u32]);
                }
            }
        }
        out
    }

    /// Reference Jacobi iteration as LAMMPS performs it: returns flags after `tries` sweeps.
    fn jacobi(net: &ContactNetwork, zmin: usize, tries: usize) -> (Vec<bool>, usize) {
        let n = net.len();
        let mut r = vec![false; n];
        for t in 0..tries {
            let mut c = vec![0usize; n];
            for p in net.pairs() {
                let (a, b) = (p[0] as usize, p[1] as usize);
                if !r[a] && !r[b] {
                    c[a] += 1;
                    c[b] += 1;
                }
            }
            let mut changed = false;
            for i in 0..n {
                if !r[i] && c[i] < zmin {
                    r[i] = true;
                    changed = true;
                }
            }
            if !changed {
                return (r, t);
            }
        }
        (r, tries)
    }

    fn random_packing<const D: usize>(seed: u64, n: usize, tilts: &[f64]) -> Packing<D> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let law = crate::psd::PowerLaw::new(3.0, 4.0).unwrap();
        let d = law.sample(n, &mut rng);
        let side = if D == 2 { 26.0 } else { 11.0 };
        let cell =
            Cell::<D>::new(Vector::<D>::repeat(-1.0), Vector::<D>::repeat(side), tilts).unwrap();
        let pos = (0..n)
            .map(|_| cell.to_cartesian(&Vector::<D>::from_fn(|_, _| rng.random_range(-0.3..1.3))))
            .collect();
        Packing::new(cell, pos, d)
    }

    #[test]
    fn contacts_match_brute_force_over_images() {
        let p2 = random_packing::<2>(1, 500, &[9.0]);
        let p3 = random_packing::<3>(2, 500, &[3.0, -4.0, 2.5]);
        for tol in [0.0, 0.05, -0.05] {
            let n2 = ContactNetwork::compute(&p2, tol).unwrap();
            let mut got: Vec<_> = n2.pairs().to_vec();
            got.sort();
            assert_eq!(got, brute_contacts(&p2, tol), "2d tol {tol}");
            let n3 = ContactNetwork::compute(&p3, tol).unwrap();
            let mut got: Vec<_> = n3.pairs().to_vec();
            got.sort();
            assert_eq!(got, brute_contacts(&p3, tol), "3d tol {tol}");
            assert!(
                got.len() > 50,
                "too few contacts ({}) to test much",
                got.len()
            );
        }
    }

    #[test]
    fn peel_equals_lammps_jacobi_and_is_order_independent() {
        let p = random_packing::<3>(3, 1500, &[1.0, 0.5, -0.5]);
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        let r = Rattlers::compute(&net, 4);
        let (reference, sweeps) = jacobi(&net, 4, 10_000);
        assert_eq!(r.flags(), &reference[..]);
        assert_eq!(r.sweeps() as usize, sweeps);
        assert!(r.count() > 0 && r.backbone_count() > 0);
        // after k sweeps LAMMPS has flagged exactly the particles of sweep ≤ k
        for k in 1..=r.sweeps() as usize {
            let (partial, _) = jacobi(&net, 4, k);
            let ours: Vec<bool> = r
                .sweep_of()
                .iter()
                .map(|&s| s >= 1 && s as usize <= k)
                .collect();
            assert_eq!(partial, ours, "after {k} sweeps");
        }
        // backbone members keep ≥ zmin backbone contacts
        for i in 0..p.len() {
            if !r.is_rattler(i) {
                assert!(r.backbone_degrees()[i] >= 4);
            }
        }
        // a permutation of the particles permutes the flags
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut order: Vec<usize> = (0..p.len()).collect();
        for k in (1..order.len()).rev() {
            order.swap(k, rng.random_range(0..=k));
        }
        let mut q = p.clone();
        q.permute(&order);
        let fq = rattler_flags(&q, None).unwrap();
        for (k, &old) in order.iter().enumerate() {
            assert_eq!(fq[k], r.is_rattler(old));
        }
    }

    /// A two-row triangular strip of disks: every interior disk has 4 contacts, the ends 2 or
    /// 3, so the peel eats it from both ends one disk per sweep.
    #[test]
    fn strip_needs_a_long_cascade() {
        let m = 60;
        let cell =
            Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(200.0, 50.0), &[0.0]).unwrap();
        let mut pos = Vec::new();
        for k in 0..m {
            pos.push(Vector::<2>::new(10.0 + k as f64, 20.0));
            pos.push(Vector::<2>::new(10.5 + k as f64, 20.0 + 0.75f64.sqrt()));
        }
        let p = Packing::new(cell, pos, vec![1.01; 2 * m]);
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        assert_eq!(net.contact_count(), 4 * m - 3);
        let r = Rattlers::compute(&net, 3);
        assert_eq!(r.count(), 2 * m, "the whole strip rattles");
        let (reference, sweeps) = jacobi(&net, 3, 10_000);
        assert_eq!(r.flags(), &reference[..]);
        assert_eq!(r.sweeps() as usize, sweeps);
        assert!(
            r.sweeps() as usize >= m - 1,
            "cascade of {} sweeps",
            r.sweeps()
        );
        // the same graph handed over as a pair list (as an engine with its own contact loop
        // would) peels the same way
        let again = ContactNetwork::from_pairs(
            net.len(),
            0.0,
            net.pairs().iter().map(|p| [p[1], p[0]]).collect(),
            net.overlaps().to_vec(),
        )
        .unwrap();
        assert_eq!(Rattlers::compute(&again, 3).flags(), r.flags());
        assert!(ContactNetwork::from_pairs(3, 0.0, vec![[1, 1]], vec![0.1]).is_err());
        assert!(ContactNetwork::from_pairs(3, 0.0, vec![[0, 3]], vec![0.1]).is_err());
        assert!(ContactNetwork::from_pairs(3, 0.0, vec![[0, 1]], vec![]).is_err());
        // with zmin = 2 (the paper's "at least d stable neighbours") the strip is rigid
        assert_eq!(Rattlers::compute(&net, 2).count(), 0);
    }

    #[test]
    fn exactly_touching_is_no_contact() {
        // power-of-two box and binary-exact positions: the distance is exactly 1 = (D+D)/2
        let cell =
            Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(16.0, 16.0), &[0.0]).unwrap();
        let pos = vec![
            Vector::<2>::new(4.0, 4.0),
            Vector::<2>::new(5.0, 4.0),  // touches 0 exactly
            Vector::<2>::new(0.5, 10.0), // touches 3 exactly across the x boundary
            Vector::<2>::new(15.5, 10.0),
            Vector::<2>::new(8.0, 0.25), // overlaps 5 across the y boundary by 0.5
            Vector::<2>::new(8.0, 15.75),
        ];
        let p = Packing::new(cell, pos, vec![1.0; 6]);
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        assert_eq!(net.pairs(), &[[4, 5]]);
        assert_eq!(net.overlaps(), &[0.5]);
        // a negative tolerance admits gaps up to |tol|: now the touching pairs count
        let near = ContactNetwork::compute(&p, -1e-9).unwrap();
        let mut got = near.pairs().to_vec();
        got.sort();
        assert_eq!(got, vec![[0, 1], [2, 3], [4, 5]]);
        // a tolerance above the overlap removes the last one
        assert_eq!(net.with_tolerance(0.5).unwrap().contact_count(), 0);
        assert!(net.with_tolerance(-1.0).is_err());
    }

    #[test]
    fn contacts_across_tilted_boundaries() {
        // 2d cell with a large tilt: the images across the y faces are shifted by xy
        let cell =
            Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(20.0, 10.0), &[7.3]).unwrap();
        let a = cell.to_cartesian(&Vector::<2>::new(0.3, 0.02));
        // b sits 0.9 from a, straight "down" through the lower y face
        let b_img = a + Vector::<2>::new(0.1, -0.85);
        let (b, image) = cell.wrap(&b_img);
        assert_ne!(image, [0, 0], "b must lie across a boundary");
        let p = Packing::new(cell.clone(), vec![a, b], vec![1.0, 1.0]);
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        assert_eq!(net.contact_count(), 1);
        let want = 1.0 - (b_img - a).norm();
        assert!((net.overlaps()[0] - want).abs() < 1e-12);
        // 3d with all three tilts: a pair across the corner of the cell
        let c3 = Cell::<3>::new(
            Vector::<3>::repeat(-2.0),
            Vector::<3>::new(9.0, 8.0, 7.0),
            &[3.9, -3.1, 2.7],
        )
        .unwrap();
        let a = c3.to_cartesian(&Vector::<3>::new(0.01, 0.99, 0.01));
        let b_img = a + Vector::<3>::new(-0.5, 0.4, -0.6);
        let (b, image) = c3.wrap(&b_img);
        assert!(image.iter().filter(|&&v| v != 0).count() >= 2);
        let p = Packing::new(c3, vec![a, b], vec![2.0, 1.0]);
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        assert_eq!(net.contact_count(), 1);
        assert!((net.overlaps()[0] - (1.5 - (b_img - a).norm())).abs() < 1e-12);
    }

    #[test]
    fn hemisphere_test_on_known_direction_sets() {
        let v2 = |deg: f64| {
            let t = deg.to_radians();
            Vector::<2>::new(t.cos(), t.sin())
        };
        assert!(in_closed_hemisphere(&[v2(0.0), v2(60.0), v2(120.0)]));
        assert!(!in_closed_hemisphere(&[v2(0.0), v2(120.0), v2(240.0)]));
        // a gap of exactly π (two opposite contacts plus one side) is in a closed half-plane
        assert!(in_closed_hemisphere(&[v2(0.0), v2(90.0), v2(180.0)]));
        assert!(!in_closed_hemisphere(&[
            v2(0.0),
            v2(90.0),
            v2(181.0),
            v2(270.0)
        ]));
        let v3 = |x: f64, y: f64, z: f64| Vector::<3>::new(x, y, z).normalize();
        let tetra = [
            v3(1.0, 1.0, 1.0),
            v3(1.0, -1.0, -1.0),
            v3(-1.0, 1.0, -1.0),
            v3(-1.0, -1.0, 1.0),
        ];
        assert!(!in_closed_hemisphere(&tetra));
        let upper = [
            v3(1.0, 0.0, 1.0),
            v3(-1.0, 0.0, 1.0),
            v3(0.0, 1.0, 1.0),
            v3(0.0, -1.0, 1.0),
        ];
        assert!(in_closed_hemisphere(&upper));
        // equator plus one pole: boundary case, inside a closed hemisphere
        let eq = [
            v3(1.0, 0.0, 0.0),
            v3(-0.5, 0.8, 0.0),
            v3(-0.5, -0.8, 0.0),
            v3(0.0, 0.0, 1.0),
        ];
        assert!(in_closed_hemisphere(&eq));
        let octa = [
            v3(1.0, 0.0, 0.0),
            v3(-1.0, 0.0, 0.0),
            v3(0.0, 1.0, 0.0),
            v3(0.0, -1.0, 0.0),
            v3(0.0, 0.0, 1.0),
            v3(0.0, 0.0, -1.0),
        ];
        assert!(!in_closed_hemisphere(&octa));
        // random sets: agree with a dense search over directions u
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut checked = [0usize; 2];
        for _ in 0..300 {
            let m = rng.random_range(4..9);
            let dirs: Vec<Vector<3>> = (0..m)
                .map(|_| {
                    v3(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    )
                })
                .collect();
            let exact = in_closed_hemisphere(&dirs);
            // margin of the best u from a fine grid: positive => clearly inside
            let mut best = f64::NEG_INFINITY;
            for a in 0..120 {
                for b in 0..60 {
                    let (th, ph) = (
                        std::f64::consts::PI * (b as f64 + 0.5) / 60.0,
                        std::f64::consts::TAU * a as f64 / 120.0,
                    );
                    let u = Vector::<3>::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                    let margin = dirs.iter().map(|n| n.dot(&u)).fold(f64::INFINITY, f64::min);
                    best = best.max(margin);
                }
            }
            if best > 0.03 {
                assert!(exact, "grid found a hemisphere the exact test missed");
                checked[0] += 1;
            } else if best < -0.03 {
                assert!(!exact, "exact test found a hemisphere the grid rules out");
                checked[1] += 1;
            }
        }
        assert!(checked[0] > 20 && checked[1] > 20, "{checked:?}");
    }

    /// Crystals where one particle keeps d + 1 contacts, all on one side.
    #[test]
    fn one_sided_particle_passes_the_count_but_fails_the_hemisphere() {
        // 2d triangular crystal, 12 × 12, spacing 1, D = 1.02
        let (nx, ny) = (12usize, 12usize);
        let h = 0.75f64.sqrt();
        let cell = Cell::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(nx as f64, ny as f64 * h),
            &[0.0],
        )
        .unwrap();
        let mut pos = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                pos.push(Vector::<2>::new(
                    i as f64 + 0.5 * (j % 2) as f64,
                    j as f64 * h,
                ));
            }
        }
        let centre = 6 * nx + 6;
        // delete the three lower neighbours of the centre: it keeps 3 contacts above y = 0
        let c = pos[centre];
        let keep: Vec<bool> = pos
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let d = cell.minimum_image(&(r - c));
                !(k != centre && d.norm() < 1.01 && d[1] < -0.1)
            })
            .collect();
        let n0 = pos.len();
        let p = Packing::new(cell, pos, vec![1.02; n0]).subset(&keep);
        let centre = keep[..centre].iter().filter(|&&k| k).count();
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        assert_eq!(net.degree(centre), 4, "two in-row neighbours and two above");
        let r = Rattlers::compute(&net, 3);
        assert_eq!(r.count(), 0);
        let hemi = Hemisphere::compute(&p, &net, &r);
        // the disk below the hole lost both upper neighbours: it is one-sided too
        let mirror = p
            .positions
            .iter()
            .position(|r| {
                (p.cell.minimum_image(&(r - c)) - Vector::<2>::new(0.0, -2.0 * h)).norm() < 1e-9
            })
            .unwrap();
        let failing: Vec<usize> = (0..p.len()).filter(|&i| hemi.fails[i]).collect();
        assert_eq!(failing, {
            let mut v = vec![centre, mirror];
            v.sort();
            v
        });
        assert_eq!(hemi.failing, 2);

        // 3d fcc crystal: the centre keeps its four upper neighbours (z > 0) only
        let m = 5usize;
        let a = 2f64.sqrt(); // cubic lattice constant for nearest distance 1
        let cell = Cell::<3>::cube(m as f64 * a).unwrap();
        let basis = [
            [0.0, 0.0, 0.0],
            [0.5, 0.5, 0.0],
            [0.5, 0.0, 0.5],
            [0.0, 0.5, 0.5],
        ];
        let mut pos = Vec::new();
        for x in 0..m {
            for y in 0..m {
                for z in 0..m {
                    for b in basis {
                        pos.push(
                            Vector::<3>::new(x as f64 + b[0], y as f64 + b[1], z as f64 + b[2]) * a,
                        );
                    }
                }
            }
        }
        let centre = 4 * (2 * m * m + 2 * m + 2);
        let c = pos[centre];
        let keep: Vec<bool> = pos
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let d = cell.minimum_image(&(r - c));
                !(k != centre && d.norm() < 1.01 && d[2] < 0.1)
            })
            .collect();
        let n0 = pos.len();
        let p = Packing::new(cell, pos, vec![1.02; n0]).subset(&keep);
        let centre = keep[..centre].iter().filter(|&&k| k).count();
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        assert_eq!(net.degree(centre), 4);
        let r = Rattlers::compute(&net, 4);
        assert!(!r.is_rattler(centre));
        let hemi = Hemisphere::compute(&p, &net, &r);
        // the sphere one lattice constant below lost its four upper neighbours: one-sided too
        let mirror = p
            .positions
            .iter()
            .position(|r| {
                (p.cell.minimum_image(&(r - c)) - Vector::<3>::new(0.0, 0.0, -a)).norm() < 1e-9
            })
            .unwrap();
        let failing: Vec<usize> = (0..p.len()).filter(|&i| hemi.fails[i]).collect();
        assert_eq!(failing, {
            let mut v = vec![centre, mirror];
            v.sort();
            v
        });
    }

    #[test]
    fn statistics_of_a_known_network() {
        let p = random_packing::<2>(6, 800, &[2.0]);
        let net = ContactNetwork::compute(&p, 0.0).unwrap();
        let r = Rattlers::compute(&net, 3);
        let s = PackingStats::compute(&p, &net, &r, 4, &DEFAULT_TOLERANCE_SCAN).unwrap();
        assert_eq!(s.n, 800);
        assert_eq!(s.rattlers + s.non_rattlers, 800);
        assert!((s.rho - p.packing_fraction()).abs() < 1e-12);
        assert!(s.rho_nr <= s.rho);
        assert!((s.z - 2.0 * net.contact_count() as f64 / 800.0).abs() < 1e-12);
        assert_eq!(s.size_bins.iter().map(|b| b.particles).sum::<usize>(), 800);
        assert_eq!(
            s.size_bins.iter().map(|b| b.rattlers).sum::<usize>(),
            s.rattlers
        );
        // a larger tolerance can only remove contacts and add rattlers
        for w in s.tolerance_scan.windows(2) {
            assert!(w[1].contacts <= w[0].contacts && w[1].rattlers >= w[0].rattlers);
        }
        assert_eq!(s.tolerance_scan[0].rattlers, s.rattlers);
        let text = s.to_text();
        assert!(text.contains("φ_R") && text.contains("isostatic"));
    }

    #[test]
    fn contacts_from_a_verlet_list_equal_a_fresh_search() {
        let p = random_packing::<3>(8, 600, &[1.0, -2.0, 0.5]);
        let nl = NeighborList::build(
            &p.cell,
            &p.positions,
            &p.diameters,
            NeighborSettings::default(),
        )
        .unwrap();
        let a = ContactNetwork::compute(&p, 0.0).unwrap();
        let b = ContactNetwork::from_neighbor_list(&p, &nl, 0.0).unwrap();
        let sorted = |n: &ContactNetwork| {
            let mut v = n.pairs().to_vec();
            v.sort();
            v
        };
        assert_eq!(sorted(&a), sorted(&b));
        // a list without skin cannot serve a negative tolerance; a stale list is refused
        let tight = NeighborList::build(
            &p.cell,
            &p.positions,
            &p.diameters,
            NeighborSettings {
                skin: 0.0,
                collection_ratio: 2.0,
            },
        )
        .unwrap();
        assert!(ContactNetwork::from_neighbor_list(&p, &tight, -0.1).is_err());
        let mut moved = p.clone();
        moved.positions[0][0] += 1.0;
        let e = ContactNetwork::from_neighbor_list(&moved, &nl, 0.0).unwrap_err();
        assert!(e.to_string().contains("rebuild"), "{e}");
    }

    #[test]
    fn bad_input_is_refused() {
        let mut p = random_packing::<2>(7, 10, &[0.0]);
        assert!(ContactNetwork::compute(&p, f64::NAN).is_err());
        p.diameters[3] = -1.0;
        let e = ContactNetwork::compute(&p, 0.0).unwrap_err().to_string();
        assert!(e.contains("id 4"), "{e}");
        let mut p = random_packing::<2>(7, 10, &[0.0]);
        p.positions[2][0] = f64::NAN;
        assert!(ContactNetwork::compute(&p, 0.0).is_err());
        // an empty packing has no contacts and no rattlers
        let e = Packing::<3>::new(Cell::cube(5.0).unwrap(), vec![], vec![]);
        assert!(rattler_flags(&e, None).unwrap().is_empty());
    }
}
