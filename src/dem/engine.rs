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

use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::cell::{Matrix, Vector};
use crate::dem::barostat::{remap, Barostat, BarostatKind};
use crate::dem::domain::Domain;
use crate::dem::force::{self, ContactLaw, ForceScratch, ForceSums, Particle};
use crate::dem::halt::{self, KineticEnergy};
use crate::dem::integrate;
use crate::dem::stability::{self, TimeStepLimit};
use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;
use crate::protocol::{HaltKe, JamParams};

/// Engine settings that are not part of the protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EngineOptions {
    /// Box control.
    pub barostat: BarostatKind,
    /// Worker threads (0: all cores). Results are bitwise reproducible for a given count.
    pub threads: usize,
    /// Skip the refusal of an unstable τ or Δt (to study the instability itself).
    pub unsafe_params: bool,
    /// Blow-up threshold: largest overlap, as a fraction of the smaller diameter.
    pub overlap_fraction: f64,
    /// Re-sort particles along a Morton curve every this many neighbor builds (0: never).
    pub sort_every: u64,
    /// Ratio of the diameter collections of the neighbor bins.
    pub collection_ratio: f64,
    /// How the deform-pressure barostat caps tilt rates (see [`crate::dem::barostat::TiltCap`]).
    #[serde(default)]
    pub tilt_cap: crate::dem::barostat::TiltCap,
}

impl Default for EngineOptions {
    fn default() -> Self {
        EngineOptions {
            barostat: BarostatKind::DeformPressure,
            threads: 1,
            unsafe_params: false,
            overlap_fraction: 0.5,
            sort_every: 10,
            collection_ratio: 2.0,
            tilt_cap: Default::default(),
        }
    }
}

/// Wall time spent per part of the step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub pair: f64,
    pub neighbor: f64,
    pub integrate: f64,
    pub barostat: f64,
    pub other: f64,
}

impl Timing {
    pub fn total(&self) -> f64 {
        self.pair + self.neighbor + self.integrate + self.barostat + self.other
    }
}

/// One row of the thermo table, with the decks' columns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermoRow {
    pub step: u64,
    /// `Σ ½ m v² / N`.
    pub ke: f64,
    /// Virial pressure tensor, LAMMPS order (xx, yy, zz, xy, xz, yz).
    pub pressure: [f64; 6],
    /// Packing fraction.
    pub phi: f64,
    pub lengths: Vec<f64>,
    /// xy (2d) or xy, xz, yz (3d).
    pub tilts: Vec<f64>,
    /// Pressure part of the halt test.
    pub okp: bool,
    /// Backbone KE per non-rattler and rattler count (backbone halt only).
    pub backbone: Option<(f64, usize)>,
}

impl ThermoRow {
    /// Column names, as LAMMPS heads the thermo output of our decks (`lammps_inputs/`).
    pub fn columns(dim: usize, backbone: bool) -> Vec<String> {
        let mut c = vec!["Step".to_string(), "v_keatom".into()];
        if backbone {
            c.push("v_kebbN".into());
            c.push("c_rh".into());
        }
        c.extend(Self::state_columns(dim, "v_phi"));
        c.push("v_okp".into());
        c
    }

    /// The pressure components, the packing-fraction column `density` and the box, as the decks
    /// name them (shared with the minimiser's table).
    pub fn state_columns(dim: usize, density: &str) -> Vec<String> {
        let mut c: Vec<String> = Self::pressure_slots(dim)
            .iter()
            .map(|k| format!("c_P[{}]", k + 1))
            .collect();
        c.push(density.into());
        c.extend(["Lx", "Ly", "Lz"].iter().take(dim).map(|s| s.to_string()));
        c.extend(
            ["Xy", "Xz", "Yz"]
                .iter()
                .take(if dim == 3 { 3 } else { 1 })
                .map(|s| s.to_string()),
        );
        c
    }

