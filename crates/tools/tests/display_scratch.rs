//! Scratch: compiles display_cmd.rs against the library until the lead wires it in.
use tools::{cli, job, output, render};
#[path = "../src/display_cmd.rs"]
#[allow(dead_code)]
mod display_cmd;
use clap::Parser;

#[test]
fn scratch_view() {
    let x = display::xvfb::Xvfb::start(320, 240).unwrap();
    std::env::set_var("DISPLAY", &x.display);
    let dir = std::env::temp_dir().join(format!("dscratch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = dir.join("s.txt");
    std::fs::write(&s, "at 0.0 drag left 10 0\nat 0.3 key h\nat 1.5 key q\n").unwrap();
    let c = cli::Cli::try_parse_from(["tessera", "view", "synthetic:8", "--size", "160x120", "--script", s.to_str().unwrap()]).unwrap();
    let cli::Cmd::View { mesh, render, interactive } = c.command else { panic!() };
    let t = std::time::Instant::now();
    let r = comm::threads::run(1, |comm| display_cmd::run_on(comm, &mesh, &render, &interactive).map_err(|e| format!("{e:#}")));
    eprintln!("{:?} in {:?}", r[0].as_ref().map_err(|_| "panic"), t.elapsed());
    assert!(matches!(r[0], Ok(Ok(()))));
    let _ = (job::start_mpi, output::to_rgba8, render::render);
}
