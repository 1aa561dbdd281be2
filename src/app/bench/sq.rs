//! `powerjam bench sq` (being written).

/// Arguments of `powerjam bench sq`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam bench sq is not available in this build yet")
}
