//! Self-checking MPI program for the whole pipeline: under `mpirun -np P` it renders every
//! case on all P ranks and on rank 0 alone (a one-rank sub-communicator), and requires the
//! stitched walls to agree within 2/255 max channel error and 0.2/255 mean. Diff images of
//! failures go to `--check-out DIR` (default `target/pipeline-check`).

use anyhow::Result;
use clap::Parser;
use comm::Communicator;
use tools::cli::{Cli, Cmd};

/// A case: its name and render arguments.
struct Case {
    name: String,
    args: Vec<String>,
}

/// How close a case must come to its group's reference image.
#[derive(Clone, Copy)]
enum Tol {
    /// P ranks against one: max 2/255, mean under 0.2/255.
    SameImage,
    /// A fast backend against the CPU reference integrator: max 8/255, PSNR at least 40 dB.
    Accuracy,
}

/// Cases that share one reference image, rendered on rank 0 alone with `reference` arguments.
struct Group {
    cases: Vec<Case>,
    reference: Vec<String>,
    tol: Tol,
}

const WALL_2X2: &str =
    "[wall]\ntile_size = [120, 100]\nmullion = [8, 6]\n\n[grid]\ncolumns = 2\nrows = 2\n";
/// The 2x2 wall's whole viewport, rendered as one tile for its reference.
const WALL_2X2_SIZE: &str = "248x206";

/// The command line: `pipeline_check [MESH] [--iso V] [--full] [--check-out DIR] [-- RENDER ARGS...]`.
struct Opts {
    mesh: String,
    iso: String,
    full: bool,
    extra: Vec<String>,
    out_dir: Option<String>,
}

fn opts() -> Opts {
    let mut o = Opts {
        mesh: "synthetic:20".into(),
        iso: "0.75".into(),
        full: false,
        extra: Vec::new(),
        out_dir: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--full" => o.full = true,
            "--iso" => o.iso = args.next().unwrap_or_default(),
            "--check-out" => o.out_dir = args.next(),
            "--" => o.extra.extend(args.by_ref()),
            _ => o.mesh = a,
        }
    }
    o
}

fn cases(o: &Opts) -> Vec<Group> {
    let (mesh, full) = (o.mesh.as_str(), o.full);
    let iso = o.iso.as_str();
    let looks: [(&str, &[&str]); 3] = [
        ("over", &[]),
        ("over+iso", &["--isosurface", iso]),
        (
            "z+iso",
            &["--mode", "z", "--volume", "off", "--isosurface", iso],
        ),
    ];
    let walls: [(&str, &[&str]); 2] = [
        ("1 tile", &["--size", "256x256"]),
        ("2x2 wall", &["--wall", "@2x2"]),
    ];
    let strategies = ["sequential", "direct", "reduce"];
    let si = ["auto", "direct", "bswap", "bswap-fold", "radixk", "tree"];
    let mut groups = Vec::new();
    for (wname, wargs) in walls {
        for (lname, largs) in looks {
            let mut base: Vec<String> = [mesh, "--azimuth", "30", "--elevation", "20"]
                .iter()
                .chain(wargs)
                .chain(largs)
                .map(|s| s.to_string())
                .collect();
            base.extend(o.extra.iter().cloned());
            let mut v = Vec::new();
            for st in strategies {
                for s in si {
                    // Every single-image strategy with every multi-tile strategy on the main
                    // look; the others sample the grid (the renderer part is the same).
                    if !full && lname != "over" && !(s == "auto" || st == "reduce") {
                        continue;
                    }
                    let mut args = base.clone();
                    args.extend(["--strategy", st, "--si-strategy", s].map(String::from));
                    v.push(Case {
                        name: format!("{wname} {lname} {st}/{s}"),
                        args,
                    });
                }
            }
            // The reference: the wall's whole viewport as one tile (mullions cut out later).
            let reference = v[0]
                .args
                .iter()
                .map(|a| match a.as_str() {
                    "--wall" => "--size".to_string(),
                    "@2x2" => WALL_2X2_SIZE.to_string(),
                    _ => a.clone(),
                })
                .collect();
            groups.push(Group {
                cases: v,
                reference,
                tol: Tol::SameImage,
            });
        }
    }
    // End to end against the CPU reference at 128x128 (the renderer's accuracy goal).
    for (lname, largs) in [("smooth", &[][..]), ("iso", &["--isosurface", iso][..])] {
        let mut args: Vec<String> = [
            mesh,
            "--azimuth",
            "30",
            "--elevation",
            "20",
            "--size",
            "128x128",
        ]
        .iter()
        .chain(largs)
        .map(|s| s.to_string())
        .collect();
        args.extend(o.extra.iter().cloned());
        let mut reference = args.clone();
        reference.extend(["--backend", "reference"].map(String::from));
        let name = format!("128x128 {lname} vs reference");
        groups.push(Group {
            cases: vec![Case { name, args }],
            reference,
            tol: Tol::Accuracy,
        });
    }
    groups
}

fn parse(args: &[String], wall_file: &std::path::Path) -> Result<(String, tools::cli::RenderArgs)> {
    let mut argv = vec!["tessera".to_string(), "render".to_string()];
    argv.extend(args.iter().map(|a| {
        if a == "@2x2" {
            wall_file.display().to_string()
        } else {
            a.clone()
        }
    }));
    match Cli::try_parse_from(&argv)?.command {
        Cmd::Render { mesh, render } => Ok((mesh, render)),
        _ => anyhow::bail!("not a render command"),
    }
}

