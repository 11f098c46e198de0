//! The opaque pass: triangles z-buffered into a band (in h, nearest wins), clipped at the near
//! plane, with perspective-correct per-vertex colour and the scene's headlight shading
//! ([`crate::scene::shade`], n·v per sample with v towards the eye).

use super::frame::FrameGeom;
use super::lines::h_near_limit;
use super::raster::Band;
use crate::scene::shade;
use geom::Vec3;

/// Z-buffers one triangle (view-space points `p`, RGB colours `c`) into the band.
pub fn raster_triangle(p: &[Vec3; 3], c: &[[f32; 3]; 3], band: &mut Band, fg: &FrameGeom) {
    let normal = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
    if normal == Vec3::ZERO {
        return;
    }
    // Clip at the near plane (perspective: the projection needs w > 0).
    let mut poly = [(Vec3::ZERO, [0.0f32; 3]); 4];
    let mut n = 0;
    for i in 0..3 {
        let (a, ca) = (p[i], c[i]);
        let (b, cb) = (p[(i + 1) % 3], c[(i + 1) % 3]);
        let (wa, wb) = (-a.z, -b.z);
        let ina = fg.parallel || wa >= fg.near;
        let inb = fg.parallel || wb >= fg.near;
        if ina {
            poly[n] = (a, ca);
            n += 1;
        }
        if ina != inb {
            let t = (fg.near - wa) / (wb - wa);
            let col = std::array::from_fn(|k| ca[k] + (cb[k] - ca[k]) * t);
            poly[n] = (a + (b - a) * t, col);
            n += 1;
        }
    }
    for k in 1..n.saturating_sub(1) {
        fill(&[poly[0], poly[k], poly[k + 1]], normal, band, fg);
    }
}

fn fill(v: &[(Vec3, [f32; 3]); 3], normal: Vec3, band: &mut Band, fg: &FrameGeom) {
    let g: [[f32; 2]; 3] = std::array::from_fn(|i| fg.to_grid(v[i].0));
    let h: [f32; 3] = std::array::from_fn(|i| fg.h_of_w(-v[i].0.z));
    let area =
        (g[1][0] - g[0][0]) * (g[2][1] - g[0][1]) - (g[2][0] - g[0][0]) * (g[1][1] - g[0][1]);
    if area.is_nan() || area.abs() <= 1e-12 || !area.is_finite() {
        return;
    }
    let inv_area = 1.0 / area;
    // Perspective-correct attributes: colour·h is affine on the grid, as h is.
    let persp = !fg.parallel;
    let col: [[f32; 3]; 3] = std::array::from_fn(|i| {
        let s = if persp { h[i] } else { 1.0 };
        v[i].1.map(|x| x * s)
    });
    let x0 = g.iter().map(|q| q[0]).fold(f32::INFINITY, f32::min).ceil();
    let x1 = g
        .iter()
        .map(|q| q[0])
        .fold(f32::NEG_INFINITY, f32::max)
        .floor();
    let y0 = g.iter().map(|q| q[1]).fold(f32::INFINITY, f32::min).ceil();
    let y1 = g
        .iter()
        .map(|q| q[1])
        .fold(f32::NEG_INFINITY, f32::max)
        .floor();
    if !(x0 <= x1 && y0 <= y1) {
        return;
    }
    let clampi = |x: f32| x.clamp(-1.0e9, 1.0e9) as i32;
    let (Some((r0, r1)), Some((c0, c1))) = (
        band.rows(clampi(y0), clampi(y1)),
        band.cols(clampi(x0), clampi(x1)),
    ) else {
        return;
    };
    let h_near = h_near_limit(fg);
    // Edge function of edge (a, b) at point q, for the vertex opposite it.
    let edge = |a: [f32; 2], b: [f32; 2], q: [f32; 2]| {
        (b[0] - a[0]) * (q[1] - a[1]) - (q[0] - a[0]) * (b[1] - a[1])
    };
    for r in r0..=r1 {
        let gy = (band.y0 + r as i32) as f32;
        for cc in c0..=c1 {
            let gx = (band.x0 + cc as i32) as f32;
            let q = [gx, gy];
            let l0 = edge(g[1], g[2], q) * inv_area;
            let l1 = edge(g[2], g[0], q) * inv_area;
            let l2 = 1.0 - l0 - l1;
            if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                continue;
            }
            let hh = l0 * h[0] + l1 * h[1] + l2 * h[2];
            let i = r * band.w + cc;
            if hh.is_nan() || hh <= band.stop[i] || hh > h_near {
                continue;
            }
            band.stop[i] = hh;
            let norm = if persp { 1.0 / hh } else { 1.0 };
            let rgb: [f32; 3] = std::array::from_fn(|k| {
                ((l0 * col[0][k] + l1 * col[1][k] + l2 * col[2][k]) * norm).clamp(0.0, 1.0)
            });
            let ndv = if persp {
                -normal.dot(fg.ray_at(gx, gy)) / band.ray_len[i]
            } else {
                normal.z
            };
            let rgb = shade(rgb, ndv);
            band.surface[i] = [rgb[0], rgb[1], rgb[2], 1.0];
        }
    }
}
