//! The real per-pixel body eight samples at a time with AVX2 (run-time detected; the scalar
//! [`super::raster::full_row`] elsewhere). A tet's row spans are packed into vectors of up
//! to two runs of consecutive samples ([`super::raster::Chunk`]): a vector takes the start of
//! a run into the lanes it has left, whole vectors take the rest, so the short rows of small
//! tets (4.8 samples on average at 800×800 for a million tets) fill 80% of the lanes.
//!
//! Every lane does exactly the scalar body's operations in the same order — no fused
//! multiply-adds, `min`/`max` with Rust's NaN rules and `clamp` with x86's
//! ([`super::table::clamp_ps`]), the table lookups reading the same entries (two 16-byte
//! loads per lane and a transpose, cheaper here than gathers), the same exp polynomial — so
//! the image is bit-for-bit the scalar one (a unit test checks it). Lanes of a constant and
//! of a varying scalar share one table lookup (the base table for the first, the cumulative
//! one for the second) and one exp; a vector with no constant lane (most of them on coarse
//! meshes, whose segments cross many table cells) skips the constant lanes' blends. Segments
//! the scalar code splits into pieces (large scalar change and optical depth over 0.3) are
//! recomputed lane by lane with the scalar code. A vector holding one run of eight samples
//! (most of them for tets covering many samples) loads and stores the band's planes whole,
//! without lane masks.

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
pub(crate) mod avx2 {
    use super::super::frame::Proj;
    use super::super::raster::{self, Band, Chunk, SATURATED, SPAN_EPS};
    use super::super::table::{PreTable, EXP2_POLY, SPLIT_ALPHA};
    use super::super::tet::TetRaster;
    use std::arch::x86_64::*;

    type V = __m256;

    /// Vectors gathered per tet before [`full_packs`] runs over them.
    const PACKS: usize = 8;

    #[inline]
    #[target_feature(enable = "avx2")]
    fn splat(x: f32) -> V {
        _mm256_set1_ps(x)
    }

