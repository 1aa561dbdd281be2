//! A packing: particles (structure of arrays) in a periodic cell.
//!
//! Masses follow LAMMPS `atom_style sphere`: `M = ρ_m π D³ / 6` from the per-particle density,
//! in 2d as well (LAMMPS uses the sphere volume for disks), so the paper's `M = π D³/6` holds
//! with `ρ_m = 1` in both dimensions. The packing fraction uses the d-dimensional volume
//! `k_d D^d` (π/4 D² for disks).
//!
//! [`place_dilute`] builds the paper's initial state: particles dropped at random, largest first,
//! into a periodic cube (square), rejecting overlaps against a grid per size class. Because a
//! new particle is never larger than one already placed, the grid of a class whose diameters are
//! at most `h` needs cells of side `h` only, and a 3ᵈ stencil in each class finds every
//! possible overlap.

use nalgebra::SVector;
use rand::Rng;

use crate::cell::{Cell, Vector};
use crate::error::{Error, Result};
use crate::psd::unit_diameter_volume;

/// Particles of one packing. All per-particle vectors have the same length.
#[derive(Clone, Debug, PartialEq)]
pub struct Packing<const D: usize> {
    pub cell: Cell<D>,
    /// LAMMPS atom ids (any positive integers, not necessarily 1..N).
    pub ids: Vec<u64>,
    /// LAMMPS atom types.
    pub types: Vec<u32>,
    pub diameters: Vec<f64>,
    /// Mass densities (LAMMPS per-atom `density`), 1 in the paper.
    pub densities: Vec<f64>,
    /// Cartesian positions.
    pub positions: Vec<Vector<D>>,
    /// Velocities, when the source had them.
    pub velocities: Option<Vec<Vector<D>>>,
    /// Image flags, when the source had them.
    pub images: Option<Vec<[i32; D]>>,
}

impl<const D: usize> Packing<D> {
    /// A packing of unit-density particles with ids 1..N and type 1.
    pub fn new(cell: Cell<D>, positions: Vec<Vector<D>>, diameters: Vec<f64>) -> Self {
        let n = positions.len();
        assert_eq!(n, diameters.len());
        Packing {
            cell,
            ids: (1..=n as u64).collect(),
            types: vec![1; n],
            diameters,
            densities: vec![1.0; n],
            positions,
            velocities: None,
            images: None,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Mass of particle `i`: `ρ_m π D³ / 6` (LAMMPS `atom_style sphere`, also in 2d).
    pub fn mass(&self, i: usize) -> f64 {
        sphere_mass(self.diameters[i], self.densities[i])
    }

    /// All masses.
    pub fn masses(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.mass(i)).collect()
    }

    /// Packing (volume, area in 2d) fraction `ρ = Σ k_d Dᵢᵈ / V`, as the paper names it (φ_R
    /// is the rattler fraction). The one place powerjam computes it.
    pub fn rho(&self) -> f64 {
        solid_volume(D, self.diameters.iter().copied()) / self.cell.volume()
    }

    /// `ρ` of the particles `keep` marks (e.g. the non-rattlers).
    pub fn rho_of(&self, keep: &[bool]) -> f64 {
        assert_eq!(keep.len(), self.len());
        let kept = self.diameters.iter().zip(keep).filter(|(_, &k)| k);
        solid_volume(D, kept.map(|(&d, _)| d)) / self.cell.volume()
    }

    /// The former name of [`Packing::rho`].
    #[deprecated(note = "use Packing::rho: ρ is the paper's name for the packing fraction")]
    pub fn packing_fraction(&self) -> f64 {
        self.rho()
    }

    /// Reduced coordinates of every particle, folded into `[0, 1)`.
    pub fn reduced_positions(&self) -> Vec<Vector<D>> {
        self.positions
            .iter()
            .map(|r| self.cell.wrapped_reduced(r))
            .collect()
    }

    /// Checks the invariants a consumer may rely on: equal lengths, finite positive diameters,
    /// finite positions, unique ids.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        let lens = [
            self.ids.len(),
            self.types.len(),
            self.diameters.len(),
            self.densities.len(),
        ];
        if lens.iter().any(|&l| l != n)
            || self.velocities.as_ref().is_some_and(|v| v.len() != n)
            || self.images.as_ref().is_some_and(|v| v.len() != n)
        {
            return Err(Error::Geometry(
                "per-particle arrays have different lengths".into(),
            ));
        }
        for i in 0..n {
            let d = self.diameters[i];
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::Geometry(format!(
                    "particle id {} has diameter {d}; diameters must be positive and finite",
                    self.ids[i]
                )));
            }
            if self.positions[i].iter().any(|v| !v.is_finite()) {
                return Err(Error::Geometry(format!(
                    "particle id {} has a non-finite position",
                    self.ids[i]
                )));
            }
        }
        let mut ids = self.ids.clone();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::Geometry(format!("atom id {} appears twice", w[0])));
        }
        Ok(())
    }

    /// Keeps the particles for which `keep[i]` is true.
    pub fn subset(&self, keep: &[bool]) -> Packing<D> {
        fn pick<T: Clone>(v: &[T], keep: &[bool]) -> Vec<T> {
            v.iter()
                .zip(keep)
                .filter(|(_, &k)| k)
                .map(|(x, _)| x.clone())
                .collect()
        }
        Packing {
            cell: self.cell.clone(),
            ids: pick(&self.ids, keep),
            types: pick(&self.types, keep),
            diameters: pick(&self.diameters, keep),
            densities: pick(&self.densities, keep),
            positions: pick(&self.positions, keep),
            velocities: self.velocities.as_ref().map(|v| pick(v, keep)),
            images: self.images.as_ref().map(|v| pick(v, keep)),
        }
    }

    /// Reorders particles by ascending id.
    pub fn sort_by_id(&mut self) {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by_key(|&i| self.ids[i]);
        self.permute(&order);
    }

    /// Reorders particles so that new index `k` holds old particle `order[k]`.
    pub fn permute(&mut self, order: &[usize]) {
        fn apply<T: Clone>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i].clone()).collect();
        }
        apply(&mut self.ids, order);
        apply(&mut self.types, order);
        apply(&mut self.diameters, order);
        apply(&mut self.densities, order);
        apply(&mut self.positions, order);
        if let Some(v) = self.velocities.as_mut() {
            apply(v, order);
        }
        if let Some(v) = self.images.as_mut() {
            apply(v, order);
        }
    }
}

