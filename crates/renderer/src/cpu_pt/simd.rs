//! The real per-pixel body eight samples at a time with AVX2 (run-time detected; the scalar
//! [`super::raster::full_row`] elsewhere).
//!
//! Every lane does exactly the scalar body's operations in the same order — no fused
//! multiply-adds, `min`/`max`/`clamp` with Rust's NaN rules, the table lookups as gathers of
//! the same entries, the same exp polynomial — so the image is bit-for-bit the scalar one (a
//! unit test checks it). Segments the scalar code splits into pieces (large scalar change and
//! optical depth over 0.3) are recomputed lane by lane with the scalar code.

/// Whether this CPU runs the SIMD body.
#[inline]
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The real per-pixel body over one row span, eight samples at a time (AVX2). (An AVX-512
/// build of the same code — 32 registers, mask registers — measured about 15% slower here.)
#[cfg(target_arch = "x86_64")]
pub(super) mod avx2 {
    use super::super::frame::Proj;
    use super::super::raster::{Band, Row, SATURATED};
    use super::super::table::{PreTable, EXP2_POLY, SPLIT_ALPHA};
    use std::arch::x86_64::*;

    type V = __m256;

    #[inline]
    #[target_feature(enable = "avx2")]
    fn splat(x: f32) -> V {
        _mm256_set1_ps(x)
    }

    /// Rust's `x.clamp(lo, hi)`: NaN stays NaN.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn clamp(x: V, lo: V, hi: V) -> V {
        let x = _mm256_blendv_ps(x, lo, _mm256_cmp_ps::<_CMP_LT_OQ>(x, lo));
        _mm256_blendv_ps(x, hi, _mm256_cmp_ps::<_CMP_GT_OQ>(x, hi))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn abs(x: V) -> V {
        _mm256_andnot_ps(splat(-0.0), x)
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn neg(x: V) -> V {
        _mm256_xor_ps(splat(-0.0), x)
    }

    /// `fast_exp_neg` per lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn exp_neg(x: V) -> V {
        let y = _mm256_mul_ps(neg(x), splat(std::f32::consts::LOG2_E));
        let zero = _mm256_cmp_ps::<_CMP_NGE_UQ>(y, splat(-126.0));
        let fi = _mm256_cvttps_epi32(_mm256_sub_ps(y, splat(0.5)));
        let f = _mm256_sub_ps(y, _mm256_cvtepi32_ps(fi));
        let [c1, c2, c3, c4, c5] = EXP2_POLY;
        let mut p = _mm256_mul_ps(f, splat(c5));
        for c in [c4, c3, c2, c1] {
            p = _mm256_mul_ps(f, _mm256_add_ps(splat(c), p));
        }
        let p = _mm256_add_ps(splat(1.0), p);
        let bits = _mm256_slli_epi32::<23>(_mm256_add_epi32(fi, _mm256_set1_epi32(127)));
        _mm256_andnot_ps(zero, _mm256_mul_ps(p, _mm256_castsi256_ps(bits)))
    }

    /// Node index k of x (Rust's `x as usize`, then at most n − 2) and the fraction x − k.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn cell(x: V, last: i32) -> (__m256i, V) {
        let k = _mm256_cvttps_epi32(x);
        let k = _mm256_min_epi32(
            _mm256_max_epi32(k, _mm256_setzero_si256()),
            _mm256_set1_epi32(last),
        );
        (k, _mm256_sub_ps(x, _mm256_cvtepi32_ps(k)))
    }

    /// Linear interpolation of a `[f32; 4]` table at nodes k, k + 1 by f, per channel.
    ///
    /// # Safety
    /// AVX2; every lane's k + 1 indexes `table`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn lerp_gather(table: &[[f32; 4]], k: __m256i, f: V) -> [V; 4] {
        let ptr = table.as_ptr().cast::<f32>();
        let k4 = _mm256_slli_epi32::<2>(k);
        std::array::from_fn(|ch| {
            let i0 = _mm256_add_epi32(k4, _mm256_set1_epi32(ch as i32));
            let i1 = _mm256_add_epi32(i0, _mm256_set1_epi32(4));
            // SAFETY: k ≤ n − 2, so 4k + ch + 4 < 4n (the caller's contract).
            let (a, b) = unsafe {
                (
                    _mm256_i32gather_ps::<4>(ptr, i0),
                    _mm256_i32gather_ps::<4>(ptr, i1),
                )
            };
            _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), f))
        })
    }

    /// `PreTable::base_at` per lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn base_at(t: &PreTable, u: V) -> [V; 4] {
        let x = clamp(_mm256_mul_ps(u, splat(t.scale)), splat(0.0), splat(t.scale));
        let (k, f) = cell(x, t.base.len() as i32 - 2);
        // SAFETY: `cell` clamps k to 0..=n−2.
        unsafe { lerp_gather(&t.base, k, f) }
    }

    /// `PreTable::cum_at` per lane (exact for the lanes of `valid`).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn cum_at(t: &PreTable, u: V, valid: V) -> [V; 4] {
        let x = _mm256_mul_ps(u, splat(t.scale));
        let (k, f) = cell(x, t.cum.len() as i32 - 2);
        // SAFETY: `cell` clamps k to 0..=n−2.
        let mut r = unsafe { lerp_gather(&t.cum, k, f) };
        let is_hi = _mm256_cmp_ps::<_CMP_GE_OQ>(x, splat(t.scale));
        let is_lo = _mm256_cmp_ps::<_CMP_LE_OQ>(x, splat(0.0));
        if _mm256_movemask_ps(_mm256_and_ps(valid, _mm256_or_ps(is_hi, is_lo))) == 0 {
            // Every lane inside the table (the common case): no linear extension.
            return r;
        }
        let s = t.base[0];
        let lo = [
            _mm256_mul_ps(u, splat(s[3])),
            _mm256_mul_ps(_mm256_mul_ps(u, splat(s[0])), splat(s[3])),
            _mm256_mul_ps(_mm256_mul_ps(u, splat(s[1])), splat(s[3])),
            _mm256_mul_ps(_mm256_mul_ps(u, splat(s[2])), splat(s[3])),
        ];
        let last = t.base.len() - 1;
        let (s, c) = (t.base[last], t.cum[last]);
        let d = _mm256_sub_ps(u, splat(1.0));
        let hi = [
            _mm256_add_ps(splat(c[0]), _mm256_mul_ps(d, splat(s[3]))),
            _mm256_add_ps(
                splat(c[1]),
                _mm256_mul_ps(_mm256_mul_ps(d, splat(s[0])), splat(s[3])),
            ),
            _mm256_add_ps(
                splat(c[2]),
                _mm256_mul_ps(_mm256_mul_ps(d, splat(s[1])), splat(s[3])),
            ),
            _mm256_add_ps(
                splat(c[3]),
                _mm256_mul_ps(_mm256_mul_ps(d, splat(s[2])), splat(s[3])),
            ),
        ];
        for ch in 0..4 {
            r[ch] = _mm256_blendv_ps(r[ch], hi[ch], is_hi);
            r[ch] = _mm256_blendv_ps(r[ch], lo[ch], is_lo);
        }
        r
    }

    /// `PreTable::piece` per lane: (r, g, b, α).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn piece(t: &PreTable, a: &[V; 4], b: &[V; 4], du: V, ell: V) -> [V; 4] {
        let dt = _mm256_sub_ps(b[0], a[0]);
        let r = _mm256_div_ps(splat(1.0), _mm256_mul_ps(du, dt));
        let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(abs(r), splat(f32::INFINITY));
        let od = _mm256_mul_ps(
            _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(dt, dt), r), ell),
            splat(t.inv_unit),
        );
        let alpha = _mm256_sub_ps(splat(1.0), exp_neg(_mm256_max_ps(od, splat(0.0))));
        let inv = _mm256_mul_ps(_mm256_mul_ps(du, r), alpha);
        let c = |ch: usize| {
            let v = _mm256_mul_ps(_mm256_sub_ps(b[ch], a[ch]), inv);
            _mm256_and_ps(clamp(v, splat(0.0), alpha), finite)
        };
        [c(1), c(2), c(3), _mm256_and_ps(alpha, finite)]
    }

    /// `PreTable::segment` per lane for the lanes of `valid`: (r, g, b, α).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn segment(t: &PreTable, uf: V, ub: V, ell: V, valid: V) -> [V; 4] {
        let du = _mm256_sub_ps(ub, uf);
        let cells = _mm256_mul_ps(abs(du), splat(t.scale));
        let is_const = _mm256_cmp_ps::<_CMP_LT_OQ>(cells, splat(0.5));
        let linear = _mm256_andnot_ps(is_const, valid);
        let mut out = [_mm256_setzero_ps(); 4];
        if _mm256_movemask_ps(linear) != 0 {
            // SAFETY: AVX2 (the caller's contract).
            let (a, b) = unsafe { (cum_at(t, uf, linear), cum_at(t, ub, linear)) };
            out = piece(t, &a, &b, du, ell);
            // The scalar split test's first half (opacity over SPLIT_ALPHA); the scalar
            // segment decides the rest for those lanes and gives these bits when it keeps one
            // piece.
            let split = _mm256_and_ps(
                linear,
                _mm256_cmp_ps::<_CMP_GT_OQ>(out[3], splat(SPLIT_ALPHA)),
            );
            let bits = _mm256_movemask_ps(split);
            if bits != 0 {
                split_lanes(t, bits, [uf, ub, ell], &mut out);
            }
        }
        if _mm256_movemask_ps(_mm256_and_ps(is_const, valid)) != 0 {
            let u = _mm256_mul_ps(splat(0.5), _mm256_add_ps(uf, ub));
            // SAFETY: AVX2 (the caller's contract).
            let s = unsafe { base_at(t, u) };
            let e = _mm256_mul_ps(_mm256_mul_ps(s[3], ell), splat(t.inv_unit));
            let alpha = _mm256_sub_ps(splat(1.0), exp_neg(e));
            let c = [
                _mm256_mul_ps(s[0], alpha),
                _mm256_mul_ps(s[1], alpha),
                _mm256_mul_ps(s[2], alpha),
                alpha,
            ];
            for ch in 0..4 {
                out[ch] = _mm256_blendv_ps(out[ch], c[ch], is_const);
            }
        }
        out
    }

    /// Eight segments (rows: uf, ub, ell) through [`segment`], all lanes valid.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(test)]
    #[target_feature(enable = "avx2")]
    pub unsafe fn segment_lanes(t: &PreTable, lanes: &[[f32; 8]; 3]) -> [[f32; 8]; 4] {
        // SAFETY: each array holds eight f32; AVX2 per the contract.
        unsafe {
            let [uf, ub, ell] = lanes.map(|l| _mm256_loadu_ps(l.as_ptr()));
            let all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
            let seg = segment(t, uf, ub, ell, all);
            let mut out = [[0.0f32; 8]; 4];
            for (o, s) in out.iter_mut().zip(seg) {
                _mm256_storeu_ps(o.as_mut_ptr(), s);
            }
            out
        }
    }

    /// Lanes `bits` of `out` recomputed by the scalar segment (which splits them into pieces).
    #[cold]
    #[inline(never)]
    fn split_lanes(t: &PreTable, bits: i32, args: [V; 3], out: &mut [V; 4]) {
        let lanes = |v: V| {
            let mut a = [0.0f32; 8];
            // SAFETY: `a` holds eight f32.
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) };
            a
        };
        let [uf, ub, ell] = args.map(lanes);
        let mut o = out.map(lanes);
        for i in (0..8).filter(|i| bits & (1 << i) != 0) {
            let s = t.segment(uf[i], ub[i], ell[i]);
            o[0][i] = s.color[0];
            o[1][i] = s.color[1];
            o[2][i] = s.color[2];
            o[3][i] = s.alpha;
        }
        // SAFETY: each array holds eight f32.
        *out = o.map(|a| unsafe { _mm256_loadu_ps(a.as_ptr()) });
    }

    /// The real body over one row span, eight samples at a time; returns the fragments
    /// composited. A span outside the band's buffers falls back to the scalar body.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub unsafe fn full_row<P: Proj, const K: usize>(
        row: &Row,
        band: &mut Band,
        tab: &PreTable,
        h_near: f32,
    ) -> u64 {
        let n = row.b.saturating_sub(row.a);
        let len_ok = row.b <= band.stop.len()
            && row.b <= band.ray_len.len()
            && band.rgba.iter().all(|p| row.b <= p.len());
        if !len_ok {
            return super::super::raster::full_row::<P, K>(row, band, tab, h_near);
        }
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let one = splat(1.0);
        let mut count = 0u64;
        let mut c = 0usize;
        while c < n {
            let k = row.a + c;
            let left = (n - c).min(8) as i32;
            let inb = _mm256_cmpgt_epi32(_mm256_set1_epi32(left), lane);
            // SAFETY (all loads and stores below): lanes of `inb` are k..k + left ≤ row.b, inside
            // every plane (checked above); masked-off lanes are not accessed.
            let (al, stop) = unsafe {
                (
                    _mm256_maskload_ps(band.rgba[3].as_ptr().add(k), inb),
                    _mm256_maskload_ps(band.stop.as_ptr().add(k), inb),
                )
            };
            let gx = _mm256_add_ps(
                splat(row.x_start),
                _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(c as i32), lane)),
            );
            let face =
                |j: usize| _mm256_add_ps(splat(row.base[j]), _mm256_mul_ps(splat(row.sx[j]), gx));
            let mut hf = splat(h_near);
            for j in 0..K {
                hf = _mm256_min_ps(face(j), hf);
            }
            let mut hb = stop;
            for j in K..4 {
                hb = _mm256_max_ps(face(j), hb);
            }
            let live = _mm256_cmp_ps::<_CMP_NGE_UQ>(al, splat(SATURATED));
            let hit = _mm256_cmp_ps::<_CMP_GT_OQ>(hf, hb);
            let valid = _mm256_and_ps(_mm256_and_ps(live, hit), _mm256_castsi256_ps(inb));
            let bits = _mm256_movemask_ps(valid);
            c += 8;
            if bits == 0 {
                continue;
            }
            count += bits.count_ones() as u64;
            // SAFETY: as above.
            let len = unsafe { _mm256_maskload_ps(band.ray_len.as_ptr().add(k), inb) };
            let (wf, wb) = if P::PERSP {
                let r = _mm256_div_ps(one, _mm256_mul_ps(hf, hb));
                (_mm256_mul_ps(hb, r), _mm256_mul_ps(hf, r))
            } else {
                (neg(hf), neg(hb))
            };
            let ell = _mm256_mul_ps(_mm256_sub_ps(wb, wf), len);
            let uu0 = _mm256_add_ps(splat(row.ua), _mm256_mul_ps(splat(row.u0x), gx));
            let uu1 = _mm256_add_ps(splat(row.ub), _mm256_mul_ps(splat(row.u1x), gx));
            let uf = _mm256_add_ps(uu0, _mm256_mul_ps(wf, uu1));
            let ubk = _mm256_add_ps(uu0, _mm256_mul_ps(wb, uu1));
            // SAFETY: AVX2 is enabled in this function.
            let seg = unsafe { segment(tab, uf, ubk, ell, valid) };
            let tr = _mm256_sub_ps(one, al);
            for (ch, s) in seg.iter().enumerate() {
                let p = band.rgba[ch].as_mut_ptr();
                // SAFETY: as above.
                unsafe {
                    let old = if ch == 3 {
                        al
                    } else {
                        _mm256_maskload_ps(p.add(k), inb)
                    };
                    let new = _mm256_add_ps(old, _mm256_mul_ps(tr, *s));
                    _mm256_maskstore_ps(p.add(k), inb, _mm256_blendv_ps(old, new, valid));
                }
            }
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::super::table::{PreTable, TABLE_SIZE};
    use super::super::{CpuPtBackend, PixelBody, RasterMode};
    use super::*;
    use crate::backend::{Backend, FrameView, Piece};
    use crate::scene::Scene;
    use crate::transfer::{PiecewiseFunction, TransferFunction};
    use geom::camera::Camera;

    /// Cool to Warm with a sharp opacity peak and a near-opaque top: segments of every kind
    /// (constant scalar, linear, split into pieces, outside the range).
    fn sharp_tf() -> TransferFunction {
        let mut tf = TransferFunction::preset("Cool to Warm").unwrap();
        tf.opacity = PiecewiseFunction::from_points(&[
            (0.0, 0.0),
            (0.3, 0.0),
            (0.33, 1.0),
            (0.36, 0.0),
            (0.8, 0.1),
            (1.0, 0.9),
        ]);
        tf
    }

    fn table() -> PreTable {
        PreTable::new(&sharp_tf().bake(TABLE_SIZE), 0.05).unwrap()
    }

    #[test]
    fn simd_segments_match_scalar_bits() {
        if !available() {
            eprintln!("no AVX2: nothing to compare");
            return;
        }
        let t = table();
        let mut state = 7u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut consts, mut splits) = (0, 0);
        for _ in 0..4000 {
            let mut lanes = [[0.0f32; 8]; 3];
            #[allow(clippy::needless_range_loop)]
            for i in 0..8 {
                let uf = next() * 2.0 - 0.5;
                // Mostly short scalar changes, some long ones, some none.
                let du = match i % 4 {
                    0 => 0.0,
                    1 => (next() - 0.5) * 1e-3,
                    2 => (next() - 0.5) * 0.05,
                    _ => (next() - 0.5) * 1.5,
                };
                lanes[0][i] = uf;
                lanes[1][i] = uf + du;
                lanes[2][i] = next() * 0.5;
            }
            // SAFETY: AVX2 checked above.
            let got = unsafe { avx2::segment_lanes(&t, &lanes) };
            for i in 0..8 {
                let (uf, ub, ell) = (lanes[0][i], lanes[1][i], lanes[2][i]);
                let want = t.segment(uf, ub, ell);
                let cells = (ub - uf).abs() * (TABLE_SIZE - 1) as f32;
                consts += (cells < 0.5) as u32;
                splits += (cells >= 0.5 && want.alpha > 0.3 && want.alpha < 0.95) as u32;
                let w = [want.color[0], want.color[1], want.color[2], want.alpha];
                for ch in 0..4 {
                    assert_eq!(
                        got[ch][i].to_bits(),
                        w[ch].to_bits(),
                        "lane {i} channel {ch}: uf {uf} ub {ub} ell {ell}: {} vs {}",
                        got[ch][i],
                        w[ch]
                    );
                }
            }
        }
        assert!(consts > 1000 && splits > 100, "{consts} {splits}");
    }

    fn scene() -> Scene {
        let m = mesh::synthetic::synthetic(7);
        let arr = &m.point_arrays[0];
        let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
        let (lo, hi) = arr.range(None).unwrap();
        let mut tf = sharp_tf();
        tf.rescale(lo, hi);
        Scene {
            piece: Piece::from_mesh(&m, &s).unwrap(),
            opaque: Default::default(),
            tf,
            unit_distance: 0.02,
            volume: true,
            generation: 1,
        }
    }

    fn render(scene: &Scene, view: &FrameView, simd: bool) -> (Vec<[f32; 4]>, u64) {
        let mut b = CpuPtBackend::new();
        b.set_raster_mode(RasterMode {
            body: PixelBody::Full,
            simd,
        });
        let (tiles, _) = b.render(scene, view).unwrap();
        (tiles[0].color.clone(), b.last_stats().fragments)
    }

    #[test]
    fn simd_frames_match_scalar_bits() {
        if !available() {
            eprintln!("no AVX2: nothing to compare");
            return;
        }
        let scene = scene();
        let bounds = geom::Aabb::from_points(
            scene
                .piece
                .points
                .iter()
                .map(|p| geom::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)),
        );
        for parallel in [false, true] {
            let mut cam = Camera {
                parallel,
                ..Camera::default()
            };
            cam.reset(&bounds, 1.0);
            cam.azimuth(30.0);
            cam.elevation(20.0);
            let view = FrameView::single(cam, 97, 83);
            let (a, fa) = render(&scene, &view, true);
            let (b, fb) = render(&scene, &view, false);
            assert_eq!(fa, fb);
            assert!(fa > 2000, "{fa} fragments");
            let lit = a.iter().filter(|p| p[3] > 0.05).count();
            assert!(lit > 500, "{lit} lit pixels");
            for (k, (p, q)) in a.iter().zip(&b).enumerate() {
                assert_eq!(
                    p.map(f32::to_bits),
                    q.map(f32::to_bits),
                    "pixel {k}: {p:?} {q:?}"
                );
            }
        }
    }
}
