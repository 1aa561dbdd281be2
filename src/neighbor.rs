//! Size-aware neighbor lists for broad size distributions.
//!
//! With diameters spanning a factor λ, one bin grid sized for the largest particle puts O(λᵈ)
//! small particles in every bin and makes a list build cost O(N λᵈ). Following LAMMPS
//! `neighbor multi` with `neigh_modify collection/interval` (Ogarko & Luding 2012; Shire et al.
//! 2021), particles are split into *collections* by diameter (geometric intervals of ratio 2–3),
//! each collection has its own bin grid with bins at least as wide as its largest cut-off, and
//! each pair of collections is searched from one side only: a particle searches its own grid
//! (partners of higher index) and, for each other collection, either the larger collection's
//! grid by a 3ᵈ stencil or, where that is cheaper, the smaller collection's grid by a stencil as
//! wide as its reach. Small particles searching the sparse grids of the large ones visit mostly
//! empty bins; past a few collections it is the few large particles that search (the choice is
//! made per build from the expected cost of both sides). Each pair is found once, and the cost
//! stays O(N log λ).
//!
//! Bins live in reduced coordinates of the size-reduced cell (see [`crate::cell`]): a bin of
//! reduced width `1/nₐ` along axis `a` spans the perpendicular distance `wₐ/nₐ`, so choosing
//! `nₐ = ⌊wₐ / cut⌋` makes the ±1 stencil complete for any tilt.
//!
//! The list is a half list (each pair once) in compressed rows, valid while no pair absent from
//! it can have come into contact. [`NeighborList::needs_rebuild`] tests a rigorous bound that
//! covers both particle motion and box deformation: with `A = H H₀⁻¹` the affine map of the box
//! since the build and `u` the largest non-affine displacement, a pair absent at build (farther
//! than `(Dᵢ+Dⱼ)/2 + skin`) is still apart while `2u + ‖A − I‖ (D_max + skin) ≤ skin`.
//!
//! Every listed pair also carries the periodic image it was found at ([`NeighborList::image_code`]):
//! `j`'s image nearest to `i` is `r_j + H n` with `n` an integer vector in the user's basis. A
//! force kernel that keeps positions unwrapped between builds then needs no minimum-image search
//! per pair and step: it adds the shift `H n` (a table of at most 5ᵈ vectors, recomputed when the
//! box deforms) and stays exact for any tilt, as LAMMPS's ghost atoms do.

use rayon::prelude::*;

use crate::cell::{Cell, Matrix, Vector};
use crate::error::{Error, Result};

/// Parameters of the list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeighborSettings {
    /// Verlet skin added to every contact distance `(Dᵢ + Dⱼ)/2` (LAMMPS `neighbor 0.3 multi`).
    pub skin: f64,
    /// Ratio between the upper bounds of consecutive collections (2–3 works well).
    pub collection_ratio: f64,
}

impl Default for NeighborSettings {
    fn default() -> Self {
        NeighborSettings {
            skin: 0.3,
            collection_ratio: 2.0,
        }
    }
}

/// Diameter collections: collection `c` holds diameters in `(upper[c-1], upper[c]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Collections {
    /// Upper diameter bound of each collection; the last is the largest diameter.
    pub upper: Vec<f64>,
}

impl Collections {
    /// Geometric intervals of ratio `ratio` from `dmin` up to `dmax`.
    pub fn geometric(dmin: f64, dmax: f64, ratio: f64) -> Self {
        let n = if dmax > dmin {
            ((dmax / dmin).ln() / ratio.ln()).ceil().max(1.0) as usize
        } else {
            1
        };
        let upper = (0..n)
            .map(|c| {
                if c + 1 == n {
                    dmax
                } else {
                    dmin * ratio.powi(c as i32 + 1)
                }
            })
            .collect();
        Collections { upper }
    }

    /// Collection of diameter `d`.
    pub fn of(&self, d: f64) -> usize {
        self.upper
            .partition_point(|&u| u < d)
            .min(self.upper.len() - 1)
    }

    /// Number of collections.
    pub fn len(&self) -> usize {
        self.upper.len()
    }
    /// Never true: there is always at least one collection.
    pub fn is_empty(&self) -> bool {
        self.upper.is_empty()
    }
}

/// Bins of one collection over the unit cube of reduced coordinates.
#[derive(Debug)]
struct BinGrid<const D: usize> {
    n: [usize; D],
    /// `nₐ` as a float and the inverse perpendicular width of one slab of bins, per axis (the
    /// stencil test runs for every particle and grid: no division or conversion there).
    nf: [f64; D],
    inv_slab: [f64; D],
    /// Flat-index step of one bin along each axis.
    stride: [usize; D],
    /// Compressed rows: members of bin `b` are `members[start[b]..start[b+1]]`.
    start: Vec<u32>,
    members: Vec<u32>,
    /// Reduced position and diameter of each member, in the same order (read sequentially).
    data: Vec<(Vector<D>, f64)>,
}