/// Solid volume (area in 2d) `Σ k_d Dᵈ` of particles of `diameters` in `dim` dimensions.
pub fn solid_volume(dim: usize, diameters: impl IntoIterator<Item = f64>) -> f64 {
    let k = unit_diameter_volume(dim);
    diameters.into_iter().map(|d| k * d.powi(dim as i32)).sum()
}

/// `ρ_m π D³ / 6`.
pub fn sphere_mass(diameter: f64, density: f64) -> f64 {
    density * std::f64::consts::PI * diameter.powi(3) / 6.0
}

/// How particle masses scale with diameter. Masses do not enter the static force balance, so a
/// jammed state does not depend on them; they set how fast damped dynamics get there. The paper
/// uses unit density (`M ∝ D³`): the largest particles are λ³ times heavier than the smallest
/// and the backbone relaxes on their slow time. The smallest particle keeps its paper mass in
/// every choice, so the stable time step (set by the lightest contact) is unchanged.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Masses {
    /// Unit density, `M = π D³/6` (the paper).
    Paper,
    /// `M ∝ D^(d−1)` (density `D^(d−4)`): mass in proportion to the contact surface, so every
    /// particle's contact stiffness over mass is about the same.
    Surface,
    /// Every particle as heavy as the smallest (density `D⁻³`).
    Equal,
}

impl Masses {
    /// The exponent `e` of the per-atom density `D^e` in `dim` dimensions (the smallest
    /// diameter is 1, so it keeps its paper mass). The LAMMPS decks write the same power
    /// (`deck --masses`).
    pub fn density_exponent(self, dim: usize) -> i32 {
        match self {
            Masses::Paper => 0,
            Masses::Surface => dim as i32 - 4,
            Masses::Equal => -3,
        }
    }

    /// The LAMMPS per-atom density of a particle of diameter `d` in `dim` dimensions.
    pub fn density(self, d: f64, dim: usize) -> f64 {
        d.powi(self.density_exponent(dim))
    }

