//! The accuracy section (issue 5's accuracy goal): `tessera render` with each native CPU
//! backend (cpu-pt, cpu-ray: `auto` picks one of them) on 1 and 3 ranks, and the CPU reference
//! on 3 ranks, each against the CPU reference on 1 rank, at 800×800, on blunt fin, heated disk
//! and synthetic:30 with a smooth, a sharp-peaked and a near-opaque transfer function and the
//! smooth one with an opaque isosurface inside: PSNR (goal ≥ 40 dB) and max channel error
//! (goal ≤ 8/255) on the RGBA8 result; plus, beyond the goal, the near-opaque function at a
//! tenth of the unit distance. Beside every look without an isosurface, where pvbatch is
//! installed, ParaView 5.11's own picture of the same case — the same transfer function and
//! unit distance, the same camera (the reference's `--save-camera` file) — against the same
//! reference: how far ParaView's projected tetrahedra are from the ground truth that Tessera
//! is held to.
//!
//! The PNGs `tessera` writes are opaque (composited over the background), so a render is made
//! over black and over white and the premultiplied RGBA8 result is rebuilt from the pair
//! ([`Rgba8Image::from_black_and_white`]): RGB from the black one, α from the difference. The
//! reference on 3 ranks (a diagnostic: clipping at the partition boxes and compositing) is
//! rendered over black only and compared on RGB. Everything lands in `bench/tmp/accuracy/`:
//! the transfer functions (`tf-*.toml`), one folder and stats file per render, and a diff PNG
//! per comparison (`<data>-<look>-<backend>-P<ranks>-diff.png`, 16× the largest channel error
//! per pixel). Each case's parameters hold the mean error, the worst pixel, the number of
//! pixels over 8/255, the errors over black and over white, and both frame times.

use crate::bench::{tessera, Case};
use crate::bench_cases::{attempt, data_set, DataSet};
use anyhow::{bail, Context, Result};
use renderer::imagecmp::{compare, count_over, write_diff, Rgba8Image};
use renderer::reference::cases::ISO_FRACTION;
use std::path::{Path, PathBuf};

/// The goal's thresholds and where they come from.
const GOAL_PSNR_DB: f64 = 40.0;
const GOAL_MAX: u8 = 8;
const GOAL: &str = "goal (issue 5)";

/// The goal's transfer functions as `--tf` TOML, in node coordinates 0..1 (`tessera` rescales
/// them to the data range): the same functions as `renderer::reference::scenes::accuracy_tfs`.
const TFS: [(&str, &str); 3] = [
    (
        "smooth",
        "# Cool to Warm, linear opacity ramp (written by cargo xtask bench)\n\
         preset = \"Cool to Warm\"\nopacity = [[0.0, 0.0], [1.0, 1.0]]\n",
    ),
    (
        "sharp",
        "# Viridis, an opacity peak of height 1 and width 10% at 30% (cargo xtask bench)\n\
         preset = \"Viridis\"\n\
         opacity = [[0.0, 0.0], [0.25, 0.0], [0.3, 1.0], [0.35, 0.0], [1.0, 0.0]]\n",
    ),
    (
        "opaque",
        "# Black-Body, opacity 0 to 1 over the first 20% then 1 (cargo xtask bench)\n\
         preset = \"Black-Body Radiation\"\nopacity = [[0.0, 0.0], [0.2, 1.0], [1.0, 1.0]]\n",
    ),
];

/// A look: its name, its transfer function, whether the opaque isosurface is drawn.
type Look = (&'static str, &'static str, bool);

/// The goal's four looks.
const LOOKS: [Look; 4] = [
    ("smooth", "smooth", false),
    ("sharp", "sharp", false),
    ("opaque", "opaque", false),
    ("iso", "smooth", true),
];

/// The camera of every case (as `renderer::reference::cases`): reset, then these moves.
const VIEW: [&str; 4] = ["--azimuth", "30", "--elevation", "20"];

/// One render: the rebuilt RGBA8 image (the black one alone when no white render was made),
/// both opaque PNGs, and the mean frame time of its launches.
struct Shot {
    rgba: Rgba8Image,
    black: Rgba8Image,
    white: Option<Rgba8Image>,
    frame_s: f64,
}

/// What one case renders: data set, look, size.
struct Job<'a> {
    root: &'a Path,
    data: &'a DataSet,
    look: &'static str,
    tf: PathBuf,
    iso: Option<f64>,
    /// Also ParaView's picture of the case ([`paraview_cases`]).
    paraview: bool,
    /// `--unit-distance`, when not ParaView's default.
    unit: Option<f64>,
    size: &'a str,
    dir: PathBuf,
}

