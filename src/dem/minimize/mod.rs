//! Jamming by minimisation: the enthalpy `H = U + p_a V` of the packing, with the cell as degrees
//! of freedom, minimised by preconditioned L-BFGS from the dilute state to the jammed one.
//!
//! **Why.** The paper's protocol integrates the inertial dynamics of particles up to λ³ heavier
//! than the smallest; the jammed state it ends in is a local minimum of the enthalpy at the
//! applied pressure (a mechanically stable packing at constant `P_a`, Dagois-Bohy et al. 2012),
//! and the dynamics that lead there are not part of what is measured. Here the energy is
//! `U = Σ ½ k_n δ²` over contacts, whose force is exactly the paper's elastic term (the damping
//! term vanishes at rest), and the variables are the particle positions in a reference cell and
//! the strain of the cell.
//!
//! **Variables.** With `H_ref` the cell at the last restart and `A = I + ε` (ε upper triangular,
//! so the cell stays in LAMMPS's restricted triclinic form), a particle at reference position `u`
//! sits at `x = lo + A (u − lo)` in the cell `A H_ref`. The gradient is
//! `∂H/∂u_i = −Aᵀ F_i` and `∂H/∂ε_αβ = [(p_a V I − W) A^{−T}]_αβ` (α ≤ β), with `W` the pair
//! virial `Σ r_ij ⊗ F_ij`: it vanishes exactly when every component of the virial pressure
//! tensor `W/V` equals `p_a δ_αβ`, the paper's target (diagonal `p_a`, off-diagonal 0).
//!
//! **Minimiser.** L-BFGS (Nocedal 1980) with a diagonal preconditioner: a particle with `z`
//! contacts gets the stiffness `k_n max(z/d, 1)`, the cell strain its affine stiffness
//! `Σ k_n (r_α/r)² r_β²` over contacts (never below `p_a V / ε_max`, so that a dilute cell, which
//! has no stiffness yet, compresses at the strain cap). Broad size distributions give contact
//! numbers from `d + 1` to thousands; without the preconditioner the large particles set the
//! step and the small ones barely move. Each iteration caps the largest particle move at
//! `δ_max D_min` and the largest strain at `ε_max`, then backtracks (Armijo) on the enthalpy,
//! computed as `U + p_a V_ref (det A − 1)` with `det A − 1` summed from `ln(1 + ε_αα)` so that
//! its last digits survive at `p_a = 10⁻⁶`. The reference is renewed (and the history cleared)
//! when the strain since the last restart exceeds [`RESTART_STRAIN`] or the contact count
//! has changed by more than a tenth.
//!
//! **Free particles.** The L-BFGS direction moves particles without a contact along their
//! remembered steps; in packings of mostly rattlers that keeps pressing them into their cages,
//! and [`FreeParticles`] holds them instead (`hold`), or also steps rattlers off their last
//! contacts (`release`).
//!
//! **Neighbor list.** A Verlet list whose skin follows the lifetime of the lists
//! ([`SkinControl`]): larger while the compression or the rattlers expire it at once, back at
//! `--skin` once the packing holds still.
//!
//! **Halt.** Every stress component within `tol_p · p_a` of its target and
//! `max_i |F_i| / (p_a D_i^(d−1)) < tol_f` over all particles (rattlers included: they must have
//! left their contacts or balanced them).
//!
//! **Where it breaks.** A particle move of more than one smallest diameter per iteration
//! lets particles pass through each other, and a strain step above 0.1 moves the largest
//! particles through their neighbors: both caps are refused beyond those values. An input whose
//! particles already overlap by more than `overlap_fraction` of the smaller diameter is refused
//! (it is not a packing; a minimiser would push such pairs apart in an arbitrary direction), and a
//! run whose line search can no longer lower the enthalpy while the halt test still fails stops
//! with the residual it reached instead of reporting a jammed state.

use serde::{Deserialize, Serialize};

use crate::dem::engine::ThermoRow;
use crate::error::{Error, Result};
use crate::packing::Packing;

mod lbfgs;
mod minimizer;
mod skin;

pub use lbfgs::Lbfgs;
pub use minimizer::{MinimizeTiming, Minimizer};
pub use skin::SkinControl;

