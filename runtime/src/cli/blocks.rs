//! `ctrlgraph blocks [--markdown]`: the block catalog.

use super::Outcome;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Full Markdown catalog (docs/blocks.md).
    #[arg(long)]
    markdown: bool,
}

impl Args {
    pub fn execute(self) -> Outcome {
        let reg = ctrlgraph_blocks::registry();
        if self.markdown {
            print!("{}", ctrlgraph::tools::catalog::markdown(&reg));
        } else {
            print!("{}", ctrlgraph::tools::catalog::text(&reg));
        }
        Ok(ExitCode::SUCCESS)
    }
}
