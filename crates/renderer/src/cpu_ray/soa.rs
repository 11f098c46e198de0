//! The AVX2 walk: eight rays per vector ("structure of arrays"), each step loading the eight
//! current tets' records, computing every lane's exit, segment, shading and compositing in
//! vectors; only lanes that leave the mesh, finish or start go through the scalar
//! [`RayState`] code (their next entry, a new ray).
//!
//! Per lane the arithmetic is the scalar walk's, operation for operation ([`exit_of`]'s
//! minimum over the faces in the same pairing, no fused multiply-adds), so the image is the
//! scalar walk's bit for bit.
//!
//! [`exit_of`]: super::walk::exit_of

use super::topology::{Ray, TetRec, BOUNDARY};
use super::walk::{RayState, WalkParams, LANES, STEP_LIMIT, TRIVIAL_SEGMENT};
use crate::cpu_pt::raster::SATURATED;
use std::arch::x86_64::*;

/// Groups of [`LANES`] rays in flight (one group's steps run while the records the other
/// prefetched arrive).
const GROUPS: usize = 2;

/// One group's rays, lane by lane.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Soa {
    ox: [f32; LANES],
    oy: [f32; LANES],
    oz: [f32; LANES],
    dx: [f32; LANES],
    dy: [f32; LANES],
    dz: [f32; LANES],
    len: [f32; LANES],
    t_stop: [f32; LANES],
    t_in: [f32; LANES],
    u_in: [f32; LANES],
    last_exit: [f32; LANES],
    rgba: [[f32; LANES]; 4],
    cur: [u32; LANES],
    steps: [u32; LANES],
    frags: [u32; LANES],
    /// Per lane: its sample and the rest of its scalar state (entries, flags).
    key: [usize; LANES],
    rest: [RayState; LANES],
    /// Bit per lane: it holds a ray that is in a tet.
    live: u32,
}

impl Soa {
    fn new(blank: RayState) -> Soa {
        Soa {
            ox: [0.0; LANES],
            oy: [0.0; LANES],
            oz: [0.0; LANES],
            dx: [0.0; LANES],
            dy: [0.0; LANES],
            dz: [0.0; LANES],
            len: [0.0; LANES],
            t_stop: [0.0; LANES],
            t_in: [0.0; LANES],
            u_in: [0.0; LANES],
            last_exit: [0.0; LANES],
            rgba: [[0.0; LANES]; 4],
            cur: [0; LANES],
            steps: [0; LANES],
            frags: [0; LANES],
            key: [0; LANES],
            rest: [blank; LANES],
            live: 0,
        }
    }

    /// Lane `i` as a [`RayState`].
    fn get(&self, i: usize) -> RayState {
        let mut s = self.rest[i];
        s.ray = Ray {
            o: geom::Vec3::new(self.ox[i], self.oy[i], self.oz[i]),
            d: geom::Vec3::new(self.dx[i], self.dy[i], self.dz[i]),
        };
        s.len = self.len[i];
        s.t_stop = self.t_stop[i];
        s.t_in = self.t_in[i];
        s.u_in = self.u_in[i];
        s.last_exit = self.last_exit[i];
        s.cur = self.cur[i];
        s.out.rgba = std::array::from_fn(|c| self.rgba[c][i]);
        s.out.steps = self.steps[i];
        s.out.fragments = self.frags[i];
        s
    }

    /// Stores `s` in lane `i`.
    fn put(&mut self, i: usize, s: &RayState) {
        self.rest[i] = *s;
        (self.ox[i], self.oy[i], self.oz[i]) = (s.ray.o.x, s.ray.o.y, s.ray.o.z);
        (self.dx[i], self.dy[i], self.dz[i]) = (s.ray.d.x, s.ray.d.y, s.ray.d.z);
        self.len[i] = s.len;
        self.t_stop[i] = s.t_stop;
        self.t_in[i] = s.t_in;
        self.u_in[i] = s.u_in;
        self.last_exit[i] = s.last_exit;
        self.cur[i] = s.cur;
        for c in 0..4 {
            self.rgba[c][i] = s.out.rgba[c];
        }
        self.steps[i] = s.out.steps;
        self.frags[i] = s.out.fragments;
    }
}

