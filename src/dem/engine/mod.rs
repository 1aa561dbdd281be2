//! The engine: one step is LAMMPS's `Verlet::run` iteration for the decks' fixes —
//! `initial_integrate` (nve/sphere), neighbor decision and rebuild, pair forces,
//! `final_integrate`, `end_of_step` (the barostat, then the halt test every `K` steps), output.
//!
//! Positions are kept unwrapped between neighbor builds and wrapped (in the size-reduced basis)
//! at each build; pairs carry their periodic image, so the force loop never searches for a
//! minimum image. At every `sort_every`-th build the particles are reordered along a Morton curve
//! of their reduced coordinates so that neighbors sit close in memory. All of this is invisible
//! outside: [`Engine::packing`] returns the particles in their input order, wrapped into the cell
//! with image flags.
//!
//! * [`state`] — the engine's settings outside the protocol and the state a run carries from
//!   step to step (what a checkpoint saves whole);
//! * [`observe`] — what a run reports: thermo rows with the decks' columns, progress, the
//!   observer and the summary;
//! * `step.rs` — one step, in LAMMPS's order of operations;
//! * `run.rs` — the run loop: output cadence, the halt test and the blow-up check every `K`
//!   steps.

pub mod observe;
mod run;
pub mod state;
mod step;

pub use observe::{Observer, Progress, RunSummary, Silent, ThermoRow, Timing};
pub use state::{EngineOptions, EngineState};
pub(crate) use step::morton_order;

use std::sync::Arc;

use crate::cell::Vector;
use crate::dem::barostat::Barostat;
use crate::dem::domain::Domain;
use crate::dem::force::{ContactLaw, ForceScratch, ForceSums, Particle};
use crate::dem::integrate;
use crate::dem::stability::{self, TimeStepLimit};
use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;
use crate::protocol::JamParams;

/// The native DEM engine for a packing of dimension `D`.
pub struct Engine<const D: usize> {
    st: EngineState<D>,
    law: ContactLaw,
    dtfm: Vec<f64>,
    list: NeighborList<D>,
    codes_table: Vec<[i32; D]>,
    shifts: Vec<Vector<D>>,
    scratch: ForceScratch<D>,
    pool: Arc<rayon::ThreadPool>,
    timing: Timing,
    limit: TimeStepLimit,
    dmin: f64,
    last_stats: ForceSums,
    /// The last step's final half-kick is still to be applied (see `step_once`); false
    /// whenever control is outside the run loops.
    kick_pending: bool,
}

/// LAMMPS's sphere mass from a diameter and density (`atom_style sphere`, also in 2d).
pub fn lammps_mass(diameter: f64, density: f64) -> f64 {
    let r = 0.5 * diameter;
    4.0 * std::f64::consts::PI / 3.0 * r * r * r * density
}

/// The engine's thread pool (`threads` = 0: all cores).
pub(crate) fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if threads > 0 {
        b = b.num_threads(threads);
    }
    b.build()
        .map(Arc::new)
        .map_err(|e| Error::Param(format!("cannot start {threads} threads: {e}")))
}

