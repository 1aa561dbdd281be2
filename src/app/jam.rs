//! `powerjam jam` (being written).

/// Arguments of `powerjam jam`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam jam is not available in this build yet")
}
