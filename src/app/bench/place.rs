//! `powerjam bench place` (being written).

/// Arguments of `powerjam bench place`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam bench place is not available in this build yet")
}
