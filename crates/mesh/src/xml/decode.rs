//! Decoding of one VTK XML `<DataArray>`: ascii, inline base64, appended raw or base64 data,
//! each uncompressed or compressed in blocks (zlib, lz4), with 32- or 64-bit headers in either
//! byte order. Every size is checked against the bytes that are there before it is used.

use std::borrow::Cow;
use std::io::Read;
use std::path::Path;

use base64::Engine;
use rayon::prelude::*;

use super::doc::{Appended, Doc, Element};
use super::numeric::{self, Scalar};
use crate::{Location, MeshError};

/// The block compressor named by `<VTKFile compressor=…>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compressor {
    None,
    Zlib,
    Lz4,
    Lzma,
}

/// What the `<VTKFile>` element says about how the arrays are stored.
pub struct Ctx<'a> {
    pub path: &'a Path,
    pub data: &'a [u8],
    pub doc: &'a Doc,
    pub big_endian: bool,
    pub header64: bool,
    pub compressor: Compressor,
}

/// Decoded values of an array: packed binary in the file's byte order, or ascii text (byte
/// ranges of the file).
enum Payload<'a> {
    Binary(Cow<'a, [u8]>),
    Ascii(&'a [(usize, usize)]),
}

/// A byte source: raw bytes of the file, or base64 text decoded on demand.
enum Src<'a> {
    Raw { bytes: &'a [u8], pos: usize },
    B64(B64Stream<'a>),
}

impl<'a> Src<'a> {
    fn remaining(&self) -> usize {
        match self {
            Src::Raw { bytes, pos } => bytes.len() - pos,
            Src::B64(s) => s.remaining(),
        }
    }
    fn read(&mut self, n: u64) -> Result<Cow<'a, [u8]>, String> {
        let avail = self.remaining();
        let n = usize::try_from(n)
            .ok()
            .filter(|&n| n <= avail)
            .ok_or_else(|| {
                format!("needs {n} bytes but only {avail} remain: truncated or corrupt")
            })?;
        match self {
            Src::Raw { bytes, pos } => {
                let s = &bytes[*pos..*pos + n];
                *pos += n;
                Ok(Cow::Borrowed(s))
            }
            Src::B64(s) => s.read(n).map(Cow::Owned),
        }
    }
}

/// Base64 text (no whitespace) decoded in order; a padded group may end one encoded stream
/// and another begin after it, as VTK writes headers and data separately.
struct B64Stream<'a> {
    text: &'a [u8],
    pos: usize,
    spare: Vec<u8>,
}

impl B64Stream<'_> {
    fn remaining(&self) -> usize {
        (self.text.len() - self.pos) / 4 * 3 + self.spare.len()
    }
    fn read(&mut self, n: usize) -> Result<Vec<u8>, String> {
        let engine = &base64::engine::general_purpose::STANDARD;
        let mut out = Vec::with_capacity(n);
        let take = self.spare.len().min(n);
        out.extend(self.spare.drain(..take));
        while out.len() < n {
            let rest = &self.text[self.pos..];
            let groups = rest.len() / 4;
            if groups == 0 {
                return Err("base64 data ends early".into());
            }
            // Full groups up to the next padded one decode as one run.
            let run = rest
                .iter()
                .position(|&b| b == b'=')
                .map_or(groups, |e| e / 4);
            let want = (n - out.len()).div_ceil(3);
            let g = if run == 0 { 1 } else { run.min(want) };
            engine
                .decode_vec(&rest[..4 * g], &mut out)
                .map_err(|e| format!("bad base64 at character {}: {e}", self.pos))?;
            self.pos += 4 * g;
            if out.len() > n {
                self.spare = out.split_off(n);
            }
        }
        Ok(out)
    }
}

/// Text of `el` with ASCII whitespace removed.
fn strip_ws<'a>(data: &'a [u8], el: &Element) -> Cow<'a, [u8]> {
    let pieces: Vec<&[u8]> = el.text.iter().map(|&(s, e)| &data[s..e]).collect();
    if let [one] = pieces[..] {
        let t = one.trim_ascii();
        if !t.iter().any(u8::is_ascii_whitespace) {
            return Cow::Borrowed(t);
        }
    }
    Cow::Owned(
        pieces
            .concat()
            .into_iter()
            .filter(|b| !b.is_ascii_whitespace())
            .collect(),
    )
}

/// Largest expansion of a compressed block: zlib's deflate tops out near 1032:1, LZ4 at 255:1.
fn max_expansion(c: Compressor, compressed: u64) -> u64 {
    let ratio = if c == Compressor::Lz4 { 255 } else { 1032 };
    compressed.saturating_mul(ratio).saturating_add(64)
}

impl<'a> Ctx<'a> {
    /// An error at element `el`.
    pub fn err(&self, el: &Element, msg: impl Into<String>) -> MeshError {
        MeshError::new(self.path, Location::Element(el.describe()), msg)
    }