/// Strain since the last restart beyond which the reference cell is renewed.
pub const RESTART_STRAIN: f64 = 0.02;
/// Largest accepted particle move per iteration, in smallest diameters.
pub const MAX_DISPLACEMENT_LIMIT: f64 = 1.0;
/// Largest accepted strain step per iteration.
pub const MAX_STRAIN_LIMIT: f64 = 0.1;
/// Default ceiling of the adaptive skin (`--skin-max`), in the units of the positions: three
/// smallest diameters of `generate`'s packings (σ = 1). 3d β = 2.5, λ = 200 ran at 12.0, 11.3,
/// 8.7, 7.7 and 7.1 ms per evaluation with fixed skins of 0.3, 1, 2, 3 and 4, its force
/// evaluation growing from 0.7 to 1.4 ms at 4; [`SkinControl`] holds a dense packing near the floor.
pub const SKIN_MAX: f64 = 3.0;
/// Iterations between renewals of the preconditioner (contacts form and open as the packing
/// rearranges; a stale preconditioner lets the large particles set the step again).
pub const PRECONDITION_EVERY: u64 = 50;
/// Under [`FreeParticles::Release`], the step of a particle with 1 to d contacts in units of its
/// force over `k_n` (1 would take a single contact exactly to zero overlap).
pub const RELEASE_STEP: f64 = 2.0;
/// Armijo constant of the line search.
const ARMIJO: f64 = 1e-4;
/// Line-search trials before the history is dropped.
const MAX_TRIALS: usize = 30;
/// Consecutive failed line searches (from steepest descent) before the run gives up.
const MAX_STALLS: usize = 3;

/// Parameters of a minimisation jam.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MinimizeParams {
    /// Applied pressure `p_a`.
    pub pressure: f64,
    /// Relative tolerance on every stress component.
    pub tol_p: f64,
    /// Tolerance on `max_i |F_i| / (p_a D_i^(d−1))`.
    pub tol_f: f64,
    /// Upper bound on force evaluations.
    pub max_evaluations: u64,
    /// L-BFGS corrections kept.
    pub memory: usize,
    /// Largest particle move per iteration, in units of the smallest diameter.
    pub max_displacement: f64,
    /// Largest strain step per iteration.
    pub max_strain: f64,
    /// Verlet skin of the neighbor list: the smallest the minimiser uses (see [`SkinControl`]).
    pub skin: f64,
    /// Largest skin the minimiser may grow to when its lists live only a few evaluations; at or
    /// below `skin` the skin stays fixed (and 0, the value of summaries written before the
    /// skin adapted, holds it fixed too).
    #[serde(default)]
    pub skin_max: f64,
    /// Normal spring stiffness `k_n`.
    pub kn: f64,
    /// Thermo row, progress report and checkpoint opportunity every this many iterations.
    pub thermo_every: u64,
    /// Refuse inputs with an overlap beyond this fraction of the smaller diameter.
    pub overlap_fraction: f64,
    /// The cell is a degree of freedom (enthalpy at `p_a`); false minimises the energy `U` in
    /// the fixed input cell, whose force-balanced state must then hold the target stresses
    /// (else the run is refused: a held cell cannot move its pressure).
    pub cell_free: bool,
    /// What the search direction does with particles that have no contact.
    #[serde(default = "FreeParticles::before_format_4")]
    pub free_particles: FreeParticles,
}

/// What the search direction does with the particles that touch nothing, or too little.
///
/// A particle without a contact has no force, yet the L-BFGS direction moves it: the
/// correction pairs remember its steps from while it had a contact, and the two-loop recursion
/// carries them on. Where the backbone holds most particles that helps (a particle that opens
/// its contacts for an iteration keeps moving with its neighbors), and `move` is the default:
/// from `generate`'s dilute states, 3d β = 3.3 λ = 10 and 2d β = 2.5 λ = 32 (seeds 1–3) reached
/// the halt in 2.0–5.5× fewer evaluations than with `hold`. In a packing of mostly rattlers
/// (3d β = 3.3 λ = 32 at N = 231,227: 170,000 rattlers, most without a contact) the carried
/// moves keep pressing rattlers into the walls of their cages, and each new contact spoils the
/// curvature the history has learned: there the largest |F_i| / (p_a D_i²) had median 1.6
/// over 175,000 evaluations with `move`, 0.26 with `hold` and 0.021 with `release`
/// (docs/BENCHMARKS.md, "Rattlers and the search direction").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FreeParticles {
    /// The direction moves them like every other particle (formats 2 and 3 knew nothing else).
    Move,
    /// A particle without a contact keeps its reference position: it rides with the cell's
    /// strain. Its gradient is zero, so the slope `g·d` of the direction is unchanged.
    Hold,
    /// As `hold`, and a particle with 1 to d contacts (too few to balance nonzero forces: a
    /// rattler's last contacts, in a packing near its jammed state) steps off them by
    /// [`RELEASE_STEP`] times its force over `k_n` instead of the L-BFGS direction, which leaves a
    /// gap as wide as its overlap was, so that the next small move of a neighbor does not close
    /// it again. Where such particles are transient members of the backbone this breaks the
    /// backbone's convergence (2d β = 2.5 λ = 32, seed 1: 1.56 million evaluations against
    /// 27,250 with `move`): it is for packings of mostly rattlers.
    Release,
}

