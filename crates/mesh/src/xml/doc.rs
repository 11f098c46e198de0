//! The XML part of a VTK XML file as a small element tree (element names, attributes, byte
//! ranges of text), parsed with quick-xml up to `<AppendedData>`, whose raw bytes are found by
//! hand (they are not XML text).

use std::path::Path;

use quick_xml::events::{BytesStart, Event};

use crate::{Location, MeshError};

/// One XML element.
#[derive(Debug)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    /// Indices of the child elements in [`Doc::elems`].
    pub children: Vec<usize>,
    /// Byte ranges of the element's text in the file.
    pub text: Vec<(usize, usize)>,
    /// Byte offset of the start tag.
    pub pos: usize,
}

impl Element {
    /// The value of attribute `key`.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
    /// A description for error messages: `<Name Name="x">` at byte N.
    pub fn describe(&self) -> String {
        match self.attr("Name") {
            Some(n) => format!("<{} Name=\"{n}\"> at byte {}", self.name, self.pos),
            None => format!("<{}> at byte {}", self.name, self.pos),
        }
    }
}

/// Where the `<AppendedData>` section's data begins.
#[derive(Clone, Copy, Debug)]
pub enum Appended {
    /// Raw bytes from this file offset (just after the `_`).
    Raw { base: usize },
    /// Base64 text from `base` to `end`.
    Base64 { base: usize, end: usize },
}

/// A parsed VTK XML file.
#[derive(Debug)]
pub struct Doc {
    pub elems: Vec<Element>,
    /// Index of the root element (`VTKFile`).
    pub root: usize,
    pub appended: Option<Appended>,
}

fn xml_err(path: &Path, pos: u64, msg: impl std::fmt::Display) -> MeshError {
    MeshError::new(path, Location::Byte(pos), format!("malformed XML: {msg}"))
}

fn element(path: &Path, e: &BytesStart<'_>, pos: usize) -> Result<Element, MeshError> {
    let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    let mut attrs = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| xml_err(path, pos as u64, err))?;
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let value = a
            .unescape_value()
            .map_err(|err| xml_err(path, pos as u64, err))?;
        attrs.push((key, value.into_owned()));
    }
    Ok(Element {
        name,
        attrs,
        children: Vec::new(),
        text: Vec::new(),
        pos,
    })
}

impl Doc {
    /// Parses `data` (the whole file).
    pub fn parse(data: &[u8], path: &Path) -> Result<Doc, MeshError> {
        let mut reader = quick_xml::Reader::from_reader(data);
        let mut elems: Vec<Element> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        let mut root = None;
        let mut appended = None;
        loop {
            let before = reader.buffer_position() as usize;
            let ev = reader
                .read_event()
                .map_err(|e| xml_err(path, reader.error_position(), e))?;
            let after = reader.buffer_position() as usize;
            let (e, is_start) = match ev {
                Event::Start(e) => (e, true),
                Event::Empty(e) => (e, false),
                Event::End(_) => {
                    stack.pop();
                    continue;
                }
                Event::Text(_) => {
                    if let Some(&p) = stack.last() {
                        elems[p].text.push((before, after));
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let el = element(path, &e, before)?;
            if el.name == "AppendedData" {
                if is_start {
                    appended = Some(find_appended(data, path, &el, after)?);
                }
                break;
            }
            let id = elems.len();
            elems.push(el);
            match stack.last() {
                Some(&p) => elems[p].children.push(id),
                None if root.is_none() => root = Some(id),
                None => return Err(xml_err(path, before as u64, "a second root element")),
            }
            if is_start {
                stack.push(id);
            }
        }
        let root = root.ok_or_else(|| {
            MeshError::new(path, Location::None, "no XML element: not a VTK XML file")
        })?;
        if elems[root].name != "VTKFile" {
            return Err(MeshError::new(
                path,
                Location::Element(elems[root].describe()),
                "the root element is not <VTKFile>",
            ));
        }
        Ok(Doc {
            elems,
            root,
            appended,
        })
    }

    /// The children of element `id` named `name`.
    pub fn children<'d>(&'d self, id: usize, name: &'d str) -> impl Iterator<Item = usize> + 'd {
        self.elems[id]
            .children
            .iter()
            .copied()
            .filter(move |&c| self.elems[c].name == name)
    }

    /// The first child of `id` named `name`.
    pub fn child(&self, id: usize, name: &str) -> Option<usize> {
        self.children(id, name).next()
    }
}

/// Locates the data of `<AppendedData encoding=…>` whose start tag ends at `after`.
fn find_appended(
    data: &[u8],
    path: &Path,
    el: &Element,
    after: usize,
) -> Result<Appended, MeshError> {
    let rest = data.get(after..).unwrap_or(&[]);
    let skip = rest
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(rest.len());
    if rest.get(skip) != Some(&b'_') {
        return Err(MeshError::new(
            path,
            Location::Byte((after + skip) as u64),
            "<AppendedData> does not start with '_'",
        ));
    }
    let base = after + skip + 1;
    match el.attr("encoding") {
        Some("raw") => Ok(Appended::Raw { base }),
        Some("base64") => {
            let tail = &data[base..];
            let len = tail
                .iter()
                .position(|b| b.is_ascii_whitespace() || *b == b'<')
                .unwrap_or(tail.len());
            Ok(Appended::Base64 {
                base,
                end: base + len,
            })
        }
        other => Err(MeshError::new(
            path,
            Location::Element(el.describe()),
            format!("unknown AppendedData encoding {other:?} (expected raw or base64)"),
        )),
    }
}
