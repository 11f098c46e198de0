//! Same-host transport for large messages: each rank owns one shared segment (a `memfd`) that
//! every rank on its host maps; a large message to a host peer is copied into a block of the
//! sender's segment in one piece, and only a small descriptor travels through MPI. The
//! receiver reads the block in place ([`crate::Received`] lends it) and gives it back by
//! setting a flag in the block's header when the message is dropped.
//!
//! Open MPI's shared-memory transport (`vader`) copies a large message twice, in 32 KB
//! fragments through a pipeline that both ranks must drive; here the sender copies once and
//! the receiver not at all.
//!
//! Lifetime: a `memfd` has no name, so nothing is left behind when a rank exits or dies; its
//! memory goes away when the last rank that maps it exits. Peers open it once at start-up
//! through `/proc/<pid>/fd/<fd>` (same user), verify a random token in its header, and the
//! owner closes its descriptor after every rank has agreed (one all-reduce) that all mappings
//! succeeded; if any failed, no rank uses the transport.
//!
//! Segment layout: a 64-byte header (token, world rank), then blocks, 64-byte aligned, each a
//! 64-byte header (`released` flag, sequence number, length) and the message.

use std::collections::hash_map::RandomState;
use std::fs::File;
use std::hash::{BuildHasher, Hasher};
use std::os::fd::{AsRawFd, FromRawFd};
use std::sync::atomic::{fence, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use mpi::collective::SystemOperation;
use mpi::topology::{Communicator as _, SimpleCommunicator};
use mpi::traits::CommunicatorCollectives as _;

use crate::{Lent, Received};

/// The environment variable that turns the transport off (`off` or `0`).
pub const SHM_ENV: &str = "TESSERA_MPI_SHM";
/// The size of each rank's segment (address space; pages are used as blocks touch them).
pub const SEGMENT_BYTES: usize = 256 << 20;
/// Smaller messages go through MPI itself.
pub const MIN_SHM_BYTES: usize = 32 << 10;
/// The length of a descriptor: offset, sequence number and length (u64 each).
pub const DESC_BYTES: usize = 24;

const ALIGN: usize = 64;
const SEGMENT_HEADER: usize = 64;
const BLOCK_HEADER: usize = 64;
/// Block header words: the `released` flag (u32 at 0), sequence (u64 at 8), length (u64 at 16).
const SEQ_AT: usize = 8;
const LEN_AT: usize = 16;

/// One mapping of a segment.
pub(super) struct Segment {
    ptr: *mut u8,
    len: usize,
}

// SAFETY: the mapping is plain shared memory; concurrent access goes through atomics (headers)
// or through blocks that the protocol gives to one side at a time.
unsafe impl Send for Segment {}
// SAFETY: as above.
unsafe impl Sync for Segment {}

impl Segment {
    /// A new anonymous segment of `len` bytes and its file (kept open until peers mapped it).
    fn create(len: usize) -> std::io::Result<(Segment, File)> {
        // SAFETY: the name is a NUL-terminated literal; the flags are valid.
        let fd = unsafe { libc::memfd_create(c"tessera-comm".as_ptr(), libc::MFD_CLOEXEC) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `fd` is a fresh descriptor that nothing else owns.
        let file = unsafe { File::from_raw_fd(fd) };
        file.set_len(len as u64)?;
        Ok((Segment::map(&file, len)?, file))
    }

    /// Map the segment that rank process `pid` holds open as descriptor `fd`.
    fn open(pid: u64, fd: u64, len: usize) -> std::io::Result<Segment> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(format!("/proc/{pid}/fd/{fd}"))?;
        if file.metadata()?.len() < len as u64 {
            return Err(std::io::Error::other("segment shorter than expected"));
        }
        Segment::map(&file, len)
    }

    fn map(file: &File, len: usize) -> std::io::Result<Segment> {
        // SAFETY: a fresh shared mapping of an open file of at least `len` bytes.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Segment {
            ptr: ptr.cast(),
            len,
        })
    }

    /// The 8-byte word at `at` (8-aligned, inside the segment: callers check).
    fn word(&self, at: usize) -> &AtomicU64 {
        debug_assert!(at.is_multiple_of(8) && at + 8 <= self.len);
        // SAFETY: in bounds and aligned (the mapping is page-aligned); shared words are only
        // accessed atomically.
        unsafe { &*self.ptr.add(at).cast::<AtomicU64>() }
    }

    /// The `released` flag of the block at `off`.
    fn released(&self, off: usize) -> &AtomicU32 {
        debug_assert!(off.is_multiple_of(ALIGN) && off + BLOCK_HEADER <= self.len);
        // SAFETY: in bounds and aligned, accessed atomically only.
        unsafe { &*self.ptr.add(off).cast::<AtomicU32>() }
    }

    /// The bytes `at..at + len` (inside the segment: callers check).
    ///
    /// # Safety
    /// Nobody may write them while the slice lives (the block protocol's guarantee).
    unsafe fn bytes(&self, at: usize, len: usize) -> &[u8] {
        debug_assert!(at + len <= self.len);
        // SAFETY: in bounds (the caller's check); no writer meanwhile (the caller's promise).
        unsafe { std::slice::from_raw_parts(self.ptr.add(at), len) }
    }
}

