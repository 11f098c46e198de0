//! `tessera wall check | rankfile | preview`: inspect a wall layout, place ranks, draw it.

use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::Path;
use wall_config::Wall;

/// The resolved layout as a table and a small text sketch.
pub fn check_text(wall: &Wall) -> String {
    let mut s = String::new();
    let v = wall.viewport;
    let _ = writeln!(
        s,
        "wall viewport {}x{} px, {} tile(s), needs at least {} MPI rank(s)",
        v.w,
        v.h,
        wall.tiles.len(),
        wall.ranks_needed()
    );
    let _ = writeln!(
        s,
        "{:>4}  {:>6} {:>6} {:>6} {:>6}  {:>5}  {:<12} {:>7}  mode",
        "tile", "x", "y", "width", "height", "rank", "host", "monitor"
    );
    for t in &wall.tiles {
        let mode = match (t.fullscreen, t.window) {
            (true, _) | (false, None) => "fullscreen".to_string(),
            (false, Some(w)) => format!("window {}x{}+{}+{}", w.w, w.h, w.x, w.y),
        };
        let _ = writeln!(
            s,
            "{:>4}  {:>6} {:>6} {:>6} {:>6}  {:>5}  {:<12} {:>7}  {}{}",
            t.id,
            t.viewport.x,
            t.viewport.y,
            t.viewport.w,
            t.viewport.h,
            t.display_rank,
            t.host.as_deref().unwrap_or("-"),
            t.monitor
                .map(|m| m.to_string())
                .unwrap_or_else(|| "-".into()),
            mode,
            if t.controller { "  (controller)" } else { "" }
        );
    }
    s.push('\n');
    s.push_str(&sketch(wall, 60));
    s
}

/// A character sketch of the wall, `cols` characters wide: each tile drawn as its id.
fn sketch(wall: &Wall, cols: usize) -> String {
    let v = wall.viewport;
    let sx = v.w as f64 / cols as f64;
    // Terminal cells are about twice as tall as wide.
    let rows = ((v.h as f64 / sx) / 2.0).round().clamp(1.0, 40.0) as usize;
    let sy = v.h as f64 / rows as f64;
    let mut out = String::new();
    for r in 0..rows {
        for c in 0..cols {
            let (px, py) = (
                ((c as f64 + 0.5) * sx) as i64,
                ((r as f64 + 0.5) * sy) as i64,
            );
            let ch = wall
                .tiles
                .iter()
                .find(|t| {
                    px >= t.viewport.x
                        && px < t.viewport.right()
                        && py >= t.viewport.y
                        && py < t.viewport.bottom()
                })
                .map(|t| char::from_digit((t.id % 36) as u32, 36).unwrap_or('#'))
                .unwrap_or(' ');
            out.push(ch);
        }
        out.push('\n');
    }
    out
}

/// An Open MPI rankfile: display ranks on their tiles' hosts, render-only ranks spread round
/// robin over the hosts, slots numbered per host.
pub fn rankfile(wall: &Wall, ranks: usize) -> Result<String> {
    wall.check_world(ranks).map_err(anyhow::Error::msg)?;
    let mut hosts: Vec<String> = wall
        .tiles
        .iter()
        .map(|t| t.host.clone().unwrap_or_else(|| "localhost".into()))
        .collect();
    hosts.sort();
    hosts.dedup();
    let mut slots: std::collections::BTreeMap<String, usize> = Default::default();
    let mut next = 0usize;
    let mut s = String::from(
        "# Open MPI rankfile written by `tessera wall rankfile`; use with mpirun --rankfile FILE\n",
    );
    for rank in 0..ranks {
        let host = match wall.tile_of_rank(rank) {
            Some(t) => t.host.clone().unwrap_or_else(|| "localhost".into()),
            None => {
                let h = hosts[next % hosts.len()].clone();
                next += 1;
                h
            }
        };
        let slot = slots.entry(host.clone()).or_insert(0);
        let _ = writeln!(s, "rank {rank}={host} slot={slot}");
        *slot += 1;
    }
    Ok(s)
}

