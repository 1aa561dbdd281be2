//! `powerjam sq` (being written).

/// Arguments of `powerjam sq`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam sq is not available in this build yet")
}
