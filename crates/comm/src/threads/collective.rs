//! Collectives of the thread communicator, built over its point-to-point mailboxes.
//!
//! Each collective has its own reserved tag (from [`crate::RESERVED_TAG_BASE`] up). Because
//! collectives are called in the same order on every rank and each `(source, tag)` queue is
//! FIFO, successive collectives of one kind cannot mix up their messages.
//!
//! Algorithms: dissemination barrier (⌈log₂ n⌉ rounds), binomial-tree broadcast, direct
//! gather, all-gather and all-to-all-v, and all-reduce as a gather to rank 0, a reduction in
//! rank order there, and a broadcast of the result, so every rank gets bit-identical values.

use super::ThreadComm;
use crate::{CommError, Communicator, ReduceOp, Result, RESERVED_TAG_BASE};

const TAG_BARRIER: u32 = RESERVED_TAG_BASE;
const TAG_BROADCAST: u32 = RESERVED_TAG_BASE + 1;
const TAG_GATHER: u32 = RESERVED_TAG_BASE + 2;
pub(super) const TAG_ALLGATHER: u32 = RESERVED_TAG_BASE + 3;
const TAG_ALLTOALLV: u32 = RESERVED_TAG_BASE + 4;
const TAG_REDUCE: u32 = RESERVED_TAG_BASE + 5;
const TAG_REDUCE_RESULT: u32 = RESERVED_TAG_BASE + 6;
pub(super) const TAG_SPLIT: u32 = RESERVED_TAG_BASE + 7;

pub(super) fn barrier(c: &ThreadComm) -> Result<()> {
    let (n, r) = (c.size(), c.rank());
    let mut step = 1;
    while step < n {
        c.post((r + step) % n, TAG_BARRIER, Vec::new())?;
        c.take((r + n - step) % n, TAG_BARRIER)?;
        step <<= 1;
    }
    Ok(())
}

/// Binomial-tree broadcast on `tag` (ranks relative to `root`).
fn broadcast_on(c: &ThreadComm, tag: u32, root: usize, data: &mut Vec<u8>) -> Result<()> {
    let n = c.size();
    let rel = (c.rank() + n - root) % n;
    let mut mask = 1;
    while mask < n {
        if rel & mask != 0 {
            *data = c.take((rel - mask + root) % n, tag)?;
            break;
        }
        mask <<= 1;
    }
    mask >>= 1;
    while mask > 0 {
        if rel + mask < n {
            c.post((rel + mask + root) % n, tag, data.clone())?;
        }
        mask >>= 1;
    }
    Ok(())
}

pub(super) fn broadcast(c: &ThreadComm, root: usize, data: &mut Vec<u8>) -> Result<()> {
    broadcast_on(c, TAG_BROADCAST, root, data)
}

pub(super) fn gather(c: &ThreadComm, root: usize, data: &[u8]) -> Result<Option<Vec<Vec<u8>>>> {
    if c.rank() != root {
        c.post(root, TAG_GATHER, data.to_vec())?;
        return Ok(None);
    }
    let all = (0..c.size())
        .map(|src| {
            if src == root {
                Ok(data.to_vec())
            } else {
                c.take(src, TAG_GATHER)
            }
        })
        .collect::<Result<_>>()?;
    Ok(Some(all))
}

pub(super) fn allgather(c: &ThreadComm, tag: u32, data: &[u8]) -> Result<Vec<Vec<u8>>> {
    let (n, me) = (c.size(), c.rank());
    for dest in (0..n).filter(|&d| d != me) {
        c.post(dest, tag, data.to_vec())?;
    }
    (0..n)
        .map(|src| {
            if src == me {
                Ok(data.to_vec())
            } else {
                c.take(src, tag)
            }
        })
        .collect()
}

pub(super) fn alltoallv(c: &ThreadComm, sends: &[Vec<u8>]) -> Result<Vec<Vec<u8>>> {
    let me = c.rank();
    for (dest, data) in sends.iter().enumerate().filter(|&(d, _)| d != me) {
        c.post(dest, TAG_ALLTOALLV, data.clone())?;
    }
    (0..c.size())
        .map(|src| {
            if src == me {
                Ok(sends[me].clone())
            } else {
                c.take(src, TAG_ALLTOALLV)
            }
        })
        .collect()
}

