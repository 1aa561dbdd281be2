//! Shared helpers of the DEM tests: small power-law packings in every state the engine meets,
//! LAMMPS decks that run the same steps as the engine, and a reader for the dumps they write.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use powerjam::cell::{Cell, Vector};
use powerjam::lammps::runner::{Lammps, Target};
use powerjam::packing::{place_dilute, Packing};
use powerjam::protocol::JamParams;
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
    let s = (p.packing_fraction() / phi).powf(1.0 / D as f64);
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

/// `neigh_modify collection/interval` bounds for diameters up to `dmax` (ratio 2).
pub fn collections(dmax: f64) -> String {
    let mut b = Vec::new();
    let mut u = 2.0;
    while u < dmax {
        b.push(format!("{u}"));
        u *= 2.0;
    }
    b.push(format!("{}", dmax + 0.01));
    format!("{} {}", b.len(), b.join(" "))
}

/// A LAMMPS 2021 deck that runs `steps` steps (`run 0` for 0) of the engine's protocol with a
/// fixed box (`deform = false`) or the deform-variable barostat, dumping positions, velocities
/// and forces and printing the pressure tensor every `every` steps with %.17g.
pub fn deck(
    dim: usize,
    params: &JamParams,
    dmax: f64,
    deform: bool,
    steps: u64,
    every: u64,
) -> String {
    let baro = if deform {
        Barostat::Variable
    } else {
        Barostat::Fixed
    };
    deck_for(dim, params, dmax, baro, steps, every)
}

/// Box control of a test deck.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Barostat {
    Fixed,
    /// `fix deform` variables (2021).
    Variable,
    /// `fix deform/pressure` (≥ 2024).
    Pressure,
}

/// [`deck`] with any box control.
pub fn deck_for(
    dim: usize,
    params: &JamParams,
    dmax: f64,
    baro: Barostat,
    steps: u64,
    every: u64,
) -> String {
    let deform = baro == Barostat::Variable;
    let mut s = String::new();
    let f = powerjam::output::fmt_f64;
    s += &format!(
        "units lj\natom_style sphere\ndimension {dim}\nboundary p p p\nread_data data.in\n\
         neighbor {} multi\nneigh_modify delay 0 every 1 check yes collection/interval {}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke {} 0.0 {} 0.0 0.0 0{}\npair_coeff * *\ntimestep {}\n\
         compute P all pressure NULL virial\nfix pv all ave/time 1 1 1 c_P[*]\n",
        f(params.skin),
        collections(dmax),
        f(params.kn),
        f(params.gamma_n),
        if params.limit_damping {
            " limit_damping"
        } else {
            ""
        },
        f(params.dt)
    );
    s += if dim == 2 {
        "fix 1 all nve/sphere disc\nfix 2 all enforce2d\n"
    } else {
        "fix 1 all nve/sphere\n"
    };
    if deform {
        s += &format!(
            "variable pa equal {}\nvariable g equal 1.0/({}*{})\nvariable rmax equal {}\n",
            f(params.pressure),
            f(params.tau),
            f(params.pressure),
            f(params.rate_max)
        );
        let axes: &[(&str, &str, usize, &str)] = if dim == 3 {
            &[
                ("x", "lx", 1, ""),
                ("y", "ly", 2, ""),
                ("z", "lz", 3, ""),
                ("xy", "ly", 4, "t"),
                ("xz", "lz", 5, "t"),
                ("yz", "lz", 6, "t"),
            ]
        } else {
            &[("x", "lx", 1, ""), ("y", "ly", 2, ""), ("xy", "ly", 4, "t")]
        };
        let mut args = String::new();
        for (name, l, k, kind) in axes {
            let err = if kind.is_empty() {
                format!("(c_P[{k}]-v_pa)*v_g")
            } else {
                format!("c_P[{k}]*v_g")
            };
            s += &format!(
                "variable e{name} equal 0.5*(abs({err}+v_rmax)-abs({err}-v_rmax))\n\
                 variable r{name} equal {l}*v_e{name}\n"
            );
            let cur = if kind.is_empty() {
                l.to_string()
            } else {
                name.to_string()
            };
            s += &format!(
                "variable {name}0 equal $({cur})\nvariable d{name} equal {cur}-v_{name}0+dt*v_r{name}\n"
            );
            args += &format!(" {name} variable v_d{name} v_r{name}");
        }
        s += &format!(
            "fix 3 all deform 1{args} remap x{}\n",
            if dim == 3 { " flip no" } else { "" }
        );
    }
    if baro == Barostat::Pressure {
        let mut args = String::new();
        for a in ["x", "y", "z"].iter().take(dim) {
            args += &format!(" {a} pressure ${{pa}} ${{gain}}");
        }
        let tilts: &[&str] = if dim == 3 {
            &["xy", "xz", "yz"]
        } else {
            &["xy"]
        };
        for t in tilts {
            args += &format!(" {t} pressure 0.0 ${{gain}}");
        }
        s += &format!(
            "variable pa index {}\nvariable tau index {}\nvariable gain equal 1.0/(${{tau}}*${{pa}})\n\
             fix 3 all deform/pressure 1{args} max/rate {} normalize/pressure no remap x flip no units box\n\
             fix_modify 3 press P\n",
            f(params.pressure),
            f(params.tau),
            f(params.rate_max)
        );
    }
    s += "thermo_style custom step c_P[1] c_P[2] c_P[3] c_P[4] c_P[5] c_P[6] lx ly lz xy xz yz\n\
          thermo_modify norm no format float %.17g\n";
    s += &format!(
        "thermo {every}\ndump d all custom {every} out.dump id x y z vx vy vz fx fy fz\n\
         dump_modify d format float %.17g sort id\nrun {steps}\n"
    );
    s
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
