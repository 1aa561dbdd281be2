//! `powerjam info` (being written).

/// Arguments of `powerjam info`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam info is not available in this build yet")
}
