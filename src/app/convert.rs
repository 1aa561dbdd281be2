//! `powerjam convert IN -o OUT`: one frame of a dump to a data file, a data file to a dump, or a
//! dump frame to another dump (e.g. to gzip it). Outputs are written atomically.

use std::path::{Path, PathBuf};

use crate::app::input::InputArgs;
use crate::lammps::{data, dump};
use crate::with_packing;

/// Output format of `powerjam convert`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum To {
    /// LAMMPS data file (`atom_style sphere`, read_data).
    Data,
    /// LAMMPS `dump custom` text (gzip when the name ends in .gz).
    Dump,
}

/// Arguments of `powerjam convert`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Output file.
    #[arg(short, long, value_name = "OUT")]
    pub output: Option<PathBuf>,
    /// Output file as a second positional argument: deprecated, use `-o OUT` like every other
    /// subcommand.
    #[arg(value_name = "LEGACY_OUT", hide = true, conflicts_with = "output")]
    pub legacy_output: Option<PathBuf>,
    /// Output format (default: from the name — `*.data`, `data.*` → data; `*.dump`,
    /// `*.lammpstrj`, `*.gz`, `dump.*` → dump).
    #[arg(long, value_enum)]
    pub to: Option<To>,
    /// Title line of a data file.
    #[arg(long, default_value = "written by powerjam convert")]
    pub title: String,
}

fn guess(out: &Path) -> Option<To> {
    let name = out.file_name()?.to_string_lossy().to_lowercase();
    if name.ends_with(".data") || name.starts_with("data.") || name.ends_with(".lmp") {
        Some(To::Data)
    } else if name.ends_with(".dump")
        || name.ends_with(".lammpstrj")
        || name.ends_with(".gz")
        || name.starts_with("dump.")
        || name.ends_with(".atom")
    {
        Some(To::Dump)
    } else {
        None
    }
}

/// The output path: `-o OUT`, or the deprecated positional form with a note.
fn output_path(args: &Args) -> anyhow::Result<PathBuf> {
    match (&args.output, &args.legacy_output) {
        (Some(o), _) => Ok(o.clone()),
        (None, Some(o)) => {
            eprintln!(
                "note: `convert IN OUT` is deprecated; write `convert IN -o {}` as every other \
                 subcommand takes its output",
                o.display()
            );
            Ok(o.clone())
        }
        (None, None) => anyhow::bail!("convert needs an output file: -o OUT"),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let output = output_path(&args)?;
    let to = match args.to.or_else(|| guess(&output)) {
        Some(t) => t,
        None => anyhow::bail!(
            "cannot tell the format of {} from its name; add --to data or --to dump",
            output.display()
        ),
    };
    let loaded = args.input.load()?;
    let timestep = loaded.timestep.unwrap_or(0);
    match to {
        To::Data => {
            if !loaded.extra.is_empty() {
                eprintln!(
                    "note: a data file has no room for the columns {}; they are not written",
                    loaded
                        .extra
                        .iter()
                        .map(|(n, _)| n.as_str())
                        .collect::<Vec<_>>()
                        .join(" ")
                );
            }
            with_packing!(&loaded.packing, p => data::write_data(&output, p, &args.title))?;
        }
        To::Dump => {
            let extra: Vec<(&str, &[f64])> = loaded
                .extra
                .iter()
                .map(|(n, v)| (n.as_str(), v.as_slice()))
                .collect();
            with_packing!(&loaded.packing, p => dump::write_dump(&output, p, timestep, &extra))?;
        }
    }
    let n = with_packing!(&loaded.packing, p => p.len());
    eprintln!(
        "wrote {} ({} atoms, {}d, {})",
        output.display(),
        n,
        loaded.packing.dim(),
        match to {
            To::Data => "data file",
            To::Dump => "dump",
        }
    );
    Ok(())
}
