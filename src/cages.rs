//! The rattlers' cages, sampled: hard-sphere Monte Carlo of the rattlers inside a frozen backbone.
//!
//! A rattler carries no force, so a jammed state fixes only where the backbone (the non-rattlers)
//! is; each rattler may sit anywhere in the free volume its cage leaves it, and a cage may be a
//! whole pore network that a gas of small particles roams. Which point it occupies is a property
//! of the route, not of the jammed state. The paper's protocol integrates inertial dynamics until
//! the kinetic energy has decayed, so its rattlers have been moving through their cages while the
//! backbone formed; an energy minimiser moves a rattler only while something overlaps it, and
//! leaves it wherever the compression pushed it: pressed against the surfaces of the larger
//! particles that swept through the space it was in. Where nearly every particle is a rattler
//! (3d, β ≤ 3), that difference dominates the S(q) of all particles between 2π/λ and q ≈ 1 and
//! lowers the fitted d_f (docs/ARCHITECTURE.md, "Cage sampling").
//!
//! [`CageSampler`] replaces the route's choice by the one a long dynamics converges to: every
//! rattler uniform over its free volume, with hard-core exclusion against all particles. It runs
//! Metropolis sweeps in which each rattler in turn tries a displacement uniform in a cube of half
//! width `a_c D_i` and keeps it only if it then overlaps nothing (δ ≤ 0 with every neighbour: the
//! hard-sphere limit of the Hookean law, at any temperature). The backbone does not move, so the
//! packing's pressure, contact network and force balance are those of the jammed state, less the
//! rattlers' own contacts. A rattler that starts with overlaps (the minimiser's halt leaves them
//! small) keeps its place until a trial clears them all, so no overlap is ever created.
//!
//! Moves are tested against a Verlet list of the size-aware [`crate::neighbor`] kind with skin
//! `s`: a pair absent from the list is farther apart than `(Dᵢ + Dⱼ)/2 + s`, so it cannot overlap
//! while no particle has moved more than `s/2` since the build. A trial that would take a rattler
//! past `s/2` from where the list was built is rejected and the list rebuilt after the sweep (the
//! rejection is rare, since each trial is at most `s/4` long, and it does not bias the walk: the
//! rebuilt list lets the same move through at the next sweep). The step widths `a_c` are adapted
//! per size collection toward the target acceptance during the first sweeps only, then frozen,
//! so the sampling that follows is a plain Metropolis chain with uniform stationary measure.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::cell::{Matrix, Vector};
use crate::error::{Error, Result};
use crate::neighbor::{Collections, NeighborList, NeighborSettings};
use crate::packing::Packing;
use crate::progress::Progress;

/// Settings of a cage sampling.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CageParams {
    /// Metropolis sweeps (each rattler tries one move per sweep).
    pub sweeps: usize,
    /// Sweeps at the start during which the step widths adapt (then frozen).
    pub adapt_sweeps: usize,
    /// Acceptance the adaptation aims for.
    pub target_acceptance: f64,
    /// Verlet skin of the overlap list (σ units); each trial is at most `skin/4` long.
    pub skin: f64,
    /// Seed of the move generator.
    pub seed: u64,
}

impl CageParams {
    /// `sweeps` sweeps with the defaults: a tenth of them (at most 100) adapting toward 40 %
    /// acceptance, skin 1 σ, seed 1.
    pub fn new(sweeps: usize) -> Self {
        CageParams {
            sweeps,
            adapt_sweeps: (sweeps / 10).min(100),
            target_acceptance: 0.4,
            skin: 1.0,
            seed: 1,
        }
    }

    fn validate(&self) -> Result<()> {
        if self.sweeps == 0 {
            return Err(Error::Param(
                "cage sampling needs at least one sweep (--sweeps N, N ≥ 1)".into(),
            ));
        }
        if !(self.skin > 0.0) || !self.skin.is_finite() {
            return Err(Error::Param(format!(
                "cage sampling skin {} is not a positive length: use --skin with a value near the smallest diameter",
                self.skin
            )));
        }
        if !(self.target_acceptance > 0.0 && self.target_acceptance < 1.0) {
            return Err(Error::Param(format!(
                "target acceptance {} must lie strictly between 0 and 1",
                self.target_acceptance
            )));
        }
        if self.adapt_sweeps >= self.sweeps {
            return Err(Error::Param(format!(
                "{} adapting sweeps leave none of the {} sweeps to sample with: adapt over fewer",
                self.adapt_sweeps, self.sweeps
            )));
        }
        Ok(())
    }
}

