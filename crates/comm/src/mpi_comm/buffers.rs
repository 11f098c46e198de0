//! Byte counts and buffers for rsmpi calls: MPI's `int` count limit, `…v` layouts, and
//! buffer pointers that Open MPI cannot mistake for `MPI_IN_PLACE`.

use mpi::Count;

use crate::{CommError, Result};

/// The error for a buffer of `len` bytes that MPI's `int` counts cannot describe.
pub(super) fn too_big(len: impl std::fmt::Display) -> CommError {
    CommError::Mpi(format!(
        "a buffer of {len} bytes exceeds MPI's count limit of {} bytes",
        Count::MAX
    ))
}

/// MPI's limit on one buffer's element count.
pub(super) fn count(len: usize) -> Result<Count> {
    Count::try_from(len).map_err(|_| too_big(len))
}

/// Counts and displacements of a variable-size collective from per-rank byte lengths.
pub(super) fn layout(lens: &[u64]) -> Result<(Vec<Count>, Vec<Count>, usize)> {
    let mut counts = Vec::with_capacity(lens.len());
    let mut displs = Vec::with_capacity(lens.len());
    let mut total = 0usize;
    for &len in lens {
        let len = usize::try_from(len).map_err(|_| too_big(len))?;
        displs.push(count(total)?);
        counts.push(count(len)?);
        total = total
            .checked_add(len)
            .ok_or_else(|| too_big("over usize::MAX"))?;
    }
    count(total)?;
    Ok((counts, displs, total))
}

/// Cut `buf` into the pieces described by `counts` (laid out back to back).
pub(super) fn cut(buf: &[u8], counts: &[Count]) -> Vec<Vec<u8>> {
    let mut at = 0usize;
    counts
        .iter()
        .map(|&c| {
            let len = usize::try_from(c).unwrap_or(0);
            let piece = buf[at..at + len].to_vec();
            at += len;
            piece
        })
        .collect()
}

/// `data`, or for an empty buffer an empty slice of a real static array. An empty Rust slice
/// may point at address 1, which Open MPI reads as `MPI_IN_PLACE` in collectives.
pub(super) fn real_ptr(data: &[u8]) -> &[u8] {
    static ANCHOR: [u8; 1] = [0];
    if data.is_empty() {
        &ANCHOR[..0]
    } else {
        data
    }
}

/// A zeroed receive buffer of `len` bytes whose pointer is a real allocation even when empty
/// (see [`real_ptr`]).
pub(super) fn recv_buffer(len: usize) -> Vec<u8> {
    let mut buf = Vec::with_capacity(len.max(1));
    buf.resize(len, 0);
    buf
}
