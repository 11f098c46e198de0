//! The `tessera` binary: subcommands that wire the crates together.

use clap::Parser;
use tools::{cli, demo, display_cmd, job, launch, meshcmd, partcmd, render, wall};

fn main() {
    // hwloc's GL plugin opens $DISPLAY while MPI starts (also in a singleton's own daemon) and
    // Xlib exits the process if that connection breaks; Tessera needs no GPU topology from it.
    // Set before any thread starts; a user's own HWLOC_COMPONENTS is kept.
    if std::env::var_os("HWLOC_COMPONENTS").is_none() {
        std::env::set_var("HWLOC_COMPONENTS", "-gl");
    }
    let cli = cli::Cli::parse();
    let code = match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            // A collective error was agreed by every rank and rank 0 has printed it. Errors
            // before MPI started are the same on every rank: the launcher's rank 0 prints them.
            let rank = launch::env_rank();
            if rank == 0 && e.downcast_ref::<job::Collective>().is_none() {
                eprintln!("error: {e:#}");
            }
            1
        }
    };
    std::process::exit(code);
}

fn run(cli: cli::Cli) -> anyhow::Result<()> {
    use cli::Cmd;
    let single = matches!(
        cli.command,
        Cmd::Info { .. } | Cmd::Generate { .. } | Cmd::Convert { .. } | Cmd::Wall { .. }
    );
    if single && launch::env_rank() != 0 {
        // Single-process commands run on rank 0 only when started under mpirun.
        return Ok(());
    }
    match cli.command {
        Cmd::Info { mesh, input, json } => meshcmd::info(&mesh, input.q.as_deref(), json),
        Cmd::Generate { mesh, out, write } => meshcmd::generate(&mesh, &out, &write),
        Cmd::Convert {
            input,
            output,
            inputs,
            write,
        } => meshcmd::convert(&input, inputs.q.as_deref(), &output, &write),
        Cmd::Partition {
            mesh,
            input,
            regions,
            cut,
            json,
            write,
        } => partcmd::run(
            &mesh,
            input.q.as_deref(),
            &regions,
            cut,
            json,
            write.as_deref(),
        ),
        Cmd::Render { mesh, render } => render::render(&mesh, &render, None),
        Cmd::Demo { out } => demo::run(&out),
        Cmd::Display {
            mesh,
            render,
            interactive,
        } => display_cmd::run_display(&mesh, &render, &interactive, false),
        Cmd::View {
            mesh,
            render,
            interactive,
        } => display_cmd::run_display(&mesh, &render, &interactive, true),
        Cmd::Wall { command } => wall::run(&command),
    }
}