impl FreeParticles {
    /// The behaviour of states and summaries written before the choice existed.
    pub fn before_format_4() -> Self {
        FreeParticles::Move
    }
}

impl MinimizeParams {
    /// Defaults at pressure `p_a` with the paper's tolerance on the stresses.
    pub fn new(pressure: f64) -> Self {
        MinimizeParams {
            pressure,
            tol_p: 1e-3,
            tol_f: 1e-3,
            max_evaluations: 2_000_000,
            memory: 10,
            max_displacement: 0.5,
            max_strain: 0.05,
            skin: 0.5,
            skin_max: SKIN_MAX,
            kn: 1.0,
            thermo_every: 100,
            overlap_fraction: 0.5,
            cell_free: true,
            free_particles: FreeParticles::Move,
        }
    }

    /// Defaults with the pressure, stress tolerance, skin and stiffness of a jam's parameters.
    pub fn for_jam(j: &crate::protocol::JamParams) -> Self {
        let mut p = MinimizeParams::new(j.pressure);
        p.tol_p = j.tol_p;
        p.skin = j.skin;
        p.kn = j.kn;
        p
    }

    /// Refuses values outside the range where the method is defined.
    pub fn validate(&self) -> Result<()> {
        let pos = crate::protocol::require_positive;
        pos("--pressure", self.pressure)?;
        pos("--tol-p", self.tol_p)?;
        pos("--tol-f", self.tol_f)?;
        pos("--kn", self.kn)?;
        pos("--max-displacement", self.max_displacement)?;
        pos("--max-strain", self.max_strain)?;
        if !(self.skin.is_finite() && self.skin > 0.0) {
            return Err(Error::Param(format!(
                "--skin {} must be > 0 (the minimiser moves particles between list builds)",
                self.skin
            )));
        }
        if !(self.skin_max.is_finite() && self.skin_max >= 0.0) {
            return Err(Error::Param(format!(
                "--skin-max {} must be finite and ≥ 0 (at or below --skin the skin stays fixed)",
                self.skin_max
            )));
        }
        if self.max_displacement > MAX_DISPLACEMENT_LIMIT {
            return Err(Error::Param(format!(
                "--max-displacement {} is beyond the minimiser's step cap {MAX_DISPLACEMENT_LIMIT} \
                 (in smallest diameters): a larger move per iteration lets particles pass through \
                 each other and the minimum found is not the packing's; use 0.5",
                self.max_displacement
            )));
        }
        if self.max_strain > MAX_STRAIN_LIMIT {
            return Err(Error::Param(format!(
                "--max-strain {} is beyond the minimiser's strain cap {MAX_STRAIN_LIMIT}: one \
                 such step moves the largest particles through their neighbors; use 0.05",
                self.max_strain
            )));
        }
        if self.memory == 0 || self.memory > 100 {
            return Err(Error::Param(format!(
                "--memory {} must be between 1 and 100 L-BFGS corrections (10 is usual)",
                self.memory
            )));
        }
        if self.thermo_every == 0 {
            return Err(Error::Param("--thermo-every must be ≥ 1".into()));
        }
        if !(self.overlap_fraction > 0.0 && self.overlap_fraction <= 1.0) {
            return Err(Error::Param(format!(
                "overlap fraction {} must be in (0, 1]",
                self.overlap_fraction
            )));
        }
        Ok(())
    }
}