impl Job<'_> {
    /// The case's base name, e.g. `synthetic30-iso`.
    fn stem(&self) -> String {
        format!("{}-{}", self.data.label.replace(':', ""), self.look)
    }

    /// Where the reference render on one rank saves its camera (a ParaView `.pvcc`).
    fn camera_file(&self) -> PathBuf {
        self.dir.join(format!("{}-camera.pvcc", self.stem()))
    }

    /// `tessera render` on `np` ranks with `backend` over black, and over white when `alpha`.
    fn shoot(&self, backend: &str, np: usize, alpha: bool) -> Result<Shot> {
        let mut frame_s = 0.0;
        let mut imgs = Vec::with_capacity(2);
        let backgrounds = [("black", "0,0,0"), ("white", "1,1,1")];
        for (bg_name, bg) in &backgrounds[..if alpha { 2 } else { 1 }] {
            let tag = format!("{}-{backend}-P{np}-{bg_name}", self.stem());
            let out = self.dir.join(&tag);
            let stats = self.dir.join(format!("{tag}.json"));
            let mut args: Vec<String> = vec!["render".into()];
            args.extend(self.data.args());
            args.extend(VIEW.map(String::from));
            for (k, v) in [
                ("--size", self.size.to_string()),
                ("--tf", self.tf.display().to_string()),
                ("--backend", backend.to_string()),
                ("--background", bg.to_string()),
                ("--out", out.display().to_string()),
                ("--stats", stats.display().to_string()),
            ] {
                args.extend([k.to_string(), v]);
            }
            if let Some(v) = self.iso {
                args.extend(["--isosurface".to_string(), format!("{v:e}")]);
            }
            if let Some(u) = self.unit {
                args.extend(["--unit-distance".to_string(), format!("{u:e}")]);
            }
            if backend == "reference" && np == 1 && *bg_name == "black" {
                // The view as ParaView reads it, for ParaView's picture of the same case.
                let cam = self.camera_file().display().to_string();
                args.extend(["--save-camera".to_string(), cam]);
            }
            let argv: Vec<&str> = args.iter().map(String::as_str).collect();
            // One retry: an mpirun launch here now and then dies of something else (hwloc's GL
            // plugin probes X display :0 at MPI start-up, and Xlib exits when a display test's
            // Xvfb goes away under it); a second failure is the case's error.
            if let Err(e) = tessera(self.root, np, &argv) {
                eprintln!("bench: {tag}: {e:#}; retrying once");
                tessera(self.root, np, &argv)?;
            }
            frame_s += frame_seconds(&stats)?;
            let png = out.join("wall.png");
            imgs.push(Rgba8Image::read_png(&png).with_context(|| png.display().to_string())?);
        }
        let launches = imgs.len() as f64;
        let white = if alpha { imgs.pop() } else { None };
        let black = imgs.pop().context("no render")?;
        let rgba = match &white {
            Some(w) => Rgba8Image::from_black_and_white(&black, w)
                .with_context(|| format!("{}: {backend} P={np}", self.stem()))?,
            None => black.clone(),
        };
        Ok(Shot {
            rgba,
            black,
            white,
            frame_s: frame_s / launches,
        })
    }
}

/// The first frame's `frame_s` of a `tessera.stats/1` file.
fn frame_seconds(path: &Path) -> Result<f64> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("tessera render wrote no {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    v.get("frames")
        .and_then(|f| f.get(0))
        .and_then(|f| f.get("frame_s"))
        .and_then(serde_json::Value::as_f64)
        .with_context(|| format!("{}: no frames[0].frame_s", path.display()))
}

/// What the cases need to know of a data set, from `tessera info --json`.
struct DataInfo {
    /// The range of the array `tessera render` maps by default (the first point array, else
    /// the first array).
    range: (f64, f64),
    /// ParaView's default opacity unit distance: bounds diagonal / ∛(input cells).
    default_unit: f64,
}

