//! The per-sample walk: from each entry, tet to tet through shared faces, compositing each
//! tet's exact segment front to back with cpu-pt's pre-integrated colour.
//!
//! In a tet, the ray leaves through the face with the smallest t among those it leaves
//! through (n·d > 0): the planes are shared bit for bit with the neighbour (negated), so the
//! next tet sees that face with n·d < 0 and never leaves through it again, and its entry t is
//! this exit t exactly, as is its entry scalar (carried, not recomputed). A ray lying in a
//! face's plane (n·d = 0) neither enters nor leaves through it. An exit t before the entry
//! (rounding at an edge or vertex) is a zero-length step into the neighbour.
//!
//! One ray is a small state machine ([`RayState`]). Where the CPU has AVX2, [`walk_lanes`]
//! runs the walk of `super::soa`: eight rays per vector, two groups in flight, every step
//! (exit, segment, cpu-pt's AVX2 shading, compositing) in vectors. Elsewhere (or with
//! `simd` off) the scalar loop here steps two groups of eight [`RayState`]s; both give the
//! same bits.

use super::topology::{Ray, TetRec, BOUNDARY};
use crate::cpu_pt::raster::SATURATED;
use crate::cpu_pt::table::PreTable;

/// The most tets one ray visits (no hang on a mesh whose faces form a cycle).
pub const STEP_LIMIT: u32 = 1 << 16;

/// Rays per group in [`walk_lanes`] (one AVX2 vector of segments).
pub const LANES: usize = 8;

/// Groups of [`LANES`] rays in flight in [`walk_lanes`].
const GROUPS: usize = 2;

/// What the walk does with each segment: shade it (the real body), composite a constant
/// (the trivial body of the raw rates: the walk's own cost, every step of it) or no walk at
/// all (the frame's setup alone).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WalkBody {
    #[default]
    Full,
    Trivial,
    Skip,
}

/// How to walk: the body, and whether AVX2 may be used where the CPU has it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WalkMode {
    pub body: WalkBody,
    pub simd: bool,
}

impl Default for WalkMode {
    fn default() -> Self {
        WalkMode {
            body: WalkBody::Full,
            simd: true,
        }
    }
}

/// The trivial body's premultiplied colour and opacity per segment: small enough that no ray
/// saturates within [`STEP_LIMIT`]'s reach on the meshes measured (2⁻¹⁰: over 5000 steps).
pub const TRIVIAL_SEGMENT: f32 = 1.0 / 1024.0;

/// What a sample's walk needs besides its ray and entries.
#[derive(Clone, Copy, Debug)]
pub struct WalkParams<'a> {
    pub tets: &'a [TetRec],
    pub table: &'a PreTable,
    /// Scalar normalization u = (s − lo)·inv.
    pub lo: f32,
    pub inv: f32,
    /// The scene's size, the scale of [`dup_eps`].
    pub scale: f32,
    /// Shade with AVX2.
    pub simd: bool,
    /// Composite [`TRIVIAL_SEGMENT`] instead of shading.
    pub trivial: bool,
}

/// The result of one sample's walk.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Walked {
    /// Premultiplied colour and opacity of the volume in front of `t_stop`.
    pub rgba: [f32; 4],
    pub fragments: u32,
    pub steps: u32,
    /// The walk ran out of steps.
    pub limited: bool,
}

/// Slack (in t) under which an entry counts as behind the last exit (a duplicate), rather than
/// a re-entry where the walk left the piece.
#[inline(always)]
fn dup_eps(t: f32, scale: f32) -> f32 {
    1e-5 * (t.abs() + scale)
}

/// The exit face of `r` for `ray`: (t, face), face 4 when none. The first face of smallest t
/// among those with n·d > 0 (and a t that is not NaN).
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
pub fn exit_of(r: &TetRec, ray: &Ray) -> (f32, usize) {
    let (o, d) = (ray.o, ray.d);
    let mut best = f32::INFINITY;
    let mut face = 4;
    for f in 0..4 {
        let nd = r.nx[f] * d.x + r.ny[f] * d.y + r.nz[f] * d.z;
        let no = r.nx[f] * o.x + r.ny[f] * o.y + r.nz[f] * o.z;
        let t = (r.e[f] - no) / nd;
        if nd > 0.0 && t < best {
            best = t;
            face = f;
        }
    }
    (best, face)
}

