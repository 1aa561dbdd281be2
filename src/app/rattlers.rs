//! `powerjam rattlers` (being written).

/// Arguments of `powerjam rattlers`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam rattlers is not available in this build yet")
}