impl Drop for Segment {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `map`; nothing borrows it any more (lent blocks hold an
        // `Arc` of their segment).
        unsafe { libc::munmap(self.ptr.cast(), self.len) };
    }
}

/// A block of this rank's segment that a message occupies until its receiver releases it.
struct Block {
    off: usize,
    size: usize,
}

/// This rank's blocks in use, by offset, and the last sequence number handed out.
struct Outbox {
    blocks: Vec<Block>,
    seq: u64,
}

impl Outbox {
    /// Forget the blocks their receivers released, then place `len` bytes in the lowest gap
    /// that fits (so blocks reuse pages already touched): `(offset, sequence)`, or `None` when
    /// nothing fits.
    fn alloc(&mut self, seg: &Segment, len: usize) -> Option<(usize, u64)> {
        let size = BLOCK_HEADER
            .checked_add(len)?
            .checked_next_multiple_of(ALIGN)?;
        self.blocks
            .retain(|b| seg.released(b.off).load(Ordering::Acquire) == 0);
        let mut at = SEGMENT_HEADER;
        let mut index = self.blocks.len();
        for (i, b) in self.blocks.iter().enumerate() {
            if b.off - at >= size {
                index = i;
                break;
            }
            at = b.off + b.size;
        }
        if index == self.blocks.len() && seg.len - at < size {
            return None;
        }
        self.blocks.insert(index, Block { off: at, size });
        self.seq += 1;
        seg.released(at).store(0, Ordering::Relaxed);
        seg.word(at + SEQ_AT).store(self.seq, Ordering::Relaxed);
        seg.word(at + LEN_AT).store(len as u64, Ordering::Relaxed);
        Some((at, self.seq))
    }
}

/// A block of a peer's segment lent to this rank; dropping it releases the block.
struct LentBlock {
    seg: Arc<Segment>,
    off: usize,
    len: usize,
}

impl Lent for LentBlock {
    fn bytes(&self) -> &[u8] {
        // SAFETY: checked in bounds by `Arena::take`; the sender does not reuse the block
        // before `drop` releases it.
        unsafe { self.seg.bytes(self.off + BLOCK_HEADER, self.len) }
    }
}

impl Drop for LentBlock {
    fn drop(&mut self) {
        self.seg.released(self.off).store(1, Ordering::Release);
    }
}

/// This process's shared segment and its host peers' segments.
pub(super) struct Arena {
    own: Segment,
    outbox: Mutex<Outbox>,
    /// By world rank: the segments of the other ranks on this host.
    peers: Vec<Option<Arc<Segment>>>,
}

fn random_token() -> u64 {
    let mut h = RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.finish() | 1
}

/// What each rank tells its host peers at set-up: usable, world rank, pid, fd, token.
const RECORD: usize = 5;