/// Acceptance and step width of one size collection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectionSteps {
    /// Upper diameter bound of the collection.
    pub d_upper: f64,
    /// Rattlers in it.
    pub rattlers: usize,
    /// Step half width over diameter, as frozen after the adaptation.
    pub step_over_d: f64,
    /// Acceptance over the sampling sweeps (after the adaptation).
    pub acceptance: f64,
}

/// What a sampling did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CageReport {
    pub sweeps: usize,
    pub adapt_sweeps: usize,
    /// The overlap list's skin (absent, 0, in reports written before it was recorded).
    #[serde(default)]
    pub skin: f64,
    /// Rattlers moved by the sampling (every other particle stays bit for bit).
    pub rattlers: usize,
    /// Rattlers that started overlapping something.
    pub overlapping_at_start: usize,
    /// Of those, still overlapping at the end (no trial cleared them).
    pub overlapping_at_end: usize,
    /// Trials and accepted trials over the sampling sweeps.
    pub trials: u64,
    pub accepted: u64,
    /// Root-mean-square displacement of the rattlers over the whole sampling (σ units).
    pub rms_displacement: f64,
    /// Verlet-list builds, the first included.
    pub list_builds: usize,
    pub collections: Vec<CollectionSteps>,
}

/// Hard-sphere Monte Carlo of the rattlers in a frozen backbone (module docs).
pub struct CageSampler {
    params: CageParams,
}

/// A neighbour entry of the full list: the partner and the shift that puts its image nearest.
struct Entry<const D: usize> {
    j: u32,
    shift: Vector<D>,
}

impl CageSampler {
    pub fn new(params: CageParams) -> Result<Self> {
        params.validate()?;
        Ok(CageSampler { params })
    }

