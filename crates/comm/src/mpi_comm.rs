//! MPI implementation of [`crate::Communicator`] over rsmpi.
//!
//! [`MpiComm::init`] calls `MPI_Init_thread` asking for `MPI_THREAD_SERIALIZED` and returns the
//! world communicator; a singleton run (no `mpirun`) works and has one rank. The rsmpi
//! `Universe` is kept alive in an `Arc` shared by the world and every communicator split from
//! it, so `MPI_Finalize` runs when the last of them is dropped; drop them on the main thread.
//!
//! Threads: the trait is `Send + Sync`, so one process-wide lock serialises every MPI call made
//! through these communicators (hence the serialized threading level). A blocking receive holds
//! the lock, so two threads of one rank must not wait on each other through MPI.
//!
//! Point-to-point: `send` copies the buffer (`send_vec` takes it over) and posts `MPI_Isend`,
//! keeping the request until a later call finds it complete (or `Drop` waits for it, up to
//! [`DROP_WAIT`]), so it never blocks on the receiver.
//! `exchange` posts non-blocking sends, then receives each `(source, tag)` in order with a
//! matched probe (`MPI_Mprobe`) sized by the probed message, then waits for the sends.
//!
//! Same host: a message of at least [`shm::MIN_SHM_BYTES`] to a rank on this host is copied
//! once into this rank's shared segment and only a descriptor goes through MPI ([`shm`],
//! `framing`); `exchange_written` and `send_written` let the caller write such a message
//! straight into the block (no copy at all); `exchange_lent` hands such messages to the
//! receiver in place, `recv` and `exchange` copy them out once. `TESSERA_MPI_SHM=off` turns
//! this off.
//!
//! Waiting: on a host with more ranks than cores, waits poll non-blocking calls between short
//! sleeps instead of spinning in MPI, so that idle ranks give their cores to busy ones
//! ([`wait`]; `TESSERA_MPI_WAIT=sleep|block|auto`).
//! Variable-size collectives first exchange the byte counts, then use the `…v` collective.
//!
//! Errors: argument problems are found before anything is sent (see the crate docs), and
//! messages that do not fit MPI's `int` counts (2^31 − 1 bytes per message or per collective
//! buffer) are [`CommError::Mpi`] on every rank of the collective. MPI's default error handler
//! (`MPI_ERRORS_ARE_FATAL`) stays installed, so a failure inside the MPI library ends the job.

use std::borrow::Cow;
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::{Color, Group as _, SimpleCommunicator};
use mpi::traits::{
    Communicator as _, CommunicatorCollectives as _, Destination as _, Root as _, Source as _,
};
use mpi::Threading;

mod buffers;
mod framing;
mod pending;
pub mod shm;
pub mod wait;

use buffers::{count, cut, layout, real_ptr, recv_buffer, too_big};
use pending::PendingSend;
pub use wait::WaitPolicy;

use crate::{
    check_alltoallv_len, check_exchange, check_rank, check_split_args, check_user_tag, CommError,
    Communicator, Outgoing, Received, ReduceOp, Result, Writer, Written,
};

/// How long dropping a communicator waits for its pending sends to be received.
pub const DROP_WAIT: Duration = Duration::from_secs(30);

fn system_op(op: ReduceOp) -> SystemOperation {
    match op {
        ReduceOp::Sum => SystemOperation::sum(),
        ReduceOp::Min => SystemOperation::min(),
        ReduceOp::Max => SystemOperation::max(),
    }
}

/// What every communicator of this process shares: the MPI lock and the universe.
struct Env {
    lock: Mutex<()>,
    threading: Threading,
    /// How this process waits for MPI (decided once, at `init`).
    wait: WaitPolicy,
    /// The same-host transport, when it is on and this rank has host peers.
    arena: Option<shm::Arena>,
    /// Dropped (`MPI_Finalize`) with the last communicator.
    _universe: Universe,
}

