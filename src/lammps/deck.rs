//! LAMMPS input decks for the paper's constant-pressure jamming protocol.
//!
//! Two templates live in `lammps_inputs/` (compiled into the binary), one per LAMMPS generation
//! ([`Target`]); the dimension-dependent pieces (which tensor components the barostat drives,
//! the halt condition, the thermo columns) are generated here from the component list of the
//! cell, so 2d and 3d come from one code path. Every number a run depends on comes from
//! [`JamParams`], the same struct the native engine reads.
//!
//! What the decks must get right, learned by running both builds:
//! * 2021: `fix deform` variable styles are relative to the box at the start of each `run`, so
//!   the start-of-run lengths and tilts are captured in equal-style variables right before `run`;
//!   `fix ave/time 1 1 1 c_P[*]` forces the virial to be tallied every step; no `min`/`max` of
//!   scalars exist, so the clamp is `½(|x+r| − |x−r|)`.
//! * 2024: `fix deform/pressure` applies `L ← L + Δt·L·gain·(P − p_a)` (its documentation's sign is
//!   wrong), caps the tilt *velocity* with `max/rate`, and needs `fix_modify … press` to control
//!   the virial-only tensor.
//! * Both: `flip no` (with `flip yes`, `yz` together with `xy` is an error in 3d), and
//!   `fix halt … error continue` so the final `write_data` and the contact/rattler pass still run.
//! * `neighbor multi` with `collection/interval` bounds given as diameters, the last one at or
//!   above the largest diameter; `comm_modify vel yes` because granular pairs need ghost velocities.
//! * Masses (`deck --masses`): `set group all density v_…` from the radius; 2021 has no `radius`
//!   atom-variable keyword and refuses a per-atom compute in a variable before the first run, so
//!   the radius comes from `fix store/state 0 radius` (stored when the fix is defined).

use serde::Serialize;

use crate::error::{Error, Result};
use crate::lammps::runner::Target;
use crate::packing::Masses;
use crate::protocol::{HaltKe, JamParams};

const TEMPLATE_2021: &str = include_str!("../../lammps_inputs/jam-2021.lmp");
const TEMPLATE_2024: &str = include_str!("../../lammps_inputs/jam-2024.lmp");

/// LAMMPS neighbor-list style.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum NeighborStyle {
    /// Size-aware collections (`neighbor multi` + `collection/interval`): O(N log λ).
    Multi,
    /// One bin grid sized for the largest particle: O(N λᵈ) at large λ.
    Bin,
}

/// Everything a deck needs beyond the protocol parameters.
#[derive(Clone, Debug, Serialize)]
pub struct DeckSpec {
    pub target: Target,
    pub params: JamParams,
    pub neighbor: NeighborStyle,
    /// Smallest and largest diameter of the packing (for the neighbor collections).
    pub d_min: f64,
    pub d_max: f64,
    /// Default data file the deck reads (`-var data FILE` overrides it).
    pub data: String,
    /// Default output prefix (`-var out PREFIX` overrides it): `PREFIX.data`, `PREFIX.dump`.
    pub out: String,
    /// Per-particle densities the deck sets right after `read_data`, overriding the data
    /// file's (`None`: the data file's densities stand, and the deck has no `set` line).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub masses: Option<Masses>,
}

/// Ratio between consecutive collection bounds (LAMMPS `collection/interval`).
pub const COLLECTION_RATIO: f64 = 2.0;

/// Upper diameter bounds of the `neighbor multi` collections: geometric with ratio 2 from
/// `d_min`, a last bound just above `d_max`, and no sliver collection right below it.
pub fn collection_bounds(d_min: f64, d_max: f64) -> Vec<f64> {
    let mut b = Vec::new();
    let mut x = d_min * COLLECTION_RATIO;
    while x < d_max / 1.3 {
        b.push(x);
        x *= COLLECTION_RATIO;
    }
    b.push(d_max * 1.001);
    b
}

/// The diagonal components driven to `p_a`: (axis name, index in `c_P`).
fn diagonal(dim: usize) -> Vec<(&'static str, usize)> {
    [("x", 1), ("y", 2), ("z", 3)]
        .into_iter()
        .take(dim)
        .collect()
}