/// Walks the rays `next_ray` hands out, eight per vector, calling `done` as each finishes
/// (the AVX2 form of [`super::walk::walk_lanes`]).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub unsafe fn walk_soa(
    p: &WalkParams<'_>,
    entries: &[(f32, u32)],
    mut next_ray: impl FnMut(usize) -> Option<(usize, RayState)>,
    mut done: impl FnMut(usize, &RayState),
) {
    if p.tets.is_empty() {
        return;
    }
    let blank = RayState::new(Ray::default(), 0.0, 0.0, (0, 0));
    let mut groups = [Soa::new(blank); GROUPS];
    // Lanes to (re)fill, per group: all at first.
    let mut need = [(1u32 << LANES) - 1; GROUPS];
    let mut more = true;
    loop {
        let mut any = false;
        for (g, soa) in groups.iter_mut().enumerate() {
            fixup(
                soa,
                need[g],
                entries,
                p,
                &mut more,
                &mut next_ray,
                &mut done,
            );
            if soa.live != 0 {
                any = true;
                // SAFETY: AVX2 per this function's contract.
                need[g] = unsafe { step(soa, p) };
            } else {
                need[g] = 0;
            }
        }
        if !any {
            return;
        }
    }
}

/// Lanes in `need` (finished, out of the mesh, or empty): hands finished rays to `done`,
/// moves each to its next entry or takes a new ray while `more`.
#[inline(always)]
fn fixup(
    soa: &mut Soa,
    need: u32,
    entries: &[(f32, u32)],
    p: &WalkParams<'_>,
    more: &mut bool,
    next_ray: &mut impl FnMut(usize) -> Option<(usize, RayState)>,
    done: &mut impl FnMut(usize, &RayState),
) {
    let mut bits = need;
    while bits != 0 {
        let i = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let mut lane = if soa.live & (1 << i) != 0 {
            Some((soa.key[i], soa.get(i)))
        } else {
            None
        };
        soa.live &= !(1 << i);
        loop {
            match &mut lane {
                Some((k, s)) => {
                    if s.ensure_tet(entries, p) {
                        soa.key[i] = *k;
                        soa.put(i, s);
                        soa.live |= 1 << i;
                        break;
                    }
                    done(*k, s);
                    lane = None;
                }
                None if *more => {
                    lane = next_ray(i);
                    *more = lane.is_some();
                }
                None => break,
            }
        }
    }
}

/// The 4×4 transposes of eight records' 16-byte rows at `off` floats: face (or component)
/// k of lanes 0..8 in vector k.
#[inline(always)]
unsafe fn rows(r: &[*const f32; LANES], off: usize) -> [__m256; 4] {
    // SAFETY: (caller) AVX2; each pointer is a 32-byte aligned record of 24 floats and
    // `off` + 4 ≤ 24 is a multiple of 4.
    unsafe {
        let a = |j: usize| {
            _mm256_insertf128_ps::<1>(
                _mm256_castps128_ps256(_mm_load_ps(r[j].add(off))),
                _mm_load_ps(r[j + 4].add(off)),
            )
        };
        let (a0, a1, a2, a3) = (a(0), a(1), a(2), a(3));
        let t0 = _mm256_unpacklo_ps(a0, a1);
        let t1 = _mm256_unpackhi_ps(a0, a1);
        let t2 = _mm256_unpacklo_ps(a2, a3);
        let t3 = _mm256_unpackhi_ps(a2, a3);
        [
            _mm256_shuffle_ps::<0b01_00_01_00>(t0, t2),
            _mm256_shuffle_ps::<0b11_10_11_10>(t0, t2),
            _mm256_shuffle_ps::<0b01_00_01_00>(t1, t3),
            _mm256_shuffle_ps::<0b11_10_11_10>(t1, t3),
        ]
    }
}

/// Loads a lane array (AVX).
#[inline(always)]
unsafe fn ld(a: &[f32; LANES]) -> __m256 {
    // SAFETY: eight floats, 32-byte aligned inside `Soa`.
    unsafe { _mm256_load_ps(a.as_ptr()) }
}

/// Stores a lane array (AVX).
#[inline(always)]
unsafe fn st(a: &mut [f32; LANES], v: __m256) {
    // SAFETY: eight floats, 32-byte aligned inside `Soa`.
    unsafe { _mm256_store_ps(a.as_mut_ptr(), v) }
}

/// Loads a lane array of integers (AVX).
#[inline(always)]
unsafe fn ldi(a: &[u32; LANES]) -> __m256i {
    // SAFETY: eight 32-bit values, 32-byte aligned inside `Soa`.
    unsafe { _mm256_load_si256(a.as_ptr().cast()) }
}

