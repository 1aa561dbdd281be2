//! `powerjam validate` (being written).

/// Arguments of `powerjam validate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam validate is not available in this build yet")
}