    /// Sets the densities of `packing` to this choice.
    pub fn apply<const D: usize>(self, packing: &mut Packing<D>) {
        for (rho, &d) in packing.densities.iter_mut().zip(&packing.diameters) {
            *rho = self.density(d, D);
        }
    }
}

/// A packing of either dimension, for code paths that learn `D` at run time.
#[derive(Clone, Debug, PartialEq)]
pub enum AnyPacking {
    Two(Packing<2>),
    Three(Packing<3>),
}

impl AnyPacking {
    /// 2 or 3.
    pub fn dim(&self) -> usize {
        match self {
            AnyPacking::Two(_) => 2,
            AnyPacking::Three(_) => 3,
        }
    }
}

impl From<Packing<2>> for AnyPacking {
    fn from(p: Packing<2>) -> Self {
        AnyPacking::Two(p)
    }
}
impl From<Packing<3>> for AnyPacking {
    fn from(p: Packing<3>) -> Self {
        AnyPacking::Three(p)
    }
}

/// Runs `$body` with `$p` bound to the `Packing<2>` or `Packing<3>` inside an [`AnyPacking`]
/// (by value, reference or mutable reference, following the expression).
#[macro_export]
macro_rules! with_packing {
    ($any:expr, $p:ident => $body:expr) => {
        match $any {
            $crate::packing::AnyPacking::Two($p) => $body,
            $crate::packing::AnyPacking::Three($p) => $body,
        }
    };
}

/// Result of [`place_dilute`]: attempts are reported so a user sees how close to the
/// placement limit the request was.
#[derive(Clone, Debug)]
pub struct Placement {
    pub attempts: u64,
}

/// Largest number of random trials for one particle before the placement is declared
/// impossible at the requested packing fraction.
pub const MAX_TRIALS_PER_PARTICLE: u64 = 100_000;

/// Places particles of the given diameters without overlap, at random, largest first, in a
/// periodic cube (square) `[0, L)ᵈ` whose side gives packing fraction `phi0`.
///
/// Returns the packing with particles in the order of the input `diameters` (ids 1..N in that
/// order) and the placement statistics.
pub fn place_dilute<const D: usize, R: Rng>(
    diameters: &[f64],
    phi0: f64,
    rng: &mut R,
) -> Result<(Packing<D>, Placement)> {
    if !(phi0.is_finite() && phi0 > 0.0 && phi0 < 0.5) {
        return Err(Error::Param(format!(
            "--phi0 {phi0}: random sequential placement needs a dilute packing fraction \
             0 < φ0 < 0.5 (the paper starts dilute; 0.05–0.2 places quickly)"
        )));
    }
    if diameters.is_empty() {
        return Err(Error::Param("no particles to place".into()));
    }
    if let Some(d) = diameters.iter().find(|d| !(d.is_finite() && **d > 0.0)) {
        return Err(Error::Param(format!(
            "diameter {d} is not positive and finite"
        )));
    }
    let vol = solid_volume(D, diameters.iter().copied());
    let side = (vol / phi0).powf(1.0 / D as f64);
    let dmax = diameters.iter().cloned().fold(0.0, f64::max);
    let dmin = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    if dmax > 0.5 * side {
        return Err(Error::Geometry(format!(
            "the largest particle (D = {dmax}) is more than half the box side L = {side:.4}: \
             a periodic box this small lets a particle overlap its own image; add particles"
        )));
    }
    let cell = Cell::<D>::cube(side)?;

    // size classes: upper bounds dmin·2^c, the last one holding dmax
    let nclass = ((dmax / dmin).log2().floor() as usize + 1).max(1);
    let class_hi: Vec<f64> = (0..nclass)
        .map(|c| {
            if c + 1 == nclass {
                dmax
            } else {
                dmin * 2f64.powi(c as i32 + 1)
            }
        })
        .collect();
    let class_of = |d: f64| -> usize {
        let c = (d / dmin).log2().floor() as usize;
        c.min(nclass - 1)
    };
    let mut grids: Vec<Grid<D>> = class_hi.iter().map(|&h| Grid::new(side, h)).collect();

    let mut order: Vec<usize> = (0..diameters.len()).collect();
    order.sort_by(|&a, &b| diameters[b].total_cmp(&diameters[a]));
    let mut positions = vec![Vector::<D>::zeros(); diameters.len()];
    // one linked-list successor per particle: each particle sits in exactly one grid
    let mut next = vec![EMPTY; diameters.len()];
    let mut attempts = 0u64;
    for &i in &order {
        let di = diameters[i];
        let mut placed = false;
        for _ in 0..MAX_TRIALS_PER_PARTICLE {
            attempts += 1;
            let s = SVector::<f64, D>::from_fn(|_, _| rng.random::<f64>());
            let r = s * side;
            let free = grids
                .iter()
                .all(|g| g.none_within(&r, &positions, &next, diameters, di, side));
            if free {
                positions[i] = r;
                grids[class_of(di)].insert(i, &r, &mut next);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::Geometry(format!(
                "could not place particle {} (D = {di}) without overlap in {MAX_TRIALS_PER_PARTICLE} \
                 random trials at φ0 = {phi0}; lower --phi0",
                i + 1
            )));
        }
    }
    Ok((
        Packing::new(cell, positions, diameters.to_vec()),
        Placement { attempts },
    ))
}

