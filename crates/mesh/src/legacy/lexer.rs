//! The VTK legacy format's lexer: keyword tokens, ASCII numbers and big-endian binary blocks over
//! an in-memory file, every size checked against the bytes left before anything is allocated.

use std::path::Path;

use crate::{Location, MeshError};

/// A legacy data type name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataType {
    Bit,
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
}

impl DataType {
    pub fn parse(s: &str) -> Option<DataType> {
        Some(match s.to_ascii_lowercase().as_str() {
            "bit" => DataType::Bit,
            "unsigned_char" | "vtktypeuint8" => DataType::U8,
            "char" | "signed_char" | "vtktypeint8" => DataType::I8,
            "unsigned_short" | "vtktypeuint16" => DataType::U16,
            "short" | "vtktypeint16" => DataType::I16,
            "unsigned_int" | "vtktypeuint32" => DataType::U32,
            // Legacy files store vtkIdType as 32-bit ints.
            "int" | "vtktypeint32" | "vtkidtype" | "idtype" => DataType::I32,
            "unsigned_long" | "vtktypeuint64" | "unsigned_long_long" | "unsigned___int64" => {
                DataType::U64
            }
            "long" | "vtktypeint64" | "long_long" | "__int64" => DataType::I64,
            "float" | "vtktypefloat32" => DataType::F32,
            "double" | "vtktypefloat64" => DataType::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            DataType::Bit | DataType::U8 | DataType::I8 => 1,
            DataType::U16 | DataType::I16 => 2,
            DataType::U32 | DataType::I32 | DataType::F32 => 4,
            DataType::U64 | DataType::I64 | DataType::F64 => 8,
        }
    }

    fn decode(self, b: &[u8]) -> f64 {
        let a2 = |b: &[u8]| [b[0], b[1]];
        let a4 = |b: &[u8]| [b[0], b[1], b[2], b[3]];
        let a8 = |b: &[u8]| [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        match self {
            DataType::Bit | DataType::U8 => b[0] as f64,
            DataType::I8 => b[0] as i8 as f64,
            DataType::U16 => u16::from_be_bytes(a2(b)) as f64,
            DataType::I16 => i16::from_be_bytes(a2(b)) as f64,
            DataType::U32 => u32::from_be_bytes(a4(b)) as f64,
            DataType::I32 => i32::from_be_bytes(a4(b)) as f64,
            DataType::U64 => u64::from_be_bytes(a8(b)) as f64,
            DataType::I64 => i64::from_be_bytes(a8(b)) as f64,
            DataType::F32 => f32::from_be_bytes(a4(b)) as f64,
            DataType::F64 => f64::from_be_bytes(a8(b)),
        }
    }
}

/// A cursor over the file's bytes.
pub struct Lexer<'a> {
    data: &'a [u8],
    pub pos: usize,
    path: &'a Path,
    pub binary: bool,
}

impl<'a> Lexer<'a> {
    pub fn new(data: &'a [u8], path: &'a Path) -> Self {
        Lexer {
            data,
            pos: 0,
            path,
            binary: false,
        }
    }

    /// An error at byte `at`: located by line in ASCII files, by byte offset in binary ones.
    pub fn error(&self, at: usize, msg: impl Into<String>) -> MeshError {
        let at = at.min(self.data.len());
        let loc = if self.binary {
            Location::Byte(at as u64)
        } else {
            let line = self.data[..at].iter().filter(|&&c| c == b'\n').count() + 1;
            Location::Line(line)
        };
        MeshError::new(self.path, loc, msg)
    }

    fn skip_ws(&mut self) {
        while self.pos < self.data.len() && self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    fn token_end(&self, from: usize) -> usize {
        let mut e = from;
        while e < self.data.len() && !self.data[e].is_ascii_whitespace() {
            e += 1;
        }
        e
    }

    /// The next whitespace-separated token and its offset, or None at the end of the file.
    pub fn token(&mut self) -> Option<(usize, &'a [u8])> {
        self.skip_ws();
        if self.pos >= self.data.len() {
            return None;
        }
        let start = self.pos;
        self.pos = self.token_end(start);
        Some((start, &self.data[start..self.pos]))
    }

    /// The next token without consuming it.
    pub fn peek(&self) -> Option<&'a [u8]> {
        let mut s = self.pos;
        while s < self.data.len() && self.data[s].is_ascii_whitespace() {
            s += 1;
        }
        (s < self.data.len()).then(|| &self.data[s..self.token_end(s)])
    }

