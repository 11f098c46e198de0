//! Bytes on the wire for sparse images: a 16-byte header, then either the runs and the active
//! pixels or, when that would be larger, every pixel (dense fallback); optionally lz4.
//!
//! Header: magic `b'T'`, flags (bit 0 dense, bit 1 depth, bit 2 lz4, bit 3 full), colour
//! format code, 0, then little-endian u32 pixel count, run count and active count. A dense body
//! is every pixel's colour, then (in z mode) every depth; "full" marks a dense body whose pixels
//! are all active, which the receiver then reads in place without scanning it. Decoding checks
//! every count against the length the receiver expects before allocating anything.

use crate::image::ColorFormat;
use crate::runs::Builder;
use crate::sparse::{Sparse, View};
use crate::FAR_DEPTH;
use std::borrow::Cow;

/// Size of the message header; an encoded image is never larger than its dense form plus this.
pub const WIRE_HEADER_BYTES: usize = 16;

const MAGIC: u8 = b'T';
const DENSE: u8 = 1;
const DEPTH: u8 = 2;
const LZ4: u8 = 4;
const FULL: u8 = 8;
/// Whether this machine's f32 and u32 are laid out as on the wire (little-endian).
const NATIVE: bool = cfg!(target_endian = "little");

/// Encode `s` with colour in `format`; with `lz4`, the body is compressed when that helps.
pub fn encode_sparse(s: &Sparse, format: ColorFormat, lz4: bool) -> Vec<u8> {
    encode_view(&s.view(), format, lz4)
}

/// The shape of `s`'s message without lz4: `(total length, dense body, every pixel active)`.
fn shape(s: &View<'_>, format: ColorFormat) -> (usize, bool, bool) {
    let pb = format.bytes_per_pixel() + if s.has_depth() { 4 } else { 0 };
    let sparse_bytes = 8 * s.runs.len() + pb * s.active();
    // Every pixel active: the dense body is the pixels as they are (no runs to write or read).
    let full = s.active() == s.len;
    let dense = full || sparse_bytes > pb * s.len;
    let body_len = if dense { pb * s.len } else { sparse_bytes };
    (WIRE_HEADER_BYTES + body_len, dense, full)
}

/// The length of [`encode_into`]'s message for `s`.
pub(crate) fn encoded_len(s: &View<'_>, format: ColorFormat) -> usize {
    shape(s, format).0
}

/// Write `s`'s message without lz4 into `out`, which must be exactly [`encoded_len`] bytes:
/// the header, then the body, each byte written once (so a message can be written straight
/// into the buffer it is sent from).
pub(crate) fn encode_into(s: &View<'_>, format: ColorFormat, out: &mut [u8]) {
    let (len, dense, full) = shape(s, format);
    debug_assert_eq!(out.len(), len);
    let mut flags = if s.has_depth() { DEPTH } else { 0 };
    if dense {
        flags |= DENSE | if full { FULL } else { 0 };
    }
    let mut o = Out { b: out, at: 0 };
    put_header(&mut o, flags, format, [s.len, s.runs.len(), s.active()]);
    if dense {
        write_dense(s, format, &mut o);
    } else {
        put_u32s(bytemuck::cast_slice(&s.runs), &mut o);
        let c = o.take(s.active() * format.bytes_per_pixel());
        format.write_slice(&s.color, c);
        if let Some(d) = &s.depth {
            put_u32s(bytemuck::cast_slice(d), &mut o);
        }
    }
}

/// The header: magic, `flags`, format, then the pixel, run and active counts.
fn put_header(o: &mut Out<'_>, flags: u8, format: ColorFormat, counts: [usize; 3]) {
    o.take(4).copy_from_slice(&[MAGIC, flags, format.code(), 0]);
    // Lengths fit in u32: layouts refuse tiles of 2^32 pixels or more.
    for v in counts {
        o.take(4).copy_from_slice(&(v as u32).to_le_bytes());
    }
}

/// The length of the message of an image of `n` pixels, every one active (with depth iff
/// `z`): what [`encode_full_into`] writes.
pub(crate) fn full_len(n: usize, format: ColorFormat, z: bool) -> usize {
    WIRE_HEADER_BYTES + n * (format.bytes_per_pixel() + if z { 4 } else { 0 })
}

