//! Box control at constant applied pressure, each style reproducing one LAMMPS deck step for step.
//!
//! Both styles act at `end_of_step`, after the second half-kick, on the virial-only pressure
//! `P = W/V` of the forces just computed, with `V` the box before the change. They set a target
//! box, then map every position through lamda coordinates of the old box to the new one
//! (`remap x`: positions move affinely, velocities do not). `flip no`: tilts may grow past half a
//! length.
//!
//! * [`BarostatKind::DeformVariable`] — the Debian LAMMPS 29Sep2021 deck: `fix deform` with
//!   `variable` styles on every length and tilt. LAMMPS's `variable` style gives the change
//!   *relative to the box at the start of the run*, so the deck integrates incrementally:
//!   `Δ = l − l₀ + Δt·l·ε`, `lo = lo₀ − Δ/2`, `hi = hi₀ + Δ/2`, with the strain rate
//!   `ε = clamp((P_αα − p_a)·g, r_max)`, `g = 1/(τ p_a)`, `clamp(x, r) = (|x + r| − |x − r|)/2`;
//!   tilts `t = t₀ + (t − t₀ + Δt·l⊥·clamp(P_αβ·g, r_max))` with `l⊥ = l_y` for xy and `l_z`
//!   for xz, yz.
//! * [`BarostatKind::DeformPressure`] — LAMMPS ≥ 2024 `fix deform/pressure` with
//!   `normalize/pressure no`, `max/rate r_max` and `fix_modify press` on the virial-only compute:
//!   `ε = gain·(P_αα − p_a)` capped at `±r_max`, `L ← L (1 + Δt ε)` about the start-of-run
//!   centre; tilts `t ← t + Δt·v`, `v = l⊥·gain·P_αβ`, capped as [`TiltCap`] says.
//!
//! **The tilt cap of `fix deform/pressure`.** `max/rate` is meant to bound strain rates: a length
//! changes by at most `r_max·L` per unit time, a tilt by at most `r_max·l⊥`
//! ([`TiltCap::Fixed`], the default, and LAMMPS after pull request #5191, merged 2026-09).
//! LAMMPS 2024 up to the 2025.7.22 release (the newest PyPI wheel) applied the cap to the tilt
//! velocity itself, `|v| ≤ r_max` ([`TiltCap::Wheel2025`]): for a cell of side L the tilts may then
//! move L times slower than intended (for the paper's cells, L ≈ 170 … 9,000). Both modes compute
//! `v` the same way and differ only on steps where a tilt reaches its cap, so runs whose tilt rates
//! stay below `r_max` (in length units and in strain units) are identical under both.
//! * [`BarostatKind::None`] — a fixed box (force and trajectory checks).
//!
//! A τ below the stability rule of [`crate::protocol`] makes the discrete controller overshoot
//! every step: the length rate alternates in sign, pinned at `±r_max`. [`Barostat`] counts such
//! alternations and reports the oscillation instead of letting the run drift on.

use serde::{Deserialize, Serialize};

use crate::dem::domain::{Domain, XY, XZ, YZ};
use crate::error::{Error, Result};
use crate::protocol::{stable_tau, JamParams};

/// Which box control a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum BarostatKind {
    /// Fixed box.
    None,
    /// `fix deform` variable styles (LAMMPS 2021 deck).
    DeformVariable,
    /// `fix deform/pressure` (LAMMPS ≥ 2024 deck).
    DeformPressure,
}

impl BarostatKind {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BarostatKind::None => "none",
            BarostatKind::DeformVariable => "deform-variable",
            BarostatKind::DeformPressure => "deform-pressure",
        }
    }
}

/// How `max/rate` caps the tilt rates of the deform-pressure barostat.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TiltCap {
    /// The intended semantics (LAMMPS after pull request #5191): `|d(tilt)/dt| ≤ r_max·l⊥`.
    #[default]
    Fixed,
    /// LAMMPS 2024 … 2025.7.22 (the PyPI wheel): `|d(tilt)/dt| ≤ r_max`; round-off parity with it.
    #[value(name = "wheel2025")]
    #[serde(rename = "wheel2025")]
    Wheel2025,
}

impl TiltCap {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            TiltCap::Fixed => "fixed",
            TiltCap::Wheel2025 => "wheel2025",
        }
    }

    /// What a checkpoint written before the option existed ran with.
    fn legacy() -> Self {
        TiltCap::Wheel2025
    }
}

/// Steps of sustained period-2 alternation pinned at the rate cap that count as an oscillation.
pub const OSCILLATION_STEPS: u32 = 200;