/// Cubic grid over `[0, side)ᵈ` for one size class, as linked lists (a head per cell, the
/// successors in a per-particle array) so insertion is O(1). Cells are allocated on first use:
/// the many fine cells of the small classes cost nothing until small particles arrive.
struct Grid<const D: usize> {
    n: usize,
    width: f64,
    head: Vec<u32>,
    /// One bit per cell: the dilute grids are mostly empty, and this bitset stays in cache
    /// where the head array (4 bytes a cell) does not.
    filled: Vec<u64>,
    occupied: bool,
}

const EMPTY: u32 = u32::MAX;

impl<const D: usize> Grid<D> {
    fn new(side: f64, class_hi: f64) -> Self {
        // cells at least as wide as the largest overlap distance with this class
        // at most 2^27 cells: beyond that wider cells (more particles each) stay correct
        let cap = 2f64.powf(27.0 / D as f64).floor();
        let n = (side / class_hi).floor().clamp(1.0, cap) as usize;
        Grid {
            n,
            width: side / n as f64,
            head: Vec::new(),
            filled: Vec::new(),
            occupied: false,
        }
    }

    fn cell_of(&self, r: &Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for a in 0..D {
            c[a] = ((r[a] / self.width) as usize).min(self.n - 1);
        }
        c
    }

    fn flat(&self, c: &[usize; D]) -> usize {
        let mut f = 0;
        for a in (0..D).rev() {
            f = f * self.n + c[a];
        }
        f
    }

    fn insert(&mut self, i: usize, r: &Vector<D>, next: &mut [u32]) {
        if !self.occupied {
            let cells = self.n.pow(D as u32);
            self.head = vec![EMPTY; cells];
            self.filled = vec![0; cells.div_ceil(64)];
            self.occupied = true;
        }
        let f = self.flat(&self.cell_of(r));
        self.filled[f / 64] |= 1 << (f % 64);
        next[i] = self.head[f];
        self.head[f] = i as u32;
    }

