//! `powerjam bench dump` (being written).

/// Arguments of `powerjam bench dump`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam bench dump is not available in this build yet")
}