fn data_info(root: &Path, d: &DataSet) -> Result<DataInfo> {
    let mut args = vec!["info".to_string()];
    args.extend(d.args());
    args.push("--json".into());
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let text = tessera(root, 1, &argv)?;
    let v: serde_json::Value =
        serde_json::from_str(&text).context("tessera info --json: not JSON")?;
    let arrays = v
        .get("arrays")
        .and_then(serde_json::Value::as_array)
        .context("tessera info --json: no arrays")?;
    let first = arrays
        .iter()
        .find(|a| a.get("association").and_then(|s| s.as_str()) == Some("point"))
        .or_else(|| arrays.first())
        .with_context(|| format!("{}: no arrays to render", d.label))?;
    let range = pair(first.get("range")).context("tessera info --json: array without range")?;
    if range.0 > range.1 {
        bail!("tessera info --json: bad range {range:?}");
    }
    let bounds = v.get("bounds").and_then(serde_json::Value::as_array);
    let corner = |i: usize| -> Option<[f64; 3]> {
        let c = bounds?.get(i)?.as_array()?;
        Some([
            c.first()?.as_f64()?,
            c.get(1)?.as_f64()?,
            c.get(2)?.as_f64()?,
        ])
    };
    let (lo, hi) = corner(0)
        .zip(corner(1))
        .context("tessera info --json: no bounds")?;
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let cells: f64 = v
        .get("cells")
        .and_then(serde_json::Value::as_object)
        .context("tessera info --json: no cells")?
        .values()
        .filter_map(serde_json::Value::as_f64)
        .sum();
    let default_unit = if cells > 0.0 && diagonal > 0.0 {
        diagonal / cells.cbrt()
    } else {
        1.0
    };
    Ok(DataInfo {
        range,
        default_unit,
    })
}

/// `[a, b]` as numbers.
fn pair(v: Option<&serde_json::Value>) -> Option<(f64, f64)> {
    let a = v?.as_array()?;
    Some((a.first()?.as_f64()?, a.get(1)?.as_f64()?))
}

/// The PSNR and max-error cases of `got` against `want`, with diagnostics as parameters.
fn compare_cases(
    job: &Job<'_>,
    what: &str,
    got: &Shot,
    want: &Shot,
    params: &[(&str, serde_json::Value)],
) -> Result<Vec<Case>> {
    let name = format!("{}-{}", job.stem(), what.replace(" P=", "-P"));
    // Without a white render on either side only RGB over black is compared (the alpha
    // channel of both is then 255).
    let (a, b, what) = match (&got.white, &want.white) {
        (Some(_), Some(_)) => (&got.rgba, &want.rgba, what.to_string()),
        _ => (&got.black, &want.black, format!("{what} (RGB over black)")),
    };
    let st = compare(a, b)?;
    let on_black = compare(&got.black, &want.black)?;
    let on_white = match (&got.white, &want.white) {
        (Some(g), Some(w)) => Some(compare(g, w)?),
        _ => None,
    };
    let over = count_over(a, b, GOAL_MAX)?;
    let diff = job.dir.join(format!("{name}-diff.png"));
    write_diff(a, b, &diff)?;
    let label = format!("accuracy {} {} {what}", job.data.label, job.look);
    let tag = |c: Case| {
        let mut c = c
            .param("data", job.data.label)
            .param("look", job.look)
            .param("size", job.size)
            .param("mean_255", st.mean)
            .param("worst_px", vec![st.worst.0, st.worst.1])
            .param("pixels_over_goal", over)
            .param("psnr_on_black_db", finite(on_black.psnr))
            .param("max_on_black", on_black.max)
            .param("frame_s", got.frame_s)
            .param("reference_frame_s", want.frame_s)
            .param("diff", diff.display().to_string());
        if let Some(w) = &on_white {
            c = c
                .param("psnr_on_white_db", finite(w.psnr))
                .param("max_on_white", w.max);
        }
        if let Some(u) = job.unit {
            c = c.param("unit_distance", u);
        }
        for (k, v) in params {
            c = c.param(k, v.clone());
        }
        c
    };
    eprintln!(
        "bench: {label}: PSNR {:.2} dB, max {}/255, mean {:.3}/255, {over} px over {GOAL_MAX} \
         (worst at {:?}); diff {}",
        st.psnr,
        st.max,
        st.mean,
        st.worst,
        diff.display()
    );
    Ok(vec![
        tag(Case::from_runs(
            format!("{label} PSNR"),
            "dB",
            vec![finite(st.psnr)],
        ))
        .with_reference(GOAL_PSNR_DB, GOAL),
        tag(Case::from_runs(
            format!("{label} max error"),
            "/255",
            vec![f64::from(st.max)],
        ))
        .with_reference(f64::from(GOAL_MAX), GOAL),
    ])
}

