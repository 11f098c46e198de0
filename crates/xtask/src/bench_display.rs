//! The interactive display case: `tessera display` on a 2×2 wall of 640×360 tiles, 4 ranks,
//! under `xvfb-run`, driven by a scripted drag with level of detail on; frames/s while the
//! drag lasts (goal: at least 10) and at full quality after it.
//!
//! The figures come from the controller's status line (key `h`), which `tessera display` prints
//! to stderr about once a second as `frame N … lod on (interacting)|full`: each pair of
//! consecutive lines in the same state gives one sample, frames between them over the time
//! between their arrivals. The frame times the lines name give the time to full quality after
//! the last input (the controller's 0.5 s hold, then the reduced frame in flight, then one full
//! frame), and the job's CPU seconds (all ranks, from `/proc/self/stat`'s children times) go
//! with the figures: the machine is shared, so wall-clock rates alone mislead.

use crate::bench::{bin_dir, stderr_gist, Case};
use crate::bench_cases::attempt;
use anyhow::{bail, Context, Result};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::time::Instant;

/// Tile size and grid of the wall.
const TILE: (u32, u32) = (640, 360);

/// How long the controller keeps reduced detail after the last input (display's
/// `INTERACTION_HOLD_S`).
const HOLD_S: f64 = 0.5;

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

/// The frame times (ms) of the lines in state `lod`.
fn frame_ms(lines: &[Status], lod: bool) -> Vec<f64> {
    lines
        .iter()
        .filter(|s| s.lod == lod)
        .map(|s| s.frame_ms)
        .collect()
}

fn median(v: &[f64]) -> f64 {
    crate::bench::Case::from_runs("", "", v.to_vec()).median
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

/// The script: status line on, `drag_s` seconds of a left drag (4 px every 50 ms) from t = 1,
/// then `still_s` seconds without input, then q.
fn script_text(drag_s: f64, still_s: f64) -> String {
    let mut s = String::from("at 0 key h\n");
    let steps = (drag_s / 0.05).round() as usize;
    for k in 0..steps {
        s += &format!("at {:.2} drag left 4 0\n", 1.0 + k as f64 * 0.05);
    }
    s += &format!("at {:.2} key q\n", 1.0 + drag_s + still_s);
    s
}

/// Runs the display job and collects its status lines with their arrival times, and the job's
/// CPU seconds.
fn run_display(
    root: &Path,
    mesh: &str,
    drag_s: f64,
    still_s: f64,
) -> Result<(Vec<Status>, Option<f64>)> {
    let tmp = root.join("bench/tmp");
    let wall = tmp.join("display-wall.toml");
    let script = tmp.join("display-script.txt");
    std::fs::write(&wall, wall_text()).with_context(|| format!("{}", wall.display()))?;
    std::fs::write(&script, script_text(drag_s, still_s))
        .with_context(|| format!("{}", script.display()))?;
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
    let mut lines = Vec::new();
    let mut other = Vec::new();
    if let Some(err) = child.stderr.take() {
        for line in BufReader::new(err).lines() {
            let line = line?;
            match parse_status(&line, t0.elapsed().as_secs_f64()) {
                Some(s) => lines.push(s),
                None => other.push(line),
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
    Ok((lines, cpu))
}

/// Frames/s of `tessera display` on synthetic:40 (quick: synthetic:16), interacting and still.
pub fn display(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let (mesh, drag_s, still_s) = if quick {
        ("synthetic:16", 4.0, 3.0)
    } else {
        ("synthetic:40", 10.0, 9.0)
    };
    let name = format!("display {mesh} 2x2 wall of 640x360 P=4");
    attempt(out, "display", &name, || {
        let (lines, cpu_s) = run_display(root, mesh, drag_s, still_s)?;
        let moving = fps_samples(&lines, true);
        let still = fps_samples(&lines, false);
        if moving.is_empty() {
            bail!("no status lines while interacting ({} lines)", lines.len());
        }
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
        let mut cases = vec![param(Case::from_runs(
            format!("{name}, dragging (LOD)"),
            "frames/s",
            moving,
        ))
        .with_reference(10.0, "goal of issue 9")];
        if !still.is_empty() {
            cases.push(param(Case::from_runs(
                format!("{name}, still (full quality)"),
                "frames/s",
                still,
            )));
        }
        cases.push(param(Case::from_runs(
            format!("{name}, frame time dragging (LOD)"),
            "ms",
            moving_ms.clone(),
        )));
        if !still_ms.is_empty() {
            cases.push(param(Case::from_runs(
                format!("{name}, frame time still (full quality)"),
                "ms",
                still_ms.clone(),
            )));
            // The hold, the reduced frame under way when it ends, then one full frame.
            let to_full = HOLD_S + (median(&moving_ms) + median(&still_ms)) / 1e3;
            cases.push(param(Case::from_runs(
                format!("{name}, full quality after the last input (hold + frames)"),
                "s",
                vec![to_full],
            )));
        }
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
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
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
    fn script_drags_for_the_given_time_then_quits() {
        let s = script_text(1.0, 2.0);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines.len(), 1 + 20 + 1);
        assert_eq!(lines[0], "at 0 key h");
        assert_eq!(lines[1], "at 1.00 drag left 4 0");
        assert_eq!(lines[20], "at 1.95 drag left 4 0");
        assert_eq!(lines[21], "at 4.00 key q");
        assert_eq!(wall_text().matches("[[tile]]").count(), 4);
        assert!(wall_text().contains("viewport = [640, 360, 640, 360]"));
    }
}