/// Pixels per step of [`encode_full_into`].
pub(crate) const FULL_CHUNK: usize = 64;

/// Write the message of an image of `n` pixels (`n > 0`), every one active, into `out`
/// ([`full_len`] bytes): the same bytes [`encode_into`] writes for that image. `pixels(at,
/// colours, depths)` produces the pixels from `at` on, up to [`FULL_CHUNK`] at a time
/// (depths only with `z`), so that they are computed straight into the message.
pub(crate) fn encode_full_into(
    n: usize,
    format: ColorFormat,
    z: bool,
    out: &mut [u8],
    mut pixels: impl FnMut(usize, &mut [[f32; 4]], &mut [f32]),
) {
    debug_assert_eq!(out.len(), full_len(n, format, z));
    let flags = DENSE | FULL | if z { DEPTH } else { 0 };
    let (head, body) = out.split_at_mut(WIRE_HEADER_BYTES);
    put_header(
        &mut Out { b: head, at: 0 },
        flags,
        format,
        [n, usize::from(n > 0), n],
    );
    let bpp = format.bytes_per_pixel();
    let (colors, depths) = body.split_at_mut(n * bpp);
    let mut c = [[0.0f32; 4]; FULL_CHUNK];
    let mut d = [0.0f32; FULL_CHUNK];
    let mut at = 0;
    while at < n {
        let m = (n - at).min(FULL_CHUNK);
        pixels(at, &mut c[..m], &mut d[..m]);
        format.write_slice(&c[..m], &mut colors[at * bpp..(at + m) * bpp]);
        if z {
            let mut o = Out {
                b: &mut depths[4 * at..4 * (at + m)],
                at: 0,
            };
            put_u32s(bytemuck::cast_slice(&d[..m]), &mut o);
        }
        at += m;
    }
}

/// [`encode_sparse`] for a possibly borrowed image (lz4, when on, compresses the body
/// [`encode_into`] wrote).
pub(crate) fn encode_view(s: &View<'_>, format: ColorFormat, lz4: bool) -> Vec<u8> {
    let len = encoded_len(s, format);
    let mut out = crate::pool::take_bytes(len);
    out.resize(len, 0);
    encode_into(s, format, &mut out);
    let body_len = len - WIRE_HEADER_BYTES;
    if lz4 && body_len > 64 {
        let c = lz4_flex::block::compress(&out[WIRE_HEADER_BYTES..]);
        if c.len() < body_len {
            out[1] |= LZ4;
            out.truncate(WIRE_HEADER_BYTES);
            out.extend_from_slice(&c);
        }
    }
    out
}

/// A message being written front to back.
struct Out<'a> {
    b: &'a mut [u8],
    at: usize,
}

impl Out<'_> {
    /// The next `n` bytes.
    fn take(&mut self, n: usize) -> &mut [u8] {
        let s = &mut self.b[self.at..self.at + n];
        self.at += n;
        s
    }
}

/// Write 32-bit words (run counts, or depths as their bits) little-endian.
fn put_u32s(v: &[u32], out: &mut Out<'_>) {
    let dst = out.take(4 * v.len());
    if NATIVE {
        dst.copy_from_slice(bytemuck::cast_slice(v));
    } else {
        for (x, d) in v.iter().zip(dst.chunks_exact_mut(4)) {
            d.copy_from_slice(&x.to_le_bytes());
        }
    }
}

/// `n` far-plane depths.
fn put_far(n: usize, out: &mut Out<'_>) {
    let far = FAR_DEPTH.to_bits().to_le_bytes();
    out.take(4 * n)
        .chunks_exact_mut(4)
        .for_each(|d| d.copy_from_slice(&far));
}

