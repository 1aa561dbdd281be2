//! The minimiser itself: variables, enthalpy and gradient, preconditioner, line search and the
//! halt test (the method is described in the parent module).

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::lbfgs::{dot, step_from, Diagonal};
use super::{
    FreeParticles, Lbfgs, MinimizeObserver, MinimizeParams, MinimizeRow, MinimizeState,
    MinimizeSummary, SkinControl, ARMIJO, MAX_STALLS, MAX_TRIALS, PRECONDITION_EVERY, RELEASE_STEP,
    RESTART_STRAIN,
};
use crate::cell::{Cell, Matrix, Vector};
use crate::dem::domain::Domain;
use crate::dem::force::{self, ContactLaw, ForceScratch, ForceSums, Particle};
use crate::dem::halt;
use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};
use crate::packing::Packing;

/// Where a minimisation spent its wall time, in seconds (as LAMMPS's timing breakdown: pair
/// forces, neighbor lists, the minimiser's own vector work, and the rest).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MinimizeTiming {
    pub force: f64,
    pub neighbor: f64,
    pub lbfgs: f64,
    pub other: f64,
}

/// What one evaluation gives.
#[derive(Clone, Copy, Debug, Default)]
struct Evaluation {
    /// `U + p_a V_ref (det A − 1)`.
    enthalpy: f64,
    sums: ForceSums,
    volume: f64,
    /// `max_i |F_i| / (p_a D_i^(d−1))`, taken in the gradient's pass over the forces.
    residual: f64,
}

/// The minimiser for a packing of dimension `D`.
pub struct Minimizer<const D: usize> {
    st: MinimizeState,
    law: ContactLaw,
    p: Vec<Particle<D>>,
    f: Vec<Vector<D>>,
    g: Vec<f64>,
    eval: Evaluation,
    list: NeighborList<D>,
    held: Vec<Vector<D>>,
    held_a_inv: Matrix<D>,
    shifts: Vec<Vector<D>>,
    scratch: ForceScratch<D>,
    pool: Arc<rayon::ThreadPool>,
    dmin: f64,
    dmax: f64,
    /// `D_i^(d−1)` for the residual.
    dscale: Vec<f64>,
    /// Search direction and the state before the step (buffers reused by every iteration).
    d: Vec<f64>,
    z0: Vec<f64>,
    g0: Vec<f64>,
    timing: MinimizeTiming,
}

