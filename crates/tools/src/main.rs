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
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => std::process::exit(refused(&e)),
    };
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

/// A command line clap did not take: help and version text (and the help clap shows for a
/// missing subcommand) as clap prints it, an error as one `error:` line; either from the
/// launcher's rank 0 only (every rank gets the same arguments and the same answer). Returns
/// the exit status, clap's (0 for help, 2 for an error).
fn refused(e: &clap::Error) -> i32 {
    use clap::error::ErrorKind;
    if launch::env_rank() == 0 {
        match e.kind() {
            ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                let _ = e.print();
            }
            _ => eprintln!("{}", usage_error_line(e)),
        }
    }
    e.exit_code()
}

/// Clap's message for a refused command line as one line: its first paragraph (what is wrong
/// and, for a bad value, the values the option takes) with its lines joined, then where to
/// look; clap's tips and usage block are left out.
fn usage_error_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let first = text.split("\n\n").next().unwrap_or_default();
    let first = first.trim().strip_prefix("error:").unwrap_or(first).trim();
    // The command that was refused, from clap's usage line ("Usage: tessera render <MESH>").
    let command = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Usage: "))
        .map(|u| {
            let words: Vec<&str> = u
                .split_whitespace()
                .take_while(|w| !w.starts_with(['<', '[', '-']))
                .collect();
            words.join(" ")
        })
        .filter(|c| !c.is_empty())
        .unwrap_or_else(|| "tessera".into());
    geom::one_line(&format!("error: {first} (see `{command} --help`)"))
}

fn run(cli: cli::Cli) -> anyhow::Result<()> {
    use cli::Cmd;
    let single = matches!(
        cli.command,
        Cmd::Info { .. } | Cmd::Generate { .. } | Cmd::Convert { .. } | Cmd::Wall { .. }
    );
    if single && launch::env_world_size() > 1 {
        // Under mpirun a single-process command runs on rank 0; every rank then exits with
        // its outcome (rank 0 prints the error, if any, once).
        let comm = job::start_mpi()?;
        let outcome = if comm::Communicator::rank(&comm) == 0 {
            dispatch(cli).map_err(|e| format!("{e:#}"))
        } else {
            Ok(())
        };
        return job::phase(&comm, outcome);
    }
    dispatch(cli)
}

/// Runs the subcommand (on this rank; the collective ones with every rank).
fn dispatch(cli: cli::Cli) -> anyhow::Result<()> {
    use cli::Cmd;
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