/// A barostat and the state it carries between steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Barostat<const D: usize> {
    pub kind: BarostatKind,
    pa: f64,
    /// `1/(τ p_a)`.
    gain: f64,
    rate_max: f64,
    dt: f64,
    tau: f64,
    #[serde(default = "TiltCap::legacy")]
    tilt_cap: TiltCap,
    /// The box when the run started (LAMMPS `lo_start`, `hi_start`, `tilt_start`).
    start: Domain<D>,
    /// Sign of the last length rate per axis, for the oscillation test.
    last_sign: [i8; 3],
    alternating: u32,
}

/// The strain rates a step applied (for progress reports and the oscillation test).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rates {
    /// Length strain rates (1/time) per axis.
    pub length: [f64; 3],
}

impl<const D: usize> Barostat<D> {
    /// A barostat for `params`, starting from box `start`.
    pub fn new(kind: BarostatKind, params: &JamParams, start: Domain<D>) -> Self {
        let gain = 1.0 / (params.tau * params.pressure);
        // the ≥ 2024 deck passes the gain as `${gain}`, an equal-style variable that LAMMPS
        // substitutes as text with 15 significant digits
        let gain = match kind {
            BarostatKind::DeformPressure => format!("{gain:.14e}").parse().unwrap_or(gain),
            _ => gain,
        };
        Barostat {
            kind,
            pa: params.pressure,
            gain,
            rate_max: params.rate_max,
            dt: params.dt,
            tau: params.tau,
            tilt_cap: TiltCap::Fixed,
            start,
            last_sign: [0; 3],
            alternating: 0,
        }
    }

    /// The same barostat with tilt cap `cap` (deform-pressure only; the others ignore it).
    pub fn with_tilt_cap(mut self, cap: TiltCap) -> Self {
        self.tilt_cap = cap;
        self
    }

    /// How this barostat caps tilt rates.
    pub fn tilt_cap(&self) -> TiltCap {
        self.tilt_cap
    }

    /// The start-of-run box.
    pub fn start(&self) -> &Domain<D> {
        &self.start
    }

    /// The new box after a step whose virial is `w` (LAMMPS order), or `None` for a fixed box.
    /// Fails when the controller oscillates (τ too small).
    pub fn end_of_step(&mut self, d: &Domain<D>, w: &[f64; 6]) -> Result<Option<Domain<D>>> {
        let inv_v = 1.0 / d.volume();
        let p = |k: usize| w[k] * inv_v;
        let (new, rates) = match self.kind {
            BarostatKind::None => return Ok(None),
            BarostatKind::DeformVariable => self.deform_variable(d, &p),
            BarostatKind::DeformPressure => self.deform_pressure(d, &p),
        };
        self.watch(&rates)?;
        Ok(Some(new))
    }

    fn deform_variable(&self, d: &Domain<D>, p: &dyn Fn(usize) -> f64) -> (Domain<D>, Rates) {
        let (g, r, pa, dt) = (self.gain, self.rate_max, self.pa, self.dt);
        let clamp = |x: f64| 0.5 * ((x + r).abs() - (x - r).abs());
        let s = &self.start;
        let mut out = *d;
        let mut rates = Rates::default();
        for a in 0..D {
            let e = clamp((p(a) - pa) * g);
            let l = d.prd(a);
            let l0 = s.prd(a);
            let del = l - l0 + dt * (l * e);
            out.lo[a] = s.lo[a] - 0.5 * del;
            out.hi[a] = s.hi[a] + 0.5 * del;
            rates.length[a] = e;
        }
        // fix deform evaluates yz (3), xz (4), xy (5): P[5] with l_z, P[4] with l_z, P[3] with l_y
        let tilt_target = |slot: usize, pk: usize, lperp: f64| {
            let e = clamp(p(pk) * g);
            let t = d.tilt[slot];
            s.tilt[slot] + (t - s.tilt[slot] + dt * (lperp * e))
        };
        let mut target = d.tilt;
        if D == 3 {
            target[YZ] = tilt_target(YZ, 5, d.prd(2));
            target[XZ] = tilt_target(XZ, 4, d.prd(2));
        }
        target[XY] = tilt_target(XY, 3, d.prd(1));
        // 2021 `end_of_step`: bring each target to the image closest to the current tilt ratio
        let order: &[usize] = if D == 3 { &[YZ, XZ, XY] } else { &[XY] };
        for &slot in order {
            let idenom = if slot == YZ { 1 } else { 0 };
            let denom = out.prd(idenom);
            let current = d.tilt[slot] / d.prd(idenom);
            let mut t = target[slot];
            while t / denom - current > 0.0 {
                t -= denom;
            }
            while t / denom - current < 0.0 {
                t += denom;
            }
            if (t / denom - 1.0 - current).abs() < (t / denom - current).abs() {
                t -= denom;
            }
            target[slot] = t;
        }
        out.tilt = target;
        (out, rates)
    }

