//! Thermo output of a LAMMPS log.
//!
//! A thermo block starts at a header whose first word is `Step` and holds one row of numbers per
//! thermo step until `Loop time`. Warnings may interleave with rows; they are skipped. Each `run`
//! produces one block, so a log holds a list of them.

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
}