/// Draw the layout: tiles in colour with their id, rank and host, mullions black.
pub fn preview(wall: &Wall, out: &Path) -> Result<()> {
    const FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
    let bytes = std::fs::read(FONT).with_context(|| {
        format!("cannot read the font {FONT} (install the Debian package fonts-dejavu-core)")
    })?;
    let font = ab_glyph::FontRef::try_from_slice(&bytes)
        .with_context(|| format!("{FONT}: not a TrueType font"))?;
    let v = wall.viewport;
    let scale = (1024.0 / v.w.max(v.h) as f64).min(1.0);
    let (w, h) = (
        ((v.w as f64 * scale).ceil() as u32).max(1),
        ((v.h as f64 * scale).ceil() as u32).max(1),
    );
    let mut img = image::RgbaImage::from_pixel(w, h, image::Rgba([0, 0, 0, 255]));
    for t in &wall.tiles {
        let hue = (t.id as f64 * 0.618_034) % 1.0;
        let [r, g, b] = hsv(hue, 0.35, 0.85);
        let x0 = (t.viewport.x as f64 * scale).round() as u32;
        let y0 = (t.viewport.y as f64 * scale).round() as u32;
        let x1 = ((t.viewport.right() as f64 * scale).round() as u32).min(w);
        let y1 = ((t.viewport.bottom() as f64 * scale).round() as u32).min(h);
        for y in y0..y1 {
            for x in x0..x1 {
                let edge = x == x0 || y == y0 || x + 1 == x1 || y + 1 == y1;
                let c = if edge { [40, 40, 40] } else { [r, g, b] };
                img.put_pixel(x, y, image::Rgba([c[0], c[1], c[2], 255]));
            }
        }
        let size = ((y1 - y0) as f32 / 8.0).clamp(8.0, 28.0);
        let lines = [
            format!("tile {}{}", t.id, if t.controller { " *" } else { "" }),
            format!("rank {}", t.display_rank),
            t.host.clone().unwrap_or_else(|| "localhost".into()),
            format!("{}x{}", t.viewport.w, t.viewport.h),
        ];
        for (i, line) in lines.iter().enumerate() {
            draw_text(
                &mut img,
                &font,
                line,
                x0 as f32 + size * 0.5,
                y0 as f32 + size * (1.3 * i as f32 + 1.4),
                size,
            );
        }
    }
    img.save(out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}

fn draw_text(
    img: &mut image::RgbaImage,
    font: &ab_glyph::FontRef<'_>,
    text: &str,
    x: f32,
    baseline: f32,
    px: f32,
) {
    use ab_glyph::{Font, ScaleFont};
    let sf = font.as_scaled(px);
    let mut pen = x;
    for ch in text.chars() {
        let id = sf.glyph_id(ch);
        let glyph = id.with_scale_and_position(px, ab_glyph::point(pen, baseline));
        pen += sf.h_advance(id);
        if let Some(og) = font.outline_glyph(glyph) {
            let bb = og.px_bounds();
            og.draw(|gx, gy, cov| {
                let (px, py) = (bb.min.x as i64 + gx as i64, bb.min.y as i64 + gy as i64);
                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                    let p = img.get_pixel_mut(px as u32, py as u32);
                    for c in 0..3 {
                        p.0[c] = (p.0[c] as f32 * (1.0 - cov)).round() as u8;
                    }
                }
            });
        }
    }
}

fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    let (r, g, b) = match i as i64 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [
        (r * 255.0).round() as u8,
        (g * 255.0).round() as u8,
        (b * 255.0).round() as u8,
    ]
}

/// `tessera wall …`.
pub fn run(cmd: &crate::cli::WallCmd) -> Result<()> {
    use crate::cli::WallCmd;
    match cmd {
        WallCmd::Check { wall } => {
            let w = wall_config::load(wall)?;
            print!("{}", check_text(&w));
        }
        WallCmd::Rankfile { wall, ranks } => {
            if *ranks == 0 {
                bail!("--ranks must be at least 1");
            }
            let w = wall_config::load(wall)?;
            print!("{}", rankfile(&w, *ranks)?);
        }
        WallCmd::Preview { wall, out } => {
            let w = wall_config::load(wall)?;
            preview(&w, out)?;
            eprintln!("preview: {}", out.display());
        }
    }
    Ok(())
}