    /// Moves the particles flagged in `movable` (the rattlers) by the sampling; every other
    /// particle keeps its position exactly. A moved position is the old one plus the walk's
    /// displacement, so an unwrapped trajectory stays unwrapped (writers wrap it). `progress`
    /// counts sweeps.
    pub fn run<const D: usize>(
        &self,
        packing: &mut Packing<D>,
        movable: &[bool],
        progress: &dyn Progress,
    ) -> Result<CageReport> {
        let p = &self.params;
        let n = packing.len();
        if movable.len() != n {
            return Err(Error::Param(format!(
                "{} rattler flags for {} particles",
                movable.len(),
                n
            )));
        }
        packing.validate()?;
        let cell = packing.cell.clone();
        let widest = max_skin(packing);
        if n > 0 && p.skin >= widest {
            return Err(Error::Param(format!(
                "cage sampling: a skin of {} does not fit this cell (D_max + skin must stay below \
                 half its smallest width, {:.4}): use --skin below {:.4}",
                p.skin,
                cell.min_image_radius(),
                widest.max(0.0)
            )));
        }
        let diameters = packing.diameters.clone();
        let movers: Vec<u32> = (0..n as u32).filter(|&i| movable[i as usize]).collect();
        let dmin = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
        let dmax = diameters.iter().cloned().fold(0.0, f64::max);
        let collections = if n == 0 {
            Collections { upper: vec![1.0] }
        } else {
            Collections::geometric(dmin, dmax, 2.0)
        };
        let class: Vec<u8> = diameters.iter().map(|&d| collections.of(d) as u8).collect();
        let nc = collections.len();
        // the walk runs on wrapped positions (the list's image codes need them); the displacement
        // is added to the caller's positions at the end, so unwrapped input stays unwrapped
        let mut pos: Vec<Vector<D>> = packing.positions.iter().map(|r| cell.wrap(r).0).collect();
        let mut disp = vec![Vector::<D>::zeros(); n];
        let cap = 0.25 * p.skin / (D as f64).sqrt();
        let mut step = vec![0.1f64; nc];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
        let mut order = movers.clone();
        let settings = NeighborSettings {
            skin: p.skin,
            ..NeighborSettings::default()
        };
        let mut list_builds = 0usize;
        let mut build = |pos: &[Vector<D>]| -> Result<(Vec<u32>, Vec<Entry<D>>)> {
            list_builds += 1;
            full_list(&cell, pos, &diameters, settings)
        };
        let (mut start_of, mut entries) = build(&pos)?;
        let mut reference = pos.clone();
        let overlapping =
            |i: usize, r: &Vector<D>, pos: &[Vector<D>], s: &[u32], e: &[Entry<D>]| {
                let di = diameters[i];
                e[s[i] as usize..s[i + 1] as usize].iter().any(|x| {
                    let j = x.j as usize;
                    let c = 0.5 * (di + diameters[j]);
                    (r - pos[j] - x.shift).norm_squared() < c * c
                })
            };
        let overlapping_at_start = movers
            .iter()
            .filter(|&&i| overlapping(i as usize, &pos[i as usize], &pos, &start_of, &entries))
            .count();
        let reach2 = (0.5 * p.skin) * (0.5 * p.skin);
        let mut trials = vec![0u64; nc];
        let mut accepted = vec![0u64; nc];
        for sweep in 0..p.sweeps {
            let adapting = sweep < p.adapt_sweeps;
            if sweep == p.adapt_sweeps {
                trials.iter_mut().for_each(|t| *t = 0);
                accepted.iter_mut().for_each(|a| *a = 0);
            }
            let mut sweep_trials = vec![0u64; nc];
            let mut sweep_accepted = vec![0u64; nc];
            let mut blocked = false;
            order.shuffle(&mut rng);
            for &i in &order {
                let i = i as usize;
                let c = class[i] as usize;
                let h = (step[c] * diameters[i]).min(cap);
                let trial: Vector<D> =
                    pos[i] + Vector::<D>::from_fn(|_, _| rng.random_range(-h..=h));
                sweep_trials[c] += 1;
                if (trial - reference[i]).norm_squared() > reach2 {
                    blocked = true;
                    continue;
                }
                if !overlapping(i, &trial, &pos, &start_of, &entries) {
                    disp[i] += trial - pos[i];
                    pos[i] = trial;
                    sweep_accepted[c] += 1;
                }
            }
            for c in 0..nc {
                trials[c] += sweep_trials[c];
                accepted[c] += sweep_accepted[c];
                if adapting && sweep_trials[c] > 0 {
                    let rate = sweep_accepted[c] as f64 / sweep_trials[c] as f64;
                    // past cap/D_lower every member's trial is already cut to the cap
                    let lower = if c == 0 {
                        dmin
                    } else {
                        collections.upper[c - 1]
                    };
                    step[c] = if rate > p.target_acceptance {
                        (step[c] * 1.2).min(cap / lower)
                    } else {
                        step[c] / 1.2
                    };
                }
            }
            let far = movers.iter().any(|&i| {
                let i = i as usize;
                let h = (step[class[i] as usize] * diameters[i]).min(cap) * (D as f64).sqrt();
                let left = 0.5 * p.skin - h;
                (pos[i] - reference[i]).norm_squared() > left * left
            });
            if blocked || far {
                // the list's image codes need positions in the cell again
                for &i in &movers {
                    pos[i as usize] = cell.wrap(&pos[i as usize]).0;
                }
                (start_of, entries) = build(&pos)?;
                reference.clone_from(&pos);
            }
            progress.inc(1);
        }
        let overlapping_at_end = movers
            .iter()
            .filter(|&&i| overlapping(i as usize, &pos[i as usize], &pos, &start_of, &entries))
            .count();
        let mut sum2 = 0.0;
        for &i in &movers {
            let i = i as usize;
            sum2 += disp[i].norm_squared();
            packing.positions[i] += disp[i];
        }
        let collections_report = (0..nc)
            .map(|c| CollectionSteps {
                d_upper: collections.upper[c],
                rattlers: movers
                    .iter()
                    .filter(|&&i| class[i as usize] as usize == c)
                    .count(),
                step_over_d: step[c],
                acceptance: if trials[c] > 0 {
                    accepted[c] as f64 / trials[c] as f64
                } else {
                    0.0
                },
            })
            .filter(|s| s.rattlers > 0)
            .collect();
        Ok(CageReport {
            sweeps: p.sweeps,
            adapt_sweeps: p.adapt_sweeps,
            skin: p.skin,
            rattlers: movers.len(),
            overlapping_at_start,
            overlapping_at_end,
            trials: trials.iter().sum(),
            accepted: accepted.iter().sum(),
            rms_displacement: if movers.is_empty() {
                0.0
            } else {
                (sum2 / movers.len() as f64).sqrt()
            },
            list_builds,
            collections: collections_report,
        })
    }
}

/// The skin [`CageParams::new`]'s callers use by default: 4 σ (wide enough that the list is
/// rebuilt every few sweeps, docs/BENCHMARKS.md, "Cage sampling against its cost"), or half the
/// widest the cell holds where that is less.
pub fn default_skin<const D: usize>(packing: &Packing<D>) -> f64 {
    DEFAULT_SKIN.min(0.5 * max_skin(packing))
}