/// Cap on bins per collection (memory bound); fewer, fuller bins stay correct.
const MAX_BINS: usize = 1 << 26;
/// Cap on bins per member of a collection.
const BINS_PER_MEMBER: usize = 2;

impl<const D: usize> BinGrid<D> {
    fn new(
        widths: &Vector<D>,
        bin_extent: f64,
        s: &[Vector<D>],
        diameters: &[f64],
        members: &[u32],
    ) -> Self {
        let mut n = [1usize; D];
        for a in 0..D {
            n[a] = ((widths[a] / bin_extent).floor() as usize).max(1);
        }
        // a sparse collection (the few small particles of a broad packing, spread over a cell
        // sized by the large ones) gets bins as wide as its members' spacing, not its cut-off:
        // the bins, which every build allocates and scans, stay in proportion to the members
        let cap = MAX_BINS.min(BINS_PER_MEMBER * members.len().max(1));
        while n.iter().product::<usize>() > cap {
            let f = (cap as f64 / n.iter().product::<usize>() as f64).powf(1.0 / D as f64);
            for v in n.iter_mut() {
                *v = ((*v as f64 * f).floor() as usize).clamp(1, (*v - 1).max(1));
            }
        }
        let nbins: usize = n.iter().product();
        let mut count = vec![0u32; nbins + 1];
        let bin_of: Vec<usize> = members
            .iter()
            .map(|&i| flat(&n, &bin_coords(&n, &s[i as usize])))
            .collect();
        for &b in &bin_of {
            count[b + 1] += 1;
        }
        for b in 0..nbins {
            count[b + 1] += count[b];
        }
        let mut fill = count.clone();
        let mut sorted = vec![0u32; members.len()];
        for (k, &b) in bin_of.iter().enumerate() {
            sorted[fill[b] as usize] = members[k];
            fill[b] += 1;
        }
        let data = sorted
            .iter()
            .map(|&i| (s[i as usize], diameters[i as usize]))
            .collect();
        BinGrid {
            n,
            nf: std::array::from_fn(|a| n[a] as f64),
            inv_slab: std::array::from_fn(|a| n[a] as f64 / widths[a]),
            stride: std::array::from_fn(|a| n[..a].iter().product()),
            start: count,
            members: sorted,
            data,
        }
    }

    /// Visits the bins within `reach` of the point `s` (reduced coordinates in `[0, 1)`), each
    /// once, as runs `lo..=hi` of consecutive bins along axis 0.
    ///
    /// Along axis `a` the bin `m` slabs above the point's own is within reach when its near
    /// face, `m − 1 + (1 − f)` slabs away (`f` the point's fraction of its bin), is closer than
    /// `reach` (slab width `wₐ/nₐ`, with `wₐ` the perpendicular width, so this holds for any
    /// tilt); the same below with `m − 1 + f`. A grid whose bins are wider than the reach gives
    /// the ±1 stencil with its far slabs pruned; a larger particle searching the grid of a
    /// smaller collection gets as many bins as its reach spans. Bins are numbered with axis 0
    /// fastest, so the bins of one row are one range of the members array unless the row
    /// wraps around the cell, where it is split in two.
    #[inline(always)]
    fn for_each_run(&self, s: &Vector<D>, reach: f64, mut visit: impl FnMut((usize, usize))) {
        // per axis: the first bin and the number of bins, wrapped without divisions
        let mut first = [0usize; D];
        let mut count = [0usize; D];
        for a in 0..D {
            let n = self.n[a];
            let x = s[a] * self.nf[a];
            let c = axis_bin(x, n);
            let f = x - c as f64;
            let r = reach * self.inv_slab[a];
            // truncation instead of ⌈·⌉ − 1 takes one bin too many only when the reach ends
            // exactly on a face, which is safe
            let up = (r + f) as usize;
            let down = (r + 1.0 - f) as usize;
            if up + down + 1 >= n {
                count[a] = n;
            } else {
                first[a] = if c >= down { c - down } else { c + n - down };
                count[a] = up + down + 1;
            }
        }
        let n0 = self.n[0];
        let (r0, r1) = if first[0] + count[0] <= n0 {
            ((first[0], first[0] + count[0] - 1), None)
        } else {
            ((first[0], n0 - 1), Some((0, first[0] + count[0] - n0 - 1)))
        };
        // an odometer over the rows (axes 1.., axis 1 fastest)
        let mut bin = first;
        let mut done = [0usize; D];
        loop {
            let mut off = 0;
            for a in 1..D {
                off += bin[a] * self.stride[a];
            }
            visit((off + r0.0, off + r0.1));
            if let Some((lo, hi)) = r1 {
                visit((off + lo, off + hi));
            }
            let mut a = 1;
            loop {
                if a >= D {
                    return;
                }
                done[a] += 1;
                bin[a] = if bin[a] + 1 == self.n[a] {
                    0
                } else {
                    bin[a] + 1
                };
                if done[a] < count[a] {
                    break;
                }
                done[a] = 0;
                bin[a] = first[a];
                a += 1;
            }
        }
    }