/// The exit face of `r` for `ray`: (t, face), face 4 when none. The first face of smallest t
/// among those with n·d > 0 (and a t that is not NaN), the four faces in one SSE vector and
/// without branches (which face wins is unpredictable); n·d as the scalar code computes it, so
/// a shared face's two tets still see exactly opposite signs.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn exit_of(r: &TetRec, ray: &Ray) -> (f32, usize) {
    use std::arch::x86_64::*;
    // SAFETY: SSE and SSE2 are part of x86_64; the record is 32-byte aligned, so each of its
    // 16-byte rows is aligned for `_mm_load_ps`.
    unsafe {
        let [nx, ny, nz, e] = [&r.nx, &r.ny, &r.nz, &r.e].map(|a| _mm_load_ps(a.as_ptr()));
        let dot = |x: f32, y: f32, z: f32| {
            let a = _mm_add_ps(
                _mm_mul_ps(nx, _mm_set1_ps(x)),
                _mm_mul_ps(ny, _mm_set1_ps(y)),
            );
            _mm_add_ps(a, _mm_mul_ps(nz, _mm_set1_ps(z)))
        };
        let (o, d) = (ray.o, ray.d);
        let nd = dot(d.x, d.y, d.z);
        let no = dot(o.x, o.y, o.z);
        let t = _mm_div_ps(_mm_sub_ps(e, no), nd);
        let ok = _mm_and_ps(_mm_cmpgt_ps(nd, _mm_setzero_ps()), _mm_cmpord_ps(t, t));
        let inf = _mm_set1_ps(f32::INFINITY);
        let tm = _mm_or_ps(_mm_and_ps(ok, t), _mm_andnot_ps(ok, inf));
        let m = _mm_min_ps(tm, _mm_shuffle_ps::<0b10_11_00_01>(tm, tm));
        let m = _mm_min_ps(m, _mm_shuffle_ps::<0b01_00_11_10>(m, m));
        let best = _mm_cvtss_f32(m);
        let hit = _mm_movemask_ps(_mm_and_ps(ok, _mm_cmpeq_ps(tm, m)));
        if best == f32::INFINITY || hit == 0 {
            return (f32::INFINITY, 4);
        }
        (best, hit.trailing_zeros() as usize)
    }
}

/// A hint to bring tet `t`'s record (two cache lines) into the cache.
#[inline(always)]
fn prefetch(tets: &[TetRec], t: u32) {
    #[cfg(target_arch = "x86_64")]
    if let Some(r) = tets.get(t as usize) {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = (r as *const TetRec).cast::<i8>();
        // SAFETY: a prefetch never faults; both addresses lie inside the record.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.add(std::mem::size_of::<TetRec>() - 1));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (tets, t);
}

/// The normalized scalar of `r` at t along `ray`.
#[inline(always)]
fn scalar_at(r: &TetRec, ray: &Ray, t: f32, p: &WalkParams<'_>) -> f32 {
    let g = r.grad;
    let so = g[0] * ray.o.x + g[1] * ray.o.y + g[2] * ray.o.z + g[3];
    let sd = g[0] * ray.d.x + g[1] * ray.d.y + g[2] * ray.d.z;
    (so - p.lo + t * sd) * p.inv
}

/// No current tet.
pub(super) const NONE: u32 = u32::MAX;

/// One step's pending segment: where the ray leaves the tet and the segment to shade.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pending {
    t_out: f32,
    face: u8,
    u_out: f32,
    /// Segment (u_f, u_b, ℓ); shaded only when `shade`.
    pub seg: [f32; 3],
    pub shade: bool,
}

/// One ray's walk, step by step.
#[derive(Clone, Copy, Debug)]
pub struct RayState {
    pub(super) ray: Ray,
    pub(super) len: f32,
    pub(super) t_stop: f32,
    /// Its entries: `next..end` of the band's list.
    pub(super) next: u32,
    pub(super) end: u32,
    pub(super) cur: u32,
    pub(super) t_in: f32,
    pub(super) u_in: f32,
    pub(super) last_exit: f32,
    pub out: Walked,
    pub(super) done: bool,
}

impl RayState {
    /// A ray with entries `range` of the band's list, the volume cut at `t_stop`; `len` is the
    /// ray's length per unit t.
    pub fn new(ray: Ray, len: f32, t_stop: f32, range: (u32, u32)) -> RayState {
        RayState {
            ray,
            len,
            t_stop,
            next: range.0,
            end: range.1,
            cur: NONE,
            t_in: 0.0,
            u_in: 0.0,
            last_exit: f32::NEG_INFINITY,
            out: Walked::default(),
            done: false,
        }
    }

