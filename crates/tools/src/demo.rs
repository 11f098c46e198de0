//! `tessera demo`: a synthetic volume with an opaque isosurface inside, on a built-in 2x2 wall.

use anyhow::Result;
use clap::Parser;
use std::path::Path;

/// The demo's wall: 2x2 panels of 480x320 with 12-pixel mullions.
pub const WALL: &str =
    "[wall]\ntile_size = [480, 320]\nmullion = [12, 12]\n\n[grid]\ncolumns = 2\nrows = 2\n";

/// Run the demo into `out`.
pub fn run(out: &Path) -> Result<()> {
    let wall = wall_config::parse(WALL, Path::new("built-in demo wall"))?;
    let out_s = out.to_string_lossy().into_owned();
    let args = [
        "tessera",
        "render",
        "synthetic:40",
        "--preset",
        "Plasma",
        "--isosurface",
        "0.62",
        "--unit-distance",
        "0.1",
        "--azimuth",
        "35",
        "--elevation",
        "25",
        "--dolly",
        "1.6",
        "--background",
        "0.05,0.05,0.08",
        "--out",
        &out_s,
    ];
    let cli = crate::cli::Cli::try_parse_from(args)?;
    let crate::cli::Cmd::Render { mesh, render } = cli.command else {
        unreachable!("the demo's arguments parse as render")
    };
    crate::render::render(&mesh, &render, Some(wall))?;
    if crate::launch::env_rank() == 0 {
        println!(
            "demo tiles: {}/tile-0.png .. tile-3.png, whole wall: {}/wall.png",
            out.display(),
            out.display()
        );
    }
    Ok(())
}