/// The tilt components driven to zero shear stress: (tilt name, index in `c_P`, length it leans on).
fn tilts(dim: usize) -> Vec<(&'static str, usize, &'static str)> {
    if dim == 2 {
        vec![("xy", 4, "ly")]
    } else {
        vec![("xy", 4, "ly"), ("xz", 5, "lz"), ("yz", 6, "lz")]
    }
}

fn num(x: f64) -> String {
    crate::output::fmt_f64(x)
}

impl DeckSpec {
    /// The deck for `packing`: its diameter range sets the neighbor collections; it reads
    /// `in.data` and writes `jam.*` unless `-var data` / `-var out` say otherwise.
    pub fn for_packing<const D: usize>(
        target: Target,
        params: JamParams,
        neighbor: NeighborStyle,
        packing: &crate::packing::Packing<D>,
    ) -> Self {
        let d = &packing.diameters;
        DeckSpec {
            target,
            params,
            neighbor,
            d_min: d.iter().copied().fold(f64::INFINITY, f64::min),
            d_max: d.iter().copied().fold(0.0, f64::max),
            data: "in.data".into(),
            out: "jam".into(),
            masses: None,
        }
    }

    /// Checks the combination: valid protocol parameters, diameters, and features the target has.
    pub fn validate(&self) -> Result<()> {
        self.params.validate()?;
        if !(self.d_min.is_finite()
            && self.d_min > 0.0
            && self.d_max >= self.d_min
            && self.d_max.is_finite())
        {
            return Err(Error::Param(format!(
                "diameters must satisfy 0 < D_min ≤ D_max (got {} and {})",
                self.d_min, self.d_max
            )));
        }
        if self.params.halt_ke == HaltKe::Backbone && self.target == Target::Lammps2021 {
            return Err(Error::Param(
                "--halt-ke backbone needs compute rattlers/atom, which LAMMPS 29Sep2021 lacks; \
                 use --target lammps-2024 or --halt-ke all"
                    .into(),
            ));
        }
        for s in [&self.data, &self.out] {
            if s.is_empty() || s.chars().any(|c| c.is_whitespace() || c == '$' || c == '#') {
                return Err(Error::Param(format!(
                    "file name {s:?} cannot be used in a LAMMPS deck (no spaces, '$' or '#')"
                )));
            }
        }
        Ok(())
    }

    /// Renders the deck text: the template of the target with its placeholders filled.
    pub fn render(&self) -> Result<String> {
        self.validate()?;
        let mut subs = self.protocol_subs();
        subs.extend(self.neighbor_subs());
        subs.extend(dimension_subs(self.params.dim));
        subs.extend(tensor_subs(self.params.dim));
        subs.extend(trajectory_subs(self.params.dump_every));
        subs.extend(masses_subs(self.masses, self.params.dim));
        let template = match self.target {
            Target::Lammps2021 => {
                subs.extend(controller_2021(self.params.dim));
                TEMPLATE_2021
            }
            Target::Lammps2024 => {
                subs.extend(deform_2024(self.params.dim));
                subs.extend(ke_test_2024(self.params.halt_ke));
                TEMPLATE_2024
            }
        };
        fill(template, &subs)
    }

    /// File names and the protocol's numbers.
    fn protocol_subs(&self) -> Subs {
        let p = &self.params;
        let d = p.dim;
        vec![
            ("PARTICLES", if d == 2 { "disks" } else { "spheres" }.into()),
            ("DIM", d.to_string()),
            ("DATA", self.data.clone()),
            ("OUT", self.out.clone()),
            ("SKIN", num(p.skin)),
            ("KN", num(p.kn)),
            ("GAMMA_N", num(p.gamma_n)),
            (
                "LIMIT_DAMPING",
                if p.limit_damping {
                    " limit_damping".into()
                } else {
                    String::new()
                },
            ),
            ("DT", num(p.dt)),
            ("PRESSURE", num(p.pressure)),
            ("TAU", num(p.tau)),
            ("RATE_MAX", num(p.rate_max)),
            ("TOL_P", num(p.tol_p)),
            ("TOL_KE", num(p.tol_ke)),
            ("MAX_STEPS", p.max_steps.to_string()),
            ("THERMO_EVERY", p.thermo_every.to_string()),
            ("HALT_EVERY", p.halt_every.to_string()),
            ("ZMIN", p.zmin().to_string()),
        ]
    }

