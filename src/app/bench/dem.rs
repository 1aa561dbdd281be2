//! `powerjam bench dem` (being written).

/// Arguments of `powerjam bench dem`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam bench dem is not available in this build yet")
}