    /// A header word (4 or 8 bytes) in the file's byte order.
    fn uint(&self, b: &[u8]) -> u64 {
        let mut a = [0u8; 8];
        let n = b.len().min(8);
        if self.big_endian {
            a[8 - n..].copy_from_slice(&b[..n]);
            u64::from_be_bytes(a)
        } else {
            a[..n].copy_from_slice(&b[..n]);
            u64::from_le_bytes(a)
        }
    }

    fn uints(&self, b: &[u8]) -> Vec<u64> {
        let ty = if self.header64 {
            Scalar::U64
        } else {
            Scalar::U32
        };
        let w = ty.size();
        b.chunks_exact(w).map(|c| self.uint(c)).collect()
    }

    /// Reads a header and the (decompressed) data that follows from `src`.
    fn unpack<'s>(&self, src: &mut Src<'s>) -> Result<Cow<'s, [u8]>, String> {
        let hs: u64 = if self.header64 { 8 } else { 4 };
        if self.compressor == Compressor::None {
            let n = self.uint(&src.read(hs)?);
            return src.read(n);
        }
        if self.compressor == Compressor::Lzma {
            return Err("vtkLZMADataCompressor is not supported: re-save the file uncompressed or with zlib/lz4".into());
        }
        let h = self.uints(&src.read(3 * hs)?);
        let (nb, bs, last) = (h[0], h[1], h[2]);
        if nb > src.remaining() as u64 / hs {
            return Err(format!("{nb} compressed blocks cannot fit in the data"));
        }
        let csizes = self.uints(&src.read(nb * hs)?);
        let total = csizes
            .iter()
            .try_fold(0u64, |s, &c| s.checked_add(c))
            .ok_or("block sizes overflow")?;
        let blob = src.read(total)?;
        if last > bs {
            return Err(format!(
                "last block size {last} exceeds the block size {bs}"
            ));
        }
        let mut start = 0usize;
        let mut jobs = Vec::with_capacity(csizes.len());
        for (i, &c) in csizes.iter().enumerate() {
            let size = if i + 1 == csizes.len() && last != 0 {
                last
            } else {
                bs
            };
            if size > max_expansion(self.compressor, c) {
                return Err(format!(
                    "block {i} claims {size} bytes from {c} compressed bytes"
                ));
            }
            let end = start + c as usize;
            jobs.push((&blob[start..end], size as usize));
            start = end;
        }
        let comp = self.compressor;
        let blocks: Vec<Result<Vec<u8>, String>> = jobs
            .par_iter()
            .enumerate()
            .map(|(i, &(c, size))| {
                let out = match comp {
                    Compressor::Lz4 => {
                        lz4_flex::block::decompress(c, size).map_err(|e| e.to_string())
                    }
                    _ => {
                        let mut out =
                            Vec::with_capacity(size.min(c.len().saturating_mul(8) + 1024));
                        flate2::read::ZlibDecoder::new(c)
                            .take(size as u64 + 1)
                            .read_to_end(&mut out)
                            .map(|_| out)
                            .map_err(|e| e.to_string())
                    }
                };
                match out {
                    Ok(o) if o.len() == size => Ok(o),
                    Ok(o) => Err(format!(
                        "block {i} decompressed to {} bytes, not {size}",
                        o.len()
                    )),
                    Err(e) => Err(format!("block {i}: {e}")),
                }
            })
            .collect();
        let mut all =
            Vec::with_capacity(blocks.iter().map(|b| b.as_ref().map_or(0, Vec::len)).sum());
        for b in blocks {
            all.extend_from_slice(&b?);
        }
        Ok(Cow::Owned(all))
    }

    /// The element's data in its stored form.
    fn payload<'e>(&self, el: &'e Element) -> Result<Payload<'e>, MeshError>
    where
        'a: 'e,
    {
        let format = el.attr("format").unwrap_or("ascii");
        let wrap = |e: String| self.err(el, e);
        match format {
            "ascii" => Ok(Payload::Ascii(&el.text)),
            "binary" => {
                let text = strip_ws(self.data, el);
                let mut src = Src::B64(B64Stream {
                    text: &text,
                    pos: 0,
                    spare: Vec::new(),
                });
                let out = self.unpack(&mut src).map(Cow::into_owned).map_err(wrap)?;
                Ok(Payload::Binary(Cow::Owned(out)))
            }
            "appended" => {
                let offset: usize = el
                    .attr("offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or_else(|| self.err(el, "appended array without a valid offset"))?;
                match self.doc.appended {
                    None => {
                        Err(self.err(el, "format=\"appended\" but the file has no <AppendedData>"))
                    }
                    Some(Appended::Raw { base }) => {
                        let start = base
                            .checked_add(offset)
                            .filter(|&s| s <= self.data.len())
                            .ok_or_else(|| {
                                self.err(el, format!("offset {offset} is past the end of the file"))
                            })?;
                        let mut src = Src::Raw {
                            bytes: &self.data[start..],
                            pos: 0,
                        };
                        let out = self.unpack(&mut src).map_err(|e| {
                            self.err(el, format!("appended data at byte {start}: {e}"))
                        })?;
                        Ok(Payload::Binary(out))
                    }
                    Some(Appended::Base64 { base, end }) => {
                        let start =
                            base.checked_add(offset)
                                .filter(|&s| s <= end)
                                .ok_or_else(|| {
                                    self.err(
                                        el,
                                        format!(
                                            "offset {offset} is past the end of the appended data"
                                        ),
                                    )
                                })?;
                        let mut src = Src::B64(B64Stream {
                            text: &self.data[start..end],
                            pos: 0,
                            spare: Vec::new(),
                        });
                        let out = self.unpack(&mut src).map(Cow::into_owned).map_err(|e| {
                            self.err(el, format!("appended data at byte {start}: {e}"))
                        })?;
                        Ok(Payload::Binary(Cow::Owned(out)))
                    }
                }
            }
            other => Err(self.err(el, format!("unknown format {other:?}"))),
        }
    }

    /// The element's type.
    pub fn scalar(&self, el: &Element) -> Result<Scalar, MeshError> {
        let t = el
            .attr("type")
            .ok_or_else(|| self.err(el, "no type attribute"))?;
        Scalar::from_vtk(t).ok_or_else(|| self.err(el, format!("unsupported type {t:?}")))
    }

    /// Components per tuple (`NumberOfComponents`, default 1).
    pub fn components(&self, el: &Element) -> Result<usize, MeshError> {
        match el.attr("NumberOfComponents") {
            None => Ok(1),
            Some(c) => c
                .trim()
                .parse::<usize>()
                .ok()
                .filter(|&c| (1..=1024).contains(&c))
                .ok_or_else(|| self.err(el, format!("bad NumberOfComponents {c:?}"))),
        }
    }

    /// The whitespace-separated tokens of text ranges.
    fn tokens<'t>(&self, ranges: &'t [(usize, usize)]) -> impl Iterator<Item = &'a [u8]> + 't
    where
        'a: 't,
    {
        let data = self.data;
        ranges
            .iter()
            .flat_map(move |&(s, e)| data[s..e].split(u8::is_ascii_whitespace))
            .filter(|t| !t.is_empty())
    }

    /// Room for the values of ascii text: the expected count, but no more than the text holds.
    fn ascii_capacity(&self, ranges: &[(usize, usize)], want: Option<usize>) -> usize {
        let chars: usize = ranges.iter().map(|&(s, e)| e - s).sum();
        want.unwrap_or(0).min(chars / 2 + 1)
    }

    fn check_len(&self, el: &Element, got: usize, want: Option<usize>) -> Result<(), MeshError> {
        match want {
            Some(w) if w != got => Err(self.err(el, format!("has {got} values, expected {w}"))),
            _ => Ok(()),
        }
    }

    fn binary_len(&self, el: &Element, b: &[u8], ty: Scalar) -> Result<(), MeshError> {
        if !b.len().is_multiple_of(ty.size()) {
            return Err(self.err(
                el,
                format!(
                    "{} bytes is not a whole number of {} values",
                    b.len(),
                    ty.vtk_name()
                ),
            ));
        }
        Ok(())
    }

    /// The element's values as `f64`; `want` is the expected value count, if known.
    pub fn read_f64(&self, el: &Element, want: Option<usize>) -> Result<Vec<f64>, MeshError> {
        let ty = self.scalar(el)?;
        let v = match self.payload(el)? {
            Payload::Binary(b) => {
                self.binary_len(el, &b, ty)?;
                numeric::to_f64(&b, ty, self.big_endian)
            }
            Payload::Ascii(ranges) => {
                let mut v = Vec::with_capacity(self.ascii_capacity(ranges, want));
                for t in self.tokens(ranges) {
                    v.push(parse_f64(t).ok_or_else(|| {
                        self.err(el, format!("bad number {:?}", String::from_utf8_lossy(t)))
                    })?);
                }
                v
            }
        };
        self.check_len(el, v.len(), want)?;
        Ok(v)
    }

    /// The element's values as `i64` (indices, offsets, types); `want` as in [`Ctx::read_f64`].
    pub fn read_i64(&self, el: &Element, want: Option<usize>) -> Result<Vec<i64>, MeshError> {
        let ty = self.scalar(el)?;
        let v = match self.payload(el)? {
            Payload::Binary(b) => {
                self.binary_len(el, &b, ty)?;
                numeric::to_i64(&b, ty, self.big_endian)
            }
            Payload::Ascii(ranges) => {
                let mut v = Vec::with_capacity(self.ascii_capacity(ranges, want));
                for t in self.tokens(ranges) {
                    let s = std::str::from_utf8(t).ok();
                    let x = s.and_then(|s| s.parse::<i64>().ok()).or_else(|| {
                        parse_f64(t)
                            .filter(|f| f.fract() == 0.0 && f.abs() < 9.0e15)
                            .map(|f| f as i64)
                    });
                    v.push(x.ok_or_else(|| {
                        self.err(el, format!("bad integer {:?}", String::from_utf8_lossy(t)))
                    })?);
                }
                v
            }
        };
        self.check_len(el, v.len(), want)?;
        Ok(v)
    }
}

fn parse_f64(t: &[u8]) -> Option<f64> {
    std::str::from_utf8(t).ok()?.parse().ok()
}