/// Stores a lane array of integers (AVX).
#[inline(always)]
unsafe fn sti(a: &mut [u32; LANES], v: __m256i) {
    // SAFETY: eight 32-bit values, 32-byte aligned inside `Soa`.
    unsafe { _mm256_store_si256(a.as_mut_ptr().cast(), v) }
}

/// Bits of the lanes set in `m`.
#[inline(always)]
unsafe fn bits(m: __m256) -> u32 {
    // SAFETY: AVX per the caller.
    unsafe { _mm256_movemask_ps(m) as u32 }
}

/// One step of every live lane (the scalar `prepare_with` and `apply` of each, in vectors);
/// returns the lanes that need [`fixup`].
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn step(soa: &mut Soa, p: &WalkParams<'_>) -> u32 {
    let first = &p.tets[0];
    let recs: [*const f32; LANES] = std::array::from_fn(|i| {
        // Idle lanes and lanes out of a tet (NONE) read the first record, masked out below.
        let r: &TetRec = p.tets.get(soa.cur[i] as usize).unwrap_or(first);
        (r as *const TetRec).cast::<f32>()
    });
    // SAFETY: AVX2 per this function's contract; every pointer is a record of `p.tets`.
    unsafe {
        let lane_bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        let live_v = _mm256_cmpeq_epi32(
            _mm256_and_si256(_mm256_set1_epi32(soa.live as i32), lane_bit),
            lane_bit,
        );
        let live = _mm256_castsi256_ps(live_v);
        let steps = ldi(&soa.steps);
        let lim = _mm256_and_ps(
            live,
            _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                steps,
                _mm256_set1_epi32(STEP_LIMIT as i32 - 1),
            )),
        );
        let go = _mm256_andnot_ps(lim, live);
        let one_i = _mm256_set1_epi32(1);
        sti(
            &mut soa.steps,
            _mm256_add_epi32(steps, _mm256_and_si256(_mm256_castps_si256(go), one_i)),
        );
        let (ox, oy, oz) = (ld(&soa.ox), ld(&soa.oy), ld(&soa.oz));
        let (dx, dy, dz) = (ld(&soa.dx), ld(&soa.dy), ld(&soa.dz));
        let (nx, ny) = (rows(&recs, 0), rows(&recs, 4));
        let (nz, e) = (rows(&recs, 8), rows(&recs, 12));
        let zero = _mm256_setzero_ps();
        let inf = _mm256_set1_ps(f32::INFINITY);
        let tf: [__m256; 4] = std::array::from_fn(|f| {
            let dot = |x, y, z| {
                let s = _mm256_add_ps(_mm256_mul_ps(nx[f], x), _mm256_mul_ps(ny[f], y));
                _mm256_add_ps(s, _mm256_mul_ps(nz[f], z))
            };
            let nd = dot(dx, dy, dz);
            let no = dot(ox, oy, oz);
            let t = _mm256_div_ps(_mm256_sub_ps(e[f], no), nd);
            let ok = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(nd, zero),
                _mm256_cmp_ps::<_CMP_ORD_Q>(t, t),
            );
            _mm256_blendv_ps(inf, t, ok)
        });
        // exit_of's pairing: min(min(t0, t1), min(t2, t3)).
        let m = _mm256_min_ps(_mm256_min_ps(tf[0], tf[1]), _mm256_min_ps(tf[2], tf[3]));
        let none = _mm256_cmp_ps::<_CMP_EQ_OQ>(m, inf);
        let nbr = rows(&recs, 20);
        let nbr: [__m256i; 4] = std::array::from_fn(|f| _mm256_castps_si256(nbr[f]));
        // The first face whose t is the minimum: blended from the last.
        let mut next = nbr[3];
        for f in (0..3).rev() {
            let hit = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_EQ_OQ>(tf[f], m));
            next = _mm256_blendv_epi8(next, nbr[f], hit);
        }
        let f4 = _mm256_and_ps(go, none);
        let ex = _mm256_andnot_ps(none, go);
        let (t_in, u_in, t_stop) = (ld(&soa.t_in), ld(&soa.u_in), ld(&soa.t_stop));
        // t_exit.max(t_in) and t_out.min(t_stop) (t_exit is never NaN).
        let t_out = _mm256_max_ps(t_in, m);
        let t_end = _mm256_min_ps(t_stop, t_out);
        let [gx, gy, gz, _] = rows(&recs, 16);
        let slope = _mm256_mul_ps(
            _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(gx, dx), _mm256_mul_ps(gy, dy)),
                _mm256_mul_ps(gz, dz),
            ),
            _mm256_set1_ps(p.inv),
        );
        let dt = _mm256_sub_ps(t_end, t_in);
        let u_out = _mm256_add_ps(u_in, _mm256_mul_ps(dt, slope));
        let sh = _mm256_and_ps(ex, _mm256_cmp_ps::<_CMP_GT_OQ>(t_end, t_in));
        let ell = _mm256_mul_ps(dt, ld(&soa.len));
        let mut sat = _mm256_setzero_ps();
        if bits(sh) != 0 {
            // Lanes not shaded get zeros, as the scalar walk's idle lanes do.
            let seg = if p.trivial {
                [_mm256_and_ps(_mm256_set1_ps(TRIVIAL_SEGMENT), sh); 4]
            } else {
                let [uf, ub, ell] = [u_in, u_out, ell].map(|v| _mm256_and_ps(v, sh));
                crate::cpu_pt::simd::avx2::segment(p.table, uf, ub, ell, sh)
            };
            let a = ld(&soa.rgba[3]);
            let tr = _mm256_sub_ps(_mm256_set1_ps(1.0), a);
            for (c, s) in seg.iter().enumerate() {
                let v = ld(&soa.rgba[c]);
                let nv = _mm256_add_ps(v, _mm256_mul_ps(tr, *s));
                st(&mut soa.rgba[c], _mm256_blendv_ps(v, nv, sh));
            }
            let frags = ldi(&soa.frags);
            sti(
                &mut soa.frags,
                _mm256_add_epi32(frags, _mm256_and_si256(_mm256_castps_si256(sh), one_i)),
            );
            let a = ld(&soa.rgba[3]);
            sat = _mm256_and_ps(
                sh,
                _mm256_cmp_ps::<_CMP_GE_OQ>(a, _mm256_set1_ps(SATURATED)),
            );
        }
        let ex = _mm256_andnot_ps(sat, ex);
        let stop = _mm256_and_ps(ex, _mm256_cmp_ps::<_CMP_GE_OQ>(t_out, t_stop));
        let cont = _mm256_andnot_ps(stop, ex);
        // last_exit: max(last, t_in) out of the mesh, t_out where the walk goes on.
        let le = ld(&soa.last_exit);
        let le = _mm256_blendv_ps(le, _mm256_max_ps(t_in, le), f4);
        st(&mut soa.last_exit, _mm256_blendv_ps(le, t_out, cont));
        let bnd = _mm256_and_ps(
            cont,
            _mm256_castsi256_ps(_mm256_cmpeq_epi32(next, _mm256_set1_epi32(BOUNDARY as i32))),
        );
        let mv = _mm256_andnot_ps(bnd, cont);
        st(&mut soa.t_in, _mm256_blendv_ps(t_in, t_out, mv));
        st(&mut soa.u_in, _mm256_blendv_ps(u_in, u_out, mv));
        let cur = _mm256_blendv_epi8(ldi(&soa.cur), next, _mm256_castps_si256(mv));
        sti(&mut soa.cur, cur);
        // Prefetch every lane's next record (two cache lines; a lane that did not move or is
        // idle asks for a line it has, or for one that does not exist: a prefetch never
        // faults), so that it arrives while the other group steps.
        let base = p.tets.as_ptr().cast::<i8>();
        for &c in &soa.cur {
            let q = base.wrapping_add(c as usize * std::mem::size_of::<TetRec>());
            _mm_prefetch::<_MM_HINT_T0>(q);
            _mm_prefetch::<_MM_HINT_T0>(q.wrapping_add(std::mem::size_of::<TetRec>() - 1));
        }
        // Finished lanes and lanes out of the mesh go through the scalar code.
        let fin = bits(lim) | bits(sat) | bits(stop);
        let mut b = fin;
        while b != 0 {
            let i = b.trailing_zeros() as usize;
            b &= b - 1;
            soa.rest[i].done = true;
            soa.rest[i].out.limited |= bits(lim) & (1 << i) != 0;
        }
        let out = bits(f4) | bits(bnd);
        let mut b = out;
        while b != 0 {
            let i = b.trailing_zeros() as usize;
            b &= b - 1;
            soa.cur[i] = super::walk::NONE;
        }
        fin | out | (!soa.live & ((1 << LANES) - 1))
    }
}
