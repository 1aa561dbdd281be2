//! Thermo output and run timings of a LAMMPS log.
//!
//! A thermo block starts at a header whose first word is `Step` and holds one row of numbers per
//! thermo step until `Loop time`. Warnings may interleave with rows; they are skipped. Each `run`
//! produces one block, so a log holds a list of them.
//!
//! After each run LAMMPS prints its timing: `Loop time of T on P procs for S steps with N atoms`,
//! `C% CPU use with …`, and the MPI task breakdown table `Section | min | avg | max | %varavg |
//! %total` ([`parse_timing`] reads the first run's).

use serde::Serialize;

/// One thermo block: column names and rows of values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Thermo {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Thermo {
    /// Index of a column by name.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// All values of one column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.column_index(name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }

    /// Value of `name` in the last row.
    pub fn last(&self, name: &str) -> Option<f64> {
        let k = self.column_index(name)?;
        self.rows.last().map(|r| r[k])
    }
}

/// Parses every thermo block of a log.
pub fn parse_log(text: &str) -> Vec<Thermo> {
    let mut blocks = Vec::new();
    let mut cur: Option<Thermo> = None;
    for line in text.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.first() == Some(&"Step") {
            if let Some(b) = cur.take() {
                blocks.push(b);
            }
            cur = Some(Thermo {
                columns: t.iter().map(|s| s.to_string()).collect(),
                rows: Vec::new(),
            });
            continue;
        }
        let Some(b) = cur.as_mut() else { continue };
        if line.starts_with("Loop time") {
            blocks.push(cur.take().unwrap());
            continue;
        }
        if t.len() == b.columns.len() {
            let vals: Option<Vec<f64>> = t.iter().map(|s| parse_thermo_number(s)).collect();
            if let Some(v) = vals {
                b.rows.push(v);
            }
        }
    }
    if let Some(b) = cur {
        blocks.push(b);
    }
    blocks
}

fn parse_thermo_number(s: &str) -> Option<f64> {
    match s {
        "nan" | "-nan" | "NaN" => Some(f64::NAN),
        "inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        _ => s.parse().ok(),
    }
}

/// The timing LAMMPS prints after a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunTiming {
    /// Wall seconds of the run loop (`Loop time of …`).
    pub loop_seconds: f64,
    /// CPU use in percent of the wall time (`98.5% CPU use with …`), when printed.
    pub cpu_percent: Option<f64>,
    /// Average seconds per section of the MPI task breakdown (`Pair`, `Neigh`, `Comm`,
    /// `Modify`, `Output`, `Other`), in the order printed.
    pub sections: Vec<(String, f64)>,
}

/// The timing of the first run in a log; `None` when the log has no `Loop time` line.
pub fn parse_timing(text: &str) -> Option<RunTiming> {
    let mut lines = text.lines().skip_while(|l| !l.starts_with("Loop time of"));
    let loop_seconds = lines.next()?.split_whitespace().nth(3)?.parse().ok()?;
    let mut timing = RunTiming {
        loop_seconds,
        cpu_percent: None,
        sections: Vec::new(),
    };
    for l in lines {
        if l.starts_with("Loop time of") {
            break;
        }
        if timing.cpu_percent.is_none() && l.contains("% CPU use with") {
            timing.cpu_percent = l.split('%').next().and_then(|v| v.trim().parse().ok());
        }
        let cols: Vec<&str> = l.split('|').map(|s| s.trim()).collect();
        if cols.len() == 6 && SECTIONS.contains(&cols[0]) {
            if let Ok(avg) = cols[2].parse::<f64>() {
                timing.sections.push((cols[0].to_string(), avg));
            }
        }
    }
    Some(timing)
}

/// The sections of LAMMPS's MPI task timing breakdown.
const SECTIONS: [&str; 6] = ["Pair", "Neigh", "Comm", "Modify", "Output", "Other"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_blocks_of_both_generations() {
        let log = "\
LAMMPS (29 Sep 2021 - Update 2)
Step v_keatom c_P[1] v_okp 
       0           0     0.06239 0
   50000   0.0003263   7.895e-05 0
WARNING: something (src/x.cpp:1)
  100000   4.068e-05   8.247e-05 1
Loop time of 65.3555 on 1 procs for 100000 steps with 300 atoms
   Step          c_ratt        v_fratt   
    100000   12   0.04
Loop time of 0.1 on 1 procs for 0 steps with 300 atoms
";
        let b = parse_log(log);
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].columns, vec!["Step", "v_keatom", "c_P[1]", "v_okp"]);
        assert_eq!(b[0].rows.len(), 3);
        assert_eq!(b[0].last("v_okp"), Some(1.0));
        assert_eq!(b[1].column("c_ratt"), Some(vec![12.0]));
    }

    #[test]
    fn reads_the_run_timing() {
        let log = "\
Step KinEng
       0   0.1
Loop time of 2.5 on 1 procs for 1000 steps with 300 atoms

Performance: 34560.000 tau/day, 400.000 timesteps/s
97.5% CPU use with 1 MPI tasks x 1 OpenMP threads

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 1.5        | 1.5        | 1.5        |   0.0 | 60.00
Neigh   | 0.5        | 0.5        | 0.5        |   0.0 | 20.00
Comm    | 0.1        | 0.1        | 0.1        |   0.0 |  4.00
Modify  | 0.2        | 0.2        | 0.2        |   0.0 |  8.00
Output  | 0.01       | 0.01       | 0.01       |   0.0 |  0.40
Other   |            | 0.19       |            |       |  7.60
";
        let t = parse_timing(log).unwrap();
        assert_eq!(t.loop_seconds, 2.5);
        assert_eq!(t.cpu_percent, Some(97.5));
        let names: Vec<&str> = t.sections.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, SECTIONS);
        let total: f64 = t.sections.iter().map(|(_, s)| s).sum();
        assert!((total - t.loop_seconds).abs() < 1e-12);
        assert!(parse_timing("Step KinEng\n0 1\n").is_none());
    }
}
