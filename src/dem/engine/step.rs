//! One step, in the order of LAMMPS's `Verlet::run` for the decks' fixes: `initial_integrate`
//! (`nve/sphere` half-kick and drift, positions moved with the box's affine map since the last
//! neighbor build), the neighbor decision (rebuild once a particle's non-affine displacement
//! since the last build exceeds half the skin the strain has left), pair forces and the virial, `final_integrate`, and the barostat's `end_of_step`, which
//! remaps positions into the new box.
//!
//! At a rebuild the positions are wrapped in the size-reduced basis (image flags kept in the
//! user basis) and, every `sort_every` builds, reordered along a Morton curve of their reduced
//! coordinates so that neighbors in space sit close in memory.

use std::time::Instant;

use super::Engine;
use crate::cell::{Matrix, Vector};
use crate::dem::barostat::remap;
use crate::dem::force;
use crate::dem::integrate;
use crate::error::{Error, Result};
use crate::neighbor::{NeighborList, NeighborSettings};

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

impl<const D: usize> Engine<D> {
    /// Wraps positions, optionally re-sorts, and rebuilds the neighbor list.
    pub(super) fn rebuild(&mut self, first: bool) -> Result<()> {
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

    pub(super) fn refresh_codes(&mut self) -> Result<()> {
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

    pub(super) fn refresh_shifts(&mut self) {
        let d = self.st.domain;
        self.shifts = self.codes_table.iter().map(|n| d.shift(n)).collect();
    }

    /// Reorders the particles along a Morton curve of their reduced coordinates.
    pub(super) fn sort(&mut self, red: &crate::cell::Cell<D>) {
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

    pub(super) fn chunks(&self) -> usize {
        self.pool.current_num_threads()
    }

    pub(super) fn parallel(&self) -> bool {
        self.chunks() > 1
    }

    pub(super) fn compute_forces(&mut self, stats: bool) {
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
        self.advance_one(stats, true)
    }

    /// One step. Without `settle`, the final half-kick is left to the next step's first pass
    /// (it uses the same forces, and no velocity is read in between): the run loops settle
    /// every step whose state is observed, and their last one, so no caller sees a state with
    /// a kick pending.
    pub(super) fn advance_one(&mut self, stats: bool, settle: bool) -> Result<()> {
        self.st.step += 1;
        let t0 = Instant::now();
        let h = self.st.domain.h();
        let a: Matrix<D> = h * self.st.held_domain.h_inv();
        let lo = Vector::<D>::from_fn(|k, _| self.st.domain.lo[k]);
        let lo0 = Vector::<D>::from_fn(|k, _| self.st.held_domain.lo[k]);
        let affine = (a, lo - a * lo0);
        let allowed = self.list.allowed_displacement(&h);
        let par = self.parallel();
        let pending = std::mem::take(&mut self.kick_pending);
        let (p, f, dtfm, held, dt) = (
            &mut self.st.p,
            &self.st.f,
            &self.dtfm,
            &self.st.held,
            self.st.params.dt,
        );
        let worst = if par {
            self.pool
                .install(|| integrate::initial(p, f, dtfm, dt, held, &affine, true, pending))
        } else {
            integrate::initial(p, f, dtfm, dt, held, &affine, false, pending)
        };
        self.timing.integrate += t0.elapsed().as_secs_f64();
        if !(worst <= allowed * allowed) || allowed == 0.0 {
            self.rebuild(false)?;
        }
        self.compute_forces(stats);
        let t1 = Instant::now();
        if settle {
            let (p, f, dtfm) = (&mut self.st.p, &self.st.f, &self.dtfm);
            self.st.mv2 = if par {
                self.pool
                    .install(|| integrate::final_kick(p, f, dtfm, true))
            } else {
                integrate::final_kick(p, f, dtfm, false)
            };
        } else {
            self.kick_pending = true;
        }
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
}