/// Every pixel, left to right: transparent black (depth at the far plane) where inactive;
/// each byte written once.
fn write_dense(s: &View<'_>, format: ColorFormat, out: &mut Out<'_>) {
    let bpp = format.bytes_per_pixel();
    let mut at = 0usize;
    s.for_each_run(|off, c, _| {
        out.take((off - at) * bpp).fill(0);
        format.write_slice(c, out.take(c.len() * bpp));
        at = off + c.len();
    });
    out.take((s.len - at) * bpp).fill(0);
    if let Some(d) = &s.depth {
        debug_assert_eq!(d.len(), s.active());
        let mut at = 0usize;
        s.for_each_run(|off, _, dv| {
            put_far(off - at, out);
            if let Some(dv) = dv {
                put_u32s(bytemuck::cast_slice(dv), out);
            }
            at = off + dv.map_or(0, <[f32]>::len);
        });
        put_far(s.len - at, out);
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Decode a message holding `expected_len` pixels (with depth iff `with_depth`).
/// Errors name the byte offset of the fault.
pub fn decode_sparse(
    bytes: &[u8],
    expected_len: usize,
    with_depth: bool,
) -> Result<Sparse, String> {
    decode_view(bytes, expected_len, with_depth).map(View::into_owned)
}

/// [`decode_sparse`], borrowing the runs and pixels from `bytes` where their layout allows
/// (RGBA32F without lz4 on a little-endian machine), so that a received image is read in place.
pub(crate) fn decode_view(
    bytes: &[u8],
    expected_len: usize,
    with_depth: bool,
) -> Result<View<'_>, String> {
    if bytes.len() < WIRE_HEADER_BYTES {
        return Err(format!(
            "message of {} bytes is shorter than the header",
            bytes.len()
        ));
    }
    if bytes[0] != MAGIC {
        return Err(format!("byte 0: bad magic {:#04x}", bytes[0]));
    }
    let flags = bytes[1];
    if flags & !(DENSE | DEPTH | LZ4 | FULL) != 0 || flags & (FULL | DENSE) == FULL {
        return Err(format!("byte 1: unknown flags {flags:#04x}"));
    }
    let format = ColorFormat::from_code(bytes[2])
        .ok_or_else(|| format!("byte 2: unknown colour format {}", bytes[2]))?;
    if (flags & DEPTH != 0) != with_depth {
        return Err(format!(
            "byte 1: depth flag {} where {} was expected",
            flags & DEPTH != 0,
            with_depth
        ));
    }
    let (len, nruns, nactive) = (
        u32_at(bytes, 4) as usize,
        u32_at(bytes, 8) as usize,
        u32_at(bytes, 12) as usize,
    );
    if len != expected_len {
        return Err(format!(
            "byte 4: {len} pixels where {expected_len} were expected"
        ));
    }
    if nruns > len || nactive > len {
        return Err(format!(
            "byte 8: {nruns} runs / {nactive} active pixels exceed {len} pixels"
        ));
    }
    if flags & FULL != 0 && nactive != len {
        return Err(format!(
            "byte 12: {nactive} active pixels in a full image of {len}"
        ));
    }
    let pb = format.bytes_per_pixel() + if with_depth { 4 } else { 0 };
    let dense = flags & DENSE != 0;
    let body_len = if dense {
        pb * len
    } else {
        8 * nruns + pb * nactive
    };
    let raw = &bytes[WIRE_HEADER_BYTES..];
    let body = Body {
        len,
        nruns,
        nactive,
        format,
        with_depth,
        full: flags & FULL != 0,
    };
    if flags & LZ4 != 0 {
        let mut buf = vec![0u8; body_len];
        let n = lz4_flex::block::decompress_into(raw, &mut buf)
            .map_err(|e| format!("byte {WIRE_HEADER_BYTES}: lz4: {e}"))?;
        if n != body_len {
            return Err(format!(
                "byte {WIRE_HEADER_BYTES}: lz4 body of {n} bytes, expected {body_len}"
            ));
        }
        return body.read(&buf, dense).map(|v| View::into_owned(v).into());
    }
    if raw.len() != body_len {
        return Err(format!("body of {} bytes, expected {body_len}", raw.len()));
    }
    body.read(raw, dense)
}

/// What a message's header says its body holds (counts already checked against the length).
struct Body {
    len: usize,
    nruns: usize,
    nactive: usize,
    format: ColorFormat,
    with_depth: bool,
    /// A dense body whose pixels the sender says are all active.
    full: bool,
}

/// `bytes` as `T`s, borrowed when aligned and native, else converted.
fn cast_or<'b, T: bytemuck::Pod>(bytes: &'b [u8], conv: impl Fn(&[u8]) -> Vec<T>) -> Cow<'b, [T]> {
    match bytemuck::try_cast_slice(bytes) {
        Ok(v) if NATIVE => Cow::Borrowed(v),
        _ => Cow::Owned(conv(bytes)),
    }
}

fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

impl Body {
    /// The image in `body` (exactly the length the header implies).
    fn read<'b>(&self, body: &'b [u8], dense: bool) -> Result<View<'b>, String> {
        if dense {
            Ok(self.read_dense(body))
        } else {
            self.read_runs(body)
        }
    }

    fn colors<'b>(&self, b: &'b [u8]) -> Cow<'b, [[f32; 4]]> {
        if self.format == ColorFormat::Rgba32F {
            cast_or(b, |b| self.format.get_all(b))
        } else {
            Cow::Owned(self.format.get_all(b))
        }
    }

    fn read_dense<'b>(&self, body: &'b [u8]) -> View<'b> {
        let (cb, db) = body.split_at(self.len * self.format.bytes_per_pixel());
        let color = self.colors(cb);
        let depth = self.with_depth.then(|| cast_or(db, f32s));
        if self.full {
            // Every pixel active: the body is already the sparse form.
            return View {
                len: self.len,
                runs: Cow::Owned(if self.len > 0 {
                    vec![[0, self.len as u32]]
                } else {
                    vec![]
                }),
                color,
                depth,
            };
        }
        let mut out = Builder::with_capacity(self.with_depth, self.len);
        match &depth {
            Some(d) => out.push_filtered(&color, Some(d), d, |&v| v < FAR_DEPTH),
            None => out.push_filtered(&color, None, &color, |p| p[3] > 0.0),
        }
        out.finish().into()
    }

    fn read_runs<'b>(&self, body: &'b [u8]) -> Result<View<'b>, String> {
        let (rb, pixels) = body.split_at(8 * self.nruns);
        let runs: Cow<'b, [[u32; 2]]> = cast_or(rb, |b| {
            b.chunks_exact(8)
                .map(|c| [u32_at(c, 0), u32_at(c, 4)])
                .collect()
        });
        let (mut total, mut act) = (0usize, 0usize);
        for r in runs.iter() {
            total += r[0] as usize + r[1] as usize;
            act += r[1] as usize;
        }
        if total != self.len || act != self.nactive {
            return Err(format!(
                "byte {WIRE_HEADER_BYTES}: runs cover {total} pixels with {act} active; header says {} and {}",
                self.len, self.nactive
            ));
        }
        let (cb, db) = pixels.split_at(self.nactive * self.format.bytes_per_pixel());
        Ok(View {
            len: self.len,
            runs,
            color: self.colors(cb),
            depth: self.with_depth.then(|| cast_or(db, f32s)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize, share: f64, z: bool) -> Sparse {
        let mut b = Builder::new(z);
        let mut x = 12345u64;
        for _ in 0..n {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = (x >> 11) as f64 / (1u64 << 53) as f64;
            if r < share {
                b.push_one([0.125, 0.25, 0.5, 0.75], 0.5);
            } else {
                b.skip(1);
            }
        }
        b.finish()
    }

    #[test]
    fn round_trip_exact_and_bounded() {
        for z in [false, true] {
            for share in [0.0, 0.01, 0.3, 0.6, 0.97, 1.0] {
                for f in ColorFormat::ALL {
                    for lz4 in [false, true] {
                        let mut s = sample(1000, share, z);
                        s.color.iter_mut().for_each(|c| *c = f.round_trip(*c));
                        let e = encode_sparse(&s, f, lz4);
                        let pb = f.bytes_per_pixel() + if z { 4 } else { 0 };
                        assert!(
                            e.len() <= 1000 * pb + WIRE_HEADER_BYTES,
                            "{share} {f:?}: {}",
                            e.len()
                        );
                        assert_eq!(
                            decode_sparse(&e, 1000, z).unwrap(),
                            s,
                            "{share} {f:?} {lz4}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn size_follows_active_share() {
        let small = encode_sparse(&sample(10_000, 0.1, false), ColorFormat::Rgba32F, false).len();
        let big = encode_sparse(&sample(10_000, 0.5, false), ColorFormat::Rgba32F, false).len();
        assert!(small * 3 < big, "{small} {big}");
        // An all-inactive image is the header and one run.
        assert_eq!(
            encode_sparse(&Sparse::empty(500, false), ColorFormat::Rgba8, false).len(),
            WIRE_HEADER_BYTES + 8
        );
    }

    #[test]
    fn rgba32f_messages_are_read_in_place() {
        for share in [0.3, 1.0] {
            let s = sample(1000, share, true);
            let e = encode_sparse(&s, ColorFormat::Rgba32F, false);
            let v = decode_view(&e, 1000, true).unwrap();
            assert!(matches!(v.color, Cow::Borrowed(_)), "share {share}");
            assert!(matches!(v.depth, Some(Cow::Borrowed(_))), "share {share}");
            assert_eq!(v.into_owned(), s);
        }
        // Other formats and lz4 bodies are converted.
        let s = sample(1000, 0.3, false);
        let e = encode_sparse(&s, ColorFormat::Rgba16F, false);
        assert!(matches!(
            decode_view(&e, 1000, false).unwrap().color,
            Cow::Owned(_)
        ));
        let e = encode_sparse(&s, ColorFormat::Rgba32F, true);
        assert_eq!(e[1] & LZ4, LZ4);
        assert!(matches!(
            decode_view(&e, 1000, false).unwrap().color,
            Cow::Owned(_)
        ));
    }

    #[test]
    fn full_images_are_dense_and_not_scanned() {
        let mut b = Builder::new(true);
        for k in 0..50 {
            b.push_one([0.5, 0.25, 0.125, 0.5], k as f32 / 64.0);
        }
        let s = b.finish();
        let mut e = encode_sparse(&s, ColorFormat::Rgba32F, false);
        assert_eq!(e[1], DENSE | FULL | DEPTH);
        assert_eq!(e.len(), WIRE_HEADER_BYTES + 50 * 20);
        // The receiver trusts the flag: a pixel cleared on the way stays active (no scan).
        e[WIRE_HEADER_BYTES..WIRE_HEADER_BYTES + 16].fill(0);
        let v = decode_view(&e, 50, true).unwrap();
        assert_eq!((v.active(), v.runs.as_ref()), (50, &[[0u32, 50]][..]));
        assert_eq!(v.color[0], [0.0; 4]);
        drop(v);
        // Partly active dense images are scanned, and the flag needs the dense bit.
        let mut bad = e.clone();
        bad[1] = FULL | DEPTH;
        assert!(decode_sparse(&bad, 50, true)
            .unwrap_err()
            .contains("byte 1"));
        let mut bad = e;
        bad[12] = 49;
        assert!(decode_sparse(&bad, 50, true)
            .unwrap_err()
            .contains("byte 12"));
    }

    #[test]
    fn full_messages_match_encoded_full_images() {
        for z in [false, true] {
            for f in ColorFormat::ALL {
                for n in [1usize, 63, 64, 65, 200] {
                    let mut b = Builder::new(z);
                    for k in 0..n {
                        b.push_one([k as f32 / 256.0, 0.5, 0.25, 0.75], k as f32 / 512.0);
                    }
                    let s = b.finish();
                    let want = encode_sparse(&s, f, false);
                    let mut got = vec![0xaau8; full_len(n, f, z)];
                    encode_full_into(n, f, z, &mut got, |at, c, d| {
                        for (k, (c, d)) in c.iter_mut().zip(d.iter_mut()).enumerate() {
                            *c = s.color[at + k];
                            *d = s.depth.as_ref().map_or(0.0, |v| v[at + k]);
                        }
                    });
                    assert_eq!(got, want, "{f:?} z {z} n {n}");
                }
            }
        }
    }

    #[test]
    fn rejects_bad_messages() {
        let e = encode_sparse(&sample(100, 0.3, true), ColorFormat::Rgba16F, false);
        assert!(decode_sparse(&e, 99, true).unwrap_err().contains("byte 4"));
        assert!(decode_sparse(&e, 100, false).is_err());
        assert!(decode_sparse(&e[..e.len() - 1], 100, true).is_err());
        assert!(decode_sparse(&e[..10], 100, true).is_err());
        let mut bad = e.clone();
        bad[8] = 0xff; // run count
        assert!(decode_sparse(&bad, 100, true).is_err());
        let mut bad = e;
        bad[WIRE_HEADER_BYTES] ^= 1; // first run's length
        assert!(decode_sparse(&bad, 100, true)
            .unwrap_err()
            .contains("runs cover"));
    }
}
