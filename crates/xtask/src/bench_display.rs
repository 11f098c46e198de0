//! The interactive display case: `tessera display` on a 2×2 wall of 640×360 tiles, 4 ranks,
//! under `xvfb-run`, driven by scripted drags with level of detail on; frames/s while a drag
//! lasts (goal: at least 10) and at full quality after it, and the time from the end of each
//! drag to full quality (goal: at most 0.5 s).
//!
//! Each drag is a `press left`, `drag left 4 0` every 50 ms and a `release left` at the time of
//! the last move: one long drag, then a few short ones with still gaps between.
//!
//! The rates come from the controller's status line (key `h`), which `tessera display` prints
//! to stderr about once a second as `frame N … lod on (interacting)|full`: each pair of
//! consecutive lines in the same state gives one sample, frames between them over the time
//! between their arrivals. The time to full quality is measured: with the status line on the
//! controller also prints `detail full: frame N started at S s, presented at T s` for a
//! full-quality frame of a new view, on the script's clock. For a release at script time `r`
//! the first such frame with `S ≥ r` gives one sample `T − r`: the release waits for the poll
//! at the start of the next frame, which then renders at full quality. A release with no such
//! frame before the next release gives none (`measured` of `releases` in the case's params). The job's CPU seconds (all ranks, from `/proc/self/stat`'s
//! children times) go with the figures: the machine is shared, so wall-clock rates alone
//! mislead.

use crate::bench::{bin_dir, stderr_gist, Case};
use crate::bench_cases::attempt;
use anyhow::{bail, Context, Result};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::time::Instant;

/// Tile size and grid of the wall.
const TILE: (u32, u32) = (640, 360);

/// Seconds between scripted drag steps.
const STEP_S: f64 = 0.05;

/// What the script does: one long drag from t = 1, then `short` drags of `short_s` with
/// `gap_s` still before each, then `still_s` still before `q`.
#[derive(Clone, Copy, Debug)]
struct Plan {
    long_s: f64,
    short: usize,
    short_s: f64,
    gap_s: f64,
    still_s: f64,
}

/// One status line: when it arrived (seconds since the start), its frame number, that frame's
/// time and whether the frame was drawn with level of detail.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Status {
    t: f64,
    frame: u64,
    frame_ms: f64,
    lod: bool,
}

/// Parses `frame N  T ms  …  lod on (interacting)` / `… lod full` (None for any other line).
fn parse_status(line: &str, t: f64) -> Option<Status> {
    let rest = line.trim().strip_prefix("frame ")?;
    let mut words = rest.split_whitespace();
    let frame = words.next()?.parse().ok()?;
    let frame_ms = words.next()?.parse().ok()?;
    let lod = match line.rsplit_once(" lod ")?.1.trim() {
        "full" => false,
        s if s.starts_with("on") => true,
        _ => return None,
    };
    Some(Status {
        t,
        frame,
        frame_ms,
        lod,
    })
}

/// A full-quality frame of a new view: when it took its input and when it was presented, in
/// seconds on the script's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Full {
    started: f64,
    presented: f64,
}

/// Parses `detail full: frame N started at S s, presented at T s` (None for any other line,
/// and for `detail reduced: …`).
fn parse_full(line: &str) -> Option<Full> {
    let rest = line.trim().strip_prefix("detail full: frame ")?;
    let (_, times) = rest.split_once(" started at ")?;
    let (s, p) = times.split_once(" s, presented at ")?;
    Some(Full {
        started: s.parse().ok()?,
        presented: p.strip_suffix(" s")?.parse().ok()?,
    })
}

/// For each release time, the first full-quality frame that took its input at or after it (and
/// before the next release; a frame under way when a release comes shows the view before it):
/// (seconds from the release to its start, seconds from the release to its presentation).
fn latencies(releases: &[f64], full: &[Full]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for (k, &r) in releases.iter().enumerate() {
        let next = releases.get(k + 1).copied().unwrap_or(f64::INFINITY);
        if let Some(f) = full.iter().find(|f| f.started >= r && f.started < next) {
            out.push((f.started - r, f.presented - r));
        }
    }
    out
}

/// The frame times (ms) of the lines in state `lod`.
fn frame_ms(lines: &[Status], lod: bool) -> Vec<f64> {
    lines
        .iter()
        .filter(|s| s.lod == lod)
        .map(|s| s.frame_ms)
        .collect()
}

