//! What one packing is: its jamming tests and the statistics two packings are compared on.
//!
//! **Is it jammed at p_a?** With velocities zeroed ([`crate::mechanics`]): every component of
//! the static pressure tensor within `pressure_tolerance · p_a` of `p_a δ_αβ`; the force residual
//! `max_i |F_i| / (p_a D_i^(d−1))` below `max_residual`; the kinetic energy per particle of the
//! file (when it has velocities) below `max_ke`; a backbone with at least the isostatic number of
//! contacts `d (N_NR − 1) + 1`.
//!
//! **Statistics**: ρ, ρ_NR, φ_R, Z, Z_NR, the mean overlap, the mean contact number per size
//! class, S(q) of all particles and of the non-rattlers, and the slope d_f of S over a window.
//!
//! **Spread from the data.** One packing has no ensemble, but its parts do: the cell is cut into
//! `blocks^d` equal blocks in reduced coordinates (a particle belongs to the block of its
//! centre) and every ratio statistic `Σ a_i / Σ c_i` (ρ = Σ v_i / V, φ_R, Z, Z_NR, the mean
//! overlap, Z per size class) gets the delete-one-block jackknife error
//! `σ² = (B−1)/B Σ_b (X_(b) − X̄)²`. This is the finite-size spread of a packing of this size if
//! its blocks fluctuate independently; it over-estimates the spread where large particles
//! straddle block faces (centre assignment), so a verdict of *differs* from it is conservative.
//! S(q) bins carry their own standard errors (the vectors of a bin are close to independent in a
//! disordered packing; a bin of one vector gets the error `S`, that of an exponential variable).

use serde::Serialize;

use crate::contacts::{ContactNetwork, PackingStats, Rattlers};
use crate::error::{Error, Result};
use crate::fractal::{fit_slices, PowerLawFit};
use crate::mechanics::{kinetic_energy_per_particle, residual, residuals, static_forces, Residual};
use crate::packing::Packing;
use crate::psd::unit_diameter_volume;
use crate::sq::{Binning, StructureFactor, Weights};

/// Settings of a state measurement.
#[derive(Clone, Debug, Serialize)]
pub struct StateOptions {
    /// Target pressure `p_a`.
    pub pressure: f64,
    /// Contact stiffness.
    pub kn: f64,
    /// Relative tolerance of every static pressure component.
    pub pressure_tolerance: f64,
    /// Largest accepted force residual.
    pub max_residual: f64,
    /// Largest accepted kinetic energy per particle.
    pub max_ke: f64,
    /// Blocks per axis of the jackknife.
    pub blocks: usize,
    /// Diameter-class edges for the contacts per size class (ascending).
    pub class_edges: Vec<f64>,
    /// S(q) range and log bins per decade (all states of a comparison share them).
    pub q_min: f64,
    pub q_max: f64,
    pub per_decade: f64,
    /// Window of the d_f fit.
    pub fit_q: (f64, f64),
}

/// A statistic with its jackknife error.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub err: f64,
}

/// One S(q) bin.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SqPoint {
    pub q_hi: f64,
    pub q: f64,
    pub s: f64,
    pub err: f64,
    pub count: u64,
}

