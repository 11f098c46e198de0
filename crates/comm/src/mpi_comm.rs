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
//! Variable-size collectives first exchange the byte counts, then use the `…v` collective.
//!
//! Errors: argument problems are found before anything is sent (see the crate docs), and
//! messages that do not fit MPI's `int` counts (2^31 − 1 bytes per message or per collective
//! buffer) are [`CommError::Mpi`] on every rank of the collective. MPI's default error handler
//! (`MPI_ERRORS_ARE_FATAL`) stays installed, so a failure inside the MPI library ends the job.

use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::{Color, SimpleCommunicator};
use mpi::traits::{
    Communicator as _, CommunicatorCollectives as _, Destination as _, Root as _, Source as _,
};
use mpi::Threading;

mod buffers;
mod pending;

use buffers::{count, cut, layout, real_ptr, recv_buffer, too_big};
use pending::PendingSend;

use crate::{
    check_alltoallv_len, check_exchange, check_rank, check_split_args, check_user_tag, CommError,
    Communicator, Outgoing, ReduceOp, Result,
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
    /// Dropped (`MPI_Finalize`) with the last communicator.
    _universe: Universe,
}

/// An MPI communicator: the world from [`MpiComm::init`], or one made by `split`.
pub struct MpiComm {
    comm: ManuallyDrop<SimpleCommunicator>,
    rank: usize,
    size: usize,
    pending: Mutex<Vec<PendingSend>>,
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
        let env = Arc::new(Env {
            lock: Mutex::new(()),
            threading,
            _universe: universe,
        });
        Ok(MpiComm::wrap(SimpleCommunicator::world(), env))
    }

    fn wrap(comm: SimpleCommunicator, env: Arc<Env>) -> MpiComm {
        let rank = usize::try_from(comm.rank()).unwrap_or(0);
        let size = usize::try_from(comm.size()).unwrap_or(1);
        MpiComm {
            comm: ManuallyDrop::new(comm),
            rank,
            size,
            pending: Mutex::new(Vec::new()),
            env,
        }
    }

    /// The threading level MPI provided (Serialized or better with Open MPI).
    pub fn threading(&self) -> Threading {
        self.env.threading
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
        let send = values.to_vec();
        self.comm.all_reduce_into(&send[..], values, system_op(op));
        Ok(())
    }

    /// Every rank's byte length, on every rank.
    fn all_lens(&self, len: usize) -> Vec<u64> {
        let mut lens = vec![0u64; self.size];
        self.comm.all_gather_into(&(len as u64), &mut lens[..]);
        lens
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
        self.comm.barrier();
        Ok(())
    }

    fn send(&self, dest: usize, tag: u32, data: &[u8]) -> Result<()> {
        self.send_vec(dest, tag, data.to_vec())
    }

    fn send_vec(&self, dest: usize, tag: u32, data: Vec<u8>) -> Result<()> {
        check_rank(dest, self.size)?;
        check_user_tag(tag)?;
        count(data.len())?;
        let _g = self.enter();
        let send = PendingSend::post(&self.comm, dest, tag, data);
        self.pending
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(send);
        Ok(())
    }

    fn recv(&self, src: usize, tag: u32) -> Result<Vec<u8>> {
        check_rank(src, self.size)?;
        check_user_tag(tag)?;
        let _g = self.enter();
        let (data, _status) = self
            .root(src)
            .matched_probe_with_tag(tag as mpi::Tag)
            .matched_receive_vec::<u8>();
        Ok(data)
    }

    fn exchange(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Vec<u8>>> {
        check_exchange(sends, recvs, self.size)?;
        for &(_, _, data) in sends {
            count(data.len())?;
        }
        let _g = self.enter();
        let received = mpi::request::scope(|scope| {
            let requests: Vec<_> = sends
                .iter()
                .map(|&(dest, tag, data)| {
                    self.root(dest)
                        .immediate_send_with_tag(scope, real_ptr(data), tag as mpi::Tag)
                })
                .collect();
            let received: Vec<Vec<u8>> = recvs
                .iter()
                .map(|&(src, tag)| {
                    self.root(src)
                        .matched_probe_with_tag(tag as mpi::Tag)
                        .matched_receive_vec::<u8>()
                        .0
                })
                .collect();
            for request in requests {
                request.wait_without_status();
            }
            received
        });
        Ok(received)
    }

    fn broadcast(&self, root: usize, data: &mut Vec<u8>) -> Result<()> {
        check_rank(root, self.size)?;
        let _g = self.enter();
        let mut len = data.len() as u64;
        self.root(root).broadcast_into(&mut len);
        let len = usize::try_from(len).map_err(|_| too_big(len))?;
        count(len)?;
        if self.rank != root {
            data.clear();
            data.resize(len, 0);
        }
        if len > 0 {
            self.root(root).broadcast_into(&mut data[..]);
        }
        Ok(())
    }

    fn gather(&self, root: usize, data: &[u8]) -> Result<Option<Vec<Vec<u8>>>> {
        check_rank(root, self.size)?;
        let _g = self.enter();
        let (counts, displs, total) = layout(&self.all_lens(data.len()))?;
        if self.rank != root {
            self.root(root).gather_varcount_into(real_ptr(data));
            return Ok(None);
        }
        let mut buf = recv_buffer(total);
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            self.root(root)
                .gather_varcount_into_root(real_ptr(data), &mut part);
        }
        Ok(Some(cut(&buf, &counts)))
    }

    fn allgather(&self, data: &[u8]) -> Result<Vec<Vec<u8>>> {
        let _g = self.enter();
        let (counts, displs, total) = layout(&self.all_lens(data.len()))?;
        let mut buf = recv_buffer(total);
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            self.comm
                .all_gather_varcount_into(real_ptr(data), &mut part);
        }
        Ok(cut(&buf, &counts))
    }

    fn alltoallv(&self, sends: &[Vec<u8>]) -> Result<Vec<Vec<u8>>> {
        check_alltoallv_len(sends.len(), self.size)?;
        let _g = self.enter();
        let send_lens: Vec<u64> = sends.iter().map(|s| s.len() as u64).collect();
        let mut recv_lens = vec![0u64; self.size];
        self.comm
            .all_to_all_into(&send_lens[..], &mut recv_lens[..]);
        // Agree on whether every rank's buffers fit MPI's counts before moving any data.
        let send_layout = layout(&send_lens);
        let recv_layout = layout(&recv_lens);
        let local_bad = u64::from(send_layout.is_err() || recv_layout.is_err());
        let mut any_bad = 0u64;
        self.comm
            .all_reduce_into(&local_bad, &mut any_bad, SystemOperation::max());
        let (send_counts, send_displs, send_total) = send_layout?;
        let (recv_counts, recv_displs, recv_total) = recv_layout?;
        if any_bad != 0 {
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
            self.comm.all_to_all_varcount_into(&part, &mut recv_part);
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
