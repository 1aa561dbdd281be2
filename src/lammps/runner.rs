//! Finding and running LAMMPS.
//!
//! Two builds matter (see [`Target`]): the Debian package (`lmp`, 29 Sep 2021) and current
//! LAMMPS as the PyPI `lammps` wheel, whose `lmp` binary links the PyPI `mpich` wheel's
//! `libmpi.so.12` and so needs that wheel's `lib/` on `LD_LIBRARY_PATH`. A build is looked up
//! from an explicit override (`POWERJAM_LMP_2021`, `POWERJAM_LMP_2024`), then the usual places
//! (`lmp` on `PATH`; a project-local `.venv`, or `POWERJAM_VENV`), and its version banner is
//! checked so that the 2021 decks never run on a newer build by accident or vice versa.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::lammps::log::{parse_log, Thermo};

/// The LAMMPS generation a deck is written for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
pub enum Target {
    /// Debian's LAMMPS 29 Sep 2021 (`fix deform` variable styles as the barostat).
    #[value(name = "lammps-2021")]
    #[serde(rename = "lammps-2021")]
    Lammps2021,
    /// LAMMPS ≥ 2024 (`fix deform/pressure`, `compute rattlers/atom`).
    #[value(name = "lammps-2024")]
    #[serde(rename = "lammps-2024")]
    Lammps2024,
}

impl Target {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Target::Lammps2021 => "lammps-2021",
            Target::Lammps2024 => "lammps-2024",
        }
    }
}

/// A LAMMPS executable ready to run.
#[derive(Clone, Debug)]
pub struct Lammps {
    pub exe: PathBuf,
    /// Extra environment (library path for the PyPI build).
    pub env: Vec<(String, String)>,
    /// The version banner, e.g. `29 Sep 2021 - Update 2`.
    pub version: String,
    pub target: Target,
    /// `mpirun` that matches this build's MPI, when one was found.
    pub mpirun: Option<PathBuf>,
}

/// What a finished run left behind.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// Folder the run used as its working directory.
    pub workdir: PathBuf,
    /// The log text (`log.lammps`).
    pub log: String,
    /// Everything printed to the screen.
    pub screen: String,
    /// Thermo blocks parsed from the log.
    pub thermo: Vec<Thermo>,
}

impl RunOutput {
    /// Lines of the log that start with `prefix` (e.g. `FINAL:` from our decks' `print`).
    pub fn lines_starting(&self, prefix: &str) -> Vec<&str> {
        self.log.lines().filter(|l| l.starts_with(prefix)).collect()
    }
}

fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// Project-local virtual environment: `POWERJAM_VENV`, else `.venv` in the current folder or
/// any parent, else `.venv` beside this crate's manifest (tests and `cargo run`).
fn venv_dir() -> Option<PathBuf> {
    if let Some(v) = std::env::var_os("POWERJAM_VENV") {
        return Some(PathBuf::from(v));
    }
    if let Ok(mut d) = std::env::current_dir() {
        loop {
            let v = d.join(".venv");
            if v.is_dir() {
                return Some(v);
            }
            if !d.pop() {
                break;
            }
        }
    }
    let v = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv");
    v.is_dir().then_some(v)
}

/// The binary inside the PyPI `lammps` wheel and the folder holding the `mpich` wheel's
/// `libmpi.so.12`.
fn pypi_lmp(venv: &Path) -> Option<(PathBuf, PathBuf)> {
    let lib = venv.join("lib");
    for entry in std::fs::read_dir(&lib).ok()?.flatten() {
        let cand = entry.path().join("site-packages/lammps/lmp");
        if cand.is_file() {
            return Some((cand, lib.clone()));
        }
    }
    None
}

fn banner(exe: &Path, env: &[(String, String)]) -> Result<String> {
    let out = Command::new(exe)
        .arg("-h")
        .envs(env.iter().cloned())
        .stdin(Stdio::null())
        .output()
        .map_err(|e| Error::External(format!("cannot start {}: {e}", exe.display())))?;
    let text = String::from_utf8_lossy(&out.stdout);
    // "Large-scale Atomic/Molecular Massively Parallel Simulator - 29 Sep 2021 - Update 2"
    let line = text
        .lines()
        .find(|l| l.contains("Massively Parallel Simulator"))
        .ok_or_else(|| {
            Error::External(format!(
                "{} -h printed no LAMMPS banner (exit {:?}): {}",
                exe.display(),
                out.status.code(),
                String::from_utf8_lossy(&out.stderr)
                    .lines()
                    .next()
                    .unwrap_or("")
            ))
        })?;
    Ok(line
        .split(" - ")
        .skip(1)
        .collect::<Vec<_>>()
        .join(" - ")
        .trim()
        .to_string())
}

/// The release year in a version banner (`29 Sep 2021 - Update 2` → 2021).
pub fn version_year(version: &str) -> Option<u32> {
    version
        .split_whitespace()
        .filter_map(|w| w.parse::<u32>().ok())
        .find(|&y| (1990..3000).contains(&y))
}

/// A LAMMPS executable to try, the environment it needs, and its MPI launcher.
type Candidate = (PathBuf, Vec<(String, String)>, Option<PathBuf>);

