//! The `tessera` binary: subcommands that wire the crates together.

mod cli;
mod wall;

use clap::Parser;

fn main() {
    let cli = cli::Cli::parse();
    let code = match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            1
        }
    };
    std::process::exit(code);
}

fn run(cli: cli::Cli) -> anyhow::Result<()> {
    use cli::Cmd;
    let what = match cli.command {
        Cmd::Info { .. } => "info",
        Cmd::Generate { .. } => "generate",
        Cmd::Convert { .. } => "convert",
        Cmd::Partition { .. } => "partition",
        Cmd::Render { .. } => "render",
        Cmd::Demo { .. } => "demo",
        Cmd::Display { .. } => "display",
        Cmd::View { .. } => "view",
        Cmd::Wall { command } => return wall::run(&command),
    };
    anyhow::bail!("`tessera {what}` is not built yet")
}
