//! Packing statistics: φ_R, ρ, ρ_NR, Z, Z_NR, the isostatic count, the size bins and the
//! tolerance scan.

use serde::Serialize;

use super::{
    rattler_fraction_by_size, ContactNetwork, Hemisphere, Rattlers, SizeBin, DEFAULT_TOLERANCE_SCAN,
};
use crate::error::{Error, Result};
use crate::packing::Packing;

/// `φ_R` and contact counts at one overlap tolerance.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ToleranceRow {
    pub tol: f64,
    pub contacts: usize,
    pub rattlers: usize,
    pub phi_r: f64,
    pub z_nr: f64,
}

/// Statistics of a packing's contact network and rattlers (the paper's Table 1 columns and the
/// isostaticity check).
#[derive(Clone, Debug, Serialize)]
pub struct PackingStats {
    pub dim: usize,
    /// Number of particles N.
    pub n: usize,
    /// Overlap tolerance of the contacts.
    pub tol: f64,
    /// Rattler threshold (d + 1 unless overridden).
    pub zmin: usize,
    pub rattlers: usize,
    /// Non-rattlers N_NR.
    pub non_rattlers: usize,
    /// Rattler number fraction φ_R.
    pub phi_r: f64,
    /// Packing (volume, area in 2d) fraction ρ = Σ k_d Dᵈ / V.
    pub rho: f64,
    /// ρ of the non-rattlers only.
    pub rho_nr: f64,
    /// Contacts N_c (all particles).
    pub contacts: usize,
    /// Contacts among non-rattlers N_c,NR.
    pub contacts_nr: usize,
    /// Mean contact number 2 N_c / N.
    pub z: f64,
    /// Mean contact number of the backbone 2 N_c,NR / N_NR (→ 2d at isostaticity).
    pub z_nr: f64,
    /// Isostatic count d (N_NR − 1) + 1 (0 without a backbone).
    pub isostatic_contacts: usize,
    /// N_c,NR − isostatic count (≥ 0 for a rigid, jammed backbone).
    pub excess_contacts: i64,
    /// Jacobi sweeps the LAMMPS iteration needs (it converges silently with more tries).
    pub peel_sweeps: u32,
    pub max_overlap: f64,
    pub mean_overlap: f64,
    pub size_bins: Vec<SizeBin>,
    pub tolerance_scan: Vec<ToleranceRow>,
    /// Present when the hemisphere diagnostic was requested.
    pub hemisphere: Option<Hemisphere>,
}

impl PackingStats {
    /// Statistics from a computed network and its rattlers. `size_bins` is the number of
    /// logarithmic diameter bins; `scan` lists extra tolerances (each at least the network's).
    pub fn compute<const D: usize>(
        packing: &Packing<D>,
        network: &ContactNetwork,
        rattlers: &Rattlers,
        size_bins: usize,
        scan: &[f64],
    ) -> Result<Self> {
        let n = packing.len();
        let rho = packing.rho();
        let backbone: Vec<bool> = rattlers.flags().iter().map(|&r| !r).collect();
        let rho_nr = packing.rho_of(&backbone);
        let nr = rattlers.backbone_count();
        let ncnr = rattlers.backbone_contacts();
        let iso = if nr > 0 { D * (nr - 1) + 1 } else { 0 };
        let ov = network.overlaps();
        let mut tolerance_scan = Vec::with_capacity(scan.len());
        for &t in scan {
            let net = if t == network.tol() {
                network.clone()
            } else {
                network.with_tolerance(t)?
            };
            let r = Rattlers::compute(&net, rattlers.zmin());
            tolerance_scan.push(ToleranceRow {
                tol: t,
                contacts: net.contact_count(),
                rattlers: r.count(),
                phi_r: ratio(r.count(), n),
                z_nr: 2.0 * ratio(r.backbone_contacts(), r.backbone_count()),
            });
        }
        Ok(PackingStats {
            dim: D,
            n,
            tol: network.tol(),
            zmin: rattlers.zmin(),
            rattlers: rattlers.count(),
            non_rattlers: nr,
            phi_r: ratio(rattlers.count(), n),
            rho,
            rho_nr,
            contacts: network.contact_count(),
            contacts_nr: ncnr,
            z: 2.0 * ratio(network.contact_count(), n),
            z_nr: 2.0 * ratio(ncnr, nr),
            isostatic_contacts: iso,
            excess_contacts: ncnr as i64 - iso as i64,
            peel_sweeps: rattlers.sweeps(),
            max_overlap: ov.iter().cloned().fold(f64::NAN, f64::max),
            mean_overlap: if ov.is_empty() {
                f64::NAN
            } else {
                ov.iter().sum::<f64>() / ov.len() as f64
            },
            size_bins: rattler_fraction_by_size(&packing.diameters, rattlers.flags(), size_bins),
            tolerance_scan,
            hemisphere: None,
        })
    }

