//! Output files: the `--out` folder guard (only Tessera's own files are ever replaced), tile
//! and wall PNGs (RGBA8, straight alpha) and the stitched wall.

use anyhow::{bail, Context, Result};
use geom::Rect;
use std::collections::BTreeSet;
use std::path::Path;

/// The file in an output folder that lists what Tessera wrote there.
pub const MANIFEST: &str = ".tessera-outputs";

/// The names a render writes into its output folder.
pub fn output_names(tile_ids: &[usize]) -> Vec<String> {
    let mut v: Vec<String> = tile_ids.iter().map(|id| format!("tile-{id}.png")).collect();
    v.push("wall.png".into());
    v
}

/// Prepare `dir` for `names` (rank 0, before rendering): create it, refuse if any of the files
/// exists without being listed in the manifest, then record the names in the manifest.
pub fn prepare_dir(dir: &Path, names: &[String]) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let manifest = dir.join(MANIFEST);
    let mut ours: BTreeSet<String> = match std::fs::read_to_string(&manifest) {
        Ok(t) => t.lines().map(str::to_string).collect(),
        Err(_) => BTreeSet::new(),
    };
    for n in names {
        let p = dir.join(n);
        if p.exists() && !ours.contains(n) {
            bail!("{}: exists and was not written by tessera; refusing to replace it (choose another --out)", p.display());
        }
    }
    ours.extend(names.iter().cloned());
    let text: String = ours.iter().map(|n| format!("{n}\n")).collect();
    std::fs::write(&manifest, text)
        .with_context(|| format!("cannot write to the output folder {}", dir.display()))?;
    Ok(())
}

/// Premultiplied RGBA f32 to straight-alpha RGBA8.
pub fn to_rgba8(px: &[[f32; 4]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(px.len() * 4);
    for p in px {
        let a = p[3].clamp(0.0, 1.0);
        let un = |c: f32| {
            if a > 0.0 {
                (c / a).clamp(0.0, 1.0)
            } else {
                0.0
            }
        };
        out.extend([un(p[0]), un(p[1]), un(p[2]), a].map(|c| (c * 255.0).round() as u8));
    }
    out
}

/// Write an RGBA8 image of `w × h`.
pub fn write_png(path: &Path, w: u32, h: u32, rgba: Vec<u8>) -> Result<()> {
    let img = image::RgbaImage::from_raw(w, h, rgba)
        .with_context(|| format!("{}: pixel count does not match {w}x{h}", path.display()))?;
    img.save(path)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Stitch tiles (RGBA8 each, at its viewport) into the wall viewport; mullions stay black.
pub fn stitch(wall: Rect, tiles: &[(Rect, Vec<u8>)]) -> Vec<u8> {
    let (ww, wh) = (wall.w as usize, wall.h as usize);
    let mut out = vec![0u8; ww * wh * 4];
    for px in out.chunks_exact_mut(4) {
        px[3] = 255;
    }
    for (r, rgba) in tiles {
        for y in 0..r.h as usize {
            let (wy, wx) = (
                r.y as usize - wall.y as usize + y,
                r.x as usize - wall.x as usize,
            );
            if wy >= wh {
                break;
            }
            let row = &rgba[y * r.w as usize * 4..(y + 1) * r.w as usize * 4];
            let n = (r.w as usize).min(ww.saturating_sub(wx));
            out[(wy * ww + wx) * 4..(wy * ww + wx + n) * 4].copy_from_slice(&row[..n * 4]);
        }
    }
    out
}