    /// Makes sure the ray is in a tet, starting at its next entry that is not a duplicate;
    /// false when its walk is over.
    #[inline(always)]
    pub(super) fn ensure_tet(&mut self, entries: &[(f32, u32)], p: &WalkParams<'_>) -> bool {
        while !self.done && self.cur == NONE {
            let Some(&(te, tet)) = entries
                .get(self.next as usize)
                .filter(|_| self.next < self.end)
            else {
                self.done = true;
                break;
            };
            self.next += 1;
            if te >= self.t_stop {
                self.done = true;
            } else if te >= self.last_exit - dup_eps(self.last_exit, p.scale) {
                self.cur = tet;
                self.t_in = te.max(self.last_exit);
                self.u_in = scalar_at(&p.tets[tet as usize], &self.ray, self.t_in, p);
            }
        }
        !self.done
    }

    /// The current tet's exit and segment (the ray must be in a tet), given its exit (t,
    /// face) from [`exit_of`].
    #[inline(always)]
    fn prepare_with(&mut self, p: &WalkParams<'_>, exit: (f32, usize)) -> Pending {
        let mut pend = Pending {
            face: 4,
            ..Pending::default()
        };
        if self.out.steps >= STEP_LIMIT {
            self.out.limited = true;
            self.done = true;
            return pend;
        }
        self.out.steps += 1;
        let r = &p.tets[self.cur as usize];
        let (t_exit, face) = exit;
        if face == 4 {
            return pend;
        }
        let t_out = t_exit.max(self.t_in);
        let t_end = t_out.min(self.t_stop);
        pend.t_out = t_out;
        pend.face = face as u8;
        // Linear along the ray from the entry's (carried) scalar.
        let g = r.grad;
        let d = self.ray.d;
        let slope = (g[0] * d.x + g[1] * d.y + g[2] * d.z) * p.inv;
        pend.u_out = self.u_in + (t_end - self.t_in) * slope;
        pend.shade = t_end > self.t_in;
        pend.seg = [self.u_in, pend.u_out, (t_end - self.t_in) * self.len];
        pend
    }

    /// Composites the shaded segment `seg` (r, g, b, α; ignored unless `pend.shade`) and moves
    /// to the next tet.
    #[inline(always)]
    fn apply(&mut self, pend: &Pending, seg: [f32; 4], p: &WalkParams<'_>) {
        if self.done {
            return;
        }
        if pend.face == 4 {
            self.last_exit = self.last_exit.max(self.t_in);
            self.cur = NONE;
            return;
        }
        if pend.shade {
            let rgba = &mut self.out.rgba;
            let tr = 1.0 - rgba[3];
            rgba[0] += tr * seg[0];
            rgba[1] += tr * seg[1];
            rgba[2] += tr * seg[2];
            rgba[3] += tr * seg[3];
            self.out.fragments += 1;
            if rgba[3] >= SATURATED {
                self.done = true;
                return;
            }
        }
        if pend.t_out >= self.t_stop {
            self.done = true;
            return;
        }
        self.last_exit = pend.t_out;
        let next = p.tets[self.cur as usize].nbr[pend.face as usize];
        if next == BOUNDARY {
            self.cur = NONE;
        } else {
            prefetch(p.tets, next);
            self.t_in = pend.t_out;
            self.u_in = pend.u_out;
            self.cur = next;
        }
    }
}

/// Eight segments (u_f, u_b, ℓ per lane) shaded where `on` with the scalar segment: r, g,
/// b and α, each per lane.
fn shade_scalar(
    p: &WalkParams<'_>,
    seg: &[[f32; LANES]; 3],
    on: &[bool; LANES],
) -> [[f32; LANES]; 4] {
    let mut out = [[0.0; LANES]; 4];
    for i in (0..LANES).filter(|&i| on[i]) {
        let s = p.table.segment(seg[0][i], seg[1][i], seg[2][i]);
        for (o, v) in out
            .iter_mut()
            .zip([s.color[0], s.color[1], s.color[2], s.alpha])
        {
            o[i] = v;
        }
    }
    out
}

/// Walks the rays `next_ray(lane)` hands out (None: no more), [`LANES`] at a time, calling
/// `done(state)` as each finishes. Lanes should get rays far apart, so that their cache
/// misses are independent and overlap.
pub fn walk_lanes(
    p: &WalkParams<'_>,
    entries: &[(f32, u32)],
    next_ray: impl FnMut(usize) -> Option<(usize, RayState)>,
    done: impl FnMut(usize, &RayState),
) {
    #[cfg(target_arch = "x86_64")]
    if p.simd {
        // SAFETY: `simd` is only set where the CPU has AVX2.
        unsafe { super::soa::walk_soa(p, entries, next_ray, done) };
        return;
    }
    let exits = |r: &[&TetRec; LANES], ray: &[Ray; LANES]| -> [(f32, usize); LANES] {
        std::array::from_fn(|i| exit_of(r[i], &ray[i]))
    };
    if p.trivial {
        let trivial = |_: &WalkParams<'_>, _: &[[f32; LANES]; 3], on: &[bool; LANES]| {
            let lanes = on.map(|o| if o { TRIVIAL_SEGMENT } else { 0.0 });
            [lanes; 4]
        };
        lanes_loop(p, entries, next_ray, done, exits, trivial);
    } else {
        lanes_loop(p, entries, next_ray, done, exits, shade_scalar);
    }
}