/// The strain slots `(α, β)`, α ≤ β, in LAMMPS order (xx, yy, zz, xy, xz, yz).
fn slots<const D: usize>() -> Vec<(usize, usize)> {
    if D == 2 {
        vec![(0, 0), (1, 1), (0, 1)]
    } else {
        vec![(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    }
}

/// The symmetric virial tensor from LAMMPS's six components.
fn virial_matrix<const D: usize>(w: &[f64; 6]) -> Matrix<D> {
    let mut m = Matrix::<D>::zeros();
    let idx = |a: usize, b: usize| match (a.min(b), a.max(b)) {
        (0, 0) => 0,
        (1, 1) => 1,
        (2, 2) => 2,
        (0, 1) => 3,
        (0, 2) => 4,
        _ => 5,
    };
    for a in 0..D {
        for b in 0..D {
            m[(a, b)] = w[idx(a, b)];
        }
    }
    m
}

impl<const D: usize> Minimizer<D> {
    /// Sets up the minimisation of `packing` (velocities are ignored: the state is a configuration).
    pub fn new(packing: &Packing<D>, params: &MinimizeParams, threads: usize) -> Result<Self> {
        packing.validate()?;
        params.validate()?;
        if packing.is_empty() {
            return Err(Error::Param("the packing has no particles".into()));
        }
        Self::refuse_overlaps(packing, params.overlap_fraction)?;
        let n = packing.len();
        let cell = &packing.cell;
        let red = cell.size_reduced();
        let mut image = vec![0i32; n * D];
        let mut xs = Vec::with_capacity(n);
        for i in 0..n {
            let (w, im) = cell.wrap(&packing.positions[i]);
            xs.push(w);
            let base = packing.images.as_ref().map(|v| v[i]).unwrap_or([0; D]);
            for a in 0..D {
                image[i * D + a] = base[a] + im[a];
            }
        }
        let order = crate::dem::engine::morton_order(&red, xs.iter());
        let pick = |v: &dyn Fn(usize) -> f64| order.iter().map(|&i| v(i)).collect::<Vec<f64>>();
        let diam = pick(&|i| packing.diameters[i]);
        let dens = pick(&|i| packing.densities[i]);
        let mut z = Vec::with_capacity(n * D + slots::<D>().len());
        let mut img = Vec::with_capacity(n * D);
        for &i in &order {
            for a in 0..D {
                z.push(xs[i][a]);
                img.push(image[i * D + a]);
            }
        }
        z.extend(std::iter::repeat(0.0).take(slots::<D>().len()));
        let st = MinimizeState {
            params: params.clone(),
            dim: D,
            order: order.iter().map(|&i| i as u32).collect(),
            ids: order.iter().map(|&i| packing.ids[i]).collect(),
            types: order.iter().map(|&i| packing.types[i]).collect(),
            diam,
            dens,
            image: img,
            lo: cell.lo().iter().cloned().collect(),
            h_ref: cell.h().iter().cloned().collect(),
            z,
            precond: Vec::new(),
            lbfgs: Lbfgs::new(params.memory),
            contacts_at_restart: 0,
            iterations: 0,
            evaluations: 0,
            restarts: 0,
            builds: 0,
            stalls: 0,
            capped: 0,
            backtracks: 0,
            halted: false,
            thermo: Vec::new(),
            held: Vec::new(),
            held_a: Vec::new(),
            skin: params.skin,
            built_at: 0,
        };
        let mut m = Self::from_state(st, threads)?;
        m.restart()?;
        Ok(m)
    }

    /// Rebuilds a minimiser from its saved state (see [`Minimizer::state`]).
    pub fn from_state(st: MinimizeState, threads: usize) -> Result<Self> {
        if st.dim != D {
            return Err(Error::Param(format!(
                "the minimiser state is {}d, not {D}d",
                st.dim
            )));
        }
        let n = st.diam.len();
        let p: Vec<Particle<D>> = (0..n)
            .map(|k| Particle {
                x: Vector::<D>::from_fn(|a, _| st.z[k * D + a]),
                v: Vector::<D>::zeros(),
                radius: 0.5 * st.diam[k],
                mass: 1.0,
            })
            .collect();
        let dmin = st.diam.iter().cloned().fold(f64::INFINITY, f64::min);
        let dmax = st.diam.iter().cloned().fold(0.0, f64::max);
        let dscale = st.diam.iter().map(|d| d.powi(D as i32 - 1)).collect();
        let law = ContactLaw {
            kn: st.params.kn,
            gamma_n: 0.0,
            limit_damping: false,
        };
        let cell = Self::ref_cell(&st)?;
        let settings = NeighborSettings {
            skin: st.params.skin,
            collection_ratio: 2.0,
        };
        let held: Vec<Vector<D>> = st
            .held
            .chunks(D)
            .map(Vector::<D>::from_column_slice)
            .collect();
        let held_a = if held.is_empty() {
            Matrix::<D>::identity()
        } else {
            Matrix::<D>::from_column_slice(&st.held_a)
        };
        let mut m = Minimizer {
            law,
            f: vec![Vector::<D>::zeros(); n],
            g: vec![0.0; st.z.len()],
            eval: Evaluation::default(),
            list: NeighborList::build(&cell, &[], &[], settings)?,
            held: Vec::new(),
            held_a_inv: Matrix::<D>::identity(),
            shifts: Vec::new(),
            scratch: ForceScratch::default(),
            pool: crate::dem::engine::pool(threads)?,
            dmin,
            dmax,
            dscale,
            d: Vec::new(),
            z0: Vec::new(),
            g0: Vec::new(),
            timing: MinimizeTiming::default(),
            p,
            st,
        };
        let z = m.st.z.clone();
        let pool = Arc::clone(&m.pool);
        if held.is_empty() {
            pool.install(|| m.evaluate(&z, true))?;
        } else {
            // the list as it was built, then the evaluation the saved state ended with
            let (evaluations, builds, built_at) = (m.st.evaluations, m.st.builds, m.st.built_at);
            pool.install(|| m.build_list(held, held_a))?;
            pool.install(|| m.evaluate(&z, false))?;
            m.st.evaluations = evaluations;
            m.st.builds = builds;
            m.st.built_at = built_at;
        }
        Ok(m)
    }

    /// The state to save, with the neighbor list's build positions (checkpoints).
    pub fn snapshot(&self) -> MinimizeState {
        let mut st = self.st.clone();
        st.held = self.held.iter().flat_map(|x| x.iter().cloned()).collect();
        let a = self
            .held_a_inv
            .try_inverse()
            .unwrap_or_else(Matrix::<D>::identity);
        st.held_a = a.iter().cloned().collect();
        st
    }

    /// The state to keep beside results: all but the history ([`MinimizeState::without_history`]).
    pub fn lean_snapshot(&self) -> MinimizeState {
        self.st.without_history()
    }

    /// The rule of the list's skin from the parameters.
    fn skin_control(&self) -> SkinControl {
        SkinControl::new(self.st.params.skin, self.st.params.skin_max)
    }

    /// Builds the neighbor list for particles at `held` in the cell of strain `a`, with the
    /// current skin held to what the cell allows.
    fn build_list(&mut self, held: Vec<Vector<D>>, a: Matrix<D>) -> Result<()> {
        let cell = self.domain(&a).to_cell()?;
        self.held_a_inv = a
            .try_inverse()
            .ok_or_else(|| Error::Geometry("singular cell strain".into()))?;
        self.st.skin = self
            .skin_control()
            .fit(self.st.skin, crate::neighbor::widest_skin(&cell, self.dmax));
        self.st.built_at = self.st.evaluations;
        let settings = NeighborSettings {
            skin: self.st.skin,
            collection_ratio: 2.0,
        };
        self.list =
            NeighborList::build(&cell, &held, &self.st.diam, settings).map_err(|e| match e {
                Error::Geometry(m) => Error::Geometry(format!(
                    "{m} (after {} evaluations of the minimiser: the target pressure packs the \
                     cell below the size its largest particle needs)",
                    self.st.evaluations
                )),
                other => other,
            })?;
        self.held = held;
        if self.list.image_codes().is_none() {
            return Err(Error::Geometry(
                "a particle moved more than two cell lengths between restarts of the minimiser"
                    .into(),
            ));
        }
        self.scratch.invalidate();
        self.st.builds += 1;
        Ok(())
    }

    fn ref_cell(st: &MinimizeState) -> Result<Cell<D>> {
        let lo = Vector::<D>::from_fn(|a, _| st.lo[a]);
        let h = Matrix::<D>::from_column_slice(&st.h_ref);
        Cell::from_h(lo, h)
    }

    /// The state to save (checkpoints).
    pub fn state(&self) -> &MinimizeState {
        &self.st
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.p.len()
    }
    /// Never true (a minimiser has particles).
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }
    /// Iterations so far.
    pub fn iterations(&self) -> u64 {
        self.st.iterations
    }
    /// Force evaluations so far.
    pub fn evaluations(&self) -> u64 {
        self.st.evaluations
    }
    /// The parameters.
    pub fn params(&self) -> &MinimizeParams {
        &self.st.params
    }
    /// Thermo rows so far.
    pub fn thermo_rows(&self) -> &[MinimizeRow] {
        &self.st.thermo
    }
    /// True once the halt test has passed.
    pub fn halted(&self) -> bool {
        self.st.halted
    }

    fn ncell() -> usize {
        slots::<D>().len()
    }

    /// `A = I + ε` of variables `z`.
    fn strain(z: &[f64]) -> Matrix<D> {
        let n = z.len() - Self::ncell();
        let mut a = Matrix::<D>::identity();
        for (k, &(r, c)) in slots::<D>().iter().enumerate() {
            a[(r, c)] += z[n + k];
        }
        a
    }

    /// `det A − 1`, accurate when A is close to the identity.
    fn det_minus_one(a: &Matrix<D>) -> f64 {
        (0..D)
            .map(|k| (a[(k, k)] - 1.0).ln_1p())
            .sum::<f64>()
            .exp_m1()
    }

    fn domain(&self, a: &Matrix<D>) -> Domain<D> {
        let h = a * Matrix::<D>::from_column_slice(&self.st.h_ref);
        let lo: [f64; D] = std::array::from_fn(|k| self.st.lo[k]);
        let mut tilt = [0.0; 3];
        tilt[0] = h[(0, 1)];
        if D == 3 {
            tilt[1] = h[(0, 2)];
            tilt[2] = h[(1, 2)];
        }
        Domain {
            lo,
            hi: std::array::from_fn(|k| lo[k] + h[(k, k)]),
            tilt,
        }
    }

    /// Places the particles for variables `z`, rebuilds the list when needed, and evaluates
    /// forces, enthalpy and gradient (into `self.g`).
    fn evaluate(&mut self, z: &[f64], force_build: bool) -> Result<()> {
        let n = self.len();
        let a = Self::strain(z);
        if (0..D).any(|k| !(a[(k, k)] > 0.05)) || a.iter().any(|v| !v.is_finite()) {
            return Err(Error::Unstable(format!(
                "the cell collapsed after {} evaluations (strain {a:?}): the state cannot reach \
                 the target pressure",
                self.st.evaluations
            )));
        }
        let domain = self.domain(&a);
        let lo = Vector::<D>::from_fn(|k, _| self.st.lo[k]);
        // the particles are placed and, in the same pass, measured against the list's build
        // positions carried by the strain since (one pass over them per evaluation, not two)
        let check = !force_build && self.held.len() == n;
        let worst = {
            let place = |k: usize, q: &mut Particle<D>| {
                let u = Vector::<D>::from_fn(|c, _| z[k * D + c]);
                q.x = lo + a * (u - lo);
            };
            let p = &mut self.p;
            if check {
                let m = a * self.held_a_inv;
                p.par_iter_mut()
                    .zip(self.held.par_iter())
                    .enumerate()
                    .map(|(k, (q, x0))| {
                        place(k, q);
                        (q.x - (lo + m * (x0 - lo))).norm_squared()
                    })
                    .reduce(|| 0.0, f64::max)
            } else {
                p.par_iter_mut().enumerate().for_each(|(k, q)| place(k, q));
                0.0
            }
        };
        let h = domain.h();
        let expired = !check || {
            let allowed = self.list.allowed_displacement(&h);
            allowed == 0.0 || !(worst <= allowed * allowed)
        };
        // the skin follows the lifetime of the list (forced builds keep it)
        let lifetime = self.st.evaluations - self.st.built_at;
        let control = self.skin_control();
        let shrunk = if expired {
            None
        } else {
            control.shrink(self.st.skin, lifetime)
        };
        if let Some(s) = shrunk {
            self.st.skin = s;
        } else if expired && check {
            self.st.skin = control.after_expiry(self.st.skin, lifetime);
        }
        if expired || shrunk.is_some() {
            let t = Instant::now();
            let held = self.p.iter().map(|q| q.x).collect();
            self.build_list(held, a)?;
            self.timing.neighbor += t.elapsed().as_secs_f64();
        }
        let codes = self.list.image_codes().expect("checked at build");
        let list = &self.list;
        self.shifts = (0..NeighborList::<D>::image_code_count())
            .map(|c| domain.shift(&list.image_code(c as u8)))
            .collect();
        let chunks = self.pool.current_num_threads();
        let t = Instant::now();
        let sums = force::compute(
            &self.law,
            &self.p,
            &self.list,
            codes,
            &self.shifts,
            &mut self.f,
            &mut self.scratch,
            chunks,
            true,
        );
        self.timing.force += t.elapsed().as_secs_f64();
        self.st.evaluations += 1;
        // H_ref is upper triangular: its determinant is the product of its diagonal
        let v_ref: f64 = (0..D).map(|k| self.st.h_ref[k * D + k]).product();
        let volume = domain.volume();
        let pa = self.st.params.pressure;
        let enthalpy = if self.cell_active() {
            sums.energy + pa * v_ref * Self::det_minus_one(&a)
        } else {
            sums.energy
        };
        if !enthalpy.is_finite() || sums.virial.iter().any(|w| !w.is_finite()) {
            return Err(Error::Unstable(format!(
                "non-finite energy or virial after {} evaluations",
                self.st.evaluations
            )));
        }
        // gradient: −Aᵀ F for the particles, (p V I − W) A^{−T} for the strain
        let at = a.transpose();
        let residual = {
            let (g, f, scale) = (&mut self.g, &self.f, &self.dscale);
            g[..n * D]
                .par_chunks_mut(D)
                .zip(f.par_iter())
                .zip(scale.par_iter())
                .map(|((gk, fk), sk)| {
                    let v = -(at * fk);
                    gk.copy_from_slice(v.as_slice());
                    fk.norm() / (pa * sk)
                })
                .reduce(|| 0.0, f64::max)
        };
        let w = virial_matrix::<D>(&sums.virial);
        let a_inv_t = at
            .try_inverse()
            .ok_or_else(|| Error::Geometry("singular cell strain".into()))?;
        let gc = (Matrix::<D>::identity() * (pa * volume) - w) * a_inv_t;
        let free = self.cell_active();
        for (k, &(r, c)) in slots::<D>().iter().enumerate() {
            self.g[n * D + k] = if free { gc[(r, c)] } else { 0.0 };
        }
        self.eval = Evaluation {
            enthalpy,
            sums,
            volume,
            residual,
        };
        Ok(())
    }

    /// Refuses an input that is not a packing (huge overlaps or coincident particles), before
    /// any force is evaluated on it.
    fn refuse_overlaps(packing: &Packing<D>, frac: f64) -> Result<()> {
        let sf = crate::mechanics::static_forces(packing, 1.0)?;
        for (k, &[i, j]) in sf.pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            let (di, dj) = (packing.diameters[i], packing.diameters[j]);
            let ov = sf.overlaps[k] / di.min(dj);
            if ov > frac || sf.overlaps[k] >= 0.5 * (di + dj) {
                return Err(Error::Geometry(format!(
                    "particles {} and {} overlap by {ov:.3} of the smaller diameter (limit \
                     {frac}): the input is not a packing, and a minimiser would push them \
                     apart in an arbitrary direction; start from `powerjam generate`'s dilute \
                     placement or a jammed state",
                    packing.ids[i], packing.ids[j]
                )));
            }
        }
        Ok(())
    }

    /// Calls `each(i, j, r_ij, |r_ij|²)` for every pair of the list in contact (internal order).
    fn for_each_contact(&self, mut each: impl FnMut(usize, usize, &Vector<D>, f64)) {
        let (start, nbr) = self.list.raw();
        let codes = self.list.image_codes().expect("checked at build");
        for i in 0..self.len() {
            for k in start[i] as usize..start[i + 1] as usize {
                let j = nbr[k] as usize;
                let del = self.p[i].x - (self.p[j].x + self.shifts[codes[k] as usize]);
                let rs = self.p[i].radius + self.p[j].radius;
                let r2 = del.norm_squared();
                if r2 < rs * rs {
                    each(i, j, &del, r2);
                }
            }
        }
    }

    /// Contacts per particle (internal order).
    fn contact_counts(&self) -> Vec<u32> {
        let mut z = vec![0u32; self.len()];
        self.for_each_contact(|i, j, _, _| {
            z[i] += 1;
            z[j] += 1;
        });
        z
    }

    /// Contacts per particle (internal order) and the strain stiffness of the contacts.
    fn contact_stiffness(&self) -> (Vec<u32>, Vec<f64>, usize) {
        let mut z = vec![0u32; self.len()];
        let sl = slots::<D>();
        let mut cell = vec![0.0; sl.len()];
        let mut total = 0;
        self.for_each_contact(|i, j, del, r2| {
            z[i] += 1;
            z[j] += 1;
            total += 1;
            for (m, &(a, b)) in sl.iter().enumerate() {
                cell[m] += self.law.kn * del[a] * del[a] / r2 * del[b] * del[b];
            }
        });
        (z, cell, total)
    }

    /// Renews the reference cell (ε → 0, positions wrapped), the preconditioner and the list,
    /// and clears the L-BFGS history.
    fn restart(&mut self) -> Result<()> {
        let n = self.len();
        let a = Self::strain(&self.st.z);
        let domain = self.domain(&a);
        let cell = domain.to_cell()?;
        for k in 0..n {
            let (w, im) = cell.wrap(&self.p[k].x);
            for c in 0..D {
                self.st.z[k * D + c] = w[c];
                self.st.image[k * D + c] += im[c];
            }
        }
        self.st.h_ref = cell.h().iter().cloned().collect();
        let nc = Self::ncell();
        for k in 0..nc {
            self.st.z[n * D + k] = 0.0;
        }
        self.st.lbfgs.clear();
        self.st.restarts += 1;
        let z = self.st.z.clone();
        self.evaluate(&z, true)?;
        self.precondition();
        Ok(())
    }

    /// Renews the diagonal preconditioner from the current contacts.
    fn precondition(&mut self) {
        let n = self.len();
        let nc = Self::ncell();
        let (zc, cell_k, total) = self.contact_stiffness();
        let kn = self.law.kn;
        let floor = self.st.params.pressure * self.eval.volume / self.st.params.max_strain;
        let mut pre = Vec::with_capacity(n * D + nc);
        for &c in &zc {
            let s = kn * (c as f64 / D as f64).max(1.0);
            pre.extend(std::iter::repeat(1.0 / s).take(D));
        }
        for &s in &cell_k {
            pre.push(1.0 / s.max(floor));
        }
        self.st.precond = pre;
        self.st.contacts_at_restart = total;
    }

    /// The largest `max_i |F_i| / (p_a D_i^(d−1))` of the last evaluation.
    fn residual(&self) -> f64 {
        self.eval.residual
    }

    fn row(&self) -> MinimizeRow {
        let n = self.len();
        let a = Self::strain(&self.st.z);
        let dom = self.domain(&a);
        let v = self.eval.volume;
        let pressure = self.eval.sums.virial.map(|w| w / v);
        let k = crate::psd::unit_diameter_volume(D);
        let rho = self
            .st
            .diam
            .iter()
            .map(|d| k * d.powi(D as i32))
            .sum::<f64>()
            / v;
        MinimizeRow {
            iteration: self.st.iterations,
            evaluations: self.st.evaluations,
            energy: self.eval.sums.energy / n as f64,
            pressure,
            rho,
            lengths: (0..D).map(|k| dom.prd(k)).collect(),
            tilts: if D == 2 {
                vec![dom.tilt[0]]
            } else {
                dom.tilt.to_vec()
            },
            residual: self.residual(),
            contacts: self.eval.sums.contacts,
            okp: halt::pressure_ok::<D>(&pressure, self.st.params.pressure, self.st.params.tol_p),
        }
    }

    /// The cell is a variable (enthalpy) or held (energy in the input cell).
    fn cell_active(&self) -> bool {
        self.st.params.cell_free
    }

    /// The halt test: forces balanced and every stress at its target.
    fn converged(&self) -> bool {
        self.pressure_ok() && self.residual() < self.st.params.tol_f
    }

    fn pressure_ok(&self) -> bool {
        let v = self.eval.volume;
        let pressure = self.eval.sums.virial.map(|w| w / v);
        halt::pressure_ok::<D>(&pressure, self.st.params.pressure, self.st.params.tol_p)
    }

    /// A held cell in force balance off the target pressure is a dead end: no move of the
    /// particles changes it (a dilute state balances at P = 0), so it is refused with the way
    /// out instead of being reported as jammed.
    fn refuse_held_cell_off_target(&self) -> Result<()> {
        if self.cell_active() || self.residual() >= self.st.params.tol_f || self.pressure_ok() {
            return Ok(());
        }
        let row = self.row();
        Err(Error::Param(format!(
            "the cell is held (--barostat none) and its force-balanced state has P = {:.4e}              (xx) against the target p_a = {:e} (error {:.3e} > --tol-p {}) after {}              evaluations: a held cell cannot reach the target; drop --barostat none so that the              cell relaxes to p_a, or start from a state at the target's density",
            row.pressure[0],
            self.st.params.pressure,
            halt::pressure_error::<D>(&row.pressure, self.st.params.pressure),
            self.st.params.tol_p,
            self.st.evaluations
        )))
    }

    /// The largest step length along `d` that respects the caps on particle moves and strain.
    ///
    /// A strain step `Δε` moves two particles a distance `r` apart by `|Δε| r` relative to each
    /// other, and neighbors of the largest particle sit up to `D_max` apart: with a broad size
    /// distribution the strain cap is therefore also held to `δ_max D_min / D_max`, or one step
    /// of the cell would push the smallest particles through the largest (at λ = 32 the default
    /// strain cap alone moves them 1.6 smallest diameters).
    fn step_cap(&self, d: &[f64]) -> f64 {
        let n = self.len();
        let pmax = d[..n * D]
            .par_chunks(D)
            .map(|v| v.iter().map(|x| x * x).sum::<f64>())
            .reduce(|| 0.0, f64::max)
            .sqrt();
        let smax = d[n * D..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut cap = 1.0f64;
        let dp = self.st.params.max_displacement * self.dmin;
        if pmax > dp {
            cap = cap.min(dp / pmax);
        }
        let strain_cap = self.st.params.max_strain.min(dp / self.dmax);
        if smax > strain_cap {
            cap = cap.min(strain_cap / smax);
        }
        cap
    }

    /// The direction's components for particles that touch nothing or too little
    /// ([`FreeParticles`]): under `hold` a particle without a contact keeps its reference
    /// position (its force is zero, so the slope `g·d` stays what it was); under `release` a
    /// particle with 1 to d contacts (`counts`, given under `release` only) also steps off them,
    /// by [`RELEASE_STEP`] times its force over `k_n`, in place of the L-BFGS direction.
    fn treat_free_particles(&self, d: &mut [f64], counts: Option<&[u32]>) {
        if self.st.params.free_particles == FreeParticles::Move {
            return;
        }
        let n = self.len();
        if let Some(zc) = counts {
            let kn = self.law.kn;
            for i in 0..n {
                if zc[i] >= 1 && (zc[i] as usize) <= D {
                    for c in 0..D {
                        d[i * D + c] = -RELEASE_STEP * self.g[i * D + c] / kn;
                    }
                }
            }
        }
        d[..n * D]
            .par_chunks_mut(D)
            .zip(self.g[..n * D].par_chunks(D))
            .for_each(|(d, g)| {
                if g.iter().all(|&x| x == 0.0) {
                    d.iter_mut().for_each(|x| *x = 0.0);
                }
            });
    }

    /// One iteration: direction, capped backtracking line search, history update. Returns
    /// false when the line search could not lower the enthalpy even from steepest descent.
    fn iterate(&mut self) -> Result<bool> {
        let t = Instant::now();
        let mut d = std::mem::take(&mut self.d);
        self.st
            .lbfgs
            .direction(&self.g, &Diagonal(&self.st.precond), &mut d);
        // the contacts of the state, counted once for both directions this iteration may try
        let counts = (self.st.params.free_particles == FreeParticles::Release)
            .then(|| self.contact_counts());
        self.treat_free_particles(&mut d, counts.as_deref());
        let mut slope = dot(&self.g, &d);
        if !(slope < 0.0) {
            self.st.lbfgs.clear();
            self.st
                .lbfgs
                .direction(&self.g, &Diagonal(&self.st.precond), &mut d);
            self.treat_free_particles(&mut d, counts.as_deref());
            slope = dot(&self.g, &d);
        }
        self.timing.lbfgs += t.elapsed().as_secs_f64();
        if !(slope < 0.0) {
            self.d = d;
            return Ok(false);
        }
        // the state before the step moves to z0 and g0 (no copy): every trial writes all of z
        // from z0, and every evaluation all of g
        let mut z0 = std::mem::take(&mut self.z0);
        let mut g0 = std::mem::take(&mut self.g0);
        std::mem::swap(&mut z0, &mut self.st.z);
        std::mem::swap(&mut g0, &mut self.g);
        self.st.z.resize(z0.len(), 0.0);
        self.g.resize(g0.len(), 0.0);
        let h0 = self.eval.enthalpy;
        let mut alpha = self.step_cap(&d);
        if alpha < 1.0 {
            self.st.capped += 1;
        }
        let mut accepted = false;
        for trial in 0..MAX_TRIALS {
            if trial > 0 {
                self.st.backtracks += 1;
            }
            step_from(&mut self.st.z, &z0, alpha, &d);
            let z = std::mem::take(&mut self.st.z);
            let r = self.evaluate(&z, false);
            self.st.z = z;
            r?;
            let dh = self.eval.enthalpy - h0;
            if dh <= ARMIJO * alpha * slope {
                accepted = true;
                break;
            }
            // quadratic interpolation, kept within [0.1, 0.5] of the last trial
            let denom = 2.0 * (dh - slope * alpha);
            let next = if denom > 0.0 {
                -slope * alpha * alpha / denom
            } else {
                0.5 * alpha
            };
            alpha = next.clamp(0.1 * alpha, 0.5 * alpha);
        }
        let t = Instant::now();
        if accepted {
            // the pair is kept only when its curvature is positive
            self.st.lbfgs.update(&z0, &self.st.z, &g0, &self.g);
        }
        self.timing.lbfgs += t.elapsed().as_secs_f64();
        let had_history = !self.st.lbfgs.is_empty();
        self.d = d;
        if !accepted {
            // back to the state at z0
            self.st.z.copy_from_slice(&z0);
            self.evaluate(&z0, false)?;
        }
        self.z0 = z0;
        self.g0 = g0;
        if accepted {
            Ok(true)
        } else if had_history {
            self.st.lbfgs.clear();
            self.iterate()
        } else {
            Ok(false)
        }
    }

    /// Minimises until the halt test passes or `max_evaluations` is spent, reporting to `obs`.
    pub fn run(&mut self, obs: &mut dyn MinimizeObserver<D>) -> Result<MinimizeSummary> {
        let pool = Arc::clone(&self.pool);
        pool.install(|| self.run_in_pool(obs))
    }

    fn run_in_pool(&mut self, obs: &mut dyn MinimizeObserver<D>) -> Result<MinimizeSummary> {
        let start = Instant::now();
        self.timing = MinimizeTiming::default();
        let every = self.st.params.thermo_every;
        if self.st.thermo.is_empty() {
            let row = self.row();
            obs.thermo(&row)?;
            self.st.thermo.push(row);
        }
        self.st.halted = self.st.halted || self.converged();
        self.refuse_held_cell_off_target()?;
        while !self.st.halted && self.st.evaluations < self.st.params.max_evaluations {
            let ok = self.iterate()?;
            self.st.iterations += 1;
            if ok {
                self.st.stalls = 0;
            } else {
                self.st.stalls += 1;
            }
            self.st.halted = self.converged();
            self.refuse_held_cell_off_target()?;
            if !self.st.halted && self.st.stalls >= MAX_STALLS {
                let row = self.row();
                return Err(Error::Unstable(format!(
                    "the minimiser stalled after {} evaluations: the enthalpy cannot be lowered \
                     further in double precision while the halt test fails (residual {:.3e} \
                     against --tol-f {}, pressure error {:.3e} against --tol-p {}); loosen the \
                     tolerances or raise --pressure",
                    self.st.evaluations,
                    row.residual,
                    self.st.params.tol_f,
                    halt::pressure_error::<D>(&row.pressure, self.st.params.pressure),
                    self.st.params.tol_p
                )));
            }
            let a = Self::strain(&self.st.z);
            let strain = (a - Matrix::<D>::identity()).abs().max();
            let contacts = self.eval.sums.contacts;
            let changed = contacts.abs_diff(self.st.contacts_at_restart) * 10
                > self.st.contacts_at_restart.max(10);
            if !self.st.halted && strain > RESTART_STRAIN {
                self.restart()?;
            } else if changed || self.st.iterations % PRECONDITION_EVERY == 0 {
                self.precondition();
            }
            let done = self.st.halted || self.st.evaluations >= self.st.params.max_evaluations;
            if self.st.iterations % every == 0 || done {
                let row = self.row();
                obs.thermo(&row)?;
                self.st.thermo.push(row);
                obs.checkpoint(self)?;
            }
        }
        let wall = start.elapsed().as_secs_f64();
        let mut timing = self.timing;
        timing.other = (wall - timing.force - timing.neighbor - timing.lbfgs).max(0.0);
        Ok(MinimizeSummary {
            halted: self.st.halted,
            iterations: self.st.iterations,
            evaluations: self.st.evaluations,
            restarts: self.st.restarts,
            neighbor_builds: self.st.builds,
            capped_steps: self.st.capped,
            backtracks: self.st.backtracks,
            final_skin: self.st.skin,
            final_row: self.st.thermo.last().cloned().unwrap_or_else(|| self.row()),
            wall,
            timing,
        })
    }

    /// The current state as a packing in input order, wrapped, at rest.
    pub fn packing(&self) -> Result<Packing<D>> {
        let a = Self::strain(&self.st.z);
        let cell = self.domain(&a).to_cell()?;
        let n = self.len();
        let mut pk = Packing::new(cell.clone(), vec![Vector::<D>::zeros(); n], vec![0.0; n]);
        let mut img = vec![[0i32; D]; n];
        for k in 0..n {
            let o = self.st.order[k] as usize;
            let (w, im) = cell.wrap(&self.p[k].x);
            pk.positions[o] = w;
            img[o] = std::array::from_fn(|c| self.st.image[k * D + c] + im[c]);
            pk.ids[o] = self.st.ids[k];
            pk.types[o] = self.st.types[k];
            pk.diameters[o] = self.st.diam[k];
            pk.densities[o] = self.st.dens[k];
        }
        pk.velocities = Some(vec![Vector::<D>::zeros(); n]);
        pk.images = Some(img);
        Ok(pk)
    }

    /// Forces on the particles in input order (from the last evaluation).
    pub fn forces(&self) -> Vec<Vector<D>> {
        let mut out = vec![Vector::<D>::zeros(); self.len()];
        for (k, &o) in self.st.order.iter().enumerate() {
            out[o as usize] = self.f[k];
        }
        out
    }
}

#[cfg(test)]
mod tests;
