//! `powerjam convert` (being written).

/// Arguments of `powerjam convert`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam convert is not available in this build yet")
}
