//! `powerjam demo` (being written).

/// Arguments of `powerjam demo`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("powerjam demo is not available in this build yet")
}
