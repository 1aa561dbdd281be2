//! `powerjam deck` (being written).

/// Arguments of `powerjam deck`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam deck is not available in this build yet")
}
