//! Shared helpers of the DEM tests: small power-law packings in every state the engine meets,
//! LAMMPS decks that run the same steps as the engine, and a reader for the dumps they write.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use powerjam::cell::{Cell, Vector};
use powerjam::lammps::runner::{Lammps, Target};
use powerjam::packing::{place_dilute, Packing};
use powerjam::psd::PowerLaw;
use rand::{Rng, SeedableRng};

/// Dilute random power-law packing (β, λ) of `n` particles at packing fraction `phi0`.
pub fn dilute<const D: usize>(
    seed: u64,
    n: usize,
    beta: f64,
    lambda: f64,
    phi0: f64,
) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let law = PowerLaw::new(beta, lambda).unwrap();
    let d = law.sample_guaranteed(n, 2, &mut rng).unwrap();
    place_dilute::<D, _>(&d, phi0, &mut rng).unwrap().0
}

/// The same packing mapped affinely into a tilted cell at packing fraction `phi`
/// (overlapping when `phi` is above jamming), with random velocities of scale `vscale`.
pub fn squeezed<const D: usize>(
    seed: u64,
    n: usize,
    lambda: f64,
    phi: f64,
    vscale: f64,
) -> Packing<D> {
    let mut p = dilute::<D>(seed, n, 2.8, lambda, 0.2);
    let s = (p.rho() / phi).powf(1.0 / D as f64);
    let old = p.cell.clone();
    let len = old.lengths() * s;
    let tilts: Vec<f64> = match D {
        2 => vec![0.07 * len[0]],
        _ => vec![0.07 * len[0], -0.05 * len[0], 0.04 * len[1]],
    };
    let cell = Cell::<D>::new(Vector::<D>::repeat(-1.25), len, &tilts).unwrap();
    for r in p.positions.iter_mut() {
        *r = cell.to_cartesian(&old.to_reduced(r));
    }
    p.cell = cell;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    p.velocities = Some(
        (0..p.len())
            .map(|_| Vector::<D>::from_fn(|_, _| vscale * (rng.random::<f64>() - 0.5)))
            .collect(),
    );
    p
}

/// Debian's LAMMPS, or a panic saying how to install it.
pub fn lmp2021() -> Lammps {
    Lammps::find(Target::Lammps2021)
        .unwrap_or_else(|e| panic!("these tests run LAMMPS 29Sep2021 as the reference engine: {e}"))
}

/// LAMMPS ≥ 2024 (the PyPI wheel), or a panic saying how to install it.
pub fn lmp2024() -> Lammps {
    Lammps::find(Target::Lammps2024)
        .unwrap_or_else(|e| panic!("these tests run LAMMPS >= 2024 as the reference engine: {e}"))
}

/// One frame of a dump: box bounds line values and the per-atom columns keyed by id.
#[derive(Clone, Debug)]
pub struct Frame {
    pub step: u64,
    pub bounds: Vec<Vec<f64>>,
    pub columns: Vec<String>,
    pub atoms: BTreeMap<u64, Vec<f64>>,
}

impl Frame {
    pub fn col(&self, name: &str) -> usize {
        self.columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    }
}

/// Reads every frame of a text dump written by LAMMPS.
pub fn read_frames(path: &Path) -> Vec<Frame> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let mut frames = Vec::new();
    while let Some(l) = lines.next() {
        if !l.starts_with("ITEM: TIMESTEP") {
            continue;
        }
        let step = lines.next().unwrap().trim().parse().unwrap();
        lines.next();
        let n: usize = lines.next().unwrap().trim().parse().unwrap();
        lines.next();
        let bounds = (0..3)
            .map(|_| {
                lines
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect()
            })
            .collect();
        let header = lines.next().unwrap();
        let columns: Vec<String> = header
            .split_whitespace()
            .skip(2)
            .map(String::from)
            .collect();
        let mut atoms = BTreeMap::new();
        for _ in 0..n {
            let v: Vec<f64> = lines
                .next()
                .unwrap()
                .split_whitespace()
                .map(|v| v.parse().unwrap())
                .collect();
            atoms.insert(v[0] as u64, v);
        }
        frames.push(Frame {
            step,
            bounds,
            columns,
            atoms,
        });
    }
    frames
}

/// Writes the data file the decks read.
pub fn write_input<const D: usize>(dir: &Path, p: &Packing<D>) {
    powerjam::lammps::data::write_data(&dir.join("data.in"), p, "powerjam dem test").unwrap();
}

/// Rattler fraction φ_R and mean contact number of the non-rattlers Z_NR of a packing:
/// contacts are strict overlaps, rattlers the complement of the (d+1)-core.
pub fn network<const D: usize>(p: &Packing<D>) -> (f64, f64) {
    use powerjam::neighbor::{NeighborList, NeighborSettings};
    let s = NeighborSettings {
        skin: 0.0,
        collection_ratio: 2.0,
    };
    let nl = NeighborList::build(&p.cell, &p.positions, &p.diameters, s).unwrap();
    let n = p.len();
    let mut adj = vec![Vec::new(); n];
    for (i, j) in nl.pairs() {
        let d = p
            .cell
            .minimum_image(&(p.positions[i] - p.positions[j]))
            .norm();
        if d < 0.5 * (p.diameters[i] + p.diameters[j]) {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    let mut deg: Vec<usize> = adj.iter().map(|a| a.len()).collect();
    let mut rattler = vec![false; n];
    let mut work: Vec<usize> = (0..n).filter(|&i| deg[i] < D + 1).collect();
    for &i in &work {
        rattler[i] = true;
    }
    while let Some(i) = work.pop() {
        for &j in &adj[i] {
            if !rattler[j] {
                deg[j] -= 1;
                if deg[j] < D + 1 {
                    rattler[j] = true;
                    work.push(j);
                }
            }
        }
    }
    let nr = rattler.iter().filter(|&&r| r).count();
    let z: usize = (0..n).filter(|&i| !rattler[i]).map(|i| deg[i]).sum();
    (nr as f64 / n as f64, z as f64 / (n - nr).max(1) as f64)
}
