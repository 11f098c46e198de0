//! A bounded reader of netCDF-3 files (classic `CDF\x01` and 64-bit offset `CDF\x02`): the
//! header, and the values of one variable (or one record of a record variable), whole or a
//! contiguous range of them. A file is either held in memory or opened with only its header
//! read ([`NcFile::open`]), the values then read where they lie, so that a rank reading its
//! share of a large file reads only that share. Every count and offset is checked against the
//! file's length before anything is allocated.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;

use crate::xml::numeric::{self, Scalar};
use crate::{Location, MeshError};

const NC_DIMENSION: u32 = 0x0A;
const NC_VARIABLE: u32 = 0x0B;
const NC_ATTRIBUTE: u32 = 0x0C;
const STREAMING: u32 = 0xFFFF_FFFF;

/// A netCDF-3 external type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NcType {
    Byte,
    Char,
    Short,
    Int,
    Float,
    Double,
}

impl NcType {
    fn from_code(code: u32) -> Option<NcType> {
        Some(match code {
            1 => NcType::Byte,
            2 => NcType::Char,
            3 => NcType::Short,
            4 => NcType::Int,
            5 => NcType::Float,
            6 => NcType::Double,
            _ => return None,
        })
    }
    fn scalar(self) -> Scalar {
        match self {
            NcType::Byte => Scalar::I8,
            NcType::Char => Scalar::U8,
            NcType::Short => Scalar::I16,
            NcType::Int => Scalar::I32,
            NcType::Float => Scalar::F32,
            NcType::Double => Scalar::F64,
        }
    }
    fn size(self) -> u64 {
        self.scalar().size() as u64
    }
}

/// A dimension; `len` is 0 for the unlimited (record) dimension.
#[derive(Clone, Debug)]
pub struct Dim {
    pub name: String,
    pub len: u64,
}

/// An attribute: text for `NC_CHAR`, numbers otherwise.
#[derive(Clone, Debug, PartialEq)]
pub enum AttrValue {
    Text(String),
    Numbers(Vec<f64>),
}

/// A named attribute.
#[derive(Clone, Debug)]
pub struct Attr {
    pub name: String,
    pub value: AttrValue,
}

/// A variable of the header.
#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    /// Dimension ids, slowest first.
    pub dims: Vec<usize>,
    pub attrs: Vec<Attr>,
    pub ty: NcType,
    /// Byte offset of the data (of record 0 for a record variable).
    pub begin: u64,
    /// Whether the first dimension is the unlimited one.
    pub is_record: bool,
    /// Values per record (record variables) or in all (the others).
    pub count: u64,
}

impl Var {
    /// The text of attribute `name`, if it is a text attribute.
    pub fn text_attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|a| a.name == name)
            .and_then(|a| match &a.value {
                AttrValue::Text(t) => Some(t.as_str()),
                AttrValue::Numbers(_) => None,
            })
    }
}

/// A parsed netCDF-3 file: its header, and the bytes to read values from.
pub struct NcFile<'a> {
    /// The file's first bytes (at least its header), or all of it.
    data: Cow<'a, [u8]>,
    /// Where values beyond `data` are read from; None when `data` is the whole file.
    file: Option<File>,
    /// The file's length in bytes.
    len: u64,
    path: &'a Path,
    pub dims: Vec<Dim>,
    pub attrs: Vec<Attr>,
    pub vars: Vec<Var>,
    /// Number of records (from the header, or from the file size for a streamed file).
    pub numrecs: u64,
    /// Bytes per record over all record variables.
    recsize: u64,
    /// Variable index by name.
    index: HashMap<String, usize>,
}

struct Cursor<'a> {
    /// The bytes parsed: the file or its first part.
    data: &'a [u8],
    pos: usize,
    path: &'a Path,
    /// The whole file's length (at least `data.len()`).
    file_len: u64,
    /// Set when the header ran past `data` but not past the file: read more and parse again.
    short: bool,
}