impl Arena {
    /// Set the transport up on `world` (collective over it). `None` on every rank when it is
    /// turned off, when there is one rank, or when any rank failed to create or map a segment;
    /// `None` also on a rank alone on its host.
    pub(super) fn setup(world: &SimpleCommunicator) -> Option<Arena> {
        let size = usize::try_from(world.size()).unwrap_or(1);
        if size < 2 {
            return None;
        }
        let me = usize::try_from(world.rank()).unwrap_or(0);
        let off = std::env::var(SHM_ENV).is_ok_and(|v| matches!(v.trim(), "off" | "0"));
        let all_ok = |ok: bool| {
            let mut all = 0u64;
            world.all_reduce_into(&u64::from(ok), &mut all, SystemOperation::min());
            all == 1
        };
        if !all_ok(!off) {
            return None;
        }
        let node = world.split_shared(world.rank());
        let node_size = usize::try_from(node.size()).unwrap_or(1);
        let created = if node_size > 1 {
            Segment::create(SEGMENT_BYTES).ok()
        } else {
            None
        };
        let token = random_token();
        if let Some((seg, _)) = &created {
            seg.word(0).store(token, Ordering::Relaxed);
            seg.word(8).store(me as u64, Ordering::Relaxed);
        }
        let fd = created.as_ref().map_or(0, |(_, f)| f.as_raw_fd() as u64);
        let record: [u64; RECORD] = [
            u64::from(created.is_some()),
            me as u64,
            u64::from(std::process::id()),
            fd,
            token,
        ];
        let mut records = vec![0u64; RECORD * node_size];
        node.all_gather_into(&record[..], &mut records[..]);
        let mut peers: Vec<Option<Arc<Segment>>> = (0..size).map(|_| None).collect();
        let mut ok = node_size == 1 || created.is_some();
        for r in records.chunks_exact(RECORD) {
            let rank = usize::try_from(r[1]).unwrap_or(usize::MAX);
            if rank == me || !ok {
                continue;
            }
            let seg = (r[0] == 1 && rank < size)
                .then(|| Segment::open(r[2], r[3], SEGMENT_BYTES).ok())
                .flatten()
                .filter(|s| {
                    s.word(0).load(Ordering::Relaxed) == r[4]
                        && s.word(8).load(Ordering::Relaxed) == r[1]
                });
            match seg {
                Some(s) => peers[rank] = Some(Arc::new(s)),
                None => ok = false,
            }
        }
        // After this every peer has opened (or failed to open) this rank's file.
        let usable = all_ok(ok);
        let (own, _file) = created?;
        usable.then(|| Arena {
            own,
            outbox: Mutex::new(Outbox {
                blocks: Vec::new(),
                seq: 0,
            }),
            peers,
        })
    }

    /// An arena of `len` bytes whose world rank 1 is this process itself (its own segment
    /// mapped a second time), for tests of what goes through it.
    #[cfg(test)]
    pub(super) fn loopback(len: usize) -> Arena {
        let (own, file) = Segment::create(len).expect("memfd segment");
        let peer = Segment::open(u64::from(std::process::id()), file.as_raw_fd() as u64, len)
            .expect("the segment opens through /proc");
        Arena {
            own,
            outbox: Mutex::new(Outbox {
                blocks: Vec::new(),
                seq: 0,
            }),
            peers: vec![None, Some(Arc::new(peer))],
        }
    }

    /// Whether world rank `rank` is a peer on this host with a mapped segment.
    pub(super) fn has_peer(&self, rank: usize) -> bool {
        self.peers.get(rank).is_some_and(Option::is_some)
    }

    /// Copy `data` into a block of this rank's segment: the descriptor to send, or `None` when
    /// no block is free.
    pub(super) fn put(&self, data: &[u8]) -> Option<[u8; DESC_BYTES]> {
        self.put_with(data.len(), &mut |block| block.copy_from_slice(data))
    }

    /// Let `write` fill a block of `len` bytes of this rank's segment (the message is written
    /// once, where its receiver reads it): the descriptor to send, or `None` (and `write` not
    /// called) when no block is free.
    pub(super) fn put_with(
        &self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
    ) -> Option<[u8; DESC_BYTES]> {
        let (off, seq) = self
            .outbox
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .alloc(&self.own, len)?;
        // SAFETY: the block `off` is this rank's until its receiver releases it (nobody else
        // reads or writes it before the descriptor is sent), and it holds `len` bytes after
        // its header (`alloc` checked).
        let block =
            unsafe { std::slice::from_raw_parts_mut(self.own.ptr.add(off + BLOCK_HEADER), len) };
        write(block);
        fence(Ordering::Release);
        let mut desc = [0u8; DESC_BYTES];
        desc[0..8].copy_from_slice(&(off as u64).to_le_bytes());
        desc[8..16].copy_from_slice(&seq.to_le_bytes());
        desc[16..24].copy_from_slice(&(len as u64).to_le_bytes());
        Some(desc)
    }

