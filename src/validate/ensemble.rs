//! Ensembles of jammed states: K perturbed copies of one dilute packing, each jammed by each
//! engine (or protocol), so that engines can be compared where only statistics can agree.
//!
//! Copy k moves every particle of the dilute state by a seeded uniform displacement in
//! `[−a, a]^d` (`a` = `perturbation`, σ units; 1e-3 by default): far below any length of the
//! packing, yet enough for chaotic jamming dynamics to reach a different end state. All engines
//! jam the same K copies. The jam goes through the library: [`crate::dem::jam`] for the native
//! engine, [`crate::lammps::deck::DeckSpec`] and [`crate::lammps::runner::Lammps`] for LAMMPS.
//!
//! [`Protocol`] says how a copy is jammed: `paper` (the paper's masses, ρ_m = 1) or `masses`
//! (the same dynamics with ρ_m = 1/D, i.e. M ∝ D², which leaves the statics alone and jams
//! faster), or `minimize` (enthalpy minimisation of [`crate::dem::minimize`], native only: LAMMPS
//! has no minimiser that moves the cell with `gran/hooke`); a new protocol is one more variant
//! and one more arm in [`jam_one`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::dem::{self, BarostatKind, EngineOptions, Silent};
use crate::error::{Error, Result};
use crate::lammps::deck::{DeckSpec, NeighborStyle};
use crate::lammps::runner::Lammps;
use crate::packing::Packing;
use crate::protocol::JamParams;
use crate::validate::engines::EngineSpec;

/// How a copy is brought to the jammed state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// The paper's constant-pressure compression with its masses (ρ_m = 1).
    #[default]
    Paper,
    /// The same compression with masses rescaled to M ∝ D² (ρ_m = 1/D).
    Masses,
    /// Enthalpy minimisation at the applied pressure (native engine only; `jam --protocol
    /// minimize`), halted on the stresses and on every particle's force balance.
    Minimize,
    /// The paper's compression (either engine) to KE/N below [`crate::jam::DEFAULT_HANDOVER_KE`],
    /// then the minimiser (`jam --protocol hybrid`).
    Hybrid,
}

impl Protocol {
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Paper => "paper",
            Protocol::Masses => "masses",
            Protocol::Minimize => "minimize",
            Protocol::Hybrid => "hybrid",
        }
    }

    /// The packing this protocol starts from.
    fn prepare<const D: usize>(self, p: &Packing<D>) -> Packing<D> {
        let mut p = p.clone();
        if self == Protocol::Masses {
            p.densities = p.diameters.iter().map(|d| 1.0 / d).collect();
        }
        p
    }
}

/// Settings of an ensemble.
#[derive(Clone, Debug, Serialize)]
pub struct EnsembleOptions {
    /// Copies per engine.
    pub seeds: usize,
    /// Displacement amplitude of the copies (σ units).
    pub perturbation: f64,
    /// Protocol of engines that do not name one.
    pub protocol: Protocol,
    /// Native engine's threads.
    pub threads: usize,
}

/// One jam of the ensemble.
#[derive(Clone, Debug, Serialize)]
pub struct JamRecord {
    pub engine: String,
    pub protocol: String,
    pub seed: u64,
    pub halted: bool,
    pub steps: Option<u64>,
    pub wall_seconds: f64,
    /// The final state, relative to the output folder.
    pub file: String,
}

/// Copy `seed` of `p`: every particle displaced uniformly in `[−a, a]^d`, wrapped into the cell.
pub fn perturbed<const D: usize>(p: &Packing<D>, seed: u64, a: f64) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut q = p.clone();
    for r in q.positions.iter_mut() {
        let dr = crate::cell::Vector::<D>::from_fn(|_, _| a * (2.0 * rng.random::<f64>() - 1.0));
        *r = p.cell.wrap(&(*r + dr)).0;
    }
    q.images = None;
    q
}

