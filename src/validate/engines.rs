//! The engines validation runs, by name, with per-engine parameter overrides.
//!
//! `rust`, `lammps-2021` (Debian's 29Sep2021) and `lammps-2024` (LAMMPS ≥ 2024, the PyPI wheel),
//! each optionally followed by `:key=value` overrides that apply to that engine only:
//! `gamma-n`, `kn`, `pressure`, `tilt-cap` (native deform-pressure barostat: `fixed` or
//! `wheel2025`) and `protocol` (`paper`, `masses`, `minimize`). Overrides exist so that a validation can show
//! what it catches: `--engines lammps-2021,rust:gamma-n=0.6` must be reported as differing.

use serde::Serialize;

use crate::dem::barostat::TiltCap;
use crate::error::{Error, Result};
use crate::lammps::runner::Target;
use crate::protocol::JamParams;
use crate::validate::ensemble::Protocol;

/// Which program runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngineKind {
    Rust,
    Lammps2021,
    Lammps2024,
}

impl EngineKind {
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Rust => "rust",
            EngineKind::Lammps2021 => "lammps-2021",
            EngineKind::Lammps2024 => "lammps-2024",
        }
    }

    /// The LAMMPS build, or `None` for the native engine.
    pub fn target(self) -> Option<Target> {
        match self {
            EngineKind::Rust => None,
            EngineKind::Lammps2021 => Some(Target::Lammps2021),
            EngineKind::Lammps2024 => Some(Target::Lammps2024),
        }
    }
}

/// One engine with its overrides.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EngineSpec {
    pub kind: EngineKind,
    pub gamma_n: Option<f64>,
    pub kn: Option<f64>,
    pub pressure: Option<f64>,
    pub tilt_cap: Option<TiltCap>,
    pub protocol: Option<Protocol>,
    /// The text it was parsed from (the label in reports).
    pub label: String,
}

impl EngineSpec {
    /// The plain engine, no overrides.
    pub fn plain(kind: EngineKind) -> Self {
        EngineSpec {
            kind,
            gamma_n: None,
            kn: None,
            pressure: None,
            tilt_cap: None,
            protocol: None,
            label: kind.name().into(),
        }
    }

    /// Parses `NAME[:key=value]…`.
    pub fn parse(text: &str) -> Result<Self> {
        let mut parts = text.trim().split(':');
        let name = parts.next().unwrap_or("");
        let kind = match name {
            "rust" => EngineKind::Rust,
            "lammps-2021" => EngineKind::Lammps2021,
            "lammps-2024" => EngineKind::Lammps2024,
            _ => {
                return Err(Error::Param(format!(
                    "engine {name:?} in {text:?}: use rust, lammps-2021 or lammps-2024"
                )))
            }
        };
        let mut s = EngineSpec::plain(kind);
        s.label = text.trim().into();
        for kv in parts {
            let (k, v) = kv.split_once('=').ok_or_else(|| {
                Error::Param(format!(
                    "override {kv:?} in {text:?} must read key=value (gamma-n, kn, pressure, \
                     tilt-cap, protocol)"
                ))
            })?;
            let num = |v: &str| -> Result<f64> {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| Error::Param(format!("{k}={v} in {text:?} is not a number")))
            };
            match k {
                "gamma-n" => s.gamma_n = Some(num(v)?),
                "kn" => s.kn = Some(num(v)?),
                "pressure" => s.pressure = Some(num(v)?),
                "tilt-cap" => {
                    s.tilt_cap = Some(match v {
                        "fixed" => TiltCap::Fixed,
                        "wheel2025" => TiltCap::Wheel2025,
                        _ => {
                            return Err(Error::Param(format!(
                                "tilt-cap={v} in {text:?}: use fixed or wheel2025"
                            )))
                        }
                    });
                    if kind != EngineKind::Rust {
                        return Err(Error::Param(format!(
                            "tilt-cap in {text:?}: LAMMPS's tilt cap is the build's own; the \
                             option selects the native engine's semantics (rust:tilt-cap=…)"
                        )));
                    }
                }
                "protocol" => {
                    s.protocol = Some(match v {
                        "paper" => Protocol::Paper,
                        "masses" => Protocol::Masses,
                        "minimize" => Protocol::Minimize,
                        "hybrid" => Protocol::Hybrid,
                        _ => {
                            return Err(Error::Param(format!(
                                "protocol={v} in {text:?}: use paper, masses, minimize or hybrid"
                            )))
                        }
                    })
                }
                _ => {
                    return Err(Error::Param(format!(
                        "unknown override {k:?} in {text:?}: use gamma-n, kn, pressure, \
                         tilt-cap or protocol"
                    )))
                }
            }
        }
        Ok(s)
    }

    /// A comma-separated list of engines.
    pub fn parse_list(text: &str) -> Result<Vec<Self>> {
        text.split(',')
            .filter(|s| !s.trim().is_empty())
            .map(Self::parse)
            .collect()
    }

    /// `base` with this engine's overrides.
    pub fn params(&self, base: &JamParams) -> JamParams {
        let mut p = base.clone();
        if let Some(g) = self.gamma_n {
            p.gamma_n = g;
        }
        if let Some(k) = self.kn {
            p.kn = k;
        }
        if let Some(x) = self.pressure {
            p.pressure = x;
        }
        p
    }

    /// The native engine's tilt cap (default: the intended semantics).
    pub fn tilt_cap(&self) -> TiltCap {
        self.tilt_cap.unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn engine_lists_parse_with_overrides_and_refuse_nonsense() {
        let v = EngineSpec::parse_list("rust:gamma-n=0.6:tilt-cap=wheel2025,lammps-2021").unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].kind, EngineKind::Rust);
        assert_eq!(v[0].gamma_n, Some(0.6));
        assert_eq!(v[0].tilt_cap(), TiltCap::Wheel2025);
        assert_eq!(v[1].kind, EngineKind::Lammps2021);
        assert_eq!(v[1].tilt_cap(), TiltCap::Fixed);
        assert!(EngineSpec::parse("gromacs").is_err());
        assert!(EngineSpec::parse("rust:gamma-n").is_err());
        assert!(EngineSpec::parse("rust:gamma-n=abc").is_err());
        assert!(EngineSpec::parse("lammps-2024:tilt-cap=fixed").is_err());
        let p = v[0].params(&JamParams::paper(2, 1e-4));
        assert_eq!(p.gamma_n, 0.6);
    }
}
