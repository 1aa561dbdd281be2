//! The demo's report: per scene the system, how the jam ended, the packing statistics (ρ, ρ_NR,
//! φ_R, Z, Z_NR against the isostatic count), the fits of d_f and what the paper reports for the
//! nearest system, as JSON and as Markdown.

use serde::Serialize;

use super::Scene;
use crate::app::fit::FitReport;
use crate::fractal::PowerLawFit;

/// What the demo found for one scene (report.json).
#[derive(Debug, Serialize)]
pub struct SceneReport {
    pub scene: Scene,
    pub folder: String,
    pub particles: u64,
    pub n_big: u64,
    pub halted: bool,
    pub steps: u64,
    pub jam_wall_seconds: f64,
    pub resumed_from_step: Option<u64>,
    /// Backbone KE/N at the end of the run (the halt's test quantity).
    pub ke_backbone: f64,
    /// Change of the packing fraction over the last fifth of the run: how settled the
    /// structure is when the halt was not reached.
    pub rho_drift_last_fifth: f64,
    pub rho: f64,
    pub rho_nr: f64,
    pub phi_r: f64,
    pub z: f64,
    pub z_nr: f64,
    pub isostatic_contacts: u64,
    pub contacts_nr: u64,
    pub max_overlap: f64,
    /// Explicit-window fits: (all particles, non-rattlers).
    pub fit_all: Option<FitReport>,
    pub fit_nr: Option<FitReport>,
    /// The automatic window search on the non-rattler S(q): its fit, or why it refused.
    pub auto_fit: Result<FitReport, String>,
    /// The commands that made this scene's files, in order.
    pub commands: Vec<String>,
    pub files: Vec<String>,
}

/// The whole report.
#[derive(Debug, Serialize)]
pub struct Report {
    pub version: &'static str,
    pub quick: bool,
    pub threads: usize,
    pub wall_seconds: f64,
    pub scenes: Vec<SceneReport>,
}

pub(super) fn fit_text(fit: Option<&PowerLawFit>) -> String {
    match fit {
        Some(f) => format!(
            "{:.3} ± {:.3} over {:.3} ≤ q ≤ {:.3} ({:.2} decades)",
            f.d_f, f.uncertainty, f.q_min, f.q_max, f.decades
        ),
        None => "— (no window: the scene has no fractal regime)".into(),
    }
}

/// The human-readable report.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "# powerjam demo{}\n\npowerjam {}, {} thread(s), {:.0} s in all. Each scene was generated, \
         jammed at constant pressure by the native engine, analysed for contacts and rattlers, \
         its S(q) computed with and without rattlers and d_f fitted; the commands are listed so \
         that every number can be reproduced or scaled up.\n\n\
         The demo relaxes the paper's protocol to fit in minutes (larger Δt, 1 % pressure \
         tolerance, backbone kinetic-energy halt, a step budget, a larger Verlet skin in 2d); the \
         force law and the barostat are the paper's.\n",
        if r.quick { " (quick scenes)" } else { "" },
        r.version,
        r.threads,
        r.wall_seconds
    ));
    for sc in &r.scenes {
        let p = &sc.scene;
        s.push_str(&format!(
            "\n## {} — {}d, β = {}, λ = {}\n\n",
            p.name, p.dim, p.beta, p.lambda
        ));
        s.push_str(&format!(
            "- particles: {} ({} with D > 0.95λ), dilute start at φ0 = {}, seed {}\n",
            sc.particles, sc.n_big, p.phi0, p.seed
        ));
        s.push_str(&format!(
            "- jamming: p_a = {:e}, Δt = {}, halt when every stress component is within {} % of \
             p_a and the backbone KE/N < {:e}: {} after {} steps ({:.1} s{})\n",
            p.pressure,
            p.dt,
            p.tol_p * 100.0,
            p.tol_ke,
            if sc.halted {
                "**halted**"
            } else {
                "**not halted, step budget spent** (the state is near, not at, jamming)"
            },
            sc.steps,
            sc.jam_wall_seconds,
            match sc.resumed_from_step {
                Some(k) => format!(", this invocation resumed at step {k}"),
                None => String::new(),
            }
        ));
        if !sc.halted {
            s.push_str(&format!(
                "- at the end: backbone KE/N = {:.2e}; ρ changed by {:+.1e} over the last fifth of \
                 the steps\n",
                sc.ke_backbone, sc.rho_drift_last_fifth
            ));
        }
        s.push_str(&format!(
            "- packing fraction ρ = {:.4}, non-rattler ρ_NR = {:.4}, rattler fraction φ_R = {:.4}\n",
            sc.rho, sc.rho_nr, sc.phi_r
        ));
        s.push_str(&format!(
            "- contacts per particle Z = {:.3}, among non-rattlers Z_NR = {:.3} ({} contacts against \
             {} for isostaticity); largest overlap {:.2e} σ\n",
            sc.z, sc.z_nr, sc.contacts_nr, sc.isostatic_contacts, sc.max_overlap
        ));
        s.push_str(&format!(
            "- d_f, all particles: {}\n",
            fit_text(sc.fit_all.as_ref().map(|r| &r.fit))
        ));
        if sc.contacts_nr == 0 && sc.phi_r >= 1.0 {
            s.push_str("- d_f, non-rattlers: — (every particle is a rattler: the run ended before a backbone formed)\n");
        } else {
            s.push_str(&format!(
                "- d_f, non-rattlers: {}\n",
                fit_text(sc.fit_nr.as_ref().map(|r| &r.fit))
            ));
        }
        match &sc.auto_fit {
            Ok(v) => s.push_str(&format!(
                "- automatic window search: {}\n",
                fit_text(Some(&v.fit))
            )),
            Err(e) => s.push_str(&format!("- automatic window search refused: {e}\n")),
        }
        s.push_str(&format!("- the paper, for comparison: {}\n", p.paper));
        s.push_str(&format!(
            "\nFiles in `{}`: {}.\n\nCommands:\n\n```sh\n{}\n```\n",
            sc.folder,
            sc.files
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", "),
            sc.commands.join("\n")
        ));
    }
    s
}