    /// The expected cost of a search of this grid by `searchers` particles whose reach is
    /// `reach`: the rows of bins visited (each a loop set-up) and the members scanned.
    fn search_cost(&self, searchers: usize, reach: f64) -> f64 {
        let mut bins = 1.0;
        let mut rows = 1.0;
        for a in 0..D {
            // a neighbouring slab is in reach with probability reach/slab (expected count)
            let e = (1.0 + 2.0 * reach * self.inv_slab[a]).min(self.nf[a]);
            bins *= e;
            if a > 0 {
                rows *= e;
            }
        }
        let occupancy = self.members.len() as f64 / self.start.len().max(2) as f64;
        searchers as f64 * (ROW_COST * rows + bins * occupancy)
    }

    /// Members of the consecutive bins `lo..=hi`.
    fn bins(&self, (lo, hi): (usize, usize)) -> (&[u32], &[(Vector<D>, f64)]) {
        let r = self.start[lo] as usize..self.start[hi + 1] as usize;
        (&self.members[r.clone()], &self.data[r])
    }
}

/// Cost of setting up the scan of one row of bins, in scanned members: a rough figure (a loop
/// set-up and two reads of the bin starts against one distance test). Where this weight could
/// flip the choice of side, both sides cost about the same.
const ROW_COST: f64 = 4.0;

fn bin_coords<const D: usize>(n: &[usize; D], s: &Vector<D>) -> [usize; D] {
    std::array::from_fn(|a| axis_bin(s[a] * n[a] as f64, n[a]))
}

/// The bin along one axis of `n` bins of the point at `x = s·n` (`s` ∈ [0, 1), so `x` ∈ [0, n]):
/// the one rule for binning members and for locating a searcher, which must agree. The cast
/// through i32 keeps it one instruction.
#[inline(always)]
fn axis_bin(x: f64, n: usize) -> usize {
    (x as i32 as usize).min(n - 1)
}

fn flat<const D: usize>(n: &[usize; D], c: &[usize; D]) -> usize {
    let mut f = 0;
    for a in (0..D).rev() {
        f = f * n[a] + c[a];
    }
    f
}

#[derive(Debug)]
/// Half neighbor list in compressed rows: the neighbors `j` of `i` are [`NeighborList::of`]`(i)`;
/// every pair closer than `(Dᵢ + Dⱼ)/2 + skin` at build time appears exactly once.
pub struct NeighborList<const D: usize> {
    start: Vec<u32>,
    list: Vec<u32>,
    settings: NeighborSettings,
    collections: Collections,
    dmax: f64,
    ref_positions: Vec<Vector<D>>,
    ref_cell: Cell<D>,
    ref_h_inv: Matrix<D>,
    /// Per-pair image code (parallel to `list`), `None` when some image fell outside the code range.
    codes: Option<Vec<u8>>,
    /// Integer matrix from the size-reduced basis to the user's basis (`R = H M`).
    basis: [[i32; D]; D],
}

/// Images per axis that a code can express: shifts −2..=2 in the size-reduced basis.
const CODE_SPAN: i32 = 5;
const CODE_HALF: i32 = 2;

impl<const D: usize> NeighborList<D> {
    /// Builds the list for particles at `positions` (Cartesian, wrapped or not) with `diameters`.
    pub fn build(
        cell: &Cell<D>,
        positions: &[Vector<D>],
        diameters: &[f64],
        settings: NeighborSettings,
    ) -> Result<Self> {
        Self::build_planned(cell, positions, diameters, settings, Plan::Cheapest)
    }