/// Element types of `allreduce`: fixed-size little-endian encoding and the three operators.
pub(super) trait Element: Copy {
    const SIZE: usize;
    fn put(self, out: &mut Vec<u8>);
    fn get(bytes: &[u8]) -> Self;
    fn combine(self, other: Self, op: ReduceOp) -> Self;
}

impl Element for u64 {
    const SIZE: usize = 8;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(bytes: &[u8]) -> u64 {
        let mut b = [0u8; 8];
        b.copy_from_slice(bytes);
        u64::from_le_bytes(b)
    }
    /// Sums wrap, as MPI's `MPI_SUM` on unsigned integers does.
    fn combine(self, other: u64, op: ReduceOp) -> u64 {
        match op {
            ReduceOp::Sum => self.wrapping_add(other),
            ReduceOp::Min => self.min(other),
            ReduceOp::Max => self.max(other),
        }
    }
}

impl Element for f64 {
    const SIZE: usize = 8;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(bytes: &[u8]) -> f64 {
        f64::from_bits(u64::get(bytes))
    }
    /// Min and max ignore NaN operands (`f64::min`/`f64::max`).
    fn combine(self, other: f64, op: ReduceOp) -> f64 {
        match op {
            ReduceOp::Sum => self + other,
            ReduceOp::Min => self.min(other),
            ReduceOp::Max => self.max(other),
        }
    }
}

fn encode<E: Element>(values: &[E]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * E::SIZE);
    for &v in values {
        v.put(&mut out);
    }
    out
}

/// Reduce at rank 0 in rank order, then broadcast. The result message starts with a status
/// byte (1 = ok, 0 = the ranks passed different lengths), so a length mismatch is an error on
/// every rank rather than a hang.
pub(super) fn allreduce<E: Element>(c: &ThreadComm, values: &mut [E], op: ReduceOp) -> Result<()> {
    let mine = encode(values);
    let mut result = Vec::new();
    if c.rank() == 0 {
        let mut acc = values.to_vec();
        let mut ok = true;
        for src in 1..c.size() {
            let theirs = c.take(src, TAG_REDUCE)?;
            if theirs.len() != mine.len() {
                ok = false;
                continue;
            }
            for (a, chunk) in acc.iter_mut().zip(theirs.chunks_exact(E::SIZE)) {
                *a = a.combine(E::get(chunk), op);
            }
        }
        result.push(u8::from(ok));
        if ok {
            result.extend_from_slice(&encode(&acc));
        }
    } else {
        c.post(0, TAG_REDUCE, mine)?;
    }
    broadcast_on(c, TAG_REDUCE_RESULT, 0, &mut result)?;
    match result.split_first() {
        Some((1, body)) if body.len() == values.len() * E::SIZE => {
            for (v, chunk) in values.iter_mut().zip(body.chunks_exact(E::SIZE)) {
                *v = E::get(chunk);
            }
            Ok(())
        }
        _ => Err(CommError::Invalid(
            "allreduce: the ranks passed different numbers of values".into(),
        )),
    }
}

/// `split`'s all-gathered record: a presence byte, the colour, the key.
pub(super) fn encode_split(color: Option<u32>, key: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(13);
    out.push(u8::from(color.is_some()));
    out.extend_from_slice(&color.unwrap_or(0).to_le_bytes());
    out.extend_from_slice(&(key as u64).to_le_bytes());
    out
}

pub(super) fn decode_split(bytes: &[u8]) -> Result<(Option<u32>, u64)> {
    let bad = || CommError::Invalid(format!("split: malformed record of {} bytes", bytes.len()));
    if bytes.len() != 13 {
        return Err(bad());
    }
    let mut c = [0u8; 4];
    c.copy_from_slice(&bytes[1..5]);
    let color = (bytes[0] == 1).then_some(u32::from_le_bytes(c));
    Ok((color, u64::get(&bytes[5..13])))
}