    /// The neighbor style: size-aware collections with the diameter bounds, or one bin grid.
    fn neighbor_subs(&self) -> Subs {
        match self.neighbor {
            NeighborStyle::Multi => {
                let b = collection_bounds(self.d_min, self.d_max);
                let list: Vec<String> = b.iter().map(|&x| num(x)).collect();
                vec![
                    ("NEIGHBOR", "multi".into()),
                    (
                        "NEIGH_MODIFY",
                        format!(
                            "neigh_modify    delay 0 every 1 check yes collection/interval {} {}   # diameter bounds",
                            b.len(),
                            list.join(" ")
                        ),
                    ),
                    (
                        "COMM_MODIFY",
                        "comm_modify     mode multi vel yes reduce/multi".into(),
                    ),
                ]
            }
            NeighborStyle::Bin => vec![
                ("NEIGHBOR", "bin".into()),
                (
                    "NEIGH_MODIFY",
                    "neigh_modify    delay 0 every 1 check yes".into(),
                ),
                ("COMM_MODIFY", "comm_modify     vel yes".into()),
            ],
        }
    }
}

/// The throughput reference deck: `steps` steps of the protocol's force law (`gran/hooke`,
/// `k_n`, `γ_n`), integrator (`nve/sphere`, `enforce2d` in 2d), skin and Δt in a fixed box with
/// `neighbor multi` collections for diameters `d_min … d_max`, reading `in.data`. It is what the
/// native engine's fixed-box runs are timed against (`powerjam bench dem --lammps`).
pub fn fixed_box_deck(params: &JamParams, d_min: f64, d_max: f64, steps: u64) -> String {
    let b: Vec<String> = collection_bounds(d_min, d_max)
        .iter()
        .map(|&x| num(x))
        .collect();
    format!(
        "units lj\natom_style sphere\ndimension {}\nboundary p p p\nread_data in.data\n\
         neighbor {} multi\nneigh_modify delay 0 every 1 check yes collection/interval {} {}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke {} 0.0 {} 0.0 0.0 0\npair_coeff * *\ntimestep {}\n\
         fix 1 all nve/sphere{}\nthermo {steps}\nrun {steps}\n",
        params.dim,
        num(params.skin),
        b.len(),
        b.join(" "),
        num(params.kn),
        num(params.gamma_n),
        num(params.dt),
        if params.dim == 2 {
            " disc\nfix 2 all enforce2d"
        } else {
            ""
        },
    )
}

/// Name of the per-atom force dump [`static_deck`] writes.
pub const STATIC_FORCES_DUMP: &str = "forces.dump";
/// Prefix of the log line on which [`static_deck`] prints the pressure tensor.
pub const STATIC_PRESSURE_LINE: &str = "STATIC: pressure";

/// LAMMPS's own verdict on a state's statics: it reads `in.data`, sets every velocity to zero
/// (so the dashpot adds nothing and the kinetic part of no tensor matters), evaluates the
/// paper's elastic force law (`gran/hooke` with `k_n`, `γ_n = 0`, no tangential spring) with
/// `run 0`, dumps `id diameter fx fy fz` to [`STATIC_FORCES_DUMP`] and prints the virial-only
/// pressure tensor `xx yy zz xy xz yz` on a [`STATIC_PRESSURE_LINE`] line, all with `%.17g`
/// so that nothing is lost to the text. Runs in both builds and either dimension.
pub fn static_deck(dim: usize, kn: f64, skin: f64, d_min: f64, d_max: f64) -> String {
    let b: Vec<String> = collection_bounds(d_min, d_max)
        .iter()
        .map(|&x| num(x))
        .collect();
    let p: Vec<String> = (1..=6).map(|k| format!("$(c_P[{k}]:%.17g)")).collect();
    format!(
        "units lj\natom_style sphere\ndimension {dim}\nboundary p p p\nread_data in.data\n\
         velocity all set 0.0 0.0 0.0\n\
         neighbor {} multi\nneigh_modify delay 0 every 1 check yes collection/interval {} {}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke {} 0.0 0.0 0.0 0.0 0\npair_coeff * *\n\
         compute P all pressure NULL virial\n\
         thermo_style custom step c_P[1] c_P[2] c_P[3] c_P[4] c_P[5] c_P[6]\n\
         thermo_modify norm no format float %.17g\n\
         dump f all custom 1 {STATIC_FORCES_DUMP} id diameter fx fy fz\n\
         dump_modify f format float %.17g sort id\nrun 0\n\
         print \"{STATIC_PRESSURE_LINE} {}\"\n",
        num(skin),
        b.len(),
        b.join(" "),
        num(kn),
        p.join(" "),
    )
}