/// CPU seconds (user + system) of this process's waited-for children, from `/proc/self/stat`
/// (fields 16 and 17, in clock ticks of 1/100 s); `None` where it cannot be read.
fn children_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name may hold spaces: the fields start after its closing parenthesis.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    // Field 3 (state) is fields[0], so field n is fields[n - 3].
    let tick = |n: usize| fields.get(n - 3)?.parse::<f64>().ok();
    Some((tick(16)? + tick(17)?) / 100.0)
}

/// Frames/s samples from consecutive status lines that are both `lod`; the first pair of each
/// run is dropped (it may straddle the change of state).
fn fps_samples(lines: &[Status], lod: bool) -> Vec<f64> {
    let mut out = Vec::new();
    let mut first = true;
    for w in lines.windows(2) {
        let (a, b) = (w[0], w[1]);
        if a.lod != lod || b.lod != lod {
            first = true;
            continue;
        }
        if first {
            first = false;
            continue;
        }
        let dt = b.t - a.t;
        if dt > 0.0 && b.frame > a.frame {
            out.push((b.frame - a.frame) as f64 / dt);
        }
    }
    out
}

/// The wall file: four 640×360 windows side by side on one screen, rank i shows tile i.
fn wall_text() -> String {
    let mut s = String::new();
    for i in 0..4u32 {
        let (x, y) = ((i % 2) * TILE.0, (i / 2) * TILE.1);
        s += &format!(
            "[[tile]]\nid = {i}\nviewport = [{x}, {y}, {w}, {h}]\ndisplay_rank = {i}\n\
             window = [{x}, {y}, {w}, {h}]\n\n",
            w = TILE.0,
            h = TILE.1
        );
    }
    s
}

/// Appends one drag from `t0`: press, a 4 px step every [`STEP_S`] for `secs`, and the
/// release with the last step; returns the release time.
fn drag(s: &mut String, t0: f64, secs: f64) -> f64 {
    let steps = ((secs / STEP_S).round() as usize).max(1);
    *s += &format!("at {t0:.2} press left\n");
    for k in 0..steps {
        *s += &format!("at {:.2} drag left 4 0\n", t0 + k as f64 * STEP_S);
    }
    let release = t0 + (steps - 1) as f64 * STEP_S;
    *s += &format!("at {release:.2} release left\n");
    release
}

/// The script (status line on, then the drags of `plan`, then q) and its release times.
fn script_text(plan: &Plan) -> (String, Vec<f64>) {
    let mut s = String::from("at 0 key h\n");
    let mut releases = vec![drag(&mut s, 1.0, plan.long_s)];
    for _ in 0..plan.short {
        let t0 = releases.last().copied().unwrap_or(1.0) + plan.gap_s;
        releases.push(drag(&mut s, t0, plan.short_s));
    }
    let end = releases.last().copied().unwrap_or(1.0) + plan.still_s;
    s += &format!("at {end:.2} key q\n");
    // The times as the script file has them (two decimals).
    let releases = releases
        .iter()
        .map(|r| (r * 100.0).round() / 100.0)
        .collect();
    (s, releases)
}

/// What one display job printed: status lines with their arrival times, the presentation
/// times of full-quality frames after reduced ones, and the job's CPU seconds.
struct Run {
    lines: Vec<Status>,
    full: Vec<Full>,
    cpu_s: Option<f64>,
}

/// Runs the display job and collects its status lines with their arrival times, and the job's
/// CPU seconds.
fn run_display(root: &Path, mesh: &str, script_text: &str) -> Result<Run> {
    let tmp = root.join("bench/tmp");
    let wall = tmp.join("display-wall.toml");
    let script = tmp.join("display-script.txt");
    std::fs::write(&wall, wall_text()).with_context(|| format!("{}", wall.display()))?;
    std::fs::write(&script, script_text).with_context(|| format!("{}", script.display()))?;
    let bin = bin_dir(root).join("tessera");
    let screen = format!("-screen 0 {}x{}x24 -noreset", 2 * TILE.0, 2 * TILE.1);
    let mut cmd = std::process::Command::new("xvfb-run");
    cmd.args(["-a", "-s", &screen]);
    let mpi = crate::mpirun(4);
    cmd.arg(mpi.get_program()).args(mpi.get_args());
    for (k, v) in crate::MPI_ENV {
        cmd.env(k, v);
    }
    cmd.arg(&bin)
        .arg("display")
        .arg(mesh)
        .arg("--wall")
        .arg(&wall)
        .arg("--script")
        .arg(&script)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let cpu0 = children_cpu_s();
    let t0 = Instant::now();
    let mut child = cmd
        .spawn()
        .context("cannot start xvfb-run (apt-get install xvfb)")?;
    let (mut lines, mut full, mut other) = (Vec::new(), Vec::new(), Vec::new());
    if let Some(err) = child.stderr.take() {
        for line in BufReader::new(err).lines() {
            let line = line?;
            if let Some(s) = parse_status(&line, t0.elapsed().as_secs_f64()) {
                lines.push(s);
            } else if let Some(f) = parse_full(&line) {
                full.push(f);
            } else if !line.starts_with("detail ") {
                other.push(line);
            }
        }
    }
    let status = child.wait()?;
    let cpu = children_cpu_s().zip(cpu0).map(|(b, a)| b - a);
    if !status.success() {
        bail!(
            "tessera display on 4 ranks under xvfb-run failed ({status}): {}",
            stderr_gist(other.join("\n").as_bytes())
        );
    }
    Ok(Run {
        lines,
        full,
        cpu_s: cpu,
    })
}