/// One row of the minimiser's thermo table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MinimizeRow {
    pub iteration: u64,
    pub evaluations: u64,
    /// Elastic energy per particle.
    pub energy: f64,
    /// Virial pressure tensor, LAMMPS order (xx, yy, zz, xy, xz, yz).
    pub pressure: [f64; 6],
    /// Packing fraction ρ.
    pub rho: f64,
    pub lengths: Vec<f64>,
    pub tilts: Vec<f64>,
    /// `max_i |F_i| / (p_a D_i^(d−1))`.
    pub residual: f64,
    pub contacts: usize,
    /// Pressure part of the halt test.
    pub okp: bool,
}

impl MinimizeRow {
    /// Column names of `thermo.csv` (pressure and box columns as the decks name them).
    pub fn columns(dim: usize) -> Vec<String> {
        let mut c: Vec<String> = ["Iter", "Evals", "u_atom"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        c.extend(ThermoRow::state_columns(dim, "rho"));
        c.extend(
            ["residual", "contacts", "okp"]
                .iter()
                .map(|s| s.to_string()),
        );
        c
    }

    /// Values in the order of [`MinimizeRow::columns`].
    pub fn values(&self, dim: usize) -> Vec<f64> {
        let mut v = vec![self.iteration as f64, self.evaluations as f64, self.energy];
        v.extend(ThermoRow::state_values(
            dim,
            &self.pressure,
            self.rho,
            &self.lengths,
            &self.tilts,
        ));
        v.push(self.residual);
        v.push(self.contacts as f64);
        v.push(if self.okp { 1.0 } else { 0.0 });
        v
    }
}

/// How a minimisation ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MinimizeSummary {
    /// The halt test passed.
    pub halted: bool,
    pub iterations: u64,
    pub evaluations: u64,
    pub restarts: u64,
    pub neighbor_builds: u64,
    /// Iterations whose step the displacement or strain cap shortened.
    pub capped_steps: u64,
    /// Evaluations spent on backtracking (rejected line-search trials).
    pub backtracks: u64,
    /// The neighbor list's skin at the end (it adapts between `skin` and `skin_max`).
    pub final_skin: f64,
    pub final_row: MinimizeRow,
    /// Wall time of this process's part of the run, in seconds.
    pub wall: f64,
    /// How the wall time divides.
    pub timing: MinimizeTiming,
}

/// What the minimiser tells whoever drives it.
pub trait MinimizeObserver<const D: usize>: Send {
    /// Every `thermo_every` iterations and at the end.
    fn thermo(&mut self, _row: &MinimizeRow) -> Result<()> {
        Ok(())
    }
    /// After each thermo row, with the state consistent; may save a checkpoint.
    fn checkpoint(&mut self, _m: &Minimizer<D>) -> Result<()> {
        Ok(())
    }
}

/// An observer that does nothing.
pub struct Quiet;
impl<const D: usize> MinimizeObserver<D> for Quiet {}

/// The serialisable state of a minimisation (everything a resumed run needs, bit for bit).
pub type MinimizeState = MinimizeStateOf<MinimizeParams>;

/// A minimiser's state with its parameters of type `P`: [`MinimizeState`], or the layout of an
/// older checkpoint format whose parameters had fewer fields.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MinimizeStateOf<P> {
    pub params: P,
    pub dim: usize,
    /// Input index of each internal slot.
    order: Vec<u32>,
    ids: Vec<u64>,
    types: Vec<u32>,
    diam: Vec<f64>,
    dens: Vec<f64>,
    image: Vec<i32>,
    lo: Vec<f64>,
    h_ref: Vec<f64>,
    /// Variables: reference positions (N·d), then the strain components.
    z: Vec<f64>,
    precond: Vec<f64>,
    lbfgs: Lbfgs,
    contacts_at_restart: usize,
    iterations: u64,
    evaluations: u64,
    restarts: u64,
    builds: u64,
    stalls: usize,
    capped: u64,
    backtracks: u64,
    halted: bool,
    thermo: Vec<MinimizeRow>,
    /// Positions and strain at the last neighbor build (the list is rebuilt from them on resume,
    /// pair order included, so a resumed run continues bit for bit).
    held: Vec<f64>,
    held_a: Vec<f64>,
    /// The skin of the current list and the evaluation count when it was built
    /// ([`SkinControl`]).
    skin: f64,
    built_at: u64,
}

