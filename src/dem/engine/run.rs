//! The run loop. Every `K` steps (the decks' halt-test interval) the kinetic energy — of all
//! particles, or of the non-rattler backbone, the `(d+1)`-core of the contact graph — is
//! measured, the state is checked for a blow-up (non-finite energy or box, an overlap beyond a
//! fraction of the smaller diameter, a kinetic energy able to drive one), and the halt test
//! (every pressure component within `tol_p·p_a`, kinetic energy below `tol_ke`) decides whether
//! the run is done. Thermo rows, trajectory frames and checkpoint opportunities go to the
//! observer at their own cadences, and always at the last step.

use std::sync::Arc;
use std::time::Instant;

use super::{Engine, Observer, Progress, RunSummary, ThermoRow};
use crate::dem::halt::{self, KineticEnergy};
use crate::error::{Error, Result};
use crate::protocol::HaltKe;

impl<const D: usize> Engine<D> {
    /// Rattler flags (internal order) of the current contact network: the (d+1)-core of the
    /// graph of overlapping pairs, peeled by [`crate::contacts::Rattlers`] from the contacts
    /// this engine's Verlet list already holds.
    pub(super) fn rattlers(&self) -> Vec<bool> {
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

    pub(super) fn kinetic(&self) -> KineticEnergy {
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

    pub(super) fn thermo_row(&self, ke: &KineticEnergy) -> ThermoRow {
        let p = self.pressure();
        ThermoRow {
            step: self.st.step,
            ke: ke.per_particle,
            pressure: p,
            rho: self.rho(),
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
    pub(super) fn check_blow_up(&self, ke: &KineticEnergy) -> Result<()> {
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
            // measured: 2d β 2.5 λ 50 from a dilute file crushes small disks between large ones
            // at --rate-max 1e-3 and 3e-4 with the paper's masses, and runs with surface masses
            return bad(&format!(
                "an overlap reached {:.3} of the smaller diameter (limit {frac:.3}, see \
                 --overlap-fraction; with a broad size distribution the heavy large particles \
                 crush small ones as the box closes in: --masses surface, or a lower --rate-max)",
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
    pub(super) fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        let pool = Arc::clone(&self.pool);
        pool.install(|| f(self))
    }

    pub(super) fn run_steps(&mut self, obs: &mut dyn Observer<D>) -> Result<RunSummary> {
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
            // what this step reports, decided before it runs: a step whose velocities are read
            // below gets its final half-kick at once (a halt happens only on a check step)
            let check = next % k == 0;
            let last = next >= self.st.params.max_steps;
            let thermo = next % thermo_every == 0;
            let dump = dump_every > 0 && next % dump_every == 0;
            self.advance_one(check, check || last || thermo || dump)?;
            let t0 = Instant::now();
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
                    rho: self.rho(),
                    wall: start.elapsed(),
                });
                ke = Some(e);
            }
            let done = self.st.halted || last;
            if thermo || done {
                let e = ke.unwrap_or_else(|| self.kinetic());
                let row = self.thermo_row(&e);
                obs.thermo(&row)?;
                self.st.thermo.push(row);
            }
            if dump_every > 0 && (dump || done) {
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
            for s in 0..steps {
                e.advance_one(false, s + 1 == steps)?;
            }
            Ok(())
        })
    }
}