    /// Human-readable summary (what `powerjam rattlers` prints).
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}d packing: N = {}, contacts δ > {:e}, rattler threshold zmin = {}",
            self.dim, self.n, self.tol, self.zmin
        );
        let _ = writeln!(
            s,
            "  rattlers        {:>10}   φ_R  = {:.6}",
            self.rattlers, self.phi_r
        );
        let _ = writeln!(
            s,
            "  non-rattlers    {:>10}   (found in {} Jacobi sweeps; LAMMPS needs ntries ≥ {})",
            self.non_rattlers,
            self.peel_sweeps,
            self.peel_sweeps + 1
        );
        let _ = writeln!(
            s,
            "  ρ = {:.6}   ρ_NR = {:.6}   (k_d Dᵈ / V)",
            self.rho, self.rho_nr
        );
        let _ = writeln!(
            s,
            "  contacts N_c = {}   Z = {:.4}   backbone N_c,NR = {}   Z_NR = {:.4} (2d = {})",
            self.contacts,
            self.z,
            self.contacts_nr,
            self.z_nr,
            2 * self.dim
        );
        let _ = writeln!(
            s,
            "  isostatic count d(N_NR − 1) + 1 = {}   excess N_c,NR − iso = {}",
            self.isostatic_contacts, self.excess_contacts
        );
        if self.excess_contacts < 0 && self.non_rattlers > 0 {
            let _ = writeln!(
                s,
                "  the backbone is hypostatic: it cannot be rigid, so the packing is not jammed \
                 yet (relax it further) or --tol is too strict"
            );
        }
        let _ = writeln!(
            s,
            "  overlaps: max {:.4e}, mean {:.4e}",
            self.max_overlap, self.mean_overlap
        );
        if let Some(h) = &self.hemisphere {
            let _ = writeln!(
                s,
                "  hemisphere test: {} of {} non-rattlers pass the count but have all backbone \
                 contacts in one closed hemisphere",
                h.failing, h.checked
            );
        }
        if !self.tolerance_scan.is_empty() {
            let _ = writeln!(s, "  sensitivity to the overlap tolerance:");
            let _ = writeln!(
                s,
                "  {:>10} {:>10} {:>10} {:>10} {:>8}",
                "tol", "contacts", "rattlers", "φ_R", "Z_NR"
            );
            for r in &self.tolerance_scan {
                let _ = writeln!(
                    s,
                    "  {:>10.0e} {:>10} {:>10} {:>10.6} {:>8.4}",
                    r.tol, r.contacts, r.rattlers, r.phi_r, r.z_nr
                );
            }
        }
        if !self.size_bins.is_empty() {
            let _ = writeln!(s, "  rattler fraction by diameter:");
            let _ = writeln!(
                s,
                "  {:>9} {:>9} {:>10} {:>10} {:>9}",
                "D_lo", "D_hi", "particles", "rattlers", "fraction"
            );
            for b in &self.size_bins {
                let _ = writeln!(
                    s,
                    "  {:>9.4} {:>9.4} {:>10} {:>10} {:>9.4}",
                    b.d_lo, b.d_hi, b.particles, b.rattlers, b.rattler_fraction
                );
            }
        }
        s
    }
}

/// A whole contact analysis of one packing: the network at `tol`, the rattlers at `zmin`
/// (`None` = `d + 1`), the statistics with `size_bins` diameter bins and the tolerance scan
/// ([`DEFAULT_TOLERANCE_SCAN`] from `tol` up), and the hemisphere diagnostic when asked.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub network: ContactNetwork,
    pub rattlers: Rattlers,
    pub stats: PackingStats,
}

impl Analysis {
    pub fn compute<const D: usize>(
        p: &Packing<D>,
        tol: f64,
        zmin: Option<usize>,
        size_bins: usize,
        hemisphere: bool,
    ) -> Result<Self> {
        if size_bins == 0 {
            return Err(Error::Param("--size-bins must be at least 1".into()));
        }
        let mut scan: Vec<f64> = DEFAULT_TOLERANCE_SCAN
            .iter()
            .copied()
            .filter(|&t| t >= tol)
            .collect();
        if !scan.contains(&tol) {
            scan.insert(0, tol);
        }
        let spin = crate::progress::spinner(&format!("contacts of {} particles", p.len()));
        let network = ContactNetwork::compute(p, tol)?;
        spin.set_message("peeling rattlers");
        let rattlers = Rattlers::compute(&network, zmin.unwrap_or(D + 1));
        spin.finish_and_clear();
        let mut stats = PackingStats::compute(p, &network, &rattlers, size_bins, &scan)?;
        stats.hemisphere = hemisphere.then(|| Hemisphere::compute(p, &network, &rattlers));
        Ok(Analysis {
            network,
            rattlers,
            stats,
        })
    }

    /// The per-atom columns a dump of the analysis carries: `rattler` (1/0), `contacts`, and
    /// `one_sided` (1/0, the hemisphere diagnostic) when it was computed.
    pub fn columns(&self) -> Vec<(&'static str, Vec<f64>)> {
        let mut cols = vec![
            (
                "rattler",
                self.rattlers
                    .flags()
                    .iter()
                    .map(|&r| r as u8 as f64)
                    .collect(),
            ),
            (
                "contacts",
                self.network.degrees().iter().map(|&c| c as f64).collect(),
            ),
        ];
        if let Some(h) = &self.stats.hemisphere {
            cols.push((
                "one_sided",
                h.fails.iter().map(|&f| f as u8 as f64).collect(),
            ));
        }
        cols
    }

    /// Writes `p` as a LAMMPS dump carrying [`Analysis::columns`] (what `powerjam rattlers -o`
    /// writes, and what `sq --exclude-rattlers` reads back).
    pub fn write_dump<const D: usize>(
        &self,
        path: &std::path::Path,
        p: &Packing<D>,
        timestep: u64,
    ) -> Result<()> {
        let cols = self.columns();
        let cols: Vec<(&str, &[f64])> = cols.iter().map(|(n, v)| (*n, v.as_slice())).collect();
        crate::lammps::dump::write_dump(path, p, timestep, &cols)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}