    /// True when no particle of this grid overlaps a particle of diameter `d` at `r`.
    fn none_within(
        &self,
        r: &Vector<D>,
        pos: &[Vector<D>],
        next: &[u32],
        diam: &[f64],
        d: f64,
        side: f64,
    ) -> bool {
        if !self.occupied {
            return true;
        }
        let c = self.cell_of(r);
        // neighbouring cell indices per axis, wrapped without divisions (this loop is the whole cost)
        let n = self.n;
        let span = n.min(3);
        let mut idx = [[0usize; 3]; D];
        let mut stride = 1;
        for a in 0..D {
            let lo = if c[a] == 0 { n - 1 } else { c[a] - 1 };
            let hi = if c[a] + 1 == n { 0 } else { c[a] + 1 };
            let cand = [c[a], lo, hi];
            for k in 0..span {
                idx[a][k] = cand[k] * stride;
            }
            stride *= n;
        }
        let mut counter = [0usize; D];
        loop {
            let f: usize = (0..D).map(|a| idx[a][counter[a]]).sum();
            if self.filled[f / 64] & (1 << (f % 64)) != 0 {
                let mut j = self.head[f];
                while j != EMPTY {
                    let mut dr = pos[j as usize] - r;
                    for a in 0..D {
                        dr[a] -= side * (dr[a] / side).round();
                    }
                    let contact = 0.5 * (d + diam[j as usize]);
                    if dr.norm_squared() < contact * contact {
                        return false;
                    }
                    j = next[j as usize];
                }
            }
            // odometer over the span^D stencil
            let mut a = 0;
            loop {
                counter[a] += 1;
                if counter[a] < span {
                    break;
                }
                counter[a] = 0;
                a += 1;
                if a == D {
                    return true;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::psd::PowerLaw;
    use rand::SeedableRng;

    fn assert_no_overlap<const D: usize>(p: &Packing<D>) {
        let n = p.len();
        for i in 0..n {
            for j in i + 1..n {
                let dr = p.cell.minimum_image(&(p.positions[i] - p.positions[j]));
                let c = 0.5 * (p.diameters[i] + p.diameters[j]);
                assert!(dr.norm() >= c, "pair {i} {j} overlaps: {} < {c}", dr.norm());
            }
        }
    }

    #[test]
    fn placement_3d_has_no_overlap_and_target_fraction() {
        let law = PowerLaw::new(3.0, 8.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let d = law.sample(2000, &mut rng);
        let (p, _) = place_dilute::<3, _>(&d, 0.2, &mut rng).unwrap();
        assert!((p.rho() - 0.2).abs() < 1e-12);
        assert_no_overlap(&p);
        assert_eq!(p.diameters, d);
    }

    #[test]
    fn placement_2d_has_no_overlap() {
        let law = PowerLaw::new(2.5, 20.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let d = law.sample(3000, &mut rng);
        let (p, _) = place_dilute::<2, _>(&d, 0.3, &mut rng).unwrap();
        assert_no_overlap(&p);
        assert!(p
            .positions
            .iter()
            .all(|r| r.iter().all(|&x| (0.0..p.cell.lengths()[0]).contains(&x))));
    }

    #[test]
    fn large_broad_placement_has_no_overlap_by_neighbor_search() {
        // 60,000 spheres over a factor 40 in size: every pair closer than contact would be in
        // a skin-0 neighbor list
        use crate::neighbor::{NeighborList, NeighborSettings};
        let law = PowerLaw::new(3.3, 40.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let d = law.sample_guaranteed(60_000, 10, &mut rng).unwrap();
        let (p, _) = place_dilute::<3, _>(&d, 0.15, &mut rng).unwrap();
        let s = NeighborSettings {
            skin: 0.0,
            collection_ratio: 2.0,
        };
        let nl = NeighborList::build(&p.cell, &p.positions, &p.diameters, s).unwrap();
        assert_eq!(nl.pair_count(), 0, "overlapping pairs after placement");
        // and the search does see pairs once they are within reach
        let s = NeighborSettings {
            skin: 0.5,
            collection_ratio: 2.0,
        };
        assert!(
            NeighborList::build(&p.cell, &p.positions, &p.diameters, s)
                .unwrap()
                .pair_count()
                > 0
        );
    }

    #[test]
    fn placement_is_reproducible_from_seed() {
        let d = vec![3.0, 2.0, 1.0, 1.0, 1.5];
        let a = place_dilute::<3, _>(&d, 0.01, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5))
            .unwrap()
            .0;
        let b = place_dilute::<3, _>(&d, 0.01, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5))
            .unwrap()
            .0;
        assert_eq!(a, b);
    }

    #[test]
    fn placement_refuses_dense_or_tiny_boxes() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let d = vec![1.0; 100];
        assert!(place_dilute::<3, _>(&d, 0.5, &mut rng).is_err());
        assert!(place_dilute::<3, _>(&d, 0.0, &mut rng).is_err());
        // one huge particle among a few small ones cannot fit its own periodic image
        let d = vec![10.0, 1.0, 1.0];
        let e = place_dilute::<3, _>(&d, 0.3, &mut rng).unwrap_err();
        assert!(e.to_string().contains("half the box"));
    }

    #[test]
    fn masses_use_sphere_volume_in_2d_too() {
        let c = Cell::<2>::cube(10.0).unwrap();
        let p = Packing::new(c, vec![Vector::<2>::zeros()], vec![2.0]);
        assert!((p.mass(0) - std::f64::consts::PI * 8.0 / 6.0).abs() < 1e-15);
        assert!((p.rho() - std::f64::consts::PI / 100.0).abs() < 1e-15);
    }
}