/// Lanes of one group: a ray (its sample and state) or none.
type Group = [Option<(usize, RayState)>; LANES];

/// The lanes' loop: [`GROUPS`] groups of [`LANES`] rays in turn (one group's steps run while the
/// records the other prefetched arrive), each step: refill finished lanes, every lane's exit,
/// shade, composite.
#[inline(always)]
fn lanes_loop(
    p: &WalkParams<'_>,
    entries: &[(f32, u32)],
    mut next_ray: impl FnMut(usize) -> Option<(usize, RayState)>,
    mut done: impl FnMut(usize, &RayState),
    mut exits: impl FnMut(&[&TetRec; LANES], &[Ray; LANES]) -> [(f32, usize); LANES],
    mut shade: impl FnMut(&WalkParams<'_>, &[[f32; LANES]; 3], &[bool; LANES]) -> [[f32; LANES]; 4],
) {
    let Some(first) = p.tets.first() else { return };
    let mut groups: [Group; GROUPS] = [[None; LANES]; GROUPS];
    let mut more = true;
    loop {
        let mut active = 0;
        for (gi, lanes) in groups.iter_mut().enumerate() {
            let n = refill(
                lanes,
                entries,
                p,
                &mut more,
                |l| next_ray(gi * LANES + l),
                &mut done,
            );
            if n > 0 {
                step_group(lanes, p, first, &mut exits, &mut shade);
            }
            active += n;
        }
        if active == 0 {
            return;
        }
    }
}

/// Puts every lane of the group in a tet, handing finished rays to `done` and taking new
/// ones while `more`; returns the lanes active.
#[inline(always)]
fn refill(
    lanes: &mut Group,
    entries: &[(f32, u32)],
    p: &WalkParams<'_>,
    more: &mut bool,
    mut next_ray: impl FnMut(usize) -> Option<(usize, RayState)>,
    done: &mut impl FnMut(usize, &RayState),
) -> usize {
    let mut active = 0;
    for (l, lane) in lanes.iter_mut().enumerate() {
        loop {
            match lane {
                Some((k, s)) => {
                    if s.ensure_tet(entries, p) {
                        active += 1;
                        break;
                    }
                    done(*k, s);
                    *lane = None;
                }
                None if *more => {
                    *lane = next_ray(l);
                    *more = lane.is_some();
                }
                None => break,
            }
        }
    }
    active
}

/// One step of every active lane of the group (idle lanes compute a throw-away exit of
/// `first`).
#[inline(always)]
fn step_group(
    lanes: &mut Group,
    p: &WalkParams<'_>,
    first: &TetRec,
    exits: &mut impl FnMut(&[&TetRec; LANES], &[Ray; LANES]) -> [(f32, usize); LANES],
    shade: &mut impl FnMut(&WalkParams<'_>, &[[f32; LANES]; 3], &[bool; LANES]) -> [[f32; LANES]; 4],
) {
    let mut recs = [first; LANES];
    let mut rays = [Ray::default(); LANES];
    for (i, lane) in lanes.iter().enumerate() {
        if let Some((_, s)) = lane {
            recs[i] = &p.tets[s.cur as usize];
            rays[i] = s.ray;
        }
    }
    let ex = exits(&recs, &rays);
    let mut pend = [Pending::default(); LANES];
    let mut seg = [[0.0f32; LANES]; 3];
    let mut on = [false; LANES];
    for (i, lane) in lanes.iter_mut().enumerate() {
        if let Some((_, s)) = lane {
            pend[i] = s.prepare_with(p, ex[i]);
            on[i] = pend[i].shade;
            for (c, &v) in seg.iter_mut().zip(&pend[i].seg) {
                c[i] = v;
            }
        }
    }
    let shaded = shade(p, &seg, &on);
    for (i, lane) in lanes.iter_mut().enumerate() {
        if let Some((_, s)) = lane {
            let seg = [shaded[0][i], shaded[1][i], shaded[2][i], shaded[3][i]];
            s.apply(&pend[i], seg, p);
        }
    }
}
