//! Bytes on the wire for sparse images: a 16-byte header, then either the runs and the active
//! pixels or, when that would be larger, every pixel (dense fallback); optionally lz4.
//!
//! Header: magic `b'T'`, flags (bit 0 dense, bit 1 depth, bit 2 lz4), colour format code, 0,
//! then little-endian u32 pixel count, run count and active count. Decoding checks every count
//! against the length the receiver expects before allocating anything.

use crate::image::ColorFormat;
use crate::sparse::{Builder, Sparse};
use crate::FAR_DEPTH;

/// Size of the message header; an encoded image is never larger than its dense form plus this.
pub const WIRE_HEADER_BYTES: usize = 16;

const MAGIC: u8 = b'T';
const DENSE: u8 = 1;
const DEPTH: u8 = 2;
const LZ4: u8 = 4;

/// Encode `s` with colour in `format`; with `lz4`, the body is compressed when that helps.
pub fn encode_sparse(s: &Sparse, format: ColorFormat, lz4: bool) -> Vec<u8> {
    let pb = format.bytes_per_pixel() + if s.has_depth() { 4 } else { 0 };
    let sparse_bytes = 8 * s.run_count() + pb * s.active();
    let dense = sparse_bytes > pb * s.len();
    let mut flags = if s.has_depth() { DEPTH } else { 0 };
    let mut body = Vec::with_capacity(if dense { pb * s.len() } else { sparse_bytes });
    if dense {
        flags |= DENSE;
        write_dense(s, format, &mut body);
    } else {
        for r in &s.runs {
            body.extend_from_slice(&r[0].to_le_bytes());
            body.extend_from_slice(&r[1].to_le_bytes());
        }
        format.put_all(&s.color, &mut body);
        if let Some(d) = &s.depth {
            d.iter()
                .for_each(|v| body.extend_from_slice(&v.to_le_bytes()));
        }
    }
    let mut packed = None;
    if lz4 && body.len() > 64 {
        let c = lz4_flex::block::compress(&body);
        if c.len() < body.len() {
            flags |= LZ4;
            packed = Some(c);
        }
    }
    let payload = packed.as_ref().unwrap_or(&body);
    let mut out = Vec::with_capacity(WIRE_HEADER_BYTES + payload.len());
    out.extend_from_slice(&[MAGIC, flags, format.code(), 0]);
    // Lengths fit in u32: layouts refuse tiles of 2^32 pixels or more.
    for v in [s.len(), s.run_count(), s.active()] {
        out.extend_from_slice(&(v as u32).to_le_bytes());
    }
    out.extend_from_slice(payload);
    out
}

fn write_dense(s: &Sparse, format: ColorFormat, body: &mut Vec<u8>) {
    let mut color = vec![[0.0f32; 4]; s.len()];
    let mut depth = s.has_depth().then(|| vec![FAR_DEPTH; s.len()]);
    s.for_each_active(|i, c, d| {
        color[i] = c;
        if let Some(dv) = &mut depth {
            dv[i] = d;
        }
    });
    format.put_all(&color, body);
    if let Some(d) = &depth {
        d.iter()
            .for_each(|v| body.extend_from_slice(&v.to_le_bytes()));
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
    if flags & !(DENSE | DEPTH | LZ4) != 0 {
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
    let pb = format.bytes_per_pixel() + if with_depth { 4 } else { 0 };
    let dense = flags & DENSE != 0;
    let body_len = if dense {
        pb * len
    } else {
        8 * nruns + pb * nactive
    };
    let raw = &bytes[WIRE_HEADER_BYTES..];
    let unpacked;
    let body: &[u8] = if flags & LZ4 != 0 {
        let mut buf = vec![0u8; body_len];
        let n = lz4_flex::block::decompress_into(raw, &mut buf)
            .map_err(|e| format!("byte {WIRE_HEADER_BYTES}: lz4: {e}"))?;
        if n != body_len {
            return Err(format!(
                "byte {WIRE_HEADER_BYTES}: lz4 body of {n} bytes, expected {body_len}"
            ));
        }
        unpacked = buf;
        &unpacked
    } else {
        raw
    };
    if body.len() != body_len {
        return Err(format!("body of {} bytes, expected {body_len}", body.len()));
    }
    if dense {
        Ok(read_dense(body, len, format, with_depth))
    } else {
        read_runs(body, len, nruns, nactive, format, with_depth)
    }
}

fn read_dense(body: &[u8], len: usize, format: ColorFormat, with_depth: bool) -> Sparse {
    let (cb, db) = body.split_at(len * format.bytes_per_pixel());
    let color = format.get_all(cb);
    let mut out = Builder::with_capacity(with_depth, len);
    if with_depth {
        let depth: Vec<f32> = db
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        out.push_filtered(&color, Some(&depth), |i| depth[i] < FAR_DEPTH);
    } else {
        out.push_filtered(&color, None, |i| color[i][3] > 0.0);
    }
    out.finish()
}

fn read_runs(
    body: &[u8],
    len: usize,
    nruns: usize,
    nactive: usize,
    format: ColorFormat,
    with_depth: bool,
) -> Result<Sparse, String> {
    let mut runs = Vec::with_capacity(nruns);
    let (mut total, mut act) = (0usize, 0usize);
    for k in 0..nruns {
        let r = [u32_at(body, 8 * k), u32_at(body, 8 * k + 4)];
        total += r[0] as usize + r[1] as usize;
        act += r[1] as usize;
        runs.push(r);
    }
    if total != len || act != nactive {
        return Err(format!(
            "byte {WIRE_HEADER_BYTES}: runs cover {total} pixels with {act} active; header says {len} and {nactive}"
        ));
    }
    let b = format.bytes_per_pixel();
    let cstart = 8 * nruns;
    let color = body[cstart..cstart + nactive * b]
        .chunks_exact(b)
        .map(|c| format.get(c))
        .collect();
    let depth = with_depth.then(|| {
        body[cstart + nactive * b..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    });
    Ok(Sparse {
        len,
        runs,
        color,
        depth,
    })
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