    /// Values in the order of [`ThermoRow::state_columns`].
    pub fn state_values(
        dim: usize,
        pressure: &[f64; 6],
        rho: f64,
        lengths: &[f64],
        tilts: &[f64],
    ) -> Vec<f64> {
        let mut v: Vec<f64> = Self::pressure_slots(dim)
            .iter()
            .map(|&k| pressure[k])
            .collect();
        v.push(rho);
        v.extend_from_slice(lengths);
        v.extend_from_slice(tilts);
        v
    }

    /// Pressure components a `dim`-dimensional deck reports (LAMMPS indices − 1).
    pub fn pressure_slots(dim: usize) -> Vec<usize> {
        if dim == 3 {
            vec![0, 1, 2, 3, 4, 5]
        } else {
            vec![0, 1, 3]
        }
    }

    /// Values in the order of [`ThermoRow::columns`].
    pub fn values(&self, dim: usize) -> Vec<f64> {
        let mut v = vec![self.step as f64, self.ke];
        if let Some((k, n)) = self.backbone {
            v.push(k);
            v.push(n as f64);
        }
        v.extend(Self::state_values(
            dim,
            &self.pressure,
            self.phi,
            &self.lengths,
            &self.tilts,
        ));
        v.push(if self.okp { 1.0 } else { 0.0 });
        v
    }
}

/// A progress report (every halt-test interval).
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    pub step: u64,
    pub max_steps: u64,
    pub ke: f64,
    pub pressure_error: f64,
    pub phi: f64,
    pub wall: Duration,
}

/// What the engine tells whoever drives it (`Send`: a multi-threaded run calls it from a worker
/// of the engine's thread pool).
pub trait Observer<const D: usize>: Send {
    /// Every halt-test interval.
    fn progress(&mut self, _p: &Progress) {}
    /// Every `thermo_every` steps, at step 0 and at the last step.
    fn thermo(&mut self, _row: &ThermoRow) -> Result<()> {
        Ok(())
    }
    /// Every `dump_every` steps (when > 0).
    fn dump(&mut self, _engine: &Engine<D>) -> Result<()> {
        Ok(())
    }
    /// Every halt-test interval, with the state consistent and checked; may save a checkpoint.
    fn checkpoint(&mut self, _engine: &Engine<D>) -> Result<()> {
        Ok(())
    }
}

/// An observer that does nothing.
pub struct Silent;
impl<const D: usize> Observer<D> for Silent {}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The halt criteria were met (otherwise the step limit was reached).
    pub halted: bool,
    pub steps: u64,
    pub final_row: ThermoRow,
    pub neighbor_builds: u64,
    pub timing: Timing,
    /// Wall time of this process's part of the run, in seconds.
    pub wall: f64,
    pub dt_limit: f64,
}

/// Everything a run carries from one step to the next: the state a checkpoint saves whole and
/// [`Engine::from_state`] continues from, bit for bit. What the engine derives from it (the
/// neighbor list, image shifts, half-kick factors, the thread pool) is rebuilt on restore; the
/// neighbor list from the positions and box held at its last build, which reproduces it exactly,
/// pair order included.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct EngineState<const D: usize> {
    params: JamParams,
    opts: EngineOptions,
    p: Vec<Particle<D>>,
    f: Vec<Vector<D>>,
    ids: Vec<u64>,
    types: Vec<u32>,
    diam: Vec<f64>,
    dens: Vec<f64>,
    /// Original index of each internal slot.
    orig: Vec<u32>,
    /// Image flags (user basis) of the internal positions.
    #[serde(with = "crate::dem::serde_arrays::vec")]
    image: Vec<[i32; D]>,
    /// Positions and box at the last neighbor build.
    held: Vec<Vector<D>>,
    held_domain: Domain<D>,
    domain: Domain<D>,
    barostat: Barostat<D>,
    step: u64,
    virial: [f64; 6],
    /// `Σ m v²` after the last final half-kick.
    mv2: f64,
    builds: u64,
    thermo: Vec<ThermoRow>,
    halted: bool,
    /// Blow-up limits: overlap fraction and KE per particle (never below what the input had).
    limits: (f64, f64),
}

