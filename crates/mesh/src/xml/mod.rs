//! VTK XML files: `.vtu` and `.pvtu` readers (unstructured grids, to tetrahedra), a `.vtp`
//! reader (poly data, to a surface), and `.vtu` / `.vtp` writers in every encoding ParaView
//! reads. Appended raw data is read by byte offset, never as XML text.

pub mod cells;
mod decode;
mod doc;
pub mod numeric;
mod pvtu_write;
mod reader;
mod write;

pub use cells::Cells;
pub use pvtu_write::write_pvtu;
pub use reader::{
    pvtu_pieces, read_pvtu, read_pvtu_share, read_pvtu_share_cells, read_vtp, read_vtu,
    read_vtu_cells,
};
pub use write::{write_vtp, write_vtu, Compression, Encoding};
