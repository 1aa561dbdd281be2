//! `powerjam bench contacts` (being written).

/// Arguments of `powerjam bench contacts`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam bench contacts is not available in this build yet")
}