/// The parameters as checkpoint format 3 stored them (before free particles were held).
#[derive(Clone, Debug, Deserialize)]
pub struct MinimizeParamsV3 {
    pressure: f64,
    tol_p: f64,
    tol_f: f64,
    max_evaluations: u64,
    memory: usize,
    max_displacement: f64,
    max_strain: f64,
    skin: f64,
    skin_max: f64,
    kn: f64,
    thermo_every: u64,
    overlap_fraction: f64,
    cell_free: bool,
}

/// A minimiser's state as checkpoint format 3 stored it: runs checkpointed before free
/// particles were held go on moving them, bit for bit.
pub type MinimizeStateV3 = MinimizeStateOf<MinimizeParamsV3>;

impl From<MinimizeStateV3> for MinimizeState {
    fn from(v: MinimizeStateV3) -> Self {
        let p = &v.params;
        let params = MinimizeParams {
            pressure: p.pressure,
            tol_p: p.tol_p,
            tol_f: p.tol_f,
            max_evaluations: p.max_evaluations,
            memory: p.memory,
            max_displacement: p.max_displacement,
            max_strain: p.max_strain,
            skin: p.skin,
            skin_max: p.skin_max,
            kn: p.kn,
            thermo_every: p.thermo_every,
            overlap_fraction: p.overlap_fraction,
            cell_free: p.cell_free,
            free_particles: FreeParticles::Move,
        };
        v.with_params(params)
    }
}

/// A minimiser's state as checkpoint format 2 stored it (before the skin adapted): format 3's
/// parameters without `skin_max`, and no skin fields at the end. Read so that such runs resume
/// with their fixed skin, bit for bit.
#[derive(Deserialize)]
pub struct MinimizeStateV2 {
    params: MinimizeParamsV2,
    dim: usize,
    order: Vec<u32>,
    ids: Vec<u64>,
    types: Vec<u32>,
    diam: Vec<f64>,
    dens: Vec<f64>,
    image: Vec<i32>,
    lo: Vec<f64>,
    h_ref: Vec<f64>,
    z: Vec<f64>,
    precond: Vec<f64>,
    lbfgs: Lbfgs,
    contacts_at_restart: usize,
    iterations: u64,
    evaluations: u64,
    restarts: u64,
    builds: u64,
    stalls: usize,
    capped: u64,
    backtracks: u64,
    halted: bool,
    thermo: Vec<MinimizeRow>,
    held: Vec<f64>,
    held_a: Vec<f64>,
}

#[derive(Deserialize)]
struct MinimizeParamsV2 {
    pressure: f64,
    tol_p: f64,
    tol_f: f64,
    max_evaluations: u64,
    memory: usize,
    max_displacement: f64,
    max_strain: f64,
    skin: f64,
    kn: f64,
    thermo_every: u64,
    overlap_fraction: f64,
    cell_free: bool,
}

impl From<MinimizeStateV2> for MinimizeStateV3 {
    fn from(v: MinimizeStateV2) -> Self {
        let p = v.params;
        MinimizeStateOf {
            params: MinimizeParamsV3 {
                pressure: p.pressure,
                tol_p: p.tol_p,
                tol_f: p.tol_f,
                max_evaluations: p.max_evaluations,
                memory: p.memory,
                max_displacement: p.max_displacement,
                max_strain: p.max_strain,
                skin: p.skin,
                skin_max: 0.0,
                kn: p.kn,
                thermo_every: p.thermo_every,
                overlap_fraction: p.overlap_fraction,
                cell_free: p.cell_free,
            },
            dim: v.dim,
            order: v.order,
            ids: v.ids,
            types: v.types,
            diam: v.diam,
            dens: v.dens,
            image: v.image,
            lo: v.lo,
            h_ref: v.h_ref,
            z: v.z,
            precond: v.precond,
            lbfgs: v.lbfgs,
            contacts_at_restart: v.contacts_at_restart,
            iterations: v.iterations,
            evaluations: v.evaluations,
            restarts: v.restarts,
            builds: v.builds,
            stalls: v.stalls,
            capped: v.capped,
            backtracks: v.backtracks,
            halted: v.halted,
            thermo: v.thermo,
            held: v.held,
            held_a: v.held_a,
            skin: p.skin,
            built_at: v.evaluations,
        }
    }
}