    /// `table::clamp_ps` per lane: `min(max(x, lo), hi)`, a NaN x gives lo.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn clamp(x: V, lo: V, hi: V) -> V {
        _mm256_min_ps(_mm256_max_ps(x, lo), hi)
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
    /// The nodes are read as two 16-byte loads per lane and transposed (lanes i and i + 4
    /// share a register, one per 128-bit half): the same values as eight gathers, at about half
    /// their cost here.
    ///
    /// # Safety
    /// AVX2; every lane's k + 1 indexes `table`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn lerp_nodes(table: &[[f32; 4]], k: __m256i, f: V) -> [V; 4] {
        let ptr = table.as_ptr().cast::<f32>();
        let mut idx = [0u32; 8];
        // SAFETY: `idx` holds eight u32. (0 ≤ k < table.len(), so 4k fits.)
        unsafe { _mm256_storeu_si256(idx.as_mut_ptr().cast(), _mm256_slli_epi32::<2>(k)) };
        // One store and eight loads (the load ports have room) rather than the extracts the
        // compiler would make of plain reads (they compete with the transposes' shuffles).
        // SAFETY: each pointer is to one element of `idx`, initialized and aligned.
        let at: [usize; 8] =
            std::array::from_fn(|i| unsafe { std::ptr::read_volatile(&idx[i]) } as usize);
        // SAFETY: k ≥ 0 and k + 1 < table.len() (the caller's contract): nodes k and k + 1 of
        // every lane are inside the table.
        let (a, b) = unsafe { (transpose4(ptr, at), transpose4(ptr.add(4), at)) };
        let mut r = [_mm256_setzero_ps(); 4];
        for ch in 0..4 {
            r[ch] = _mm256_add_ps(a[ch], _mm256_mul_ps(_mm256_sub_ps(b[ch], a[ch]), f));
        }
        r
    }

    /// Channel c of the four floats at `ptr + at[i]`, lane i, for c = 0..4.
    ///
    /// # Safety
    /// AVX2; the 16 bytes at each `ptr + at[i]` are readable.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn transpose4(ptr: *const f32, at: [usize; 8]) -> [V; 4] {
        // Lanes i (low half) and i + 4 (high half) of one register.
        // SAFETY: the caller's contract.
        let (n0, n1, n2, n3) = unsafe {
            (
                _mm256_loadu2_m128(ptr.add(at[4]), ptr.add(at[0])),
                _mm256_loadu2_m128(ptr.add(at[5]), ptr.add(at[1])),
                _mm256_loadu2_m128(ptr.add(at[6]), ptr.add(at[2])),
                _mm256_loadu2_m128(ptr.add(at[7]), ptr.add(at[3])),
            )
        };
        let (t0, t1) = (_mm256_unpacklo_ps(n0, n1), _mm256_unpacklo_ps(n2, n3));
        let (t2, t3) = (_mm256_unpackhi_ps(n0, n1), _mm256_unpackhi_ps(n2, n3));
        [
            _mm256_shuffle_ps::<0x44>(t0, t1),
            _mm256_shuffle_ps::<0xEE>(t0, t1),
            _mm256_shuffle_ps::<0x44>(t2, t3),
            _mm256_shuffle_ps::<0xEE>(t2, t3),
        ]
    }

    /// `PreTable::cum_at`'s linear extension outside 0..1 on the lanes of `valid` whose
    /// x = u·scale is out of range; `r` is the lookup inside the table.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn extend_cum(t: &PreTable, u: V, x: V, valid: V, mut r: [V; 4]) -> [V; 4] {
        let is_hi = _mm256_cmp_ps::<_CMP_GE_OQ>(x, splat(t.scale));
        let is_lo = _mm256_cmp_ps::<_CMP_LE_OQ>(x, splat(0.0));
        if _mm256_movemask_ps(_mm256_and_ps(valid, _mm256_or_ps(is_hi, is_lo))) == 0 {
            // Every lane inside the table (the common case): no linear extension.
            return r;
        }
        let s = t.base()[0];
        let lo = [
            _mm256_mul_ps(u, splat(s[3])),
            _mm256_mul_ps(_mm256_mul_ps(u, splat(s[0])), splat(s[3])),
            _mm256_mul_ps(_mm256_mul_ps(u, splat(s[1])), splat(s[3])),
            _mm256_mul_ps(_mm256_mul_ps(u, splat(s[2])), splat(s[3])),
        ];
        let last = t.len() - 1;
        let (s, c) = (t.base()[last], t.cum()[last]);
        let d = _mm256_sub_ps(u, splat(1.0));
        let mut hi = [_mm256_add_ps(splat(c[0]), _mm256_mul_ps(d, splat(s[3]))); 4];
        for ch in 1..4 {
            let slope = _mm256_mul_ps(_mm256_mul_ps(d, splat(s[ch - 1])), splat(s[3]));
            hi[ch] = _mm256_add_ps(splat(c[ch]), slope);
        }
        for ch in 0..4 {
            r[ch] = _mm256_blendv_ps(r[ch], hi[ch], is_hi);
            r[ch] = _mm256_blendv_ps(r[ch], lo[ch], is_lo);
        }
        r
    }

    /// `PreTable::cum_at` per lane (exact for the lanes of `valid`).
    ///
    /// # Safety
    /// AVX2 (always inlined into [`segment`], like it without a target feature of its own).
    #[inline(always)]
    unsafe fn cum_at(t: &PreTable, u: V, valid: V) -> [V; 4] {
        // SAFETY: AVX2 (the contract); `cell` clamps k to 0..=n−2: k + n + 1 < 2n.
        unsafe {
            let n = t.len() as i32;
            let x = _mm256_mul_ps(u, splat(t.scale));
            let (k, f) = cell(x, n - 2);
            let r = lerp_nodes(t.nodes(), _mm256_add_epi32(k, _mm256_set1_epi32(n)), f);
            extend_cum(t, u, x, valid, r)
        }
    }

    /// `PreTable::segment` per lane for the lanes of `valid`: (r, g, b, α). One table lookup
    /// serves both kinds of lane — the base table at the midpoint for a (nearly) constant
    /// scalar, the cumulative table at u_f otherwise — and one exp both opacities.
    ///
    /// # Safety
    /// The CPU must have AVX2. (Always inlined, without its own target feature — a function
    /// with one cannot be — so that its caller's vectors stay in registers; its callers
    /// enable AVX2.)
    #[inline(always)]
    pub(crate) unsafe fn segment(t: &PreTable, uf: V, ub: V, ell: V, valid: V) -> [V; 4] {
        // SAFETY: AVX2 (this function's contract), for the intrinsics and helpers below.
        unsafe {
            let n = t.len() as i32;
            let scale = splat(t.scale);
            let du = _mm256_sub_ps(ub, uf);
            let cells = _mm256_mul_ps(abs(du), scale);
            let is_const = _mm256_cmp_ps::<_CMP_LT_OQ>(cells, splat(0.5));
            let xf = _mm256_mul_ps(uf, scale);
            if _mm256_movemask_ps(_mm256_and_ps(is_const, valid)) == 0 {
                // Every valid lane linear (most of a coarse mesh's segments): the general
                // path's results on them without the constant lanes' blends.
                let (k, f) = cell(xf, n - 2);
                let first = lerp_nodes(t.nodes(), _mm256_add_epi32(k, _mm256_set1_epi32(n)), f);
                let a = extend_cum(t, uf, xf, valid, first);
                let b = cum_at(t, ub, valid);
                let (_, out) = linear_pieces(t, &a, &b, du, ell, None);
                return split_check(t, valid, [uf, ub, ell], out);
            }
            let linear = _mm256_andnot_ps(is_const, valid);
            let mid = _mm256_mul_ps(splat(0.5), _mm256_add_ps(uf, ub));
            let xc = clamp(_mm256_mul_ps(mid, scale), splat(0.0), scale);
            let (k, f) = cell(_mm256_blendv_ps(xf, xc, is_const), n - 2);
            // Linear lanes read the cumulative table, n nodes on.
            let k = _mm256_add_epi32(
                k,
                _mm256_andnot_si256(_mm256_castps_si256(is_const), _mm256_set1_epi32(n)),
            );
            // `cell` clamps k to 0..=n−2, so k + 1 < 2n (`lerp_nodes`' contract).
            let first = lerp_nodes(t.nodes(), k, f);
            // The constant lanes' optical depth (the base opacity at the midpoint).
            let e = _mm256_mul_ps(_mm256_mul_ps(first[3], ell), splat(t.inv_unit));
            if _mm256_movemask_ps(linear) == 0 {
                let alpha = _mm256_sub_ps(splat(1.0), exp_neg(e));
                return [
                    _mm256_mul_ps(first[0], alpha),
                    _mm256_mul_ps(first[1], alpha),
                    _mm256_mul_ps(first[2], alpha),
                    alpha,
                ];
            }
            let a = extend_cum(t, uf, xf, linear, first);
            let b = cum_at(t, ub, linear);
            let (alpha, mut out) = linear_pieces(t, &a, &b, du, ell, Some((is_const, e)));
            for ch in 0..3 {
                out[ch] = _mm256_blendv_ps(out[ch], _mm256_mul_ps(first[ch], alpha), is_const);
            }
            split_check(t, linear, [uf, ub, ell], out)
        }
    }

    /// `PreTable::piece_od` per lane from the cumulative values `a` (front) and `b` (back):
    /// the opacity (unmasked) and the (r, g, b, α) of the linear lanes (zero where not
    /// finite). With `mixed` = (constant lanes, their optical depth), the opacity of those
    /// lanes comes from that depth (one exp for both kinds) and α of the result is theirs
    /// unmasked.
    ///
    /// # Safety
    /// AVX2 (always inlined into [`segment`]).
    #[inline(always)]
    unsafe fn linear_pieces(
        t: &PreTable,
        a: &[V; 4],
        b: &[V; 4],
        du: V,
        ell: V,
        mixed: Option<(V, V)>,
    ) -> (V, [V; 4]) {
        // SAFETY: AVX2 (the contract).
        unsafe {
            let dt = _mm256_sub_ps(b[0], a[0]);
            let r = _mm256_div_ps(splat(1.0), _mm256_mul_ps(du, dt));
            let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(abs(r), splat(f32::INFINITY));
            let od = _mm256_mul_ps(
                _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(dt, dt), r), ell),
                splat(t.inv_unit),
            );
            let mut depth = _mm256_max_ps(od, splat(0.0));
            if let Some((is_const, e)) = mixed {
                depth = _mm256_blendv_ps(depth, e, is_const);
            }
            let alpha = _mm256_sub_ps(splat(1.0), exp_neg(depth));
            let inv = _mm256_mul_ps(_mm256_mul_ps(du, r), alpha);
            let mut out = [_mm256_and_ps(alpha, finite); 4];
            if let Some((is_const, _)) = mixed {
                out[3] = _mm256_blendv_ps(out[3], alpha, is_const);
            }
            for ch in 0..3 {
                let v = _mm256_mul_ps(_mm256_sub_ps(b[ch + 1], a[ch + 1]), inv);
                out[ch] = _mm256_and_ps(clamp(v, splat(0.0), alpha), finite);
            }
            (alpha, out)
        }
    }

    /// `out` with the lanes of `linear` whose opacity is over SPLIT_ALPHA (the scalar split
    /// test's first half) recomputed by the scalar segment, which decides the rest for them
    /// and gives these bits when it keeps one piece.
    ///
    /// # Safety
    /// AVX2 (always inlined into [`segment`]).
    #[inline(always)]
    unsafe fn split_check(t: &PreTable, linear: V, args: [V; 3], mut out: [V; 4]) -> [V; 4] {
        // SAFETY: AVX2 (the contract).
        unsafe {
            let over = _mm256_cmp_ps::<_CMP_GT_OQ>(out[3], splat(SPLIT_ALPHA));
            let bits = _mm256_movemask_ps(_mm256_and_ps(linear, over));
            if bits != 0 {
                split_lanes(t, bits, args, &mut out);
            }
            out
        }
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

    /// Rust's `a.max(b)` per lane (a NaN operand loses).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn max_rs(a: V, b: V) -> V {
        // MAXPS gives its second operand where either is NaN.
        let m = _mm256_max_ps(b, a);
        _mm256_blendv_ps(m, b, _mm256_cmp_ps::<_CMP_UNORD_Q>(a, a))
    }

    /// Rust's `a.min(b)` per lane (a NaN operand loses).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn min_rs(a: V, b: V) -> V {
        let m = _mm256_min_ps(b, a);
        _mm256_blendv_ps(m, b, _mm256_cmp_ps::<_CMP_UNORD_Q>(a, a))
    }

    /// `raster::row_span` of the eight grid rows y..y + 8, the same operations per lane, cut to
    /// the columns `cols` (inclusive): the first and last columns per row and the bit mask of
    /// the rows that have a span.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn row_spans(t: &TetRaster, y: i32, cols: (i32, i32)) -> ([i32; 8], [i32; 8], i32) {
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let gy = _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(y), lane));
        let eps = splat(SPAN_EPS);
        let mut xl = splat(t.bounds.x0 - SPAN_EPS);
        let mut xr = splat(t.bounds.x1 + SPAN_EPS);
        let mut bad = _mm256_setzero_ps();
        for p in &t.pairs[..t.n_pairs.min(4)] {
            let c = _mm256_add_ps(splat(p.c0), _mm256_mul_ps(splat(p.cy), gy));
            let x = _mm256_mul_ps(neg(c), splat(p.inv));
            if p.inv > 0.0 {
                xl = max_rs(xl, _mm256_sub_ps(x, eps));
            } else if p.inv < 0.0 {
                xr = min_rs(xr, _mm256_add_ps(x, eps));
            } else {
                bad = _mm256_or_ps(bad, _mm256_cmp_ps::<_CMP_LE_OQ>(c, _mm256_setzero_ps()));
            }
        }
        let nan = _mm256_or_ps(
            _mm256_cmp_ps::<_CMP_UNORD_Q>(xl, xl),
            _mm256_cmp_ps::<_CMP_UNORD_Q>(xr, xr),
        );
        let bad = _mm256_or_ps(_mm256_or_ps(bad, nan), _mm256_cmp_ps::<_CMP_GT_OQ>(xl, xr));
        // `ceil_i`/`floor_i` are exact on −1e9..1e9.
        let lo = _mm256_cvttps_epi32(_mm256_ceil_ps(max_rs(xl, splat(-1.0e9))));
        let hi = _mm256_cvttps_epi32(_mm256_floor_ps(min_rs(xr, splat(1.0e9))));
        let lo = _mm256_max_epi32(lo, _mm256_set1_epi32(cols.0));
        let hi = _mm256_min_epi32(hi, _mm256_set1_epi32(cols.1));
        let empty = _mm256_castsi256_ps(_mm256_cmpgt_epi32(lo, hi));
        let bad = _mm256_or_ps(bad, empty);
        let (mut a, mut b) = ([0i32; 8], [0i32; 8]);
        // SAFETY: each array holds eight i32.
        unsafe {
            _mm256_storeu_si256(a.as_mut_ptr().cast(), lo);
            _mm256_storeu_si256(b.as_mut_ptr().cast(), hi);
        }
        (a, b, !_mm256_movemask_ps(bad) & 0xff)
    }

    /// The lanes of one vector: up to two runs of consecutive samples (`Chunk`s, of one row
    /// each), the first in lanes `0..c[0].n`, the second in the next `c[1].n` lanes.
    #[derive(Clone, Copy, Debug, Default)]
    pub(super) struct Pack {
        pub c: [Chunk; 2],
    }

    /// The real body over the rows `rows` (band-relative, inclusive) of `t`: row spans eight
    /// rows at a time, their samples packed into vectors of at most two runs each (a run
    /// longer than the lanes left is cut, the rest starts the next vector) for
    /// [`full_packs`]; returns the fragments composited.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub unsafe fn packed_tet<P: Proj, const K: usize>(
        t: &TetRaster,
        rows: (usize, usize),
        band: &mut Band,
        tab: &PreTable,
        h_near: f32,
    ) -> u64 {
        let mut packs = [Pack::default(); PACKS];
        let mut np = 0;
        // Whether `packs[np]` holds one run and waits for a second.
        let mut open = false;
        let mut count = 0u64;
        let (x0, y0, w) = (band.x0, band.y0, band.w);
        let cols = (x0, x0 + w as i32 - 1);
        let mut r = rows.0;
        while r <= rows.1 {
            let (lo, hi, mask) = row_spans(t, y0 + r as i32, cols);
            let left = rows.1 + 1 - r;
            let mut mask = if left < 8 {
                mask & ((1 << left) - 1)
            } else {
                mask
            };
            while mask != 0 {
                let l = mask.trailing_zeros() as usize & 7;
                mask &= mask - 1;
                let row = r + l;
                let gy = (y0 + row as i32) as f32;
                let (mut s0, mut s1) = (lo[l], hi[l]);
                if t.n_edges > 0 {
                    let Some(s) = raster::clip_edges(t, gy, (s0, s1)) else {
                        continue;
                    };
                    (s0, s1) = s;
                }
                let mut run = Chunk {
                    k: (row * w) as u32 + (s0 - x0) as u32,
                    n: (s1 + 1 - s0) as u32,
                    gx: s0 as f32,
                    gy,
                };
                // The lanes a waiting vector has left take the start of the run; whole
                // vectors take the rest while it lasts; what remains waits for the next run.
                let take = |run: &mut Chunk, m: u32| {
                    let c = Chunk { n: m, ..*run };
                    run.k += m;
                    run.n -= m;
                    run.gx += m as f32;
                    c
                };
                if open {
                    let m = run.n.min(8 - packs[np].c[0].n);
                    packs[np].c[1] = take(&mut run, m);
                    np += 1;
                    open = false;
                }
                loop {
                    if np == PACKS {
                        // SAFETY: AVX2 (this function's contract).
                        count += unsafe { full_packs::<P, K>(t, &packs, band, tab, h_near) };
                        np = 0;
                    }
                    if run.n == 0 {
                        break;
                    }
                    let m = run.n.min(8);
                    packs[np].c = [take(&mut run, m), Chunk::default()];
                    if m < 8 {
                        open = true;
                        break;
                    }
                    np += 1;
                }
            }
            r += 8;
        }
        np += open as usize;
        if np > 0 {
            // SAFETY: AVX2 (this function's contract).
            count += unsafe { full_packs::<P, K>(t, &packs[..np], band, tab, h_near) };
        }
        count
    }

    /// Eight lanes: lane i from `at[0] + i` where `m[0]` has it, from `at[1] + i` where `m[1]`
    /// has it (disjoint masks), else 0.
    ///
    /// # Safety
    /// AVX2; the unmasked lanes are readable.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load2(at: [*const f32; 2], m: [__m256i; 2]) -> V {
        // SAFETY: the caller's contract; masked-off lanes are not accessed.
        unsafe {
            _mm256_or_ps(
                _mm256_maskload_ps(at[0], m[0]),
                _mm256_maskload_ps(at[1], m[1]),
            )
        }
    }

    /// The real body over `packs` of one tet; returns the fragments composited. Packs whose
    /// samples lie outside the band's buffers fall back to the scalar body.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    unsafe fn full_packs<P: Proj, const K: usize>(
        t: &TetRaster,
        packs: &[Pack],
        band: &mut Band,
        tab: &PreTable,
        h_near: f32,
    ) -> u64 {
        let len = band
            .rgba
            .iter()
            .map(Vec::len)
            .chain([band.stop.len(), band.ray_len.len()])
            .min()
            .unwrap_or(0);
        let outside = |c: &Chunk| c.n > 8 || (c.k as usize + c.n as usize) > len;
        if packs
            .iter()
            .any(|p| p.c[0].n + p.c[1].n > 8 || p.c.iter().any(outside))
        {
            return packs
                .iter()
                .flat_map(|p| p.c)
                .filter(|c| c.n > 0)
                .map(|c| raster::full_row::<P, K>(&c.row(t), band, tab, h_near))
                .sum();
        }
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let c = TetConsts {
            f: std::array::from_fn(|i| std::array::from_fn(|j| splat(t.faces[j][i]))),
            u0: t.u0.map(|x| splat(x)),
            u1: t.u1.map(|x| splat(x)),
            lane,
            lane_f: _mm256_cvtepi32_ps(lane),
        };
        let mut count = 0u64;
        for p in packs {
            // SAFETY: AVX2 (this function's contract); the packs' runs lie inside the band's
            // planes (checked above).
            count += unsafe {
                if p.c[0].n == 8 {
                    pack_body::<P, K, true>(p, &c, band, tab, h_near)
                } else {
                    pack_body::<P, K, false>(p, &c, band, tab, h_near)
                }
            };
        }
        count
    }

    /// A tet's coefficients splatted for [`pack_body`], and the lane numbers.
    struct TetConsts {
        /// `f[i][j]`: coefficient i (c₀, cₓ, c_y) of face j.
        f: [[V; 4]; 3],
        u0: [V; 3],
        u1: [V; 3],
        lane: __m256i,
        lane_f: V,
    }

    /// The real body over one vector of `p`; returns the fragments composited. `WHOLE`: the
    /// vector is one run of eight samples (most vectors of large tets), loaded and stored
    /// whole, without lane masks or blends.
    ///
    /// # Safety
    /// AVX2 (always inlined into [`full_packs`]); the unmasked lanes of every run of `p` lie
    /// inside every plane of `band`.
    #[inline(always)]
    unsafe fn pack_body<P: Proj, const K: usize, const WHOLE: bool>(
        p: &Pack,
        c: &TetConsts,
        band: &mut Band,
        tab: &PreTable,
        h_near: f32,
    ) -> u64 {
        // SAFETY: AVX2 (the contract), for the intrinsics below.
        unsafe {
            let [a, b] = p.c;
            let (na, nb) = (a.n as i32, b.n as i32);
            let (m, gx, gy) = if WHOLE {
                let none = _mm256_setzero_si256();
                let gx = _mm256_add_ps(splat(a.gx), c.lane_f);
                ([_mm256_cmpeq_epi32(none, none), none], gx, splat(a.gy))
            } else {
                let ma = _mm256_cmpgt_epi32(_mm256_set1_epi32(na), c.lane);
                let mb =
                    _mm256_andnot_si256(ma, _mm256_cmpgt_epi32(_mm256_set1_epi32(na + nb), c.lane));
                let in_a = _mm256_castsi256_ps(ma);
                let gy = _mm256_blendv_ps(splat(b.gy), splat(a.gy), in_a);
                let gx = _mm256_add_ps(
                    _mm256_blendv_ps(splat(b.gx - na as f32), splat(a.gx), in_a),
                    c.lane_f,
                );
                ([ma, mb], gx, gy)
            };
            let [ma, mb] = m;
            // Lane i of the second run reads sample b.k + i − na.
            let off = [a.k as usize, (b.k as usize).wrapping_sub(na as usize)];
            // All loads and stores below: the unmasked lanes lie inside every plane (the
            // contract); a whole run's eight lanes are all unmasked.
            let load = |p: *const f32| {
                if WHOLE {
                    _mm256_loadu_ps(p.wrapping_add(off[0]))
                } else {
                    load2(off.map(|o| p.wrapping_add(o)), m)
                }
            };
            let (al, stop) = (load(band.rgba[3].as_ptr()), load(band.stop.as_ptr()));
            // As the scalar body: the row's base (c0 + cy·gy), then base + cx·gx.
            let face = |j: usize| {
                let base = _mm256_add_ps(c.f[0][j], _mm256_mul_ps(c.f[2][j], gy));
                _mm256_add_ps(base, _mm256_mul_ps(c.f[1][j], gx))
            };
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
            let mut valid = _mm256_and_ps(live, hit);
            if !WHOLE {
                valid = _mm256_and_ps(valid, _mm256_castsi256_ps(_mm256_or_si256(ma, mb)));
            }
            let bits = _mm256_movemask_ps(valid);
            if bits == 0 {
                return 0;
            }
            let len = load(band.ray_len.as_ptr());
            let one = splat(1.0);
            let (wf, wb) = if P::PERSP {
                let r = _mm256_div_ps(one, _mm256_mul_ps(hf, hb));
                (_mm256_mul_ps(hb, r), _mm256_mul_ps(hf, r))
            } else {
                (neg(hf), neg(hb))
            };
            let ell = _mm256_mul_ps(_mm256_sub_ps(wb, wf), len);
            let (u0, u1) = (&c.u0, &c.u1);
            let ua = _mm256_add_ps(u0[0], _mm256_mul_ps(u0[2], gy));
            let ub = _mm256_add_ps(u1[0], _mm256_mul_ps(u1[2], gy));
            let uu0 = _mm256_add_ps(ua, _mm256_mul_ps(u0[1], gx));
            let uu1 = _mm256_add_ps(ub, _mm256_mul_ps(u1[1], gx));
            let uf = _mm256_add_ps(uu0, _mm256_mul_ps(wf, uu1));
            let ubk = _mm256_add_ps(uu0, _mm256_mul_ps(wb, uu1));
            let seg = segment(tab, uf, ubk, ell, valid);
            let tr = _mm256_sub_ps(one, al);
            let vi = _mm256_castps_si256(valid);
            let sm = [_mm256_and_si256(ma, vi), _mm256_and_si256(mb, vi)];
            for (ch, s) in seg.iter().enumerate() {
                let ptr = band.rgba[ch].as_mut_ptr();
                let old = if ch == 3 { al } else { load(ptr.cast_const()) };
                let new = _mm256_add_ps(old, _mm256_mul_ps(tr, *s));
                // Only valid lanes change (a whole run stores the others' old values back).
                if WHOLE {
                    let out = _mm256_blendv_ps(old, new, valid);
                    _mm256_storeu_ps(ptr.wrapping_add(off[0]), out);
                } else {
                    _mm256_maskstore_ps(ptr.wrapping_add(off[0]), sm[0], new);
                    _mm256_maskstore_ps(ptr.wrapping_add(off[1]), sm[1], new);
                }
            }
            bits.count_ones() as u64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::frame::testing;
    use super::super::table::tests::peaked_tf as sharp_tf;
    use super::super::table::{PreTable, TABLE_SIZE};
    use super::super::{CpuPtBackend, PixelBody, RasterMode};
    use super::*;
    use crate::backend::{Backend, FrameView, Piece};
    use crate::scene::Scene;
    use geom::camera::Camera;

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
        let (mut consts, mut splits, mut all_linear) = (0, 0, 0);
        for v in 0..8000 {
            let mut lanes = [[0.0f32; 8]; 3];
            // Every other vector has no constant lane (the body's all-linear path).
            let linear_only = v % 2 == 1;
            #[allow(clippy::needless_range_loop)]
            for i in 0..8 {
                let uf = next() * 2.0 - 0.5;
                // Mostly short scalar changes, some long ones, some none.
                let du = match (i % 4, linear_only) {
                    (0, false) => 0.0,
                    (0, true) => 1e-3 + next() * 1e-2,
                    (1, _) => (next() - 0.5) * 1e-3,
                    (2, _) => (next() - 0.5) * 0.05,
                    _ => (next() - 0.5) * 1.5,
                };
                lanes[0][i] = uf;
                lanes[1][i] = uf + du;
                lanes[2][i] = next() * 0.5;
            }
            // SAFETY: AVX2 checked above.
            let got = unsafe { avx2::segment_lanes(&t, &lanes) };
            let cells = |i: usize| (lanes[1][i] - lanes[0][i]).abs() * (TABLE_SIZE - 1) as f32;
            all_linear += (0..8).all(|i| cells(i) >= 0.5) as u32;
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
        assert!(
            consts > 1000 && splits > 100 && all_linear > 300,
            "{consts} {splits} {all_linear}"
        );
    }

    /// The SIMD row spans are the scalar ones, row for row, on random small and large tets
    /// seen in perspective.
    #[test]
    fn simd_row_spans_match_scalar() {
        use super::super::raster::row_span;
        use super::super::tet::{TetRaster, Vert};
        use geom::Vec3;
        if !available() {
            eprintln!("no AVX2: nothing to compare");
            return;
        }
        let fg = testing::geom_of(30.0, (64, 64), 0.1, 100.0);
        let mut next = testing::uniform(11);
        let (mut rows, mut spans) = (0, 0);
        for i in 0..400 {
            let size = [0.02f32, 0.1, 0.6][i % 3];
            let c = Vec3::new(next(), next(), -2.0 + next());
            let v: [Vert; 4] = std::array::from_fn(|_| {
                let p = c + Vec3::new(next(), next(), next()) * size;
                Vert {
                    p: p.into(),
                    g: fg.to_grid(p),
                    u: 0.0,
                }
            });
            let Some(t) = TetRaster::new(&v, &fg) else {
                continue;
            };
            let Some([_, y0, _, y1]) = t.bounds.samples() else {
                continue;
            };
            for y in (y0..=y1).step_by(8) {
                // SAFETY: AVX2 checked above.
                let (lo, hi, mask) = unsafe { avx2::row_spans(&t, y, (i32::MIN, i32::MAX)) };
                for l in 0..8 {
                    let want = row_span(&t, (y + l as i32) as f32);
                    let got = (mask >> l & 1 == 1).then_some((lo[l], hi[l]));
                    assert_eq!(got, want, "tet {i} row {}", y + l as i32);
                    rows += 1;
                    spans += want.is_some() as u32;
                }
            }
        }
        assert!(spans > 1000 && rows > spans, "{spans} of {rows}");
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
        // The small image has rows of a few samples (vectors of two runs, runs cut across
        // vectors), the large one long rows.
        for (parallel, (w, h)) in [(false, (97, 83)), (true, (97, 83)), (false, (31, 27))] {
            let mut cam = Camera {
                parallel,
                ..Camera::default()
            };
            cam.reset(&bounds, 1.0);
            cam.azimuth(30.0);
            cam.elevation(20.0);
            let view = FrameView::single(cam, w, h);
            let (a, fa) = render(&scene, &view, true);
            let (b, fb) = render(&scene, &view, false);
            assert_eq!(fa, fb);
            let n = (w * h) as usize;
            assert!(fa as usize > n / 4, "{fa} fragments");
            let lit = a.iter().filter(|p| p[3] > 0.05).count();
            assert!(lit > n / 16, "{lit} lit pixels");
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