impl<const D: usize> EngineState<D> {
    /// The protocol parameters of the run.
    pub fn params(&self) -> &JamParams {
        &self.params
    }
    /// Engine options of the run.
    pub fn options(&self) -> &EngineOptions {
        &self.opts
    }
    /// Steps done.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Refuses a state whose per-particle arrays disagree in length (a file that decodes but
    /// was not written by [`Engine::state`]).
    fn check(&self) -> Result<()> {
        let n = self.p.len();
        let lens = [
            self.f.len(),
            self.ids.len(),
            self.types.len(),
            self.diam.len(),
            self.dens.len(),
            self.orig.len(),
            self.image.len(),
            self.held.len(),
        ];
        if n == 0 || lens.iter().any(|&l| l != n) || self.orig.iter().any(|&o| o as usize >= n) {
            return Err(Error::Param(format!(
                "inconsistent engine state: {n} particles but per-particle arrays of lengths \
                 {lens:?}"
            )));
        }
        if self.params.dim != D {
            return Err(Error::Param(format!(
                "the state's parameters are for {}d but it holds a {D}d run",
                self.params.dim
            )));
        }
        Ok(())
    }
}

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
}

/// The permutation that orders positions along a Morton curve of their reduced coordinates in
/// `red` (10 bits per axis in 3d, 16 in 2d): neighbors in space end up close in memory.
pub(crate) fn morton_order<'a, const D: usize>(
    red: &crate::cell::Cell<D>,
    xs: impl Iterator<Item = &'a Vector<D>>,
) -> Vec<usize> {
    let bits = if D == 3 { 10 } else { 16 };
    let scale = (1u64 << bits) as f64;
    let mut keys: Vec<(u64, u32)> = xs
        .enumerate()
        .map(|(k, x)| {
            let s = red.wrapped_reduced(x);
            let c: [u64; D] =
                std::array::from_fn(|a| ((s[a] * scale) as u64).min((1u64 << bits) - 1));
            let mut key = 0u64;
            for b in (0..bits).rev() {
                for a in (0..D).rev() {
                    key = (key << 1) | ((c[a] >> b) & 1);
                }
            }
            (key, k as u32)
        })
        .collect();
    keys.sort_unstable();
    keys.iter().map(|&(_, k)| k as usize).collect()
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

    /// Wraps positions, optionally re-sorts, and rebuilds the neighbor list.
    fn rebuild(&mut self, first: bool) -> Result<()> {
        let t0 = Instant::now();
        let cell = self.st.domain.to_cell()?;
        let red = cell.size_reduced();
        let m = cell.h_inv() * red.h();
        let basis: [[i32; D]; D] =
            std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)].round() as i32));
        {
            let (p, image) = (&mut self.st.p, &mut self.st.image);
            self.pool.install(|| {
                use rayon::prelude::*;
                p.par_iter_mut()
                    .zip(image.par_iter_mut())
                    .for_each(|(q, im)| {
                        let (w, t) = red.wrap(&q.x);
                        if t.iter().any(|&k| k != 0) {
                            q.x = w;
                            for (r, v) in im.iter_mut().enumerate() {
                                *v += (0..D).map(|c| basis[r][c] * t[c]).sum::<i32>();
                            }
                        }
                    })
            });
        }
        if self.st.opts.sort_every > 0 && (first || self.st.builds % self.st.opts.sort_every == 0) {
            self.sort(&red);
        }
        self.st.held = self.st.p.iter().map(|q| q.x).collect();
        self.st.held_domain = self.st.domain;
        let settings = NeighborSettings {
            skin: self.st.params.skin,
            collection_ratio: self.st.opts.collection_ratio,
        };
        let (held, diam) = (&self.st.held, &self.st.diam);
        self.list = self
            .pool
            .install(|| NeighborList::build(&cell, held, diam, settings))?;
        self.st.builds += 1;
        self.scratch.invalidate();
        self.refresh_codes()?;
        self.timing.neighbor += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn refresh_codes(&mut self) -> Result<()> {
        if self.list.image_codes().is_none() {
            return Err(Error::Geometry(
                "a particle left the cell by more than two cell lengths between neighbor builds"
                    .into(),
            ));
        }
        self.codes_table = (0..NeighborList::<D>::image_code_count())
            .map(|c| self.list.image_code(c as u8))
            .collect();
        self.refresh_shifts();
        Ok(())
    }

    fn refresh_shifts(&mut self) {
        let d = self.st.domain;
        self.shifts = self.codes_table.iter().map(|n| d.shift(n)).collect();
    }

    /// Reorders the particles along a Morton curve of their reduced coordinates.
    fn sort(&mut self, red: &crate::cell::Cell<D>) {
        let order = morton_order(red, self.st.p.iter().map(|q| &q.x));
        if order.iter().enumerate().all(|(a, &b)| a == b) {
            return;
        }
        fn apply<T: Clone>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i].clone()).collect();
        }
        apply(&mut self.st.p, &order);
        apply(&mut self.st.f, &order);
        apply(&mut self.dtfm, &order);
        apply(&mut self.st.ids, &order);
        apply(&mut self.st.types, &order);
        apply(&mut self.st.diam, &order);
        apply(&mut self.st.dens, &order);
        apply(&mut self.st.orig, &order);
        apply(&mut self.st.image, &order);
    }

    fn chunks(&self) -> usize {
        self.pool.current_num_threads()
    }

    fn parallel(&self) -> bool {
        self.chunks() > 1
    }

    fn compute_forces(&mut self, stats: bool) {
        let t0 = Instant::now();
        let chunks = self.chunks();
        let codes = self.list.image_codes().expect("codes checked at build");
        let (law, p, list, shifts, f, scratch) = (
            &self.law,
            &self.st.p,
            &self.list,
            &self.shifts,
            &mut self.st.f,
            &mut self.scratch,
        );
        let sums = self
            .pool
            .install(|| force::compute(law, p, list, codes, shifts, f, scratch, chunks, stats));
        self.st.virial = sums.virial;
        if stats {
            self.last_stats = sums;
        }
        self.timing.pair += t0.elapsed().as_secs_f64();
    }

    /// Advances one step (`stats`: also gather contact statistics for the blow-up test).
    pub fn step_once(&mut self, stats: bool) -> Result<()> {
        self.st.step += 1;
        let t0 = Instant::now();
        let h = self.st.domain.h();
        let a: Matrix<D> = h * self.st.held_domain.h_inv();
        let lo = Vector::<D>::from_fn(|k, _| self.st.domain.lo[k]);
        let lo0 = Vector::<D>::from_fn(|k, _| self.st.held_domain.lo[k]);
        let affine = (a, lo - a * lo0);
        let allowed = self.list.allowed_displacement(&h);
        let par = self.parallel();
        let (p, f, dtfm, held, dt) = (
            &mut self.st.p,
            &self.st.f,
            &self.dtfm,
            &self.st.held,
            self.st.params.dt,
        );
        let worst = if par {
            self.pool
                .install(|| integrate::initial(p, f, dtfm, dt, held, &affine, true))
        } else {
            integrate::initial(p, f, dtfm, dt, held, &affine, false)
        };
        self.timing.integrate += t0.elapsed().as_secs_f64();
        if !(worst <= allowed * allowed) || allowed == 0.0 {
            self.rebuild(false)?;
        }
        self.compute_forces(stats);
        let t1 = Instant::now();
        let (p, f, dtfm) = (&mut self.st.p, &self.st.f, &self.dtfm);
        self.st.mv2 = if par {
            self.pool
                .install(|| integrate::final_kick(p, f, dtfm, true))
        } else {
            integrate::final_kick(p, f, dtfm, false)
        };
        let t2 = Instant::now();
        self.timing.integrate += (t2 - t1).as_secs_f64();
        if let Some(new) = self
            .st
            .barostat
            .end_of_step(&self.st.domain, &self.st.virial)?
        {
            let (p, old) = (&mut self.st.p, self.st.domain);
            if par {
                self.pool.install(|| remap(p, &old, &new, true));
            } else {
                remap(p, &old, &new, false);
            }
            self.st.domain = new;
            self.refresh_shifts();
        }
        self.timing.barostat += t2.elapsed().as_secs_f64();
        Ok(())
    }

    /// Rattler flags (internal order) of the current contact network: the (d+1)-core of the
    /// graph of overlapping pairs, peeled by [`crate::contacts::Rattlers`] from the contacts
    /// this engine's Verlet list already holds.
    fn rattlers(&self) -> Vec<bool> {
        let n = self.len();
        let codes = self.list.image_codes().expect("codes checked at build");
        let (start, nbr) = self.list.raw();
        let mut pairs = Vec::new();
        let mut overlaps = Vec::new();
        for i in 0..n {
            for k in start[i] as usize..start[i + 1] as usize {
                let j = nbr[k] as usize;
                let del = self.st.p[i].x - (self.st.p[j].x + self.shifts[codes[k] as usize]);
                let rs = self.st.p[i].radius + self.st.p[j].radius;
                let r2 = del.norm_squared();
                if r2 < rs * rs {
                    pairs.push([i as u32, j as u32]);
                    overlaps.push(rs - r2.sqrt());
                }
            }
        }
        let net = crate::contacts::ContactNetwork::from_pairs(n, 0.0, pairs, overlaps)
            .expect("the Verlet list holds distinct in-range pairs");
        crate::contacts::Rattlers::compute(&net, D + 1)
            .flags()
            .to_vec()
    }

    fn kinetic(&self) -> KineticEnergy {
        let n = self.len();
        let mut ke = KineticEnergy {
            per_particle: 0.5 * self.st.mv2 / n as f64,
            ..Default::default()
        };
        if self.st.params.halt_ke == HaltKe::Backbone {
            let r = self.rattlers();
            let nr = r.iter().filter(|&&b| b).count();
            let sum: f64 = self
                .st
                .p
                .iter()
                .zip(&r)
                .filter(|(_, &b)| !b)
                .map(|(q, _)| 0.5 * q.mass * q.v.norm_squared())
                .sum();
            ke.backbone = sum / ((n - nr).max(1)) as f64;
            ke.rattlers = nr;
        }
        ke
    }

    fn thermo_row(&self, ke: &KineticEnergy) -> ThermoRow {
        let p = self.pressure();
        ThermoRow {
            step: self.st.step,
            ke: ke.per_particle,
            pressure: p,
            phi: self.rho(),
            lengths: (0..D).map(|a| self.st.domain.prd(a)).collect(),
            tilts: if D == 2 {
                vec![self.st.domain.tilt[0]]
            } else {
                self.st.domain.tilt.to_vec()
            },
            okp: halt::pressure_ok::<D>(&p, self.st.params.pressure, self.st.params.tol_p),
            backbone: (self.st.params.halt_ke == HaltKe::Backbone)
                .then_some((ke.backbone, ke.rattlers)),
        }
    }

    /// Stops with a clear error when the state has left the integrator's domain of validity.
    fn check_blow_up(&self, ke: &KineticEnergy) -> Result<()> {
        let bad = |what: &str| {
            Err(Error::Unstable(format!(
                "the run blew up at step {}: {what} (Δt too large or compression too fast for the \
                 contacts to follow). The last good checkpoint (if any) is kept; \
                 Δt = {} against the stable limit {:.4} (critical {:.4}) of this packing",
                self.st.step, self.st.params.dt, self.limit.safe, self.limit.critical
            )))
        };
        if !self.st.mv2.is_finite() || self.st.virial.iter().any(|w| !w.is_finite()) {
            return bad("kinetic energy or virial is not finite");
        }
        if self
            .st
            .domain
            .lo
            .iter()
            .chain(&self.st.domain.hi)
            .chain(&self.st.domain.tilt)
            .any(|v| !v.is_finite())
            || (0..D).any(|a| self.st.domain.prd(a) <= 0.0)
        {
            return bad("the box is no longer a box");
        }
        let (frac, e_lim) = self.st.limits;
        if self.last_stats.max_overlap > frac {
            return bad(&format!(
                "an overlap reached {:.3} of the smaller diameter (limit {frac:.3}, see \
                 --overlap-fraction)",
                self.last_stats.max_overlap
            ));
        }
        if ke.per_particle > e_lim {
            return bad(&format!(
                "kinetic energy per particle {:.4e} exceeds {e_lim:.4e}, enough to drive overlaps \
                 of {frac:.3} of the smallest diameter (½k_n(f·D_min)²)",
                ke.per_particle
            ));
        }
        Ok(())
    }

    /// Runs until the halt test passes or `max_steps` is reached, reporting to `obs`.
    pub fn run(&mut self, obs: &mut dyn Observer<D>) -> Result<RunSummary> {
        self.in_pool(|e| e.run_steps(obs))
    }

    /// Runs `f` on a worker of the engine's pool, so that every `install` of a step starts in
    /// place. Entered from outside, each of them would hand its work to the pool and wait: a
    /// wake-up per parallel loop per step (more than a second thread gains below ~10,000
    /// particles), and with one thread the forces computed on one core and the kicks on the
    /// other, pulling p and f across the caches every step.
    fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        let pool = Arc::clone(&self.pool);
        pool.install(|| f(self))
    }

    fn run_steps(&mut self, obs: &mut dyn Observer<D>) -> Result<RunSummary> {
        let start = Instant::now();
        let k = self.st.params.halt_every;
        let thermo_every = self.st.params.thermo_every;
        let dump_every = self.st.params.dump_every;
        if self.st.step == 0 && self.st.thermo.is_empty() {
            let ke = self.kinetic();
            let row = self.thermo_row(&ke);
            obs.thermo(&row)?;
            self.st.thermo.push(row);
            if dump_every > 0 {
                obs.dump(self)?;
            }
        }
        while !self.st.halted && self.st.step < self.st.params.max_steps {
            let next = self.st.step + 1;
            let check = next % k == 0;
            self.step_once(check)?;
            let t0 = Instant::now();
            let last = self.st.step >= self.st.params.max_steps;
            let mut ke = None;
            if check {
                let e = self.kinetic();
                self.check_blow_up(&e)?;
                let p = self.pressure();
                self.st.halted = halt::done::<D>(&self.st.params, &p, &e, self.len());
                obs.progress(&Progress {
                    step: self.st.step,
                    max_steps: self.st.params.max_steps,
                    ke: e.per_particle,
                    pressure_error: halt::pressure_error::<D>(&p, self.st.params.pressure),
                    phi: self.rho(),
                    wall: start.elapsed(),
                });
                ke = Some(e);
            }
            let done = self.st.halted || last;
            if self.st.step % thermo_every == 0 || done {
                let e = ke.unwrap_or_else(|| self.kinetic());
                let row = self.thermo_row(&e);
                obs.thermo(&row)?;
                self.st.thermo.push(row);
            }
            if dump_every > 0 && (self.st.step % dump_every == 0 || done) {
                obs.dump(self)?;
            }
            if check {
                obs.checkpoint(self)?;
            }
            self.timing.other += t0.elapsed().as_secs_f64();
        }
        let ke = self.kinetic();
        Ok(RunSummary {
            halted: self.st.halted,
            steps: self.st.step,
            final_row: self
                .st
                .thermo
                .last()
                .cloned()
                .unwrap_or_else(|| self.thermo_row(&ke)),
            neighbor_builds: self.st.builds,
            timing: self.timing,
            wall: start.elapsed().as_secs_f64(),
            dt_limit: self.limit.safe,
        })
    }

    /// Runs exactly `steps` more steps with no halt test or output (benchmarks, trajectories).
    pub fn advance(&mut self, steps: u64) -> Result<()> {
        self.in_pool(|e| {
            for _ in 0..steps {
                e.step_once(false)?;
            }
            Ok(())
        })
    }
}