/// The measurement of one packing.
#[derive(Clone, Debug, Serialize)]
pub struct State {
    pub source: String,
    pub dim: usize,
    pub particles: usize,
    pub rho: Estimate,
    pub rho_nr: Estimate,
    pub phi_r: Estimate,
    pub z: Estimate,
    pub z_nr: Estimate,
    pub contacts_nr: usize,
    pub isostatic_contacts: usize,
    pub excess_contacts: i64,
    /// Static virial pressure tensor, LAMMPS order.
    pub pressure: [f64; 6],
    /// Largest `|P_αβ − p_a δ_αβ| / p_a` over the components of the dimension.
    pub pressure_deviation: f64,
    /// Force residual over all particles.
    pub residual: Residual,
    /// Largest `|F_i| / (p_a D_i^(d−1))` over the non-rattlers (the jamming test: a rattler is
    /// not held by the structure, and one still touching a neighbour is unbalanced by definition).
    pub residual_nr: f64,
    /// `Σ ½ m v² / N` of the file's velocities (`None` without velocities).
    pub ke_per_particle: Option<f64>,
    pub mean_overlap: Estimate,
    /// Mean contact number per diameter class of [`StateOptions::class_edges`].
    pub class_z: Vec<Estimate>,
    pub class_counts: Vec<usize>,
    pub sq: Vec<SqPoint>,
    pub sq_nr: Vec<SqPoint>,
    pub d_f: Option<PowerLawFit>,
    pub d_f_nr: Option<PowerLawFit>,
    /// Why d_f is missing, when it is.
    pub d_f_note: Option<String>,
    #[serde(skip)]
    pub overlaps: Vec<f64>,
    #[serde(skip)]
    pub pair_forces: Vec<f64>,
    #[serde(skip)]
    pub residuals: Vec<f64>,
}

impl State {
    /// The jamming tests this state fails, in words (empty when it is jammed at p_a).
    pub fn jamming_failures(&self, o: &StateOptions) -> Vec<String> {
        let mut out = Vec::new();
        if !(self.pressure_deviation <= o.pressure_tolerance) {
            out.push(format!(
                "pressure off target by {:.3e}·p_a (tolerance {:.1e})",
                self.pressure_deviation, o.pressure_tolerance
            ));
        }
        if !(self.residual_nr <= o.max_residual) {
            out.push(format!(
                "backbone force residual {:.3e} (limit {:.1e})",
                self.residual_nr, o.max_residual
            ));
        }
        if let Some(ke) = self.ke_per_particle {
            if !(ke <= o.max_ke) {
                out.push(format!("KE/N {ke:.3e} (limit {:.1e})", o.max_ke));
            }
        }
        if self.isostatic_contacts == 0 || self.excess_contacts < 0 {
            out.push(format!(
                "backbone contacts {} below the isostatic count {}",
                self.contacts_nr, self.isostatic_contacts
            ));
        }
        out
    }
}

/// Delete-one-block jackknife of `Σ a / Σ c` with items in blocks `block` (of `nb`).
fn jackknife(block: &[usize], nb: usize, a: &[f64], c: &[f64]) -> Estimate {
    let mut sa = vec![0.0; nb];
    let mut sc = vec![0.0; nb];
    for ((&b, &x), &y) in block.iter().zip(a).zip(c) {
        sa[b] += x;
        sc[b] += y;
    }
    let (ta, tc): (f64, f64) = (sa.iter().sum(), sc.iter().sum());
    let value = if tc > 0.0 { ta / tc } else { f64::NAN };
    let loo: Vec<f64> = (0..nb)
        .filter(|&b| tc - sc[b] > 0.0)
        .map(|b| (ta - sa[b]) / (tc - sc[b]))
        .collect();
    let err = if loo.len() >= 2 {
        let m = loo.iter().sum::<f64>() / loo.len() as f64;
        let k = loo.len() as f64;
        ((k - 1.0) / k * loo.iter().map(|x| (x - m).powi(2)).sum::<f64>()).sqrt()
    } else {
        f64::NAN
    };
    Estimate { value, err }
}

fn sq_points<const D: usize>(p: &Packing<D>, o: &StateOptions) -> Result<Vec<SqPoint>> {
    let sf = StructureFactor {
        q_min: o.q_min,
        q_max: o.q_max,
        binning: Binning::Log {
            per_decade: o.per_decade,
        },
        modes: Some(if D == 2 { 255 } else { 63 }),
        ..Default::default()
    };
    let r = sf.compute(p, &Weights::Unit)?;
    Ok(r.bins
        .iter()
        .filter(|b| b.count > 0 && b.s.is_finite())
        .map(|b| SqPoint {
            q_hi: b.q_hi,
            q: b.q,
            s: b.s,
            err: b.s_err.unwrap_or(b.s / (b.count as f64).sqrt()),
            count: b.count,
        })
        .collect())
}

