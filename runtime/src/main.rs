//! The `ctrlgraph` command line: validate, run, draw and list block diagrams (the commands live in `cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
