//! The contact graph: every pair with overlap `δ > tol`, from the size-aware neighbor list.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;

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