    fn build_planned(
        cell: &Cell<D>,
        positions: &[Vector<D>],
        diameters: &[f64],
        settings: NeighborSettings,
        plan: Plan,
    ) -> Result<Self> {
        let n = positions.len();
        assert_eq!(n, diameters.len());
        check_settings(n, &settings)?;
        let dmin = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
        let dmax = diameters.iter().cloned().fold(0.0, f64::max);
        check_cell_fits(cell, n, dmax, settings.skin)?;
        let collections = if n == 0 {
            Collections { upper: vec![1.0] }
        } else {
            Collections::geometric(dmin, dmax, settings.collection_ratio)
        };
        let bcell = cell.size_reduced();
        let (s, w) = fold_reduced(&bcell, positions);
        let class: Vec<u8> = diameters.iter().map(|&d| collections.of(d) as u8).collect();
        let widths = bcell.perpendicular_widths();
        let grids: Vec<BinGrid<D>> = (0..collections.len())
            .map(|c| {
                let members: Vec<u32> = (0..n as u32)
                    .filter(|&i| class[i as usize] as usize == c)
                    .collect();
                BinGrid::new(
                    &widths,
                    collections.upper[c] + settings.skin,
                    &s,
                    diameters,
                    &members,
                )
            })
            .collect();
        let searches = plan_searches(&grids, &collections.upper, settings.skin, plan);
        let search = Search {
            s: &s,
            w: &w,
            diameters,
            class: &class,
            grids: &grids,
            searches: &searches,
            upper: &collections.upper,
            h: *bcell.h(),
            skin: settings.skin,
        };
        // rows in parallel chunks, then stitched into one compressed array
        let chunks: Vec<RowChunk> = (0..n)
            .collect::<Vec<_>>()
            .par_chunks(4096)
            .map(|idx| search.rows(idx))
            .collect();
        let (start, list, codes) = stitch(n, chunks)?;
        Ok(NeighborList {
            start,
            list,
            settings,
            collections,
            dmax,
            ref_positions: positions.to_vec(),
            ref_cell: cell.clone(),
            ref_h_inv: *cell.h_inv(),
            codes,
            basis: integer_basis(cell, &bcell),
        })
    }

    /// Image codes of the listed pairs, parallel to the flat array of [`NeighborList::raw`];
    /// `None` when the positions given to [`NeighborList::build`] were so far outside the cell
    /// that an image needed more than ±2 cells (wrap positions first to always get codes).
    pub fn image_codes(&self) -> Option<&[u8]> {
        self.codes.as_deref()
    }

    /// Number of distinct image codes (`5ᵈ`).
    pub fn image_code_count() -> usize {
        (CODE_SPAN as usize).pow(D as u32)
    }

    /// The integer image `n` (user's basis) of `code`: the pair's `j` nearest to `i` sits at
    /// `r_j + H n`, with `H` the cell matrix at build time, and stays so as the box deforms
    /// affinely.
    pub fn image_code(&self, code: u8) -> [i32; D] {
        let mut c = code as i32;
        let mut t = [0i32; D];
        for v in t.iter_mut() {
            *v = c % CODE_SPAN - CODE_HALF;
            c /= CODE_SPAN;
        }
        let mut n = [0i32; D];
        for (r, v) in n.iter_mut().enumerate() {
            *v = (0..D).map(|k| self.basis[r][k] * t[k]).sum();
        }
        n
    }

    /// The largest non-affine displacement any particle may have made since the build, in a
    /// cell deformed to matrix `h`, before the list may miss a contact (half of the skin left
    /// once the strain term of the module docs is paid); 0 when nothing is left.
    pub fn allowed_displacement(&self, h: &Matrix<D>) -> f64 {
        (0.5 * self.skin_budget(&(h * self.ref_h_inv))).max(0.0)
    }

    /// What the strain term of the module docs leaves of the skin for twice the largest
    /// displacement, for the affine map `a` of the box since the build (negative: nothing).
    fn skin_budget(&self, a: &Matrix<D>) -> f64 {
        self.settings.skin - strain_bound(a) * (self.dmax + self.settings.skin)
    }

    /// Neighbors `j` of particle `i` listed with `i` (each pair appears under one member only).
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.list[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.start.len() - 1
    }
    /// True for an empty system.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of listed pairs.
    pub fn pair_count(&self) -> usize {
        self.list.len()
    }

    /// Row offsets and the flat neighbor array (for kernels that walk the list directly).
    pub fn raw(&self) -> (&[u32], &[u32]) {
        (&self.start, &self.list)
    }

    /// All pairs `(i, j)`, each once.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.len()).flat_map(move |i| self.of(i).iter().map(move |&j| (i, j as usize)))
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &NeighborSettings {
        &self.settings
    }

    /// The diameter collections used for binning.
    pub fn collections(&self) -> &Collections {
        &self.collections
    }

    /// True when the list may miss a contact for particles now at `positions` in `cell`
    /// (see the module docs for the bound).
    pub fn needs_rebuild(&self, cell: &Cell<D>, positions: &[Vector<D>]) -> bool {
        if positions.len() != self.ref_positions.len() {
            return true;
        }
        let a = cell.h() * self.ref_h_inv;
        let budget = self.skin_budget(&a);
        if budget <= 0.0 {
            return !positions.is_empty();
        }
        let half = 0.5 * budget;
        let lo0 = *self.ref_cell.lo();
        let lo = *cell.lo();
        let limit = half * half;
        positions
            .par_iter()
            .zip(self.ref_positions.par_iter())
            .any(|(r, r0)| {
                let affine = lo + a * (r0 - lo0);
                cell.minimum_image(&(r - affine)).norm_squared() > limit
            })
    }
}