/// An MPI communicator: the world from [`MpiComm::init`], or one made by `split`.
pub struct MpiComm {
    comm: ManuallyDrop<SimpleCommunicator>,
    rank: usize,
    size: usize,
    pending: Mutex<Vec<PendingSend>>,
    /// By rank: the world rank of a host peer that messages go to through the shared-memory
    /// transport (see [`framing`]); `None` for this rank, other hosts, or no transport.
    host_peer: Vec<Option<usize>>,
    env: Arc<Env>,
}

// SAFETY: every MPI call made through an `MpiComm` (including freeing its communicator and its
// pending requests) happens while holding the process-wide `Env::lock`, which provides the
// serialisation that `MPI_THREAD_SERIALIZED` asks of the caller. The raw handles are only
// touched under that lock.
unsafe impl Send for MpiComm {}
// SAFETY: as above; `&MpiComm` methods take the lock before touching MPI.
unsafe impl Sync for MpiComm {}

impl MpiComm {
    /// Initialise MPI and return the world communicator. Fails if MPI was already initialised
    /// in this process (call it once, from the main thread).
    pub fn init() -> Result<MpiComm> {
        let (universe, threading) = mpi::initialize_with_threading(Threading::Serialized)
            .ok_or_else(|| CommError::Mpi("MPI is already initialised in this process".into()))?;
        let world = SimpleCommunicator::world();
        let env = Arc::new(Env {
            lock: Mutex::new(()),
            threading,
            wait: WaitPolicy::from_env(),
            arena: shm::Arena::setup(&world),
            _universe: universe,
        });
        Ok(MpiComm::wrap(world, env))
    }

    fn wrap(comm: SimpleCommunicator, env: Arc<Env>) -> MpiComm {
        let rank = usize::try_from(comm.rank()).unwrap_or(0);
        let size = usize::try_from(comm.size()).unwrap_or(1);
        let host_peer = match &env.arena {
            Some(arena) => {
                let ranks: Vec<mpi::Rank> = (0..comm.size()).collect();
                let world = SimpleCommunicator::world().group();
                comm.group()
                    .translate_ranks(&ranks, &world)
                    .into_iter()
                    .enumerate()
                    .map(|(r, w)| {
                        let w = w.and_then(|w| usize::try_from(w).ok());
                        w.filter(|&w| r != rank && arena.has_peer(w))
                    })
                    .collect()
            }
            None => vec![None; size],
        };
        MpiComm {
            comm: ManuallyDrop::new(comm),
            rank,
            size,
            pending: Mutex::new(Vec::new()),
            host_peer,
            env,
        }
    }

    /// Whether ranks that talk to `peer` through the shared-memory transport: `(arena, world
    /// rank of peer)`.
    fn host_peer(&self, peer: usize) -> Option<(&shm::Arena, usize)> {
        let world = self.host_peer.get(peer).copied().flatten()?;
        Some((self.env.arena.as_ref()?, world))
    }