/// Jams `p` with engine `spec` under `protocol`, working in `work`. Returns the final state,
/// whether the halt criteria were met, and the number of steps (of the dynamics, or the
/// minimiser's evaluations).
pub fn jam_one<const D: usize>(
    p: &Packing<D>,
    base: &JamParams,
    spec: &EngineSpec,
    protocol: Protocol,
    threads: usize,
    work: &Path,
) -> Result<(Packing<D>, bool, Option<u64>)> {
    let mut params = spec.params(base);
    let start = protocol.prepare(p);
    if protocol == Protocol::Hybrid {
        params.tol_ke = params.tol_ke.max(crate::jam::DEFAULT_HANDOVER_KE);
        let (stage, halted, steps) =
            jam_one(&start, &params, spec, Protocol::Paper, threads, work)?;
        if !halted {
            return Ok((stage, false, steps));
        }
        let mp = crate::dem::minimize::MinimizeParams::for_jam(&params);
        let out =
            crate::dem::minimize::jam(&stage, &mp, threads, &mut crate::dem::minimize::Quiet)?;
        return Ok((out.packing, out.summary.halted, steps));
    }
    match spec.kind.target() {
        None if protocol == Protocol::Minimize => {
            let mp = crate::dem::minimize::MinimizeParams::for_jam(&params);
            let out =
                crate::dem::minimize::jam(&start, &mp, threads, &mut crate::dem::minimize::Quiet)?;
            Ok((
                out.packing,
                out.summary.halted,
                Some(out.summary.evaluations),
            ))
        }
        Some(_) if protocol == Protocol::Minimize => Err(Error::Param(format!(
            "{}: protocol minimize runs on the native engine only (LAMMPS refuses a cell-moving \
             minimiser with gran/hooke, whose pairs carry no energy); use rust:protocol=minimize",
            spec.label
        ))),
        None => {
            let opts = EngineOptions {
                barostat: BarostatKind::DeformPressure,
                tilt_cap: spec.tilt_cap(),
                threads,
                ..Default::default()
            };
            let out = dem::jam(&start, &params, &opts, &mut Silent)?;
            Ok((out.packing, out.summary.halted, Some(out.summary.steps)))
        }
        Some(target) => {
            let deck =
                DeckSpec::for_packing(target, params, NeighborStyle::Multi, &start).render()?;
            let lmp = Lammps::find(target)?;
            std::fs::create_dir_all(work).map_err(|e| Error::io(work, e))?;
            crate::lammps::data::write_data(
                &work.join("in.data"),
                &start,
                "powerjam validate --jam",
            )?;
            let out = lmp.run(&deck, work, &[], 1)?;
            let halted = out.log.contains("Fix halt condition");
            let steps = out
                .thermo
                .first()
                .and_then(|t| t.last("Step"))
                .map(|s| s as u64);
            let fin = crate::lammps::data::read_data_dim::<D>(&work.join("jam.data"))?;
            Ok((fin, halted, steps))
        }
    }
}

/// A file-name-safe form of an engine label.
pub fn slug(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Jams `opts.seeds` perturbed copies of `p` with every engine, writing each final state to
/// `dir/states/`. Returns, per engine, the states with their records.
#[allow(clippy::type_complexity)]
pub fn jam_ensemble<const D: usize>(
    p: &Packing<D>,
    base: &JamParams,
    engines: &[EngineSpec],
    opts: &EnsembleOptions,
    dir: &Path,
    log: &mut dyn FnMut(&JamRecord),
) -> Result<Vec<Vec<(Packing<D>, JamRecord)>>> {
    if opts.seeds == 0 {
        return Err(Error::Param("--seeds must be at least 1".into()));
    }
    if !(opts.perturbation.is_finite() && opts.perturbation >= 0.0) {
        return Err(Error::Param(format!(
            "--perturbation {} must be a non-negative length",
            opts.perturbation
        )));
    }
    let states = dir.join("states");
    std::fs::create_dir_all(&states).map_err(|e| Error::io(&states, e))?;
    let work = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir(), e))?;
    let copies: Vec<Packing<D>> = (1..=opts.seeds as u64)
        .map(|k| perturbed(p, k, opts.perturbation))
        .collect();
    let mut out = Vec::new();
    for spec in engines {
        let protocol = spec.protocol.unwrap_or(opts.protocol);
        let mut side = Vec::new();
        for (k, copy) in copies.iter().enumerate() {
            let seed = k as u64 + 1;
            let t0 = Instant::now();
            let wd: PathBuf = work.path().join(format!("{}-{seed}", slug(&spec.label)));
            let (fin, halted, steps) = jam_one(copy, base, spec, protocol, opts.threads, &wd)?;
            let name = format!("states/{}-seed{seed}.data", slug(&spec.label));
            crate::lammps::data::write_data(
                &dir.join(&name),
                &fin,
                &format!("powerjam validate --jam: {} seed {seed}", spec.label),
            )?;
            let rec = JamRecord {
                engine: spec.label.clone(),
                protocol: protocol.name().into(),
                seed,
                halted,
                steps,
                wall_seconds: t0.elapsed().as_secs_f64(),
                file: name,
            };
            log(&rec);
            side.push((fin, rec));
        }
        out.push(side);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::{Cell, Vector};

    #[test]
    fn copies_are_small_seeded_displacements() {
        let cell = Cell::<2>::cube(10.0).unwrap();
        let p = Packing::new(
            cell,
            vec![Vector::<2>::new(0.0001, 5.0), Vector::<2>::new(5.0, 5.0)],
            vec![1.0, 2.0],
        );
        let a = perturbed(&p, 1, 1e-3);
        let b = perturbed(&p, 1, 1e-3);
        let c = perturbed(&p, 2, 1e-3);
        assert_eq!(a.positions, b.positions);
        assert_ne!(a.positions, c.positions);
        for (x, y) in a.positions.iter().zip(&p.positions) {
            let d = p.cell.minimum_image(&(x - y));
            assert!(d.amax() <= 1e-3 && d.amax() > 0.0);
        }
        // wrapped into the cell
        assert!(a.positions.iter().all(|r| r[0] >= 0.0 && r[0] < 10.0));
        let m = Protocol::Masses.prepare(&p);
        assert_eq!(m.densities, vec![1.0, 0.5]);
    }
}