/// An upper bound on `‖A − I‖₂`, the most the affine map `A` stretches or shrinks any
/// separation (relative to its length). The bound of the module docs needs the operator norm; the
/// Frobenius norm overstates it by √d for the isotropic strain of a compression, while
/// `√(‖M‖₁ ‖M‖∞) ≥ ‖M‖₂` is exact for a diagonal strain of equal entries and never above the
/// Frobenius norm by more than a factor √d; the smaller of the two is taken.
fn strain_bound<const D: usize>(a: &Matrix<D>) -> f64 {
    let m = a - Matrix::<D>::identity();
    let col = (0..D)
        .map(|c| (0..D).map(|r| m[(r, c)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let row = (0..D)
        .map(|r| (0..D).map(|c| m[(r, c)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    (col * row).sqrt().min(m.norm())
}

/// Refuses a skin or collection ratio that cannot make a list, and counts beyond `u32`.
fn check_settings(n: usize, settings: &NeighborSettings) -> Result<()> {
    if !(settings.skin.is_finite() && settings.skin >= 0.0) {
        return Err(Error::Param(format!(
            "neighbor skin {} must be a non-negative number",
            settings.skin
        )));
    }
    if !(settings.collection_ratio.is_finite() && settings.collection_ratio > 1.0) {
        return Err(Error::Param(format!(
            "collection ratio {} must exceed 1 (2–3 is efficient)",
            settings.collection_ratio
        )));
    }
    if n > u32::MAX as usize - 1 {
        return Err(Error::Param(format!(
            "{n} particles exceed the 2^32 neighbor-list limit"
        )));
    }
    Ok(())
}

/// The widest skin a list of particles up to `dmax` across can have in `cell`: the ±1 stencil
/// finds every partner only while the largest cut-off `dmax + skin` stays below half the
/// smallest perpendicular width (beyond it a pair would have two images in range). Zero or
/// less when the particles themselves do not fit.
pub fn widest_skin<const D: usize>(cell: &Cell<D>, dmax: f64) -> f64 {
    cell.min_image_radius() - dmax
}

fn check_cell_fits<const D: usize>(cell: &Cell<D>, n: usize, dmax: f64, skin: f64) -> Result<()> {
    if n > 0 && skin >= widest_skin(cell, dmax) {
        return Err(Error::Geometry(format!(
            "the cell is too small for its largest particle: the largest cut-off D_max + skin = \
             {:.6} must stay below half the smallest perpendicular cell width ({:.6}); \
             replicate the cell or use fewer large particles",
            dmax + skin,
            cell.min_image_radius()
        )));
    }
    Ok(())
}

/// Reduced coordinates in the size-reduced cell folded into `[0, 1)`, and the whole cells `w`
/// taken off, so that each pair's image is known exactly.
fn fold_reduced<const D: usize>(
    bcell: &Cell<D>,
    positions: &[Vector<D>],
) -> (Vec<Vector<D>>, Vec<[i32; D]>) {
    positions
        .par_iter()
        .map(|r| {
            let mut s = bcell.to_reduced(r);
            let mut w = [0i32; D];
            for a in 0..D {
                let mut k = s[a].floor();
                s[a] -= k;
                if s[a] >= 1.0 {
                    s[a] = 0.0;
                    k += 1.0;
                }
                w[a] = k as i32;
            }
            (s, w)
        })
        .unzip()
}

/// The integer matrix `M = H⁻¹ R` from the size-reduced basis `R` to the user's basis `H`.
fn integer_basis<const D: usize>(cell: &Cell<D>, bcell: &Cell<D>) -> [[i32; D]; D] {
    let mut basis = [[0i32; D]; D];
    let m = cell.h_inv() * bcell.h();
    for (r, row) in basis.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)].round() as i32;
        }
    }
    basis
}

/// The rows of one chunk of particles, before they are stitched into the whole list.
struct RowChunk {
    /// Neighbors found for each particle of the chunk, in order.
    counts: Vec<u32>,
    list: Vec<u32>,
    codes: Vec<u8>,
    /// False when some image fell outside the code range.
    codes_ok: bool,
}

/// What the pair search reads: folded reduced positions, whole cells taken off, sizes and
/// collections, the bin grids and the size-reduced cell.
struct Search<'a, const D: usize> {
    s: &'a [Vector<D>],
    w: &'a [[i32; D]],
    diameters: &'a [f64],
    class: &'a [u8],
    grids: &'a [BinGrid<D>],
    /// `searches[a·C + b]`: members of collection `a` search the grid of collection `b`.
    searches: &'a [bool],
    upper: &'a [f64],
    h: Matrix<D>,
    skin: f64,
}

impl<const D: usize> Search<'_, D> {
    /// The neighbors of particles `idx`: each searches its own collection (partners of higher
    /// index only) and, for every other collection, the grid the plan gives its side of the
    /// pair of collections, so a pair is found once.
    fn rows(&self, idx: &[usize]) -> RowChunk {
        let mut out = RowChunk {
            counts: Vec::with_capacity(idx.len()),
            list: Vec::new(),
            codes: Vec::new(),
            codes_ok: true,
        };
        for &i in idx {
            let before = out.list.len();
            let ci = self.class[i] as usize;
            for (cj, grid) in self.grids.iter().enumerate() {
                if !self.searches[ci * self.grids.len() + cj] {
                    continue;
                }
                let reach = 0.5 * (self.diameters[i] + self.upper[cj]) + self.skin;
                grid.for_each_run(&self.s[i], reach, |run| {
                    self.scan_bin(i, cj == ci, grid.bins(run), &mut out)
                });
            }
            out.counts.push((out.list.len() - before) as u32);
        }
        out
    }

    /// Lists the members of one bin within contact distance plus skin of particle `i`, with
    /// the image each was found at.
    #[inline(always)]
    fn scan_bin(
        &self,
        i: usize,
        same_collection: bool,
        (ids, data): (&[u32], &[(Vector<D>, f64)]),
        out: &mut RowChunk,
    ) {
        let (si, wi, di) = (self.s[i], self.w[i], self.diameters[i]);
        for (&j, &(sj, dj)) in ids.iter().zip(data) {
            let j = j as usize;
            if same_collection && j <= i {
                continue;
            }
            // both in [0, 1): the nearest image is at most one cell away
            let mut ds = sj - si;
            let mut k = [0f64; D];
            for a in 0..D {
                k[a] = if ds[a] > 0.5 {
                    1.0
                } else if ds[a] < -0.5 {
                    -1.0
                } else {
                    0.0
                };
                ds[a] -= k[a];
            }
            let dr = self.h * ds;
            let cut = 0.5 * (di + dj) + self.skin;
            if dr.norm_squared() < cut * cut {
                out.list.push(j as u32);
                // image of j nearest i: r_j + R t, t = w_i − w_j − k
                let mut code = 0i32;
                for a in (0..D).rev() {
                    let t = wi[a] - self.w[j][a] - k[a] as i32;
                    if t.abs() > CODE_HALF {
                        out.codes_ok = false;
                    }
                    code = code * CODE_SPAN + (t + CODE_HALF);
                }
                out.codes.push(code.clamp(0, 255) as u8);
            }
        }
    }
}