    /// The MPI message that carries `data` to `dest` (see [`framing`]).
    fn outgoing<'d>(&self, dest: usize, data: Cow<'d, [u8]>) -> Cow<'d, [u8]> {
        match self.host_peer(dest) {
            Some((arena, _)) => framing::outgoing(arena, data),
            None => data,
        }
    }

    /// Receive the next message from `src` with `tag`, reading a shared block in place.
    fn take(&self, src: usize, tag: u32) -> Result<Received> {
        let raw = self.receive(src, tag);
        match self.host_peer(src) {
            Some((arena, world)) => framing::incoming(arena, src, world, raw),
            None => Ok(raw.into()),
        }
    }

    /// The MPI message that carries a message of `len` bytes filled by `write` to `dest`.
    fn written(&self, dest: usize, len: usize, write: Writer<'_>) -> Vec<u8> {
        match self.host_peer(dest) {
            Some((arena, _)) => framing::outgoing_written(arena, len, write),
            None => crate::written_vec(len, write),
        }
    }

    /// Post one send (kept pending until complete; see [`PendingSend`]).
    fn post(&self, dest: usize, tag: u32, data: Cow<'_, [u8]>) -> Result<()> {
        check_rank(dest, self.size)?;
        check_user_tag(tag)?;
        count(data.len())?;
        let _g = self.enter();
        let wire = self.outgoing(dest, data).into_owned();
        self.keep_pending(PendingSend::post(&self.comm, dest, tag, wire));
        Ok(())
    }

    fn keep_pending(&self, send: PendingSend) {
        self.pending
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(send);
    }

    /// Post `sends`, receive `recvs` in order, then wait for the sends.
    fn exchange_in(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Received>> {
        check_exchange(sends, recvs, self.size)?;
        for &(_, _, data) in sends {
            count(data.len())?;
        }
        let _g = self.enter();
        let wires: Vec<(usize, u32, Cow<'_, [u8]>)> = sends
            .iter()
            .map(|&(dest, tag, data)| (dest, tag, self.outgoing(dest, Cow::Borrowed(data))))
            .collect();
        self.transfer(&wires, recvs)
    }

    /// Post the MPI messages `wires`, receive `recvs` in order, then wait for the sends
    /// (the caller holds the MPI lock).
    fn transfer(
        &self,
        wires: &[(usize, u32, Cow<'_, [u8]>)],
        recvs: &[(usize, u32)],
    ) -> Result<Vec<Received>> {
        let received = mpi::request::scope(|scope| {
            let requests: Vec<_> = wires
                .iter()
                .map(|(dest, tag, data)| {
                    let wait = self.wait_for(data.len() as u64);
                    let r = self.root(*dest).immediate_send_with_tag(
                        scope,
                        real_ptr(data),
                        *tag as mpi::Tag,
                    );
                    (wait, r)
                })
                .collect();
            let received: Vec<Result<Received>> = recvs
                .iter()
                .map(|&(src, tag)| self.take(src, tag))
                .collect();
            for (wait, request) in requests {
                wait::finish(wait, request);
            }
            received
        });
        received.into_iter().collect()
    }

    /// The threading level MPI provided (Serialized or better with Open MPI).
    pub fn threading(&self) -> Threading {
        self.env.threading
    }

    /// How this process waits for MPI operations (see [`wait`]).
    pub fn wait_policy(&self) -> WaitPolicy {
        self.env.wait
    }

    /// Take the process-wide MPI lock and retire completed sends.
    fn enter(&self) -> MutexGuard<'_, ()> {
        let guard = self.env.lock.lock().unwrap_or_else(|e| e.into_inner());
        let mut pending = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        let still: Vec<PendingSend> = pending.drain(..).filter_map(PendingSend::test).collect();
        *pending = still;
        guard
    }

    fn root(&self, root: usize) -> mpi::topology::Process<'_> {
        self.comm.process_at_rank(root as mpi::Rank)
    }

    /// Element-wise all-reduce of any MPI element type, in place.
    fn allreduce<T: mpi::datatype::Equivalence + Copy>(
        &self,
        values: &mut [T],
        op: ReduceOp,
    ) -> Result<()> {
        if values.is_empty() {
            return Ok(());
        }
        count(values.len())?;
        let _g = self.enter();
        self.reduce_locked(values, op);
        Ok(())
    }

    /// The all-reduce of [`MpiComm::allreduce`], with the lock already held.
    fn reduce_locked<T: mpi::datatype::Equivalence + Copy>(&self, values: &mut [T], op: ReduceOp) {
        let send = values.to_vec();
        if self.env.wait == WaitPolicy::Block {
            self.comm.all_reduce_into(&send[..], values, system_op(op));
        } else {
            mpi::request::scope(|s| {
                let r = self
                    .comm
                    .immediate_all_reduce_into(s, &send[..], values, system_op(op));
                wait::finish(self.env.wait, r);
            });
        }
    }

    /// Every rank's byte length, on every rank.
    fn all_lens(&self, len: usize) -> Vec<u64> {
        let mut lens = vec![0u64; self.size];
        let len = len as u64;
        if self.env.wait == WaitPolicy::Block {
            self.comm.all_gather_into(&len, &mut lens[..]);
        } else {
            mpi::request::scope(|s| {
                let r = self.comm.immediate_all_gather_into(s, &len, &mut lens[..]);
                wait::finish(self.env.wait, r);
            });
        }
        lens
    }

    /// How to wait for a collective that moves `bytes` in all (the same on every rank):
    /// sleeping waits only for small ones. A large transfer through Open MPI's shared-memory
    /// pipeline needs both sides to drive it, which a rank asleep between tests would stall.
    fn wait_for(&self, bytes: u64) -> WaitPolicy {
        if bytes > wait::SLEEP_MAX_BYTES {
            WaitPolicy::Block
        } else {
            self.env.wait
        }
    }

    /// Broadcast `buf` from `root`, waiting as `w` says.
    fn broadcast_into<B: mpi::datatype::BufferMut + ?Sized>(
        &self,
        w: WaitPolicy,
        root: usize,
        buf: &mut B,
    ) {
        if w == WaitPolicy::Block {
            self.root(root).broadcast_into(buf);
        } else {
            mpi::request::scope(|s| {
                let r = self.root(root).immediate_broadcast_into(s, buf);
                wait::finish(w, r);
            });
        }
    }

    /// Receive the next message from `src` with `tag`, sized by a matched probe. Under
    /// [`WaitPolicy::Sleep`] the probe (waiting for the message to arrive) is tested between
    /// sleeps; the receive of a matched message, a transfer under way, blocks.
    fn receive(&self, src: usize, tag: u32) -> Vec<u8> {
        let source = self.root(src);
        let tag = tag as mpi::Tag;
        let matched = if self.env.wait == WaitPolicy::Block {
            source.matched_probe_with_tag(tag)
        } else {
            wait::poll(|| source.immediate_matched_probe_with_tag(tag))
        };
        matched.matched_receive_vec::<u8>().0
    }
}

impl Drop for MpiComm {
    /// Waits (up to [`DROP_WAIT`]) for the sends that `send` left pending, then frees the
    /// communicator. A send still unreceived after that is abandoned and its buffer leaked
    /// (MPI may still read it), with a warning, so that a peer that stopped receiving cannot
    /// hang this rank's exit.
    fn drop(&mut self) {
        let _guard = self.env.lock.lock().unwrap_or_else(|e| e.into_inner());
        let mut pending = std::mem::take(self.pending.get_mut().unwrap_or_else(|e| e.into_inner()));
        let deadline = Instant::now() + DROP_WAIT;
        loop {
            pending = pending.into_iter().filter_map(PendingSend::test).collect();
            if pending.is_empty() || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        if !pending.is_empty() {
            eprintln!(
                "warning: rank {}: {} sent messages were never received; abandoning them",
                self.rank,
                pending.len()
            );
            pending.into_iter().for_each(PendingSend::abandon);
        }
        // SAFETY: `comm` is not used after this (we are in `drop`).
        unsafe { ManuallyDrop::drop(&mut self.comm) };
    }
}

impl Communicator for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn barrier(&self) -> Result<()> {
        let _g = self.enter();
        if self.env.wait == WaitPolicy::Block {
            self.comm.barrier();
        } else {
            wait::finish(self.env.wait, self.comm.immediate_barrier());
        }
        Ok(())
    }

    fn send(&self, dest: usize, tag: u32, data: &[u8]) -> Result<()> {
        self.post(dest, tag, Cow::Borrowed(data))
    }

    fn send_vec(&self, dest: usize, tag: u32, data: Vec<u8>) -> Result<()> {
        self.post(dest, tag, Cow::Owned(data))
    }

    fn recv(&self, src: usize, tag: u32) -> Result<Vec<u8>> {
        check_rank(src, self.size)?;
        check_user_tag(tag)?;
        let _g = self.enter();
        Ok(self.take(src, tag)?.into_vec())
    }

    fn exchange(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Vec<u8>>> {
        Ok(self
            .exchange_in(sends, recvs)?
            .into_iter()
            .map(Received::into_vec)
            .collect())
    }

    fn exchange_lent(
        &self,
        sends: &[Outgoing<'_>],
        recvs: &[(usize, u32)],
    ) -> Result<Vec<Received>> {
        self.exchange_in(sends, recvs)
    }

    fn exchange_written(
        &self,
        sends: &mut [Written<'_>],
        recvs: &[(usize, u32)],
    ) -> Result<Vec<Received>> {
        for (dest, tag, len, _) in sends.iter() {
            check_rank(*dest, self.size)?;
            check_user_tag(*tag)?;
            count(*len)?;
        }
        check_exchange(&[], recvs, self.size)?;
        let _g = self.enter();
        let wires: Vec<(usize, u32, Cow<'_, [u8]>)> = sends
            .iter_mut()
            .map(|(dest, tag, len, write)| {
                let wire = self.written(*dest, *len, &mut **write);
                (*dest, *tag, Cow::Owned(wire))
            })
            .collect();
        self.transfer(&wires, recvs)
    }

    fn send_written(&self, dest: usize, tag: u32, len: usize, write: Writer<'_>) -> Result<()> {
        check_rank(dest, self.size)?;
        check_user_tag(tag)?;
        count(len)?;
        let _g = self.enter();
        let wire = self.written(dest, len, write);
        self.keep_pending(PendingSend::post(&self.comm, dest, tag, wire));
        Ok(())
    }

    fn broadcast(&self, root: usize, data: &mut Vec<u8>) -> Result<()> {
        check_rank(root, self.size)?;
        let _g = self.enter();
        let mut len = data.len() as u64;
        self.broadcast_into(self.env.wait, root, &mut len);
        let len = usize::try_from(len).map_err(|_| too_big(len))?;
        count(len)?;
        if self.rank != root {
            data.clear();
            data.resize(len, 0);
        }
        if len > 0 {
            self.broadcast_into(self.wait_for(len as u64), root, &mut data[..]);
        }
        Ok(())
    }

    fn gather(&self, root: usize, data: &[u8]) -> Result<Option<Vec<Vec<u8>>>> {
        check_rank(root, self.size)?;
        let _g = self.enter();
        let (counts, displs, total) = layout(&self.all_lens(data.len()))?;
        let (wait, at) = (self.wait_for(total as u64), self.root(root));
        if self.rank != root {
            if wait == WaitPolicy::Block {
                at.gather_varcount_into(real_ptr(data));
            } else {
                mpi::request::scope(|s| {
                    wait::finish(wait, at.immediate_gather_varcount_into(s, real_ptr(data)));
                });
            }
            return Ok(None);
        }
        let mut buf = recv_buffer(total);
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            if wait == WaitPolicy::Block {
                at.gather_varcount_into_root(real_ptr(data), &mut part);
            } else {
                mpi::request::scope(|s| {
                    let r = at.immediate_gather_varcount_into_root(s, real_ptr(data), &mut part);
                    wait::finish(wait, r);
                });
            }
        }
        Ok(Some(cut(&buf, &counts)))
    }

    fn allgather(&self, data: &[u8]) -> Result<Vec<Vec<u8>>> {
        let _g = self.enter();
        let (counts, displs, total) = layout(&self.all_lens(data.len()))?;
        let mut buf = recv_buffer(total);
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            let wait = self.wait_for(total as u64);
            if wait == WaitPolicy::Block {
                self.comm
                    .all_gather_varcount_into(real_ptr(data), &mut part);
            } else {
                mpi::request::scope(|s| {
                    let r =
                        self.comm
                            .immediate_all_gather_varcount_into(s, real_ptr(data), &mut part);
                    wait::finish(wait, r);
                });
            }
        }
        Ok(cut(&buf, &counts))
    }

    fn alltoallv(&self, sends: &[Vec<u8>]) -> Result<Vec<Vec<u8>>> {
        check_alltoallv_len(sends.len(), self.size)?;
        let _g = self.enter();
        let send_lens: Vec<u64> = sends.iter().map(|s| s.len() as u64).collect();
        let mut recv_lens = vec![0u64; self.size];
        if self.env.wait == WaitPolicy::Block {
            self.comm
                .all_to_all_into(&send_lens[..], &mut recv_lens[..]);
        } else {
            mpi::request::scope(|s| {
                let r = self
                    .comm
                    .immediate_all_to_all_into(s, &send_lens[..], &mut recv_lens[..]);
                wait::finish(self.env.wait, r);
            });
        }
        // Agree on whether every rank's buffers fit MPI's counts before moving any data.
        let send_layout = layout(&send_lens);
        let recv_layout = layout(&recv_lens);
        // ... and on the largest number of bytes a rank moves, which decides how to wait.
        let moved = send_lens
            .iter()
            .chain(&recv_lens)
            .fold(0u64, |a, &b| a.saturating_add(b));
        let mut any_bad = [
            u64::from(send_layout.is_err() || recv_layout.is_err()),
            moved,
        ];
        self.reduce_locked(&mut any_bad, ReduceOp::Max);
        let wait = self.wait_for(any_bad[1]);
        let (send_counts, send_displs, send_total) = send_layout?;
        let (recv_counts, recv_displs, recv_total) = recv_layout?;
        if any_bad[0] != 0 {
            return Err(CommError::Mpi(
                "all-to-all-v: another rank's buffers exceed MPI's count limit".into(),
            ));
        }
        let mut packed = Vec::with_capacity(send_total.max(1));
        for s in sends {
            packed.extend_from_slice(s);
        }
        let mut buf = recv_buffer(recv_total);
        {
            let part = Partition::new(&packed[..], &send_counts[..], &send_displs[..]);
            let mut recv_part = PartitionMut::new(&mut buf[..], &recv_counts[..], &recv_displs[..]);
            if wait == WaitPolicy::Block {
                self.comm.all_to_all_varcount_into(&part, &mut recv_part);
            } else {
                mpi::request::scope(|s| {
                    let r = self
                        .comm
                        .immediate_all_to_all_varcount_into(s, &part, &mut recv_part);
                    wait::finish(wait, r);
                });
            }
        }
        Ok(cut(&buf, &recv_counts))
    }

    fn allreduce_u64(&self, values: &mut [u64], op: ReduceOp) -> Result<()> {
        self.allreduce(values, op)
    }

    fn allreduce_f64(&self, values: &mut [f64], op: ReduceOp) -> Result<()> {
        self.allreduce(values, op)
    }

    fn split(&self, color: Option<u32>, key: usize) -> Result<Option<Box<dyn Communicator>>> {
        check_split_args(color, key)?;
        let color = match color {
            Some(c) => Color::with_value(c as mpi::Rank),
            None => Color::undefined(),
        };
        let _g = self.enter();
        let sub = self
            .comm
            .split_by_color_with_key(color, key as mpi::topology::Key);
        Ok(sub.map(|c| Box::new(MpiComm::wrap(c, Arc::clone(&self.env))) as Box<dyn Communicator>))
    }

    fn abort(&self, code: i32) -> ! {
        abort_world(code)
    }
}

/// End the whole MPI job with `code` (`MPI_Abort` on the world). Without an initialised (and
/// not yet finalised) MPI, exits the process with `code` instead. Does not take the MPI lock:
/// it is meant for panics, when another thread may hold it.
pub fn abort_world(code: i32) -> ! {
    if mpi::environment::is_initialized() && !mpi::environment::is_finalized() {
        SimpleCommunicator::world().abort(code)
    } else {
        std::process::exit(code)
    }
}