    /// A token on the current line, if there is one (consumed).
    pub fn same_line(&mut self) -> Option<&'a [u8]> {
        let mut s = self.pos;
        while s < self.data.len() && matches!(self.data[s], b' ' | b'\t' | b'\r') {
            s += 1;
        }
        if s >= self.data.len() || self.data[s] == b'\n' {
            return None;
        }
        self.pos = self.token_end(s);
        Some(&self.data[s..self.pos])
    }

    /// The next token as text, naming `what` when the file ends or it is not text.
    pub fn word(&mut self, what: &str) -> Result<(usize, &'a str), MeshError> {
        let here = self.pos;
        let (at, t) = self.token().ok_or_else(|| {
            self.error(here, format!("expected {what}, found the end of the file"))
        })?;
        let s = std::str::from_utf8(t)
            .map_err(|_| self.error(at, format!("expected {what}, found non-text bytes")))?;
        Ok((at, s))
    }

    /// The next token as a count.
    pub fn count(&mut self, what: &str) -> Result<usize, MeshError> {
        let (at, s) = self.word(what)?;
        s.parse::<usize>()
            .map_err(|_| self.error(at, format!("expected {what} (a count), found {s:?}")))
    }

    /// The next token as a number.
    pub fn number(&mut self, what: &str) -> Result<f64, MeshError> {
        let (at, s) = self.word(what)?;
        s.parse::<f64>()
            .map_err(|_| self.error(at, format!("expected {what} (a number), found {s:?}")))
    }

    /// The next token as a data type name.
    pub fn data_type(&mut self) -> Result<DataType, MeshError> {
        let (at, s) = self.word("a data type")?;
        let t =
            DataType::parse(s).ok_or_else(|| self.error(at, format!("unknown data type {s:?}")))?;
        if t == DataType::Bit {
            return Err(self.error(at, "bit arrays are not supported"));
        }
        Ok(t)
    }

    /// The rest of the current line (consumed with its newline).
    pub fn rest_of_line(&mut self) -> &'a [u8] {
        let start = self.pos.min(self.data.len());
        let end = self.data[start..]
            .iter()
            .position(|&c| c == b'\n')
            .map_or(self.data.len(), |p| start + p);
        self.pos = (end + 1).min(self.data.len());
        &self.data[start..end]
    }

    /// `n` values of type `t`: ASCII tokens, or big-endian binary after the current line.
    pub fn values(&mut self, n: usize, t: DataType, what: &str) -> Result<Vec<f64>, MeshError> {
        if self.binary {
            self.rest_of_line();
            let start = self.pos;
            let left = self.data.len() - start;
            let need = n
                .checked_mul(t.size())
                .filter(|&b| b <= left)
                .ok_or_else(|| {
                    self.error(
                        start,
                        format!(
                            "{what}: {n} values of {} bytes, only {left} bytes left",
                            t.size()
                        ),
                    )
                })?;
            let bytes = &self.data[start..start + need];
            self.pos = start + need;
            Ok(bytes.chunks_exact(t.size()).map(|b| t.decode(b)).collect())
        } else {
            // Every ASCII value takes at least one byte.
            let left = self.data.len().saturating_sub(self.pos);
            if n > left {
                return Err(self.error(
                    self.pos,
                    format!("{what}: {n} values but only {left} bytes left"),
                ));
            }
            let mut v = Vec::with_capacity(n);
            for _ in 0..n {
                let (at, s) = self.word(what)?;
                let x = s
                    .parse::<f64>()
                    .map_err(|_| self.error(at, format!("{what}: {s:?} is not a number")))?;
                v.push(x);
            }
            Ok(v)
        }
    }

    /// `n` colour components in 0–1, as COLOR_SCALARS and LOOKUP_TABLE store them: unsigned
    /// bytes scaled by 1/255 in binary files, numbers already in 0–1 in ASCII ones.
    pub fn colors(&mut self, n: usize, what: &str) -> Result<Vec<f64>, MeshError> {
        if self.binary {
            Ok(self
                .values(n, DataType::U8, what)?
                .into_iter()
                .map(|v| v / 255.0)
                .collect())
        } else {
            self.values(n, DataType::F32, what)
        }
    }
}

/// Decodes VTK's %XX escapes in array names (spaces are written as %20).
pub fn decode_name(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = std::str::from_utf8(&b[i + 1..i + 3]).ok();
            if let Some(v) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}