/// How the side that searches a pair of collections is chosen (tests force either side).
#[derive(Clone, Copy, Debug)]
enum Plan {
    Cheapest,
    #[cfg_attr(not(test), allow(dead_code))]
    SmallerSearches,
    #[cfg_attr(not(test), allow(dead_code))]
    LargerSearches,
}

/// Which side searches each pair of collections: for collections `a < b`, either every member
/// of `a` searches `b`'s grid (a 3ᵈ stencil of bins at least as wide as `b`'s cut-off) or every
/// member of `b` searches `a`'s (a stencil as wide as its reach). With a broad size
/// distribution the small particles outnumber the large by far more than a large particle's
/// reach outspans a small collection's bins, so past a few collections the large ones search:
/// in a 20,000-disk packing at λ = 50, a small disk searching the five larger grids visits
/// about 15 rows of mostly empty bins, while each large disk visits about a dozen rows of the
/// small grid. The choice is made from the expected cost of both and never changes which pairs
/// are listed.
fn plan_searches<const D: usize>(
    grids: &[BinGrid<D>],
    upper: &[f64],
    skin: f64,
    plan: Plan,
) -> Vec<bool> {
    let c = grids.len();
    let mut searches = vec![false; c * c];
    for a in 0..c {
        searches[a * c + a] = true;
        for b in a + 1..c {
            let reach = 0.5 * (upper[a] + upper[b]) + skin;
            let forward = match plan {
                Plan::Cheapest => {
                    grids[b].search_cost(grids[a].members.len(), reach)
                        <= grids[a].search_cost(grids[b].members.len(), reach)
                }
                Plan::SmallerSearches => true,
                Plan::LargerSearches => false,
            };
            if forward {
                searches[a * c + b] = true;
            } else {
                searches[b * c + a] = true;
            }
        }
    }
    searches
}

/// The chunks' rows joined into one compressed array: row starts, neighbors, and the image
/// codes (`None` when some image fell outside the code range).
type Stitched = (Vec<u32>, Vec<u32>, Option<Vec<u8>>);