/// PSNR of equal images is infinite; JSON has no infinity, so it is reported as 99 dB.
fn finite(psnr: f64) -> f64 {
    psnr.min(99.0)
}

/// Every case of one data set and look: `runs` (backend, ranks, with alpha) against the
/// reference on one rank.
fn look_cases(job: &Job<'_>, runs: &[(&str, usize, bool)]) -> Result<Vec<Case>> {
    let want = job.shoot("reference", 1, true)?;
    let mut out = vec![Case::from_runs(
        format!(
            "accuracy {} {} reference P=1 frame",
            job.data.label, job.look
        ),
        "s",
        vec![want.frame_s],
    )
    .param("data", job.data.label)
    .param("look", job.look)
    .param("size", job.size)];
    for &(backend, np, alpha) in runs {
        let got = job.shoot(backend, np, alpha)?;
        let what = format!("{backend} P={np}");
        let params = [
            ("backend", backend.into()),
            ("ranks", np.into()),
            ("against", "reference P=1".into()),
        ];
        out.extend(compare_cases(job, &what, &got, &want, &params)?);
    }
    if job.paraview {
        out.extend(paraview_cases(job, &want)?);
    }
    Ok(out)
}

/// ParaView 5.11's projected tetrahedra (pvbatch, on 1 and 3 ranks) of the case: the same
/// transfer function (exported as a ParaView preset JSON, rescaled to the data range as
/// `tessera` does) and unit distance, seen through the reference's own camera (its `.pvcc`,
/// loaded by ParaView's reader), against the same reference: RGB over black, as ParaView's
/// PNG is. None of these cases where pvbatch is absent.
fn paraview_cases(job: &Job<'_>, want: &Shot) -> Result<Vec<Case>> {
    let mut scene = crate::bench_paraview::scene(job.root, job.data)?;
    if let Some(u) = job.unit {
        scene.unit_distance = u;
    }
    let mut tf = renderer::TransferFunction::load(&job.tf)?;
    tf.rescale(scene.range.0, scene.range.1);
    let tf_json = job.dir.join(format!("{}-paraview-tf.json", job.stem()));
    std::fs::write(&tf_json, tf.to_paraview_json())
        .with_context(|| format!("cannot write {}", tf_json.display()))?;
    let (w, h) = job
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .with_context(|| format!("size {:?}", job.size))?;
    let cam = job.camera_file();
    let views = crate::bench_paraview::ViewFiles {
        camera: Some(&cam),
        tf: Some(&tf_json),
    };
    let mut out = Vec::new();
    // One rank, and three as the goal's parallel runs (ParaView's own ordered compositing).
    for np in PARAVIEW_RANKS {
        let png = job.dir.join(format!("{}-paraview-P{np}.png", job.stem()));
        let pv =
            crate::bench_paraview::render(job.root, job.data, &scene, np, (w, h), 2, &png, views)?;
        let Some(r) = pv else {
            return Ok(Vec::new());
        };
        let img = Rgba8Image::read_png(&png).with_context(|| png.display().to_string())?;
        let got = Shot {
            rgba: img.clone(),
            black: img,
            white: None,
            frame_s: crate::bench::median(&r.seconds),
        };
        let params = [
            ("backend", "ParaView 5.11 projected tetrahedra".into()),
            ("ranks", np.into()),
            ("against", "reference P=1".into()),
            ("camera", cam.display().to_string().into()),
        ];
        out.extend(compare_cases(
            job,
            &format!("ParaView P={np}"),
            &got,
            want,
            &params,
        )?);
    }
    Ok(out)
}

/// The rank counts ParaView renders each accuracy case on.
const PARAVIEW_RANKS: [usize; 2] = [1, 3];

/// A group of cases: data sets × looks at one size, each look's `runs` (backend, ranks, with
/// alpha) against the reference on one rank, and the unit distance as a fraction of
/// ParaView's default (None: the default itself, as `tessera` picks it).
struct Plan {
    labels: &'static [&'static str],
    looks: &'static [Look],
    size: &'static str,
    runs: &'static [(&'static str, usize, bool)],
    unit_scale: Option<f64>,
}

/// The goal's matrix: both native CPU backends on 1 and 3 ranks (full RGBA8), and the
/// reference on 3 ranks, which isolates clipping at the partition boxes and compositing (RGB
/// over black only, to spare one slow render).
const GOAL_RUNS: [(&str, usize, bool); 5] = [
    ("cpu-pt", 1, true),
    ("cpu-pt", 3, true),
    ("cpu-ray", 1, true),
    ("cpu-ray", 3, true),
    ("reference", 3, false),
];