impl<'a> Cursor<'a> {
    fn err(&self, msg: impl Into<String>) -> MeshError {
        MeshError::new(self.path, Location::Byte(self.pos as u64), msg)
    }
    /// Bytes left in the file (not only in `data`): the bound on list counts.
    fn remaining(&self) -> usize {
        usize::try_from(self.file_len - self.pos as u64).unwrap_or(usize::MAX)
    }
    fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8], MeshError> {
        let n = usize::try_from(n)
            .ok()
            .filter(|&n| n <= self.data.len() - self.pos);
        let Some(n) = n else {
            if (self.data.len() as u64) < self.file_len {
                self.short = true;
            }
            return Err(self.err(format!("header truncated in {what}")));
        };
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, MeshError> {
        let b = self.take(4, what)?;
        Ok(u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, what: &str) -> Result<u64, MeshError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_be_bytes(a))
    }
    fn pad(&mut self, n: u64, what: &str) -> Result<(), MeshError> {
        let p = (4 - n % 4) % 4;
        self.take(p, what).map(|_| ())
    }
    /// A list count, bounded so that `count` entries of at least `min_entry` bytes fit.
    fn count(&mut self, min_entry: usize, what: &str) -> Result<usize, MeshError> {
        let at = self.pos;
        let n = self.u32(what)? as usize;
        if n > self.remaining() / min_entry {
            return Err(MeshError::new(
                self.path,
                Location::Byte(at as u64),
                format!("{what} count {n} exceeds what the file can hold"),
            ));
        }
        Ok(n)
    }
    fn name(&mut self, what: &str) -> Result<String, MeshError> {
        let n = self.u32(what)? as u64;
        let b = self.take(n, what)?;
        let s = String::from_utf8_lossy(b).into_owned();
        self.pad(n, what)?;
        Ok(s)
    }
    /// A list header: `ABSENT` (two zero words) or the tag and a bounded count.
    fn list(&mut self, tag: u32, min_entry: usize, what: &str) -> Result<usize, MeshError> {
        let at = self.pos;
        let t = self.u32(what)?;
        if t == 0 {
            let n = self.u32(what)?;
            if n != 0 {
                return Err(MeshError::new(
                    self.path,
                    Location::Byte(at as u64),
                    format!("bad empty {what}"),
                ));
            }
            return Ok(0);
        }
        if t != tag {
            return Err(MeshError::new(
                self.path,
                Location::Byte(at as u64),
                format!("expected the {what} tag {tag:#x}, found {t:#x}"),
            ));
        }
        self.count(min_entry, what)
    }
    fn attrs(&mut self) -> Result<Vec<Attr>, MeshError> {
        let n = self.list(NC_ATTRIBUTE, 12, "attribute list")?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let name = self.name("attribute name")?;
            let at = self.pos;
            let ty = NcType::from_code(self.u32("attribute type")?).ok_or_else(|| {
                MeshError::new(
                    self.path,
                    Location::Byte(at as u64),
                    format!("attribute {name}: unknown type"),
                )
            })?;
            let count = self.u32("attribute length")? as u64;
            let bytes = count
                .checked_mul(ty.size())
                .ok_or_else(|| self.err("attribute too long"))?;
            let raw = self.take(bytes, "attribute values")?;
            self.pad(bytes, "attribute padding")?;
            let value = if ty == NcType::Char {
                AttrValue::Text(trim_text(raw))
            } else {
                AttrValue::Numbers(numeric::to_f64(raw, ty.scalar(), true))
            };
            out.push(Attr { name, value });
        }
        Ok(out)
    }
}

/// Text up to the first NUL, with trailing blanks removed.
pub fn trim_text(raw: &[u8]) -> String {
    let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    String::from_utf8_lossy(&raw[..end]).trim_end().to_string()
}

/// The message for a netCDF-4 (HDF5) or CDF-5 file.
fn unsupported(kind: &str) -> String {
    format!(
        "{kind} files are not supported; convert to netCDF classic first: `nccopy -k classic IN OUT`"
    )
}

/// How many bytes [`NcFile::open`] reads first, hoping the header fits.
const FIRST_READ: u64 = 64 << 10;

