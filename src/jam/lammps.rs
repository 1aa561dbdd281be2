//! The paper's protocol in LAMMPS: the deck for the packing, one `lmp` run, its files copied
//! into the output folder under the native route's names.

use std::io::Write;
use std::time::{Duration, Instant};

use super::{JamRun, Method, Summary};
use crate::dem::{BarostatKind, ThermoRow};
use crate::error::{Error, Result};
use crate::lammps::deck::DeckSpec;
use crate::lammps::particles::read_particles;
use crate::lammps::runner::{Lammps, Target};

pub(super) fn run(job: &JamRun, target: Target) -> Result<Summary> {
    if job.resume {
        return Err(Error::Param(
            "--resume applies to the native engine (--engine rust)".into(),
        ));
    }
    let mut loaded = read_particles(&job.input, &job.read)?;
    if let Some(m) = job.masses {
        crate::with_packing!(&mut loaded.packing, p => m.apply(p));
    }
    let dim = loaded.packing.dim();
    let params = job.protocol.get(dim).clone();
    let (spec, n) = crate::with_packing!(&loaded.packing, p => (
        DeckSpec::for_packing(target, params.clone(), job.neighbor, p),
        p.len()
    ));
    let deck = spec.render()?;
    let lmp = Lammps::find(target)?;
    let work = job.output.join("lammps");
    std::fs::create_dir_all(&work).map_err(|e| Error::io(&work, e))?;
    crate::with_packing!(&loaded.packing, p => crate::lammps::data::write_data(
        &work.join("in.data"), p, "powerjam jam input"))?;
    let spinner = crate::progress::spinner(&format!("LAMMPS {} running", lmp.version));
    spinner.enable_steady_tick(Duration::from_millis(200));
    let t0 = Instant::now();
    let out = lmp.run(&deck, &work, &[], job.ranks.max(1))?;
    spinner.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let thermo = out.thermo.first().ok_or_else(|| {
        Error::External(format!(
            "LAMMPS printed no thermo output; see {}",
            work.join("log.lammps").display()
        ))
    })?;
    // the log's own column names
    crate::output::write_atomic(&job.output.join("thermo.csv"), |w| {
        writeln!(w, "{}", thermo.columns.join(","))?;
        for r in &thermo.rows {
            let v: Vec<String> = r.iter().map(|&x| crate::output::fmt_f64(x)).collect();
            writeln!(w, "{}", v.join(","))?;
        }
        Ok(())
    })?;
    let mut files = vec!["thermo.csv"];
    for (from, to) in [
        ("jam.data", "final.data"),
        ("jam.dump", "final.dump"),
        ("jam.traj.dump", "traj.dump"),
    ] {
        let src = work.join(from);
        if src.is_file() {
            std::fs::copy(&src, job.output.join(to)).map_err(|e| Error::io(&src, e))?;
            files.push(to);
        }
    }
    let last = |name: &str| thermo.last(name).unwrap_or(f64::NAN);
    let barostat = match target {
        Target::Lammps2021 => BarostatKind::DeformVariable,
        Target::Lammps2024 => BarostatKind::DeformPressure,
    };
    let mut s = Summary::base(
        job,
        Method::Paper,
        barostat.name().to_string(),
        dim,
        n,
        params,
        &files,
    );
    s.pressure = ThermoRow::pressure_slots(dim)
        .iter()
        .map(|&k| last(&format!("c_P[{}]", k + 1)))
        .collect();
    s.steps = last("Step") as u64;
    s.halted = out.log.contains("Fix halt condition");
    s.rho = last("v_phi");
    s.ke_per_particle = last("v_keatom");
    s.wall_seconds = wall;
    // a LAMMPS run is not resumed: this process is the whole run
    s.wall_seconds_total = Some(wall);
    Ok(s)
}