impl<const D: usize> Engine<D> {
    /// Sets up a run of `packing` (LAMMPS `run` setup: wrap, neighbor build, forces of step 0).
    pub fn new(packing: &Packing<D>, params: &JamParams, opts: &EngineOptions) -> Result<Self> {
        packing.validate()?;
        if packing.is_empty() {
            return Err(Error::Param("the packing has no particles".into()));
        }
        if params.dim != D {
            return Err(Error::Param(format!(
                "the parameters are for {}d but the packing is {D}d",
                params.dim
            )));
        }
        if opts.unsafe_params {
            let mut relaxed = params.clone();
            relaxed.tau = relaxed.tau.max(crate::protocol::stable_tau(
                D,
                params.pressure,
                params.dt,
                params.kn,
            ));
            relaxed.validate()?;
        } else {
            params.validate()?;
        }
        if !(opts.overlap_fraction > 0.0 && opts.overlap_fraction <= 1.0) {
            return Err(Error::Param(format!(
                "overlap fraction {} must be in (0, 1]",
                opts.overlap_fraction
            )));
        }
        let n = packing.len();
        let masses: Vec<f64> = (0..n)
            .map(|i| lammps_mass(packing.diameters[i], packing.densities[i]))
            .collect();
        let limit = if opts.unsafe_params {
            stability::time_step_limit(&masses, params.kn, params.gamma_n, D)
        } else {
            stability::check_time_step(packing, &masses, params.dt, params.kn, params.gamma_n)?
        };
        let vel = packing.velocities.clone();
        let p: Vec<Particle<D>> = (0..n)
            .map(|i| Particle {
                x: packing.positions[i],
                v: vel
                    .as_ref()
                    .map(|v| v[i])
                    .unwrap_or_else(Vector::<D>::zeros),
                radius: 0.5 * packing.diameters[i],
                mass: masses[i],
            })
            .collect();
        let domain = Domain::from_cell(&packing.cell);
        let dtfm = integrate::half_kick_factors(&p, params.dt);
        let settings = NeighborSettings {
            skin: params.skin,
            collection_ratio: opts.collection_ratio,
        };
        let cell = domain.to_cell()?;
        let xs: Vec<Vector<D>> = p.iter().map(|q| q.x).collect();
        // a provisional list; `rebuild` replaces it after wrapping
        let list = NeighborList::build(&cell, &xs[..0], &packing.diameters[..0], settings)?;
        let mut e = Engine {
            st: EngineState {
                params: params.clone(),
                opts: opts.clone(),
                f: vec![Vector::<D>::zeros(); n],
                ids: packing.ids.clone(),
                types: packing.types.clone(),
                diam: packing.diameters.clone(),
                dens: packing.densities.clone(),
                orig: (0..n as u32).collect(),
                image: packing.images.clone().unwrap_or_else(|| vec![[0; D]; n]),
                held: xs,
                held_domain: domain,
                barostat: Barostat::new(opts.barostat, params, domain).with_tilt_cap(opts.tilt_cap),
                domain,
                step: 0,
                virial: [0.0; 6],
                mv2: 0.0,
                builds: 0,
                thermo: Vec::new(),
                halted: false,
                limits: (0.0, 0.0),
                p,
            },
            law: ContactLaw {
                kn: params.kn,
                gamma_n: params.gamma_n,
                limit_damping: params.limit_damping,
            },
            dtfm,
            list,
            codes_table: Vec::new(),
            shifts: Vec::new(),
            scratch: ForceScratch::default(),
            pool: pool(opts.threads)?,
            timing: Timing::default(),
            limit,
            dmin: packing
                .diameters
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min),
            last_stats: ForceSums::default(),
            kick_pending: false,
        };
        e.rebuild(true)?;
        e.compute_forces(true);
        let frac = opts.overlap_fraction;
        let e_lim = 0.5 * params.kn * (frac * e.dmin).powi(2);
        let zero = vec![Vector::<D>::zeros(); e.len()];
        e.st.mv2 = integrate::final_kick(&mut e.st.p, &zero, &e.dtfm, false);
        e.st.limits = (
            frac.max(1.5 * e.last_stats.max_overlap),
            e_lim.max(4.0 * e.ke_per_particle()),
        );
        Ok(e)
    }

    /// Continues from a saved state (see [`crate::dem::checkpoint`]), with `threads` replacing
    /// the stored thread count when `Some`.
    pub fn from_state(mut st: EngineState<D>, threads: Option<usize>) -> Result<Self> {
        st.check()?;
        if let Some(t) = threads {
            st.opts.threads = t;
        }
        let masses: Vec<f64> = st.p.iter().map(|q| q.mass).collect();
        let limit = stability::time_step_limit(&masses, st.params.kn, st.params.gamma_n, D);
        let settings = NeighborSettings {
            skin: st.params.skin,
            collection_ratio: st.opts.collection_ratio,
        };
        let list = NeighborList::build(&st.held_domain.to_cell()?, &st.held, &st.diam, settings)?;
        let mut e = Engine {
            law: ContactLaw {
                kn: st.params.kn,
                gamma_n: st.params.gamma_n,
                limit_damping: st.params.limit_damping,
            },
            pool: pool(st.opts.threads)?,
            dtfm: integrate::half_kick_factors(&st.p, st.params.dt),
            dmin: st.diam.iter().cloned().fold(f64::INFINITY, f64::min),
            list,
            codes_table: Vec::new(),
            shifts: Vec::new(),
            scratch: ForceScratch::default(),
            timing: Timing::default(),
            limit,
            last_stats: ForceSums::default(),
            kick_pending: false,
            st,
        };
        e.refresh_codes()?;
        Ok(e)
    }

    /// The state to save: everything [`Engine::from_state`] needs to continue bit for bit.
    pub fn state(&self) -> &EngineState<D> {
        &self.st
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.st.p.len()
    }
    /// Never true (an engine has particles).
    pub fn is_empty(&self) -> bool {
        self.st.p.is_empty()
    }
    /// Current step.
    pub fn step(&self) -> u64 {
        self.st.step
    }
    /// The protocol parameters.
    pub fn params(&self) -> &JamParams {
        &self.st.params
    }
    /// Moves the step budget (a resumed run that stopped at its `max_steps` goes on from where it
    /// stood; nothing else of the protocol changes).
    pub fn set_max_steps(&mut self, n: u64) {
        self.st.params.max_steps = n;
    }
    /// Engine options.
    pub fn options(&self) -> &EngineOptions {
        &self.st.opts
    }
    /// Current box.
    pub fn domain(&self) -> &Domain<D> {
        &self.st.domain
    }
    /// Virial of the last force evaluation (LAMMPS order).
    pub fn virial(&self) -> &[f64; 6] {
        &self.st.virial
    }
    /// Pressure tensor `W/V` with the current box (LAMMPS order).
    pub fn pressure(&self) -> [f64; 6] {
        let inv = 1.0 / self.st.domain.volume();
        self.st.virial.map(|w| w * inv)
    }
    /// Kinetic energy per particle after the last full step.
    pub fn ke_per_particle(&self) -> f64 {
        0.5 * self.st.mv2 / self.len() as f64
    }
    /// Time spent so far in each part of the step.
    pub fn timing(&self) -> &Timing {
        &self.timing
    }
    /// Neighbor-list builds so far.
    pub fn neighbor_builds(&self) -> u64 {
        self.st.builds
    }
    /// The Δt limits of this packing.
    pub fn time_step_limit(&self) -> &TimeStepLimit {
        &self.limit
    }
    /// Thermo rows written so far.
    pub fn thermo_rows(&self) -> &[ThermoRow] {
        &self.st.thermo
    }
    /// True once the halt test has passed.
    pub fn halted(&self) -> bool {
        self.st.halted
    }

    /// Forces on the particles in input order (from the last evaluation).
    pub fn forces(&self) -> Vec<Vector<D>> {
        let mut out = vec![Vector::<D>::zeros(); self.len()];
        for (k, &o) in self.st.orig.iter().enumerate() {
            out[o as usize] = self.st.f[k];
        }
        out
    }

    /// Packing fraction `ρ = Σ k_d D^d / V` (as [`Packing::rho`], with the box's volume).
    pub fn rho(&self) -> f64 {
        crate::packing::solid_volume(D, self.st.diam.iter().copied()) / self.st.domain.volume()
    }

    /// The current state as a packing in input order, wrapped into the cell with image flags
    /// and velocities.
    pub fn packing(&self) -> Result<Packing<D>> {
        let cell = self.st.domain.to_cell()?;
        let n = self.len();
        let mut pk = Packing::new(cell.clone(), vec![Vector::<D>::zeros(); n], vec![0.0; n]);
        let mut vel = vec![Vector::<D>::zeros(); n];
        let mut img = vec![[0i32; D]; n];
        for k in 0..n {
            let o = self.st.orig[k] as usize;
            let (w, im) = cell.wrap(&self.st.p[k].x);
            pk.positions[o] = w;
            vel[o] = self.st.p[k].v;
            img[o] = std::array::from_fn(|a| self.st.image[k][a] + im[a]);
            pk.ids[o] = self.st.ids[k];
            pk.types[o] = self.st.types[k];
            pk.diameters[o] = self.st.diam[k];
            pk.densities[o] = self.st.dens[k];
        }
        pk.velocities = Some(vel);
        pk.images = Some(img);
        Ok(pk)
    }
}
