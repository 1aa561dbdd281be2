//! `powerjam plot` (being written).

/// Arguments of `powerjam plot`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam plot is not available in this build yet")
}