/// Placeholder name and its text.
type Subs = Vec<(&'static str, String)>;

/// What differs between disks and spheres: the packing-fraction variable and the integrator.
fn dimension_subs(d: usize) -> Subs {
    let phi = if d == 2 {
        "variable        pv atom PI*c_rad*c_rad\ncompute         vsum all reduce sum v_pv\n\
         variable        phi equal c_vsum/(lx*ly)"
    } else {
        "variable        pv atom 4.0/3.0*PI*c_rad*c_rad*c_rad\ncompute         vsum all reduce sum v_pv\n\
         variable        phi equal c_vsum/vol"
    };
    let integrate = if d == 2 {
        "fix             nve all nve/sphere disc   # 'disc': 2d moment of inertia (rotations stay inert)\n\
         fix             e2d all enforce2d"
    } else {
        "fix             nve all nve/sphere        # rotations stay inert: no friction, no torque"
    };
    vec![("PHI", phi.into()), ("INTEGRATE", integrate.into())]
}

/// The pressure-tensor components of the dimension: the halt test, the thermo columns and the
/// final report.
fn tensor_subs(d: usize) -> Subs {
    let diag = diagonal(d);
    let tilt = tilts(d);
    let okp: Vec<String> = diag
        .iter()
        .map(|(_, k)| format!("(abs(c_P[{k}]/v_pa-1)<v_tolp)"))
        .chain(
            tilt.iter()
                .map(|(_, k, _)| format!("(abs(c_P[{k}]/v_pa)<v_tolp)")),
        )
        .collect();
    let pcols: Vec<String> = diag
        .iter()
        .map(|(_, k)| format!("c_P[{k}]"))
        .chain(tilt.iter().map(|(_, k, _)| format!("c_P[{k}]")))
        .collect();
    let boxcols: Vec<String> = diag
        .iter()
        .map(|(a, _)| format!("l{a}"))
        .chain(tilt.iter().map(|(t, _, _)| t.to_string()))
        .collect();
    let names = ["xx", "yy", "zz", "xy", "xz", "yz"];
    let finalp: Vec<String> = diag
        .iter()
        .map(|(_, k)| *k)
        .chain(tilt.iter().map(|(_, k, _)| *k))
        .map(|k| format!("P{} $(c_P[{k}]:%.10e)", names[k - 1]))
        .collect();
    let finalbox: Vec<String> = boxcols
        .iter()
        .map(|c| format!("{c} $({c}:%.12f)"))
        .collect();
    vec![
        ("OKP", okp.join("&&")),
        ("THERMO_P", pcols.join(" ")),
        ("THERMO_BOX", boxcols.join(" ")),
        ("FINAL_P", finalp.join(" ")),
        ("FINAL_BOX", finalbox.join(" ")),
    ]
}

/// The deck's mass choice: every particle's density set from its diameter right after
/// `read_data`, to `D^e` with `e` from [`Masses::density_exponent`] (σ = 1). `set … density`
/// gives `M = density · (4/3)π r³` in 2d as well, as `read_data` does, so the masses are those
/// of `generate --masses`. LAMMPS 2021 has no `radius` atom-variable keyword and refuses a
/// per-atom compute in a variable before the first run, so the radius is taken by
/// `fix store/state 0`, which stores it when the fix is defined; both builds accept this.
fn masses_subs(masses: Option<Masses>, dim: usize) -> Subs {
    let Some(m) = masses else {
        return vec![("MASSES", String::new())];
    };
    let (name, law) = match m {
        Masses::Paper => ("paper", "unit density, M = pi D^3/6"),
        Masses::Surface => ("surface", "M ~ D^(d-1), density D^(d-4)"),
        Masses::Equal => ("equal", "M = pi/6 for all, density D^-3"),
    };
    let e = m.density_exponent(dim);
    let set = if e == 0 {
        "set             group all density 1.0\n".to_string()
    } else {
        format!(
            "fix             rad0 all store/state 0 radius   # the radius now (N = 0: stored at definition)\n\
             variable        massdens atom (2.0*f_rad0)^({e})\n\
             set             group all density v_massdens\n\
             variable        massdens delete\n\
             unfix           rad0\n"
        )
    };
    vec![(
        "MASSES",
        format!(
            "\n# masses '{name}': {law}, in place of the data file's densities\n\
             # (they set the speed of the damped dynamics, not the jammed state)\n{set}"
        ),
    )]
}

/// The trajectory dump, when one is asked for.
fn trajectory_subs(dump_every: u64) -> Subs {
    if dump_every > 0 {
        vec![
            (
                "TRAJECTORY",
                format!(
                    "dump            traj all custom {dump_every} ${{out}}.traj.dump id type diameter x y z vx vy vz\n\
                     dump_modify     traj format float %.16g\n"
                ),
            ),
            ("TRAJECTORY_OFF", "undump          traj\n".into()),
        ]
    } else {
        vec![
            ("TRAJECTORY", String::new()),
            ("TRAJECTORY_OFF", String::new()),
        ]
    }
}

/// LAMMPS 2021's barostat: clamped strain rates from the pressure error, as `fix deform`
/// variables relative to the box captured at the start of the run (see the module docs).
fn controller_2021(d: usize) -> Subs {
    let diag = diagonal(d);
    let tilt = tilts(d);
    let mut ctl = Vec::new();
    for (a, k) in &diag {
        ctl.push(format!(
            "variable        e{a}  equal 0.5*(abs((c_P[{k}]-v_pa)*v_g+v_rmax)-abs((c_P[{k}]-v_pa)*v_g-v_rmax))"
        ));
    }
    for (t, k, _) in &tilt {
        ctl.push(format!(
            "variable        e{t} equal 0.5*(abs(c_P[{k}]*v_g+v_rmax)-abs(c_P[{k}]*v_g-v_rmax))"
        ));
    }
    ctl.push("# length and tilt velocities (a tilt rate uses the length it leans on)".into());
    for (a, _) in &diag {
        ctl.push(format!("variable        r{a}  equal l{a}*v_e{a}"));
    }
    for (t, _, l) in &tilt {
        ctl.push(format!("variable        r{t} equal {l}*v_e{t}"));
    }
    let mut start = Vec::new();
    for (a, _) in &diag {
        start.push(format!("variable        l{a}0 equal $(l{a})"));
    }
    for (t, _, _) in &tilt {
        start.push(format!("variable        {t}0 equal $({t})"));
    }
    for (a, _) in &diag {
        start.push(format!(
            "variable        dl{a} equal l{a}-v_l{a}0+dt*v_r{a}"
        ));
    }
    for (t, _, _) in &tilt {
        start.push(format!("variable        d{t} equal {t}-v_{t}0+dt*v_r{t}"));
    }
    let args: Vec<String> = diag
        .iter()
        .map(|(a, _)| format!("{a} variable v_dl{a} v_r{a}"))
        .chain(
            tilt.iter()
                .map(|(t, _, _)| format!("{t} variable v_d{t} v_r{t}")),
        )
        .collect();
    vec![
        ("CONTROLLER", ctl.join("\n")),
        ("RUN_START", start.join("\n")),
        ("DEFORM_ARGS", args.join(" ")),
    ]
}

/// LAMMPS 2024's barostat: `fix deform/pressure` on every component.
fn deform_2024(d: usize) -> Subs {
    let args: Vec<String> = diagonal(d)
        .iter()
        .map(|(a, _)| format!("{a} pressure ${{pa}} ${{gain}}"))
        .chain(
            tilts(d)
                .iter()
                .map(|(t, _, _)| format!("{t} pressure 0.0 ${{gain}}")),
        )
        .collect();
    vec![("DEFORM_ARGS", args.join(" "))]
}

/// LAMMPS 2024's kinetic-energy halt test: of all particles, or of the rigid backbone only
/// (rattlers re-identified at each check).
fn ke_test_2024(halt_ke: HaltKe) -> Subs {
    match halt_ke {
        HaltKe::All => vec![
            (
                "KE_TEST",
                "variable        done equal v_okp&&(v_keatom<v_tolke)".into(),
            ),
            ("THERMO_KE_EXTRA", String::new()),
            ("FINAL_KE_EXTRA", String::new()),
        ],
        HaltKe::Backbone => vec![
            (
                "KE_TEST",
                "# KE per particle of the rigid backbone only: rattlers are re-identified at each check\n\
                 compute         rh all rattlers/atom radius ${zmin} 1000\n\
                 compute         kea all ke/atom\n\
                 variable        kebb atom c_kea*(1-c_rh)\n\
                 compute         kebbsum all reduce sum v_kebb\n\
                 variable        kebbN equal c_kebbsum/(0.5*(atoms-c_rh+1+abs(atoms-c_rh-1)))   # /max(N-Nr,1)\n\
                 variable        done equal v_okp&&(v_kebbN<v_tolke)&&(c_rh<atoms)"
                    .into(),
            ),
            ("THERMO_KE_EXTRA", "v_kebbN c_rh ".into()),
            ("FINAL_KE_EXTRA", "backbone-KE/N $(v_kebbN:%.6e) ".into()),
        ],
    }
}

/// `template` with every `@NAME@` replaced; a placeholder left over is an error.
fn fill(template: &str, subs: &[(&str, String)]) -> Result<String> {
    let mut text = template.to_string();
    for (k, v) in subs {
        text = text.replace(&format!("@{k}@"), v);
    }
    if let Some(pos) = text.find('@') {
        let tail: String = text[pos..].chars().take(30).collect();
        return Err(Error::Param(format!(
            "deck template has an unfilled placeholder near {tail:?}"
        )));
    }
    Ok(text)
}

// ---------------------------------------------------------------------------------------------
// Trajectory decks for `powerjam validate`: a fixed number of steps of the engines' force law and
// integrator, with every compared quantity printed or dumped at full precision.

use crate::dem::BarostatKind;

/// A LAMMPS deck that runs `steps` steps (`run 0` for 0) of the engine's force law and
/// integrator on `data.in`, with the box control of `barostat`, printing `Step`, the virial
/// pressure tensor `c_P[1..6]` and the box every `every` steps with %.17g, dumping diameters, positions,
/// velocities and forces to `out.dump` at the same steps, and writing the final state to
/// `out.data`. Target: 2021 for `None` and `DeformVariable`, ≥ 2024 for `DeformPressure`.
#[allow(clippy::too_many_arguments)]
pub fn trajectory_deck(
    dim: usize,
    params: &JamParams,
    d_min: f64,
    d_max: f64,
    barostat: BarostatKind,
    steps: u64,
    every: u64,
) -> String {
    let f = num;
    let bounds: Vec<String> = collection_bounds(d_min, d_max)
        .iter()
        .map(|&x| f(x))
        .collect();
    let mut s = format!(
        "units lj\natom_style sphere\ndimension {dim}\nboundary p p p\nread_data data.in\n\
         neighbor {} multi\nneigh_modify delay 0 every 1 check yes collection/interval {} {}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke {} 0.0 {} 0.0 0.0 0{}\npair_coeff * *\ntimestep {}\n\
         compute P all pressure NULL virial\nfix pv all ave/time 1 1 1 c_P[*]\n",
        f(params.skin),
        bounds.len(),
        bounds.join(" "),
        f(params.kn),
        f(params.gamma_n),
        if params.limit_damping {
            " limit_damping"
        } else {
            ""
        },
        f(params.dt)
    );
    s += if dim == 2 {
        "fix 1 all nve/sphere disc\nfix 2 all enforce2d\n"
    } else {
        "fix 1 all nve/sphere\n"
    };
    let lengths: Vec<(&str, &str, usize)> = [("x", "lx", 1), ("y", "ly", 2), ("z", "lz", 3)]
        .into_iter()
        .take(dim)
        .collect();
    let tilts: Vec<(&str, &str, usize)> = if dim == 3 {
        vec![("xy", "ly", 4), ("xz", "lz", 5), ("yz", "lz", 6)]
    } else {
        vec![("xy", "ly", 4)]
    };
    match barostat {
        BarostatKind::None => {}
        BarostatKind::DeformVariable => {
            s += &format!(
                "variable pa equal {}\nvariable g equal 1.0/({}*{})\nvariable rmax equal {}\n",
                f(params.pressure),
                f(params.tau),
                f(params.pressure),
                f(params.rate_max)
            );
            let mut args = String::new();
            let all = lengths.iter().map(|&(n, l, k)| (n, l, k, false));
            for (name, l, k, tilt) in all.chain(tilts.iter().map(|&(n, l, k)| (n, l, k, true))) {
                let err = if tilt {
                    format!("c_P[{k}]*v_g")
                } else {
                    format!("(c_P[{k}]-v_pa)*v_g")
                };
                let cur = if tilt {
                    name.to_string()
                } else {
                    l.to_string()
                };
                s += &format!(
                    "variable e{name} equal 0.5*(abs({err}+v_rmax)-abs({err}-v_rmax))\n\
                     variable r{name} equal {l}*v_e{name}\nvariable {name}0 equal $({cur})\n\
                     variable d{name} equal {cur}-v_{name}0+dt*v_r{name}\n"
                );
                args += &format!(" {name} variable v_d{name} v_r{name}");
            }
            s += &format!("fix 3 all deform 1{args} remap x flip no\n");
        }
        BarostatKind::DeformPressure => {
            let mut args = String::new();
            for (a, _, _) in &lengths {
                args += &format!(" {a} pressure ${{pa}} ${{gain}}");
            }
            for (t, _, _) in &tilts {
                args += &format!(" {t} pressure 0.0 ${{gain}}");
            }
            s += &format!(
                "variable pa index {}\nvariable tau index {}\nvariable gain equal 1.0/(${{tau}}*${{pa}})\n\
                 fix 3 all deform/pressure 1{args} max/rate {} normalize/pressure no remap x flip no units box\n\
                 fix_modify 3 press P\n",
                f(params.pressure),
                f(params.tau),
                f(params.rate_max)
            );
        }
    }
    s += "thermo_style custom step c_P[1] c_P[2] c_P[3] c_P[4] c_P[5] c_P[6] lx ly lz xy xz yz\n\
          thermo_modify norm no format float %.17g\n";
    s += &format!(
        "thermo {every}\ndump d all custom {every} out.dump id diameter x y z vx vy vz fx fy fz\n\
         dump_modify d format float %.17g sort id\nrun {steps}\nwrite_data out.data nocoeff\n"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(target: Target, dim: usize) -> DeckSpec {
        DeckSpec {
            target,
            params: JamParams::paper(dim, 1e-4),
            neighbor: NeighborStyle::Multi,
            d_min: 1.0,
            d_max: 50.0,
            data: "in.data".into(),
            out: "jam".into(),
            masses: None,
        }
    }

    #[test]
    fn collection_bounds_cover_the_largest_particle() {
        let b = collection_bounds(1.0, 3.0);
        assert_eq!(b.len(), 2);
        assert_eq!(b[0], 2.0);
        assert!((b[1] - 3.003).abs() < 1e-12);
        let b = collection_bounds(1.0, 300.0);
        assert!(*b.last().unwrap() >= 300.0);
        assert!(b.windows(2).all(|w| w[1] > w[0] * 1.29));
        assert_eq!(collection_bounds(1.0, 1.0).len(), 1);
    }

    #[test]
    fn decks_drive_every_component_of_the_dimension() {
        for target in [Target::Lammps2021, Target::Lammps2024] {
            let d3 = spec(target, 3).render().unwrap();
            assert!(d3.contains("dimension       3"));
            assert!(d3.contains("c_P[6]") && d3.contains("yz"));
            assert!(d3.contains("flip no"));
            assert!(d3.contains("pair_style      gran/hooke 1 0.0 0.5 0.0 0.0 0\n"));
            assert!(!d3.contains("limit_damping"));
            assert!(d3.contains("error continue"));
            let d2 = spec(target, 2).render().unwrap();
            assert!(d2.contains("enforce2d") && d2.contains("nve/sphere disc"));
            assert!(
                !d2.contains("c_P[5]")
                    && !d2.contains("c_P[6]")
                    && !d2.contains("z variable")
                    && !d2.contains("z pressure")
            );
            assert!(!d2.contains('@'));
        }
    }

    #[test]
    fn options_reach_the_deck() {
        let mut s = spec(Target::Lammps2024, 3);
        s.params.limit_damping = true;
        s.params.halt_ke = HaltKe::Backbone;
        s.params.dump_every = 500;
        s.neighbor = NeighborStyle::Bin;
        let t = s.render().unwrap();
        assert!(t.contains("0 limit_damping"));
        assert!(t.contains("v_kebbN<v_tolke"));
        assert!(t.contains("dump            traj all custom 500"));
        assert!(t.contains("neighbor        0.3 bin"));
        assert!(t.contains("comm_modify     vel yes"));
    }

    #[test]
    fn masses_are_set_only_when_asked() {
        for target in [Target::Lammps2021, Target::Lammps2024] {
            let plain = spec(target, 3).render().unwrap();
            assert!(!plain.contains("density") && !plain.contains("store/state"));
            for (dim, m, e) in [
                (3, Masses::Surface, "-1"),
                (2, Masses::Surface, "-2"),
                (2, Masses::Equal, "-3"),
            ] {
                let mut s = spec(target, dim);
                s.masses = Some(m);
                let t = s.render().unwrap();
                assert!(t.contains(&format!("(2.0*f_rad0)^({e})\n")), "{t}");
                // set before anything reads a mass: the neighbor setup and the pair style
                let set = t
                    .find("set             group all density v_massdens")
                    .unwrap();
                assert!(set > t.find("read_data").unwrap() && set < t.find("pair_style").unwrap());
            }
            let mut s = spec(target, 2);
            s.masses = Some(Masses::Paper);
            let t = s.render().unwrap();
            assert!(t.contains("set             group all density 1.0\n") && !t.contains("rad0"));
        }
    }

    #[test]
    fn impossible_combinations_are_refused() {
        let mut s = spec(Target::Lammps2021, 3);
        s.params.halt_ke = HaltKe::Backbone;
        assert!(s.render().unwrap_err().to_string().contains("lammps-2024"));
        let mut s = spec(Target::Lammps2021, 3);
        s.params.tau = 10.0;
        assert!(s.render().is_err());
        let mut s = spec(Target::Lammps2021, 2);
        s.data = "my file.data".into();
        assert!(s.render().is_err());
    }

    #[test]
    fn static_deck_evaluates_the_elastic_law_at_rest() {
        let t = static_deck(2, 1.0, 0.3, 1.0, 4.0);
        assert!(t.contains("dimension 2\n") && t.contains("velocity all set 0.0 0.0 0.0\n"));
        assert!(t.contains("pair_style gran/hooke 1 0.0 0.0 0.0 0.0 0\n"));
        assert!(t.contains("compute P all pressure NULL virial\n") && t.contains("run 0\n"));
        assert!(t.contains(&format!(
            "custom 1 {STATIC_FORCES_DUMP} id diameter fx fy fz"
        )));
        assert!(t.contains(&format!("{STATIC_PRESSURE_LINE} $(c_P[1]:%.17g)")));
        assert!(!t.contains("fix") && !t.contains('@'));
    }

    #[test]
    fn fixed_box_deck_runs_the_protocol_force_law_without_a_barostat() {
        let p = JamParams::paper(2, 1e-4);
        let t = fixed_box_deck(&p, 1.0, 50.0, 2000);
        assert!(t.contains("dimension 2\n") && t.contains("fix 2 all enforce2d"));
        assert!(t.contains(&format!(
            "pair_style gran/hooke {} 0.0 {} 0.0 0.0 0",
            num(p.kn),
            num(p.gamma_n)
        )));
        assert!(t.contains("thermo 2000\nrun 2000\n"));
        let n = collection_bounds(1.0, 50.0).len();
        assert!(t.contains(&format!("collection/interval {n} ")));
        assert!(!t.contains("deform") && !t.contains('@'));
        let t3 = fixed_box_deck(&JamParams::paper(3, 1e-4), 1.0, 5.0, 10);
        assert!(t3.contains("dimension 3\n") && !t3.contains("enforce2d"));
    }
}