fn fit(sq: &[SqPoint], window: (f64, f64)) -> std::result::Result<PowerLawFit, String> {
    if !(window.0 > 0.0 && window.0 < window.1) {
        return Err(format!(
            "the window {:.3} ≤ q ≤ {:.3} is empty (by default 2π/λ ≤ q ≤ 1: no fractal range \
             below λ = 2π); name one with --fit-qmin and --fit-qmax",
            window.0, window.1
        ));
    }
    let q: Vec<f64> = sq.iter().map(|b| b.q).collect();
    let s: Vec<f64> = sq.iter().map(|b| b.s).collect();
    let e: Vec<f64> = sq.iter().map(|b| b.err).collect();
    let c: Vec<f64> = sq.iter().map(|b| b.count as f64).collect();
    fit_slices(&q, &s, Some(&e), Some(&c), window.0, window.1).map_err(|e| e.to_string())
}

/// Measures `packing` (from `source`) against `o`.
pub fn measure<const D: usize>(
    packing: &Packing<D>,
    source: &str,
    o: &StateOptions,
) -> Result<State> {
    let n = packing.len();
    if n == 0 {
        return Err(Error::Param(format!(
            "{source}: the packing has no particles"
        )));
    }
    let sf = static_forces(packing, o.kn)?;
    let res = residual(packing, &sf.forces, o.pressure)?;
    let net = ContactNetwork::from_pairs(n, 0.0, sf.pairs.clone(), sf.overlaps.clone())?;
    let ratt = Rattlers::compute(&net, D + 1);
    let stats = PackingStats::compute(packing, &net, &ratt, 1, &[])?;
    let slots = crate::dem::ThermoRow::pressure_slots(D);
    let pressure_deviation = slots
        .iter()
        .map(|&k| {
            let target = if k < 3 { o.pressure } else { 0.0 };
            (sf.pressure[k] - target).abs() / o.pressure
        })
        .fold(0.0, f64::max);
    // jackknife blocks from wrapped reduced coordinates
    let nb1 = o.blocks.max(1);
    let nb = nb1.pow(D as u32);
    let red = packing.reduced_positions();
    let block: Vec<usize> = red
        .iter()
        .map(|s| {
            let mut b = 0;
            for a in 0..D {
                let x = s[a] - s[a].floor();
                b = b * nb1 + ((x * nb1 as f64) as usize).min(nb1 - 1);
            }
            b
        })
        .collect();
    let ones = vec![1.0; n];
    let kd = unit_diameter_volume(D);
    let vol: Vec<f64> = packing
        .diameters
        .iter()
        .map(|d| kd * d.powi(D as i32))
        .collect();
    let flags = ratt.flags();
    let nr: Vec<f64> = flags.iter().map(|&r| if r { 0.0 } else { 1.0 }).collect();
    let bvol = vec![packing.cell.volume() / nb as f64; nb];
    let per_block: Vec<usize> = (0..nb).collect();
    // ρ: particle volumes over block volumes
    let rho_sums = |w: &[f64]| {
        let mut a = vec![0.0; nb];
        for (i, &b) in block.iter().enumerate() {
            a[b] += w[i];
        }
        jackknife(&per_block, nb, &a, &bvol)
    };
    let rho = rho_sums(&vol);
    let vol_nr: Vec<f64> = vol.iter().zip(&nr).map(|(v, k)| v * k).collect();
    let rho_nr = rho_sums(&vol_nr);
    let rat: Vec<f64> = nr.iter().map(|k| 1.0 - k).collect();
    let phi_r = jackknife(&block, nb, &rat, &ones);
    let deg: Vec<f64> = net.degrees().iter().map(|&d| d as f64).collect();
    let z = jackknife(&block, nb, &deg, &ones);
    let bdeg: Vec<f64> = ratt
        .backbone_degrees()
        .iter()
        .zip(&nr)
        .map(|(&d, k)| d as f64 * k)
        .collect();
    let z_nr = jackknife(&block, nb, &bdeg, &nr);
    let pblock: Vec<usize> = sf.pairs.iter().map(|p| block[p[0] as usize]).collect();
    let mean_overlap = jackknife(&pblock, nb, &sf.overlaps, &vec![1.0; sf.overlaps.len()]);
    // contacts per size class
    let edges = &o.class_edges;
    let classes = edges.len().saturating_sub(1);
    let class_of = |d: f64| -> Option<usize> {
        if classes == 0 || d < edges[0] || d > edges[classes] {
            return None;
        }
        Some(
            edges[1..]
                .iter()
                .position(|&e| d <= e)
                .unwrap_or(classes - 1),
        )
    };
    let mut class_z = Vec::with_capacity(classes);
    let mut class_counts = Vec::with_capacity(classes);
    for k in 0..classes {
        let member: Vec<f64> = packing
            .diameters
            .iter()
            .map(|&d| if class_of(d) == Some(k) { 1.0 } else { 0.0 })
            .collect();
        let a: Vec<f64> = deg.iter().zip(&member).map(|(d, m)| d * m).collect();
        class_counts.push(member.iter().filter(|&&m| m > 0.0).count());
        class_z.push(jackknife(&block, nb, &a, &member));
    }
    let sq = sq_points(packing, o)?;
    let keep: Vec<bool> = flags.iter().map(|r| !r).collect();
    let backbone = packing.subset(&keep);
    let sq_nr = if backbone.is_empty() {
        Vec::new()
    } else {
        sq_points(&backbone, o)?
    };
    let (d_f, d_f_nr, d_f_note) = match (fit(&sq, o.fit_q), fit(&sq_nr, o.fit_q)) {
        (Ok(a), Ok(b)) => (Some(a), Some(b), None),
        (Ok(a), Err(e)) => (Some(a), None, Some(format!("backbone: {e}"))),
        (Err(e), _) => (None, None, Some(e)),
    };
    Ok(State {
        source: source.into(),
        dim: D,
        particles: n,
        rho,
        rho_nr,
        phi_r,
        z,
        z_nr,
        contacts_nr: stats.contacts_nr,
        isostatic_contacts: stats.isostatic_contacts,
        excess_contacts: stats.excess_contacts,
        pressure: sf.pressure,
        pressure_deviation,
        residual: res,
        ke_per_particle: packing
            .velocities
            .as_ref()
            .map(|_| kinetic_energy_per_particle(packing)),
        mean_overlap,
        class_z,
        class_counts,
        sq,
        sq_nr,
        d_f,
        d_f_nr,
        d_f_note,
        residual_nr: {
            let r = residuals(&sf.forces, &packing.diameters, o.pressure);
            r.iter()
                .zip(flags)
                .filter(|(_, &f)| !f)
                .map(|(x, _)| *x)
                .fold(0.0, f64::max)
        },
        residuals: residuals(&sf.forces, &packing.diameters, o.pressure),
        overlaps: sf.overlaps,
        pair_forces: sf.pair_forces,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jackknife_of_a_ratio_matches_the_block_spread() {
        // four blocks with ratios 1, 2, 3, 4 of equal weight
        let block = vec![0, 1, 2, 3];
        let a = vec![1.0, 2.0, 3.0, 4.0];
        let c = vec![1.0; 4];
        let e = jackknife(&block, 4, &a, &c);
        assert!((e.value - 2.5).abs() < 1e-15);
        // for a mean, the jackknife error is the standard error std/√B
        let sd = (((1.5f64).powi(2) * 2.0 + 0.25 * 2.0) / 3.0).sqrt();
        assert!(
            (e.err - sd / 2.0).abs() < 1e-12,
            "{} vs {}",
            e.err,
            sd / 2.0
        );
    }
}