/// Frames/s of `tessera display` on synthetic:40 (quick: synthetic:16), interacting and still,
/// and the time from each drag's release to full quality.
pub fn display(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let (mesh, plan) = if quick {
        let p = Plan {
            long_s: 3.0,
            short: 1,
            short_s: 1.0,
            gap_s: 1.5,
            still_s: 2.5,
        };
        ("synthetic:16", p)
    } else {
        let p = Plan {
            long_s: 10.0,
            short: 4,
            short_s: 1.0,
            gap_s: 2.5,
            still_s: 7.0,
        };
        ("synthetic:40", p)
    };
    let name = format!("display {mesh} 2x2 wall of 640x360 P=4");
    attempt(out, "display", &name, || {
        let (text, releases) = script_text(&plan);
        let Run { lines, full, cpu_s } = run_display(root, mesh, &text)?;
        let moving = fps_samples(&lines, true);
        let still = fps_samples(&lines, false);
        if moving.is_empty() {
            bail!("no status lines while interacting ({} lines)", lines.len());
        }
        let to_full = latencies(&releases, &full);
        if to_full.is_empty() {
            bail!("no full-quality frame after any of the releases at {releases:?}: {full:?}");
        }
        let measured = to_full.len();
        let (to_start, to_full): (Vec<f64>, Vec<f64>) = to_full.into_iter().unzip();
        let first_full: Vec<f64> = to_start
            .iter()
            .zip(&to_full)
            .map(|(s, p)| (p - s) * 1e3)
            .collect();
        let frames = lines.last().map_or(0, |s| s.frame);
        let param = |c: Case| {
            let c = c
                .param("data", mesh)
                .param("ranks", 4)
                .param("tile_w", TILE.0)
                .param("tile_h", TILE.1)
                .param("frames", frames);
            match cpu_s {
                Some(s) => c.param("job_cpu_s", s),
                None => c,
            }
        };
        let (moving_ms, still_ms) = (frame_ms(&lines, true), frame_ms(&lines, false));
        // A still period too short for two intervals between status lines (a slow, loaded run)
        // gives its rate from the still frames' own times, so that the case is always there.
        let (still, still_from) = if still.is_empty() {
            let rates = still_ms
                .iter()
                .filter(|&&m| m > 0.0)
                .map(|m| 1e3 / m)
                .collect();
            (rates, "frame times")
        } else {
            (still, "status intervals")
        };
        let mut cases = vec![param(Case::from_runs(
            format!("{name}, dragging (LOD)"),
            "frames/s",
            moving,
        ))
        .with_reference(10.0, "goal of issue 9")];
        if !still.is_empty() {
            cases.push(
                param(Case::from_runs(
                    format!("{name}, still (full quality)"),
                    "frames/s",
                    still,
                ))
                .param("from", still_from),
            );
        }
        cases.push(param(Case::from_runs(
            format!("{name}, frame time dragging (LOD)"),
            "ms",
            moving_ms,
        )));
        if !still_ms.is_empty() {
            cases.push(param(Case::from_runs(
                format!("{name}, frame time still (full quality)"),
                "ms",
                still_ms,
            )));
        }
        cases.push(
            param(Case::from_runs(
                format!("{name}, full quality after the release (measured)"),
                "s",
                to_full,
            ))
            .param("releases", releases.len())
            .param("measured", measured)
            .with_reference(0.5, "goal of issue 9"),
        );
        // Its two parts: the wait for the frame under way at the release, then the full frame.
        cases.push(param(Case::from_runs(
            format!("{name}, release to the full frame's start"),
            "s",
            to_start,
        )));
        cases.push(param(Case::from_runs(
            format!("{name}, frame time of the first full frame after a release"),
            "ms",
            first_full,
        )));
        Ok(cases)
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_lines_parse_and_give_rates_per_state() {
        let l = |t, frame, lod: &str| {
            parse_status(
                &format!("frame {frame}  85.0 ms  11.8 fps  2.1e6 tets/s  lod {lod}"),
                t,
            )
        };
        assert_eq!(
            l(1.5, 12, "on (interacting)"),
            Some(Status {
                t: 1.5,
                frame: 12,
                frame_ms: 85.0,
                lod: true
            })
        );
        assert_eq!(l(2.0, 3, "full").map(|s| s.lod), Some(false));
        assert_eq!(parse_status("error: something", 1.0), None);
        assert_eq!(parse_status("frame x  lod full", 1.0), None);
        let lines: Vec<Status> = [
            (1.0, 10, "on (interacting)"),
            (2.0, 22, "on (interacting)"),
            (3.0, 34, "on (interacting)"),
            (4.0, 46, "on (interacting)"),
            (5.0, 50, "full"),
            (6.0, 53, "full"),
            (7.0, 56, "full"),
        ]
        .into_iter()
        .filter_map(|(t, f, s)| l(t, f, s))
        .collect();
        // The first pair of each run is dropped: 22→34, 34→46 while moving; 53→56 still.
        assert_eq!(fps_samples(&lines, true), vec![12.0, 12.0]);
        assert_eq!(fps_samples(&lines, false), vec![3.0]);
        assert_eq!(frame_ms(&lines, false), vec![85.0; 3]);
    }

    #[test]
    fn this_process_has_a_children_cpu_time() {
        let before = children_cpu_s().expect("/proc/self/stat");
        // A child that spins a little, waited for.
        let ok = std::process::Command::new("sh")
            .args(["-c", "i=0; while [ $i -lt 200000 ]; do i=$((i+1)); done"])
            .status()
            .map(|s| s.success());
        assert_eq!(ok.ok(), Some(true));
        let after = children_cpu_s().expect("/proc/self/stat");
        assert!(after > before, "{before} -> {after}");
    }

    #[test]
    fn script_presses_drags_and_releases_then_quits() {
        let plan = Plan {
            long_s: 1.0,
            short: 1,
            short_s: 0.5,
            gap_s: 1.5,
            still_s: 2.0,
        };
        let (s, releases) = script_text(&plan);
        let lines: Vec<&str> = s.lines().collect();
        // key h; press, 20 steps, release; press, 10 steps, release; q.
        assert_eq!(lines.len(), 1 + 22 + 12 + 1);
        assert_eq!(lines[0], "at 0 key h");
        assert_eq!(lines[1], "at 1.00 press left");
        assert_eq!(lines[2], "at 1.00 drag left 4 0");
        assert_eq!(lines[21], "at 1.95 drag left 4 0");
        assert_eq!(lines[22], "at 1.95 release left");
        assert_eq!(lines[23], "at 3.45 press left");
        assert_eq!(lines[34], "at 3.90 release left");
        assert_eq!(lines[35], "at 5.90 key q");
        assert_eq!(releases, vec![1.95, 3.9]);
        assert_eq!(wall_text().matches("[[tile]]").count(), 4);
        assert!(wall_text().contains("viewport = [640, 360, 640, 360]"));
    }

    #[test]
    fn full_frames_after_each_release_give_the_latency() {
        assert_eq!(
            parse_full("detail full: frame 120 started at 11.900 s, presented at 12.346 s"),
            Some(Full {
                started: 11.9,
                presented: 12.346
            })
        );
        assert_eq!(
            parse_full("detail reduced: frame 7 started at 0.950 s, presented at 1.000 s"),
            None
        );
        assert_eq!(
            parse_full("detail full: frame 1 started at 1 s, presented at x s"),
            None
        );
        let f = |started, presented| Full { started, presented };
        // The first frame; one after the first release; one that started before the second
        // release (the view before it) and one after; none that started between the third
        // release and the fourth.
        let full = [
            f(0.0, 0.2),
            f(2.1, 2.4),
            f(4.5, 5.2),
            f(5.1, 5.6),
            f(9.5, 9.9),
        ];
        let got = latencies(&[2.0, 5.0, 7.0, 9.0], &full);
        assert_eq!(got.len(), 3);
        let want = [(0.1, 0.4), (0.1, 0.6), (0.5, 0.9)];
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g.0 - w.0).abs() < 1e-9 && (g.1 - w.1).abs() < 1e-9,
                "{got:?}"
            );
        }
    }
}
