//! `powerjam collapse` (being written).

/// Arguments of `powerjam collapse`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam collapse is not available in this build yet")
}