fn stitch(n: usize, chunks: Vec<RowChunk>) -> Result<Stitched> {
    let total: usize = chunks.iter().map(|r| r.list.len()).sum();
    if total >= u32::MAX as usize {
        return Err(Error::Param(format!(
            "{total} neighbor pairs exceed the 2^32 limit"
        )));
    }
    let mut start = Vec::with_capacity(n + 1);
    let mut list = Vec::with_capacity(total);
    let mut codes = Vec::with_capacity(total);
    let mut codes_ok = true;
    start.push(0u32);
    for chunk in chunks {
        let mut acc = *start.last().unwrap();
        for c in chunk.counts {
            acc += c;
            start.push(acc);
        }
        list.extend_from_slice(&chunk.list);
        codes.extend_from_slice(&chunk.codes);
        codes_ok &= chunk.codes_ok;
    }
    Ok((start, list, codes_ok.then_some(codes)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::psd::PowerLaw;
    use rand::{Rng, SeedableRng};
    use std::collections::BTreeSet;

    /// The rebuild test is rigorous only if the strain bound is at least the operator norm: checked
    /// against the SVD on random strains, and exact for an isotropic compression.
    #[test]
    fn strain_bound_covers_the_operator_norm() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..2000 {
            let m = Matrix::<3>::from_fn(|_, _| rng.random_range(-0.01..0.01));
            let a = Matrix::<3>::identity() + m;
            let exact = m.singular_values().max();
            let b = strain_bound(&a);
            assert!(b >= exact * (1.0 - 1e-12), "{b} < {exact}");
            assert!(b <= m.norm() * (1.0 + 1e-12));
        }
        let iso = Matrix::<2>::identity() * 0.99;
        assert!((strain_bound(&iso) - 0.01).abs() < 1e-15);
    }

    fn random_system<const D: usize>(
        seed: u64,
        n: usize,
        lambda: f64,
        tilts: &[f64],
        side: f64,
    ) -> (Cell<D>, Vec<Vector<D>>, Vec<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let law = PowerLaw::new(2.8, lambda).unwrap();
        let d = law.sample(n, &mut rng);
        let cell =
            Cell::<D>::new(Vector::<D>::repeat(-3.0), Vector::<D>::repeat(side), tilts).unwrap();
        // some points outside the cell, to exercise wrapping
        let pos = (0..n)
            .map(|_| cell.to_cartesian(&Vector::<D>::from_fn(|_, _| rng.random_range(-0.2..1.2))))
            .collect();
        (cell, pos, d)
    }

    fn brute<const D: usize>(
        cell: &Cell<D>,
        pos: &[Vector<D>],
        d: &[f64],
        skin: f64,
    ) -> BTreeSet<(usize, usize)> {
        let mut set = BTreeSet::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let dr = cell.minimum_image(&(pos[j] - pos[i]));
                if dr.norm() < 0.5 * (d[i] + d[j]) + skin {
                    set.insert((i, j));
                }
            }
        }
        set
    }

    fn listed<const D: usize>(nl: &NeighborList<D>) -> BTreeSet<(usize, usize)> {
        let mut set = BTreeSet::new();
        for (i, j) in nl.pairs() {
            let key = (i.min(j), i.max(j));
            assert!(set.insert(key), "pair {key:?} listed twice");
        }
        set
    }

    #[test]
    fn matches_brute_force_3d_triclinic() {
        for (seed, tilts) in [
            (1u64, [0.0, 0.0, 0.0]),
            (2, [20.0, -15.0, 18.0]),
            (3, [31.0, 7.0, -25.0]),
        ] {
            let (cell, pos, d) = random_system::<3>(seed, 1500, 6.0, &tilts, 40.0);
            let nl = NeighborList::build(&cell, &pos, &d, NeighborSettings::default()).unwrap();
            assert_eq!(listed(&nl), brute(&cell, &pos, &d, 0.3), "tilts {tilts:?}");
        }
    }

    #[test]
    fn matches_brute_force_2d_triclinic_wide_sizes() {
        for (seed, tilt) in [(4u64, 0.0), (5, 60.0), (6, -110.0)] {
            let (cell, pos, d) = random_system::<2>(seed, 3000, 25.0, &[tilt], 120.0);
            for ratio in [2.0, 3.0] {
                let s = NeighborSettings {
                    skin: 0.5,
                    collection_ratio: ratio,
                };
                let nl = NeighborList::build(&cell, &pos, &d, s).unwrap();
                assert_eq!(listed(&nl), brute(&cell, &pos, &d, 0.5));
            }
        }
    }

    /// Either side of a pair of collections may search it: both give every pair once, in 2d
    /// and 3d, for tilted cells and sizes spread over several collections (a large particle's
    /// reach then spans many bins of a small collection, wrapping around the cell).
    #[test]
    fn either_search_direction_lists_every_pair_once() {
        let s = NeighborSettings {
            skin: 0.4,
            collection_ratio: 2.0,
        };
        for plan in [Plan::SmallerSearches, Plan::LargerSearches, Plan::Cheapest] {
            for (seed, tilt) in [(7u64, 0.0), (8, -70.0)] {
                let (cell, pos, d) = random_system::<2>(seed, 2500, 30.0, &[tilt], 110.0);
                let nl = NeighborList::build_planned(&cell, &pos, &d, s, plan).unwrap();
                assert_eq!(
                    listed(&nl),
                    brute(&cell, &pos, &d, 0.4),
                    "{plan:?} tilt {tilt}"
                );
            }
            let (cell, pos, d) = random_system::<3>(9, 1500, 8.0, &[9.0, -6.0, 11.0], 30.0);
            let nl = NeighborList::build_planned(&cell, &pos, &d, s, plan).unwrap();
            assert_eq!(listed(&nl), brute(&cell, &pos, &d, 0.4), "{plan:?} 3d");
        }
    }

    #[test]
    fn few_bins_per_axis_do_not_double_count() {
        // the largest collection has one or two bins per axis
        let (cell, pos, d) = random_system::<3>(7, 400, 9.0, &[1.0, 2.0, -3.0], 20.0);
        let nl = NeighborList::build(
            &cell,
            &pos,
            &d,
            NeighborSettings {
                skin: 0.0,
                collection_ratio: 2.0,
            },
        )
        .unwrap();
        assert_eq!(listed(&nl), brute(&cell, &pos, &d, 0.0));
    }

    #[test]
    fn image_codes_give_the_nearest_image_for_any_tilt() {
        for (seed, tilts) in [(11u64, [0.0, 0.0, 0.0]), (12, [35.0, -20.0, 27.0])] {
            let (cell, pos, d) = random_system::<3>(seed, 800, 5.0, &tilts, 30.0);
            let pos: Vec<_> = pos.iter().map(|r| cell.wrap(r).0).collect();
            let nl = NeighborList::build(&cell, &pos, &d, NeighborSettings::default()).unwrap();
            let codes = nl.image_codes().expect("codes for positions within a cell");
            let (start, list) = nl.raw();
            for i in 0..pos.len() {
                for k in start[i] as usize..start[i + 1] as usize {
                    let j = list[k] as usize;
                    let n = nl.image_code(codes[k]);
                    let nv = Vector::<3>::from_fn(|a, _| n[a] as f64);
                    let dr = pos[j] + cell.h() * nv - pos[i];
                    let want = cell.minimum_image(&(pos[j] - pos[i]));
                    assert!(
                        (dr - want).norm() < 1e-9,
                        "pair {i} {j}: {dr:?} vs {want:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn too_small_cell_is_refused() {
        let cell = Cell::<3>::cube(10.0).unwrap();
        let pos = vec![Vector::<3>::zeros(), Vector::<3>::repeat(1.0)];
        let e = NeighborList::build(&cell, &pos, &[5.0, 1.0], NeighborSettings::default());
        assert!(e.unwrap_err().to_string().contains("too small"));
    }

    #[test]
    fn rebuild_bound_catches_motion_and_strain() {
        let (cell, pos, d) = random_system::<3>(8, 500, 4.0, &[1.0, 0.0, 0.5], 30.0);
        let nl = NeighborList::build(&cell, &pos, &d, NeighborSettings::default()).unwrap();
        assert!(!nl.needs_rebuild(&cell, &pos));
        let mut moved = pos.clone();
        moved[17][0] += 0.1; // below half the skin
        assert!(!nl.needs_rebuild(&cell, &moved));
        moved[17][0] += 0.1; // now beyond
        assert!(nl.needs_rebuild(&cell, &moved));
        // a whole-cell translation by a lattice vector is no motion at all
        let shifted: Vec<_> = pos.iter().map(|r| r + cell.h().column(1)).collect();
        assert!(!nl.needs_rebuild(&cell, &shifted));
        // an affine compression moves particles with the box: only the strain term counts
        let mut h = *cell.h();
        h *= 1.0 - 1e-4;
        let c2 = cell.with_h(h).unwrap();
        let remapped: Vec<_> = pos
            .iter()
            .map(|r| c2.to_cartesian(&cell.to_reduced(r)))
            .collect();
        assert!(!nl.needs_rebuild(&c2, &remapped));
        h *= 0.9;
        let c3 = cell.with_h(h).unwrap();
        let remapped: Vec<_> = pos
            .iter()
            .map(|r| c3.to_cartesian(&cell.to_reduced(r)))
            .collect();
        assert!(nl.needs_rebuild(&c3, &remapped));
    }

    #[test]
    fn stays_complete_until_rebuild_is_requested() {
        // random walk: whenever needs_rebuild says no, every contact is still listed
        let (cell, mut pos, d) = random_system::<2>(9, 800, 5.0, &[3.0], 60.0);
        let nl = NeighborList::build(&cell, &pos, &d, NeighborSettings::default()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
        let listed = listed(&nl);
        for _ in 0..200 {
            for r in pos.iter_mut() {
                r[0] += rng.random_range(-0.01..0.01);
                r[1] += rng.random_range(-0.01..0.01);
            }
            if nl.needs_rebuild(&cell, &pos) {
                break;
            }
            for pair in brute(&cell, &pos, &d, 0.0) {
                assert!(listed.contains(&pair));
            }
        }
    }
}