impl Lammps {
    /// Finds the build for `target`, or explains how to install it.
    pub fn find(target: Target) -> Result<Lammps> {
        let (candidates, hint): (Vec<Candidate>, &str) = match target {
            Target::Lammps2021 => {
                let mut c = Vec::new();
                if let Some(p) = std::env::var_os("POWERJAM_LMP_2021") {
                    c.push((PathBuf::from(p), vec![], which("mpirun")));
                }
                if let Some(p) = which("lmp") {
                    c.push((p, vec![], which("mpirun")));
                }
                (
                    c,
                    "install Debian's package (`apt-get install lammps`) or set POWERJAM_LMP_2021",
                )
            }
            Target::Lammps2024 => {
                let mut c = Vec::new();
                if let Some(p) = std::env::var_os("POWERJAM_LMP_2024") {
                    c.push((PathBuf::from(p), vec![], None));
                }
                if let Some(venv) = venv_dir() {
                    if let Some((exe, lib)) = pypi_lmp(&venv) {
                        let old = std::env::var("LD_LIBRARY_PATH").unwrap_or_default();
                        let ld = if old.is_empty() {
                            lib.display().to_string()
                        } else {
                            format!("{}:{old}", lib.display())
                        };
                        let mpirun = venv.join("bin/mpirun");
                        c.push((
                            exe,
                            vec![("LD_LIBRARY_PATH".into(), ld)],
                            mpirun.is_file().then_some(mpirun),
                        ));
                    }
                }
                if let Some(p) = which("lmp") {
                    c.push((p, vec![], which("mpirun")));
                }
                (
                    c,
                    "run scripts/test (it installs the PyPI `lammps` and `mpich` wheels into .venv), \
                     or `python3 -m venv .venv && .venv/bin/pip install lammps mpich`, \
                     or set POWERJAM_LMP_2024",
                )
            }
        };
        let mut seen = Vec::new();
        for (exe, env, mpirun) in candidates {
            match banner(&exe, &env) {
                Ok(version) => {
                    let year = version_year(&version).unwrap_or(0);
                    let ok = match target {
                        Target::Lammps2021 => year < 2024,
                        Target::Lammps2024 => year >= 2024,
                    };
                    if ok {
                        return Ok(Lammps {
                            exe,
                            env,
                            version,
                            target,
                            mpirun,
                        });
                    }
                    seen.push(format!("{} is LAMMPS {version}", exe.display()));
                }
                Err(e) => seen.push(e.to_string()),
            }
        }
        Err(Error::External(format!(
            "no LAMMPS for {} found{}; {hint}",
            target.name(),
            if seen.is_empty() {
                String::new()
            } else {
                format!(" ({})", seen.join("; "))
            }
        )))
    }

    /// True when this build has `style` of `kind` (e.g. `fix`, `deform/pressure`).
    pub fn has_style(&self, kind: &str, style: &str) -> bool {
        let Ok(out) = Command::new(&self.exe)
            .arg("-h")
            .envs(self.env.iter().cloned())
            .output()
        else {
            return false;
        };
        let text = String::from_utf8_lossy(&out.stdout);
        let header = format!("* {} styles", capitalise(kind));
        let mut inside = false;
        for l in text.lines() {
            if l.starts_with('*') {
                inside = l.starts_with(&header);
                continue;
            }
            if inside && l.split_whitespace().any(|w| w == style) {
                return true;
            }
        }
        false
    }

    /// Runs `deck` (the input script text) in `workdir` with `-var name value` pairs, on
    /// `ranks` MPI ranks (1 runs without mpirun). Fails with LAMMPS's own ERROR line.
    pub fn run(
        &self,
        deck: &str,
        workdir: &Path,
        vars: &[(&str, String)],
        ranks: usize,
    ) -> Result<RunOutput> {
        std::fs::create_dir_all(workdir).map_err(|e| Error::io(workdir, e))?;
        let input = workdir.join("in.powerjam");
        std::fs::write(&input, deck).map_err(|e| Error::io(&input, e))?;
        let mut cmd = if ranks > 1 {
            let mpirun = self.mpirun.clone().ok_or_else(|| {
                Error::External(format!(
                    "{ranks} ranks requested but no mpirun matches {}",
                    self.exe.display()
                ))
            })?;
            let mut c = Command::new(mpirun);
            // OpenMPI refuses root without this; MPICH ignores unknown env but not unknown flags
            if self.target == Target::Lammps2021 {
                c.arg("--allow-run-as-root").arg("--oversubscribe");
            }
            c.arg("-np").arg(ranks.to_string()).arg(&self.exe);
            c
        } else {
            Command::new(&self.exe)
        };
        cmd.current_dir(workdir)
            .envs(self.env.iter().cloned())
            .env("OMP_NUM_THREADS", "1")
            .arg("-in")
            .arg("in.powerjam")
            .arg("-log")
            .arg("log.lammps")
            .arg("-nocite");
        for (k, v) in vars {
            cmd.arg("-var").arg(k).arg(v);
        }
        let out = cmd
            .stdin(Stdio::null())
            .output()
            .map_err(|e| Error::External(format!("cannot start {}: {e}", self.exe.display())))?;
        let screen = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let log_path = workdir.join("log.lammps");
        let log = std::fs::read_to_string(&log_path).unwrap_or_default();
        if let Some(err) = screen
            .lines()
            .chain(log.lines())
            .find(|l| l.starts_with("ERROR"))
        {
            return Err(Error::External(format!(
                "LAMMPS {} failed in {}: {err}",
                self.version,
                workdir.display()
            )));
        }
        if !out.status.success() {
            return Err(Error::External(format!(
                "LAMMPS {} exited with {:?} in {}; last output: {}",
                self.version,
                out.status.code(),
                workdir.display(),
                screen.lines().rev().take(5).collect::<Vec<_>>().join(" | ")
            )));
        }
        let thermo = parse_log(&log);
        Ok(RunOutput {
            workdir: workdir.to_path_buf(),
            log,
            screen,
            thermo,
        })
    }
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_years() {
        assert_eq!(version_year("29 Sep 2021 - Update 2"), Some(2021));
        assert_eq!(version_year("22 Jul 2025 - Update 4"), Some(2025));
        assert_eq!(version_year("development"), None);
    }
}