/// The skin of a cell wide enough for it.
pub const DEFAULT_SKIN: f64 = 4.0;

/// The largest skin the overlap list of `packing` allows (the list needs `D_max + skin` below half
/// the cell's smallest perpendicular width; 0 or less when even the particles do not fit).
pub fn max_skin<const D: usize>(packing: &Packing<D>) -> f64 {
    let dmax = packing.diameters.iter().cloned().fold(0.0, f64::max);
    crate::neighbor::widest_skin(&packing.cell, dmax)
}

/// The full neighbour list (each pair under both members) with each entry's image shift.
fn full_list<const D: usize>(
    cell: &crate::cell::Cell<D>,
    pos: &[Vector<D>],
    diameters: &[f64],
    settings: NeighborSettings,
) -> Result<(Vec<u32>, Vec<Entry<D>>)> {
    let list = NeighborList::build(cell, pos, diameters, settings)?;
    let codes = list.image_codes().ok_or_else(|| {
        Error::Geometry("cage sampling: a wrapped position fell outside the image range".into())
    })?;
    let h: &Matrix<D> = cell.h();
    let shifts: Vec<Vector<D>> = (0..NeighborList::<D>::image_code_count())
        .map(|c| {
            let m = list.image_code(c as u8);
            h * Vector::<D>::from_fn(|a, _| m[a] as f64)
        })
        .collect();
    let n = pos.len();
    let mut count = vec![0u32; n + 1];
    for (i, j) in list.pairs() {
        count[i + 1] += 1;
        count[j + 1] += 1;
    }
    for i in 0..n {
        count[i + 1] += count[i];
    }
    let mut fill = count.clone();
    let mut entries: Vec<Entry<D>> = (0..count[n])
        .map(|_| Entry {
            j: 0,
            shift: Vector::<D>::zeros(),
        })
        .collect();
    let (rows, flat) = list.raw();
    for i in 0..n {
        for k in rows[i] as usize..rows[i + 1] as usize {
            let j = flat[k] as usize;
            let shift = shifts[codes[k] as usize];
            // j's image nearest to i is r_j + shift; i's nearest to j is r_i − shift
            entries[fill[i] as usize] = Entry { j: j as u32, shift };
            fill[i] += 1;
            entries[fill[j] as usize] = Entry {
                j: i as u32,
                shift: -shift,
            };
            fill[j] += 1;
        }
    }
    Ok((count, entries))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;

    /// A fixed sphere of diameter 6 at the centre of a tilted periodic cell of side 18 and a dilute
    /// gas of small movers (diameter 0.05), all started in one slab `s_y < 0.2`.
    fn caged_gas<const D: usize>(movers: usize) -> (Packing<D>, Vec<bool>) {
        let mut tilts = [0.0; 3];
        tilts[0] = 3.0;
        let cell = Cell::<D>::new(
            Vector::<D>::zeros(),
            Vector::<D>::repeat(18.0),
            &tilts[..D * (D - 1) / 2],
        )
        .unwrap();
        let centre = cell.to_cartesian(&Vector::<D>::repeat(0.5));
        let mut positions = vec![centre];
        let mut diameters = vec![6.0];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        while positions.len() < movers + 1 {
            let mut s = Vector::<D>::from_fn(|_, _| rng.random_range(0.0..1.0));
            s[1] *= 0.2;
            let r = cell.to_cartesian(&s);
            let clear = positions
                .iter()
                .zip(&diameters)
                .all(|(q, &d)| cell.minimum_image(&(r - q)).norm() > 0.5 * (d + 0.05));
            if clear {
                positions.push(r);
                diameters.push(0.05);
            }
        }
        let mut flags = vec![true; movers + 1];
        flags[0] = false;
        (Packing::new(cell, positions, diameters), flags)
    }

    fn ball_volume(d: usize, r: f64) -> f64 {
        if d == 2 {
            std::f64::consts::PI * r * r
        } else {
            4.0 / 3.0 * std::f64::consts::PI * r * r * r
        }
    }

    /// The chain's stationary measure is uniform over the free volume: started all in one slab,
    /// the movers end spread over both halves of the cell and in the shell around the fixed
    /// sphere in proportion to the free volume each holds (binomial counts within 4σ).
    fn spreads_uniformly<const D: usize>() {
        let m = 400;
        let (mut p, flags) = caged_gas::<D>(m);
        let before = p.positions[0];
        let mut params = CageParams::new(4000);
        params.skin = 2.0;
        let report = CageSampler::new(params)
            .unwrap()
            .run(&mut p, &flags, &std::sync::atomic::AtomicU64::new(0))
            .unwrap();
        assert_eq!(report.rattlers, m);
        assert_eq!(p.positions[0], before, "the backbone moved");
        let centre = p.positions[0];
        let free = p.cell.volume() - ball_volume(D, 3.0);
        let shell = ball_volume(D, 4.0) - ball_volume(D, 3.0);
        let (mut low_half, mut in_shell) = (0usize, 0usize);
        for r in &p.positions[1..] {
            if p.cell.wrapped_reduced(r)[1] < 0.5 {
                low_half += 1;
            }
            if p.cell.minimum_image(&(r - centre)).norm() < 4.0 {
                in_shell += 1;
            }
        }
        for (count, prob, what) in [
            (low_half, 0.5, "the lower half"),
            (in_shell, shell / free, "the shell around the fixed sphere"),
        ] {
            let mean = m as f64 * prob;
            let sd = (m as f64 * prob * (1.0 - prob)).sqrt();
            assert!(
                (count as f64 - mean).abs() < 4.0 * sd,
                "{D}d: {count} movers in {what}, expected {mean:.1} ± {sd:.1}"
            );
        }
        // and no overlap anywhere: the hard core holds for every pair
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let c = 0.5 * (p.diameters[i] + p.diameters[j]);
                let r = p
                    .cell
                    .minimum_image(&(p.positions[i] - p.positions[j]))
                    .norm();
                assert!(r >= c, "{D}d: particles {i} and {j} overlap by {}", c - r);
            }
        }
    }

    #[test]
    fn a_caged_gas_spreads_over_its_free_area_uniformly_in_2d() {
        spreads_uniformly::<2>();
    }

    #[test]
    fn a_caged_gas_spreads_over_its_free_volume_uniformly_in_3d() {
        spreads_uniformly::<3>();
    }

    /// A mover that starts overlapping the fixed sphere is never pushed deeper: it either keeps
    /// its place or ends clear of it, and the report counts it.
    #[test]
    fn an_overlapping_rattler_is_only_ever_cleared() {
        let (mut p, flags) = caged_gas::<2>(20);
        let centre = p.positions[0];
        // put mover 1 inside the fixed disk's surface by 0.01
        p.positions[1] = centre + Vector::<2>::new(3.0 + 0.025 - 0.01, 0.0);
        let report = CageSampler::new(CageParams::new(200))
            .unwrap()
            .run(&mut p, &flags, &std::sync::atomic::AtomicU64::new(0))
            .unwrap();
        assert_eq!(report.overlapping_at_start, 1);
        let gap = p.cell.minimum_image(&(p.positions[1] - centre)).norm() - 3.025;
        assert!(
            gap >= 0.0 || (gap + 0.01).abs() < 1e-12,
            "the overlap changed without clearing: gap {gap}"
        );
        assert_eq!(report.overlapping_at_end, usize::from(gap < 0.0));
    }

    #[test]
    fn settings_outside_the_method_are_refused_with_the_fix() {
        let bad = |f: fn(&mut CageParams)| {
            let mut p = CageParams::new(100);
            f(&mut p);
            CageSampler::new(p).err().expect("accepted").to_string()
        };
        assert!(bad(|p| p.sweeps = 0).contains("at least one sweep"));
        assert!(bad(|p| p.skin = 0.0).contains("--skin"));
        assert!(bad(|p| p.skin = f64::NAN).contains("--skin"));
        assert!(bad(|p| p.target_acceptance = 1.0).contains("between 0 and 1"));
        assert!(bad(|p| p.adapt_sweeps = 100).contains("adapt over fewer"));
        let (mut p, _) = caged_gas::<2>(5);
        let err = CageSampler::new(CageParams::new(10))
            .unwrap()
            .run(&mut p, &[true; 3], &std::sync::atomic::AtomicU64::new(0))
            .unwrap_err();
        assert!(
            err.to_string().contains("3 rattler flags for 6 particles"),
            "{err}"
        );
        // the skin the cell cannot hold: refused with the largest that fits (18-wide cell,
        // tilt 3: half the smallest width 8.87, less D_max = 6)
        let mut wide = CageParams::new(10);
        wide.skin = 3.0;
        let err = CageSampler::new(wide)
            .unwrap()
            .run(&mut p, &[false; 6], &std::sync::atomic::AtomicU64::new(0))
            .unwrap_err()
            .to_string();
        assert!(err.contains("use --skin below 2.87"), "{err}");
    }
}