impl<'a> NcFile<'a> {
    /// Parses `data`, the whole file held in memory.
    pub fn parse(data: &'a [u8], path: &'a Path) -> Result<NcFile<'a>, MeshError> {
        let (f, _) = NcFile::parse_part(Cow::Borrowed(data), data.len() as u64, path);
        f
    }

    /// Opens the file at `path` and reads only its header (a first part of the file, grown
    /// until the header fits); values are read from the file when asked for.
    pub fn open(path: &'a Path) -> Result<NcFile<'a>, MeshError> {
        let io =
            |e: std::io::Error| MeshError::new(path, Location::None, format!("cannot read: {e}"));
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let mut want = FIRST_READ.min(len);
        loop {
            // `want` never exceeds the file's length.
            let mut head = vec![0u8; want as usize];
            file.read_exact_at(&mut head, 0).map_err(io)?;
            match NcFile::parse_part(Cow::Owned(head), len, path) {
                (Ok(mut f), _) => {
                    if want < len {
                        f.file = Some(file);
                    }
                    return Ok(f);
                }
                (Err(_), true) if want < len => want = want.saturating_mul(4).min(len),
                (Err(e), _) => return Err(e),
            }
        }
    }

    /// Parses the header from `data`, the first part (or all) of a file of `len` bytes.
    /// The flag says the header ran past `data`: read more and try again.
    fn parse_part(
        data: Cow<'a, [u8]>,
        len: u64,
        path: &'a Path,
    ) -> (Result<NcFile<'a>, MeshError>, bool) {
        let mut short = false;
        let r = NcFile::parse_header(data, len, path, &mut short);
        (r, short)
    }

    fn parse_header(
        data: Cow<'a, [u8]>,
        file_len: u64,
        path: &'a Path,
        short: &mut bool,
    ) -> Result<NcFile<'a>, MeshError> {
        if data.starts_with(b"\x89HDF") {
            return Err(MeshError::new(
                path,
                Location::Byte(0),
                unsupported("netCDF-4/HDF5"),
            ));
        }
        if data.starts_with(b"CDF\x05") {
            return Err(MeshError::new(
                path,
                Location::Byte(0),
                unsupported("CDF-5 (64-bit data)"),
            ));
        }
        let offset64 = match data.get(..4) {
            Some(b"CDF\x01") => false,
            Some(b"CDF\x02") => true,
            _ => {
                return Err(MeshError::new(
                    path,
                    Location::Byte(0),
                    "not a netCDF file (no CDF magic)",
                ))
            }
        };
        let mut c = Cursor {
            data: &data,
            pos: 4,
            path,
            file_len,
            short: false,
        };
        let mut header = || -> Result<_, MeshError> {
            let numrecs_raw = c.u32("number of records")?;
            let ndims = c.list(NC_DIMENSION, 8, "dimension list")?;
            let mut dims = Vec::with_capacity(ndims);
            for _ in 0..ndims {
                let name = c.name("dimension name")?;
                let len = c.u32("dimension length")? as u64;
                dims.push(Dim { name, len });
            }
            let unlimited: Vec<usize> = (0..dims.len()).filter(|&i| dims[i].len == 0).collect();
            if unlimited.len() > 1 {
                return Err(c.err("more than one unlimited dimension"));
            }
            let attrs = c.attrs()?;
            let nvars = c.list(NC_VARIABLE, 24, "variable list")?;
            let mut vars = Vec::with_capacity(nvars);
            for _ in 0..nvars {
                let name = c.name("variable name")?;
                let nd = c.count(4, "variable rank")?;
                let mut vdims = Vec::with_capacity(nd);
                for _ in 0..nd {
                    let at = c.pos;
                    let id = c.u32("dimension id")? as usize;
                    if id >= dims.len() {
                        return Err(MeshError::new(
                            path,
                            Location::Byte(at as u64),
                            format!("variable {name}: dimension id {id} out of range"),
                        ));
                    }
                    vdims.push(id);
                }
                let vattrs = c.attrs()?;
                let at = c.pos;
                let ty = NcType::from_code(c.u32("variable type")?).ok_or_else(|| {
                    MeshError::new(
                        path,
                        Location::Byte(at as u64),
                        format!("variable {name}: unknown type"),
                    )
                })?;
                let _vsize = c.u32("variable size")?;
                let begin = if offset64 {
                    c.u64("variable offset")?
                } else {
                    c.u32("variable offset")? as u64
                };
                let is_record = vdims.first().is_some_and(|&d| dims[d].len == 0);
                if vdims.iter().skip(1).any(|&d| dims[d].len == 0) {
                    return Err(c.err(format!(
                        "variable {name}: the unlimited dimension must come first"
                    )));
                }
                let mut count: u64 = 1;
                for &d in vdims.iter().skip(usize::from(is_record)) {
                    count = count
                        .checked_mul(dims[d].len)
                        .ok_or_else(|| c.err(format!("variable {name}: size overflows")))?;
                }
                vars.push(Var {
                    name,
                    dims: vdims,
                    attrs: vattrs,
                    ty,
                    begin,
                    is_record,
                    count,
                });
            }
            Ok((dims, attrs, vars, numrecs_raw))
        };
        let header = header();
        *short = c.short;
        let (dims, attrs, vars, numrecs_raw) = header?;
        let per_record: Vec<u64> = vars
            .iter()
            .filter(|v| v.is_record)
            .map(|v| v.count.saturating_mul(v.ty.size()))
            .collect();
        let recsize = match per_record.as_slice() {
            [one] => *one,
            all => all
                .iter()
                .fold(0u64, |s, &b| s.saturating_add(b.saturating_add(3) / 4 * 4)),
        };
        let index = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        let mut f = NcFile {
            data,
            file: None,
            len: file_len,
            path,
            dims,
            attrs,
            vars,
            numrecs: 0,
            recsize,
            index,
        };
        f.numrecs = if numrecs_raw == STREAMING {
            let first = f.vars.iter().filter(|v| v.is_record).map(|v| v.begin).min();
            match (first, recsize) {
                (Some(b), r) if r > 0 => file_len.saturating_sub(b) / r,
                _ => 0,
            }
        } else {
            numrecs_raw as u64
        };
        for v in &f.vars {
            f.check_extent(v)?;
        }
        Ok(f)
    }

    fn var_err(&self, v: &Var, msg: impl Into<String>) -> MeshError {
        MeshError::new(
            self.path,
            Location::Element(format!("variable {}", v.name)),
            msg,
        )
    }

    /// Checks that all of a variable's data lies inside the file.
    fn check_extent(&self, v: &Var) -> Result<(), MeshError> {
        let bytes = v.count.checked_mul(v.ty.size());
        let end = if v.is_record && self.numrecs > 0 {
            bytes.and_then(|b| {
                self.recsize
                    .checked_mul(self.numrecs - 1)
                    .and_then(|r| r.checked_add(b))
            })
        } else if v.is_record {
            Some(0)
        } else {
            bytes
        }
        .and_then(|e| e.checked_add(v.begin));
        match end {
            Some(e) if e <= self.len => Ok(()),
            _ => Err(self.var_err(
                v,
                format!(
                    "data at byte {} runs past the end of the file ({} bytes)",
                    v.begin, self.len
                ),
            )),
        }
    }

    /// The length of dimension `name`.
    pub fn dim(&self, name: &str) -> Option<u64> {
        self.dims.iter().find(|d| d.name == name).map(|d| d.len)
    }

    /// The variable `name`.
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.index.get(name).map(|&i| &self.vars[i])
    }

    /// The file's length in bytes.
    pub fn file_len(&self) -> usize {
        usize::try_from(self.len).unwrap_or(usize::MAX)
    }

    /// The lengths of a variable's dimensions (the record dimension as `numrecs`).
    pub fn shape(&self, v: &Var) -> Vec<u64> {
        v.dims
            .iter()
            .map(|&d| {
                if self.dims[d].len == 0 {
                    self.numrecs
                } else {
                    self.dims[d].len
                }
            })
            .collect()
    }

    /// The raw bytes of a fixed variable, or of record `record` of a record variable.
    pub fn bytes(&self, v: &Var, record: u64) -> Result<Cow<'_, [u8]>, MeshError> {
        self.bytes_range(v, record, 0, v.count)
    }

    /// The raw bytes of values `first..first + count` of a fixed variable, or of record
    /// `record` of a record variable (values counted in the variable's row-major order).
    pub fn bytes_range(
        &self,
        v: &Var,
        record: u64,
        first: u64,
        count: u64,
    ) -> Result<Cow<'_, [u8]>, MeshError> {
        let base = if v.is_record {
            if record >= self.numrecs {
                return Err(self.var_err(
                    v,
                    format!(
                        "record {record} out of range (the file has {})",
                        self.numrecs
                    ),
                ));
            }
            v.begin + record * self.recsize
        } else {
            v.begin
        };
        if first.checked_add(count).is_none_or(|e| e > v.count) {
            return Err(self.var_err(
                v,
                format!("values {first}..+{count} out of range ({} values)", v.count),
            ));
        }
        // check_extent bounded these sums by the file length.
        let size = v.ty.size();
        let (start, len) = (base + first * size, count * size);
        if let Some(b) = self.data.get(start as usize..(start + len) as usize) {
            return Ok(Cow::Borrowed(b));
        }
        let outside = || self.var_err(v, "data outside the file");
        let file = self.file.as_ref().ok_or_else(outside)?;
        // `len` lies inside the file (check_extent), so it is bounded by the file's size.
        let mut buf = vec![0u8; len as usize];
        file.read_exact_at(&mut buf, start).map_err(|e| {
            self.var_err(v, format!("cannot read {len} bytes at byte {start}: {e}"))
        })?;
        Ok(Cow::Owned(buf))
    }

    /// The values of a variable (one record of a record variable) as `f64`.
    pub fn read_f64(&self, v: &Var, record: u64) -> Result<Vec<f64>, MeshError> {
        self.read_f64_range(v, record, 0, v.count)
    }

    /// Values `first..first + count` of a variable (of one record) as `f64`.
    pub fn read_f64_range(
        &self,
        v: &Var,
        record: u64,
        first: u64,
        count: u64,
    ) -> Result<Vec<f64>, MeshError> {
        if v.ty == NcType::Char {
            return Err(self.var_err(v, "expected numbers, found text"));
        }
        let b = self.bytes_range(v, record, first, count)?;
        Ok(numeric::to_f64(&b, v.ty.scalar(), true))
    }

    /// The values of an integer variable as `i64`.
    pub fn read_i64(&self, v: &Var, record: u64) -> Result<Vec<i64>, MeshError> {
        self.read_i64_range(v, record, 0, v.count)
    }

    /// Values `first..first + count` of an integer variable (of one record) as `i64`.
    pub fn read_i64_range(
        &self,
        v: &Var,
        record: u64,
        first: u64,
        count: u64,
    ) -> Result<Vec<i64>, MeshError> {
        if v.ty == NcType::Char {
            return Err(self.var_err(v, "expected integers, found text"));
        }
        let b = self.bytes_range(v, record, first, count)?;
        Ok(numeric::to_i64(&b, v.ty.scalar(), true))
    }

    /// The rows of a 2-D `NC_CHAR` variable (such as `name_nod_var`) as strings.
    pub fn read_strings(&self, v: &Var) -> Result<Vec<String>, MeshError> {
        let shape = self.shape(v);
        if v.ty != NcType::Char || shape.len() != 2 || v.is_record {
            return Err(self.var_err(v, "expected a 2-D text variable"));
        }
        let width = shape[1] as usize;
        let raw = self.bytes(v, 0)?;
        if width == 0 {
            return Err(self.var_err(v, "text rows of zero width"));
        }
        Ok(raw.chunks(width).map(trim_text).collect())
    }

    /// An error about this file at a named element.
    pub fn error(&self, element: impl Into<String>, msg: impl Into<String>) -> MeshError {
        MeshError::new(self.path, Location::Element(element.into()), msg)
    }
}
