//! The thermo tables of the native routes, as CSV with the decks' column names.

use std::io::Write;
use std::path::Path;

use crate::dem::minimize::MinimizeRow;
use crate::dem::ThermoRow;
use crate::error::Result;

/// Writes the engine's thermo rows (`backbone`: the halt tests the non-rattlers' KE, which
/// adds its column).
pub fn write_thermo_csv(path: &Path, dim: usize, backbone: bool, rows: &[ThermoRow]) -> Result<()> {
    write_table(
        path,
        &ThermoRow::columns(dim, backbone),
        rows.iter().map(|r| r.values(dim)),
    )
}

/// Writes the minimiser's thermo rows.
pub fn write_minimize_csv(path: &Path, dim: usize, rows: &[MinimizeRow]) -> Result<()> {
    write_table(
        path,
        &MinimizeRow::columns(dim),
        rows.iter().map(|r| r.values(dim)),
    )
}

/// A numeric table as CSV (shortest round-trip floats), atomically.
fn write_table(path: &Path, cols: &[String], rows: impl Iterator<Item = Vec<f64>>) -> Result<()> {
    crate::output::write_atomic(path, |w| {
        writeln!(w, "{}", cols.join(","))?;
        for r in rows {
            let v: Vec<String> = r.iter().map(|&x| crate::output::fmt_f64(x)).collect();
            writeln!(w, "{}", v.join(","))?;
        }
        Ok(())
    })
}