impl From<MinimizeStateV2> for MinimizeState {
    fn from(v: MinimizeStateV2) -> Self {
        MinimizeStateV3::from(v).into()
    }
}

impl<P> MinimizeStateOf<P> {
    /// The same state with other parameters (every other field moved, nothing copied).
    fn with_params<Q>(self, params: Q) -> MinimizeStateOf<Q> {
        MinimizeStateOf {
            params,
            dim: self.dim,
            order: self.order,
            ids: self.ids,
            types: self.types,
            diam: self.diam,
            dens: self.dens,
            image: self.image,
            lo: self.lo,
            h_ref: self.h_ref,
            z: self.z,
            precond: self.precond,
            lbfgs: self.lbfgs,
            contacts_at_restart: self.contacts_at_restart,
            iterations: self.iterations,
            evaluations: self.evaluations,
            restarts: self.restarts,
            builds: self.builds,
            stalls: self.stalls,
            capped: self.capped,
            backtracks: self.backtracks,
            halted: self.halted,
            thermo: self.thermo,
            held: self.held,
            held_a: self.held_a,
            skin: self.skin,
            built_at: self.built_at,
        }
    }
}

impl MinimizeState {
    /// This state without its L-BFGS history and the neighbor list's build positions: an eighth
    /// of the whole state (the ten correction pairs are twenty vectors as long as the
    /// variables), small enough to keep beside a long run's results. A run resumed from it
    /// rebuilds its list and restarts the history, as the minimiser does itself at every
    /// restart of the reference cell; it continues the same minimisation on another path in
    /// round-off, not bit for bit.
    pub fn without_history(&self) -> MinimizeState {
        MinimizeState {
            params: self.params.clone(),
            dim: self.dim,
            order: self.order.clone(),
            ids: self.ids.clone(),
            types: self.types.clone(),
            diam: self.diam.clone(),
            dens: self.dens.clone(),
            image: self.image.clone(),
            lo: self.lo.clone(),
            h_ref: self.h_ref.clone(),
            z: self.z.clone(),
            precond: self.precond.clone(),
            lbfgs: self.lbfgs.emptied(),
            contacts_at_restart: self.contacts_at_restart,
            iterations: self.iterations,
            evaluations: self.evaluations,
            restarts: self.restarts,
            builds: self.builds,
            stalls: self.stalls,
            capped: self.capped,
            backtracks: self.backtracks,
            halted: self.halted,
            thermo: self.thermo.clone(),
            held: Vec::new(),
            held_a: Vec::new(),
            skin: self.skin,
            built_at: self.built_at,
        }
    }

    /// Iterations done.
    pub fn iterations(&self) -> u64 {
        self.iterations
    }
    /// Force evaluations done.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }
    /// Neighbor-list builds done.
    pub fn builds(&self) -> u64 {
        self.builds
    }
    /// Replaces the force tolerance of the halt; a halted state is tested again against it
    /// when the run goes on (a tighter tolerance continues from it, a looser one halts as soon
    /// as the state passes it).
    pub fn retarget_tol_f(&mut self, tol_f: f64) -> Result<()> {
        let mut p = self.params.clone();
        p.tol_f = tol_f;
        p.validate()?;
        self.params = p;
        self.halted = false;
        Ok(())
    }

    /// True once the halt test has passed.
    pub fn halted(&self) -> bool {
        self.halted
    }
    /// Particles.
    pub fn len(&self) -> usize {
        self.diam.len()
    }
    /// Never true for a state of a minimiser (it has particles).
    pub fn is_empty(&self) -> bool {
        self.diam.is_empty()
    }
}

/// The result of a minimisation jam.
#[derive(Clone, Debug)]
pub struct MinimizeOutcome<const D: usize> {
    pub packing: Packing<D>,
    pub summary: MinimizeSummary,
}

/// Jams `packing` at constant applied stress by enthalpy minimisation.
pub fn jam<const D: usize>(
    packing: &Packing<D>,
    params: &MinimizeParams,
    threads: usize,
    obs: &mut dyn MinimizeObserver<D>,
) -> Result<MinimizeOutcome<D>> {
    let mut m = Minimizer::new(packing, params, threads)?;
    let summary = m.run(obs)?;
    Ok(MinimizeOutcome {
        packing: m.packing()?,
        summary,
    })
}