/// (max, mean, PSNR in dB) of the channel differences, in 1/255 units.
fn diff(a: &[u8], b: &[u8]) -> (u8, f64, f64) {
    let mut max = 0u8;
    let (mut sum, mut sq) = (0u64, 0u64);
    for (x, y) in a.iter().zip(b) {
        let d = x.abs_diff(*y);
        max = max.max(d);
        sum += d as u64;
        sq += (d as u64) * (d as u64);
    }
    let n = a.len().max(1) as f64;
    let mse = sq as f64 / n;
    let psnr = if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    };
    (max, sum as f64 / n, psnr)
}

/// Black out what no tile of `wall` covers (the mullion strips) in an RGBA8 wall image.
fn cut_mullions(wall: &wall_config::Wall, img: &mut [u8]) {
    let w = wall.viewport.w;
    for (i, px) in img.chunks_exact_mut(4).enumerate() {
        let (x, y) = (i as i64 % w, i as i64 / w);
        if !wall
            .tiles
            .iter()
            .any(|t| t.viewport.contains_rect(&geom::Rect::new(x, y, 1, 1)))
        {
            px.copy_from_slice(&[0, 0, 0, 255]);
        }
    }
}

fn main() {
    let world = match tools::job::start_mpi() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("pipeline_check: {e:#}");
            std::process::exit(2);
        }
    };
    // Any error here is local to one rank: abort the job rather than leave the others waiting.
    match run(&world) {
        Ok(0) => {}
        Ok(_) => {
            drop(world);
            std::process::exit(1)
        }
        Err(e) => {
            eprintln!("pipeline_check: rank {}: {e:#}", world.rank());
            world.abort(2)
        }
    }
}

fn run(world: &comm::mpi_comm::MpiComm) -> Result<u64> {
    let comm: &dyn Communicator = world;
    let o = opts();
    let out_dir = std::path::PathBuf::from(
        o.out_dir
            .clone()
            .unwrap_or_else(|| "target/pipeline-check".into()),
    );
    std::fs::create_dir_all(&out_dir)?;
    let wall_file = out_dir.join(format!("wall-2x2-{}.toml", comm.rank()));
    std::fs::write(&wall_file, WALL_2X2)?;
    let (mut passed, mut failed) = (0usize, Vec::new());
    let wall = wall_config::parse(WALL_2X2, &wall_file)?;
    for group in cases(&o) {
        let cases = &group.cases;
        let on_wall = cases[0].args.iter().any(|a| a == "@2x2");
        if on_wall && comm.size() < wall.tiles.len() {
            continue; // a rank displays at most one tile
        }
        // The one-rank reference of this group, on rank 0: the wall's whole viewport as one
        // tile with the mullion strips cut out.
        let solo = comm.split((comm.rank() == 0).then_some(0), 0)?;
        let reference = match &solo {
            Some(c) => {
                let args = &group.reference;
                let (m, a) = parse(args, &wall_file)?;
                let mut r = tools::render::run_pipeline(c.as_ref(), &m, &a, None, true)?.wall;
                if let (true, Some((_, _, img))) = (on_wall, r.as_mut()) {
                    cut_mullions(&wall, img);
                }
                r
            }
            None => None,
        };
        for case in cases {
            let (m, a) = parse(&case.args, &wall_file)?;
            let out = tools::render::run_pipeline(comm, &m, &a, None, true)?;
            if let (Some((w, h, img)), Some((_, _, r))) = (&out.wall, &reference) {
                let (max, mean, psnr) = diff(img, r);
                let ok = match group.tol {
                    Tol::SameImage => max <= 2 && mean < 0.2,
                    Tol::Accuracy => max <= 8 && psnr >= 40.0,
                };
                if ok {
                    passed += 1;
                } else {
                    let slug: String = case
                        .name
                        .chars()
                        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                        .collect();
                    let d: Vec<u8> = img
                        .chunks(4)
                        .zip(r.chunks(4))
                        .flat_map(|(p, q)| {
                            let m = (0..3)
                                .map(|k| p[k].abs_diff(q[k]))
                                .max()
                                .unwrap_or(0)
                                .saturating_mul(16);
                            [m, m, m, 255]
                        })
                        .collect();
                    tools::output::write_png(&out_dir.join(format!("{slug}.diff.png")), *w, *h, d)?;
                    tools::output::write_png(
                        &out_dir.join(format!("{slug}.png")),
                        *w,
                        *h,
                        img.clone(),
                    )?;
                    tools::output::write_png(
                        &out_dir.join(format!("{slug}.ref.png")),
                        *w,
                        *h,
                        r.clone(),
                    )?;
                    failed.push(format!(
                        "{}: max {max}/255, mean {mean:.3}/255, PSNR {psnr:.1} dB",
                        case.name
                    ));
                }
            }
        }
    }
    if comm.rank() == 0 {
        for f in &failed {
            eprintln!("FAIL {f}");
        }
        println!(
            "pipeline_check on {} ranks: {passed} passed, {} failed",
            comm.size(),
            failed.len()
        );
    }
    let mut bad = [failed.len() as u64];
    comm.allreduce_u64(&mut bad, comm::ReduceOp::Max)?;
    Ok(bad[0])
}