/// Beyond the goal: the near-opaque function with a unit distance of 1/10 of the default, so
/// that single cells are nearly opaque (where the visibility order and the colour model of a
/// thick segment matter most), on synthetic:30 at 400×400.
const DENSE: [Look; 1] = [("opaque-dense", "opaque", false)];

fn plans(quick: bool) -> Vec<Plan> {
    if quick {
        return vec![Plan {
            labels: &["synthetic:10"],
            looks: &LOOKS[..1],
            size: "128x128",
            runs: &[("cpu-pt", 1, true), ("cpu-ray", 1, true)],
            unit_scale: None,
        }];
    }
    vec![
        Plan {
            labels: &["blunt-fin", "heated-disk", "synthetic:30"],
            looks: &LOOKS,
            size: "800x800",
            runs: &GOAL_RUNS,
            unit_scale: None,
        },
        Plan {
            labels: &["synthetic:30"],
            looks: &DENSE,
            size: "400x400",
            runs: &[("cpu-pt", 1, true), ("cpu-ray", 1, true)],
            unit_scale: Some(0.1),
        },
    ]
}

/// The accuracy cases: the goal's matrix at 800×800 and the dense variant, or (`--quick`)
/// synthetic:10 smooth at 128×128, cpu-pt and cpu-ray on one rank only.
pub fn accuracy(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let dir = root.join("bench/tmp/accuracy");
    let tfs = match write_tfs(&dir) {
        Ok(t) => t,
        Err(e) => {
            out.push(
                Case::failed("accuracy transfer functions", "", format!("{e:#}")).kind("accuracy"),
            );
            return;
        }
    };
    for plan in plans(quick) {
        for &label in plan.labels {
            let d = data_set(root, label);
            let info = match data_info(root, &d) {
                Ok(r) => r,
                Err(e) => {
                    let name = format!("accuracy {label}");
                    out.push(Case::failed(name, "", format!("{e:#}")).kind("accuracy"));
                    continue;
                }
            };
            for &(look, tf, iso) in plan.looks {
                let name = format!("accuracy {label} {look} {}", plan.size);
                attempt(out, "accuracy", &name, || {
                    let tf = tfs
                        .iter()
                        .find(|(n, _)| *n == tf)
                        .map(|(_, p)| p.clone())
                        .with_context(|| format!("no transfer function {tf}"))?;
                    let (lo, hi) = info.range;
                    let job = Job {
                        root,
                        data: &d,
                        look,
                        tf,
                        iso: iso.then_some(lo + ISO_FRACTION * (hi - lo)),
                        // ParaView draws every look without an isosurface beside.
                        paraview: !quick && !iso,
                        unit: plan.unit_scale.map(|k| k * info.default_unit),
                        size: plan.size,
                        dir: dir.clone(),
                    };
                    look_cases(&job, plan.runs)
                });
            }
        }
    }
}

/// Writes [`TFS`] to `dir/tf-<name>.toml`; returns (name, path) pairs.
fn write_tfs(dir: &Path) -> Result<Vec<(&'static str, PathBuf)>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    TFS.iter()
        .map(|&(name, text)| {
            let p = dir.join(format!("tf-{name}.toml"));
            std::fs::write(&p, text).with_context(|| format!("{}", p.display()))?;
            Ok((name, p))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use renderer::reference::scenes::accuracy_tfs;
    use renderer::transfer::TransferFunction;

    /// The files the bench writes are the functions the 128×128 accuracy tests use.
    #[test]
    fn tf_files_match_the_accuracy_tests() {
        let (lo, hi) = (-3.0, 5.0);
        let want = accuracy_tfs(lo, hi);
        for (name, text) in TFS {
            let mut tf = TransferFunction::from_toml(text).unwrap();
            tf.rescale(lo, hi);
            let w = &want.iter().find(|(n, _)| *n == name).unwrap().1;
            for i in 0..=400 {
                let x = lo + (hi - lo) * f64::from(i) / 400.0;
                assert!(
                    (tf.opacity_at(x) - w.opacity_at(x)).abs() < 1e-12,
                    "{name} opacity at {x}"
                );
                let (a, b) = (tf.color_at(x), w.color_at(x));
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() < 1e-12, "{name} colour at {x}");
                }
            }
        }
        assert!(LOOKS.iter().all(|l| TFS.iter().any(|t| t.0 == l.1)));
    }
}
