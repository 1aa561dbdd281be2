//! `powerjam fit` (being written).

/// Arguments of `powerjam fit`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam fit is not available in this build yet")
}