    fn deform_pressure(&self, d: &Domain<D>, p: &dyn Fn(usize) -> f64) -> (Domain<D>, Rates) {
        let (gain, r, pa, dt) = (self.gain, self.rate_max, self.pa, self.dt);
        let cap = |h: f64| if h.abs() > r { r * h / h.abs() } else { h };
        let s = &self.start;
        let mut out = *d;
        let mut rates = Rates::default();
        for a in 0..D {
            let h = cap(gain * (p(a) - pa));
            let offset = 0.5 * d.prd(a) * (1.0 + dt * h);
            out.lo[a] = 0.5 * (s.lo[a] + s.hi[a]) - offset;
            out.hi[a] = 0.5 * (s.lo[a] + s.hi[a]) + offset;
            rates.length[a] = h;
        }
        let mut target = d.tilt;
        let tilt_cap = self.tilt_cap;
        let tilt = |slot: usize, pk: usize, l: f64| {
            let v = l * gain * (p(pk) - 0.0);
            let h = match tilt_cap {
                TiltCap::Wheel2025 => cap(v),
                TiltCap::Fixed if v.abs() > r * l => r * l * v.signum(),
                TiltCap::Fixed => v,
            };
            d.tilt[slot] + dt * h
        };
        if D == 3 {
            target[YZ] = tilt(YZ, 5, d.prd(2));
            target[XZ] = tilt(XZ, 4, d.prd(2));
        }
        target[XY] = tilt(XY, 3, d.prd(1));
        // ≥ 2024 `update_domain`: xy first, then yz (carrying xz along), then xz
        let order: &[usize] = if D == 3 { &[XY, YZ, XZ] } else { &[XY] };
        for &slot in order {
            let idenom = if slot == YZ { 1 } else { 0 };
            let denom = out.prd(idenom);
            let denom_inv = 1.0 / denom;
            let current = d.tilt[slot] / d.prd(idenom);
            let carry = D == 3 && slot == YZ;
            while target[slot] * denom_inv - current > 0.0 {
                target[slot] -= denom;
                if carry {
                    target[XZ] -= target[XY];
                }
            }
            while target[slot] * denom_inv - current < 0.0 {
                target[slot] += denom;
                if carry {
                    target[XZ] += target[XY];
                }
            }
            if (target[slot] * denom_inv - 1.0 - current).abs()
                < (target[slot] * denom_inv - current).abs()
            {
                target[slot] -= denom;
                if carry {
                    target[XZ] -= target[XY];
                }
            }
        }
        out.tilt = target;
        (out, rates)
    }

    /// Counts steps whose length rates flip sign while pinned at the cap.
    fn watch(&mut self, rates: &Rates) -> Result<()> {
        let mut flipped = false;
        for a in 0..D {
            let e = rates.length[a];
            let pinned = e.abs() >= 0.999 * self.rate_max;
            let sign = if e > 0.0 {
                1
            } else if e < 0.0 {
                -1
            } else {
                0
            };
            if pinned && sign != 0 && sign == -self.last_sign[a] {
                flipped = true;
            }
            self.last_sign[a] = if pinned { sign } else { 0 };
        }
        if flipped {
            self.alternating += 1;
        } else {
            self.alternating = 0;
        }
        if self.alternating >= OSCILLATION_STEPS {
            let need = stable_tau(D, self.pa, self.dt, 1.0);
            return Err(Error::Unstable(format!(
                "the barostat oscillates: for {OSCILLATION_STEPS} steps the box strain rate has \
                 flipped sign every step, pinned at ±--rate-max {}; τ = {} is below the \
                 stability limit τ ≥ 5·Δt·B·d/p_a = {need} (Δt = {}, p_a = {}); use --tau {need} \
                 or larger",
                self.rate_max, self.tau, self.dt, self.pa
            )));
        }
        Ok(())
    }
}

/// Remaps positions affinely from box `old` to box `new` through lamda coordinates
/// (`fix deform remap x`).
pub fn remap<const D: usize>(
    x: &mut [crate::dem::force::Particle<D>],
    old: &Domain<D>,
    new: &Domain<D>,
    parallel: bool,
) {
    use rayon::prelude::*;
    let hinv = old.h_inv();
    let body = |c: &mut [crate::dem::force::Particle<D>]| {
        for q in c {
            let l = old.x2lamda(&hinv, &q.x);
            q.x = new.lamda2x(&l);
        }
    };
    if parallel {
        x.par_chunks_mut(2048).for_each(body);
    } else {
        body(x);
    }
}