    /// The message that world rank `from` described with `desc`, lent in place.
    pub(super) fn take(&self, from: usize, desc: &[u8]) -> Result<Received, String> {
        let seg = self
            .peers
            .get(from)
            .and_then(Option::as_ref)
            .ok_or_else(|| {
                format!("a shared-memory descriptor from rank {from}, not a host peer")
            })?;
        if desc.len() != DESC_BYTES {
            return Err(format!(
                "a shared-memory descriptor of {} bytes (expected {DESC_BYTES})",
                desc.len()
            ));
        }
        let field = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&desc[8 * i..8 * i + 8]);
            u64::from_le_bytes(b)
        };
        let (off, seq, len) = (field(0), field(1), field(2));
        let fits = usize::try_from(off)
            .ok()
            .zip(usize::try_from(len).ok())
            .filter(|&(o, l)| {
                o.is_multiple_of(ALIGN)
                    && o >= SEGMENT_HEADER
                    && o.checked_add(BLOCK_HEADER)
                        .and_then(|e| e.checked_add(l))
                        .is_some_and(|e| e <= seg.len)
            });
        let (off, len) = fits.ok_or_else(|| {
            format!("shared-memory block at byte {off} of {len} bytes is outside the segment")
        })?;
        fence(Ordering::Acquire);
        let header = (
            seg.word(off + SEQ_AT).load(Ordering::Relaxed),
            seg.word(off + LEN_AT).load(Ordering::Relaxed),
            seg.released(off).load(Ordering::Relaxed),
        );
        if header != (seq, len as u64, 0) {
            return Err(format!(
                "shared-memory block at byte {off} holds (sequence, length, released) {header:?}, \
                 expected ({seq}, {len}, 0)"
            ));
        }
        Ok(Received::lent(Box::new(LentBlock {
            seg: Arc::clone(seg),
            off,
            len,
        })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segment(len: usize) -> Segment {
        Segment::create(len).expect("memfd segment").0
    }

    #[test]
    fn blocks_fill_the_lowest_gap_and_come_back_when_released() {
        let seg = segment(1 << 16);
        let mut out = Outbox {
            blocks: Vec::new(),
            seq: 0,
        };
        // 1000 bytes take 1088 (header + rounded up to 64).
        let a = out.alloc(&seg, 1000).expect("room");
        let b = out.alloc(&seg, 1000).expect("room");
        let c = out.alloc(&seg, 100).expect("room");
        assert_eq!((a, b, c), ((64, 1), (64 + 1088, 2), (64 + 2 * 1088, 3)));
        // Release b; a block of at most its size goes there, a larger one after c.
        seg.released(b.0).store(1, Ordering::Release);
        assert_eq!(
            out.alloc(&seg, 2000).map(|x| x.0),
            Some(64 + 2 * 1088 + 192)
        );
        assert_eq!(out.alloc(&seg, 1024), Some((64 + 1088, 5)));
        // Too large for what is left: none.
        assert_eq!(out.alloc(&seg, 1 << 16), None);
        assert_eq!(out.alloc(&seg, usize::MAX - 10), None);
    }

    #[test]
    fn a_message_is_lent_in_place_and_released_on_drop() {
        let arena = Arena::loopback(1 << 20);
        let data: Vec<u8> = (0..100_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let desc = arena.put(&data).expect("room");
        let got = arena.take(1, &desc).expect("a valid descriptor");
        assert!(got.is_lent());
        assert_eq!(&got[..], &data[..]);
        // Until released, the block is not reused; a second message goes after it.
        let desc2 = arena.put(&data[..10]).expect("room");
        assert_eq!(&desc2[..8], &(64u64 + 64 + 100_032).to_le_bytes());
        drop(got);
        assert_eq!(arena.own.released(64).load(Ordering::Acquire), 1);
        // Released: the next message reuses the first block.
        let desc3 = arena.put(&data[..5]).expect("room");
        assert_eq!(&desc3[..8], &64u64.to_le_bytes());
        // A descriptor that does not match the block's header is refused.
        let err = arena.take(1, &desc).expect_err("stale sequence number");
        assert!(err.contains("expected (1, 100000, 0)"), "{err}");
        let mut bad = desc3;
        bad[0..8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        assert!(arena
            .take(1, &bad)
            .expect_err("out of bounds")
            .contains("outside"));
        assert!(arena
            .take(0, &desc3)
            .expect_err("no peer")
            .contains("not a host peer"));
        assert!(arena
            .take(1, &desc3[..8])
            .expect_err("short")
            .contains("8 bytes"));
    }
}
