//! In-process thread ranks implementing [`crate::Communicator`], for unit tests.
//!
//! [`run`] starts `n` threads, rank `r` running `f(&comm_r)`, and returns each rank's outcome.
//! Messages go through per-destination mailboxes keyed by `(source, tag)`, each a FIFO queue, so
//! `send` never blocks and messages between a pair with one tag arrive in the order sent.
//! Collectives are built over point-to-point messages on tags from [`crate::RESERVED_TAG_BASE`]
//! up (see [`collective`]).
//!
//! Failure is contagious and prompt: when a rank panics (or calls `abort`), every other rank's
//! next or current wait returns [`CommError::PeerFailed`] with the failed rank's number; when a
//! rank returns while a peer still waits for a message from it, that wait fails the same way.
//! Waits poll the failure state every few milliseconds, so nothing hangs. A wait that sees no
//! message and no failure for the run's timeout (default [`DEFAULT_TIMEOUT`]) returns
//! [`CommError::Timeout`], which turns a deadlock in the code under test into an error.
//!
//! Rank numbers in `PeerFailed` are world ranks: the index into [`run`]'s result vector, also
//! inside sub-communicators made by `split`.

mod collective;

use std::collections::{HashMap, VecDeque};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant};

use crate::{
    check_alltoallv_len, check_exchange, check_rank, check_split_args, check_user_tag, CommError,
    Communicator, Outgoing, ReduceOp, Result,
};

/// How long a wait may see neither a message nor a failure before it gives up.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(60);
/// How often a waiting rank looks at the failure state.
const POLL: Duration = Duration::from_millis(5);
/// Stack size of each rank's thread (the main thread's usual 8 MiB).
const STACK_SIZE: usize = 8 << 20;
/// "No rank has failed" in [`World::failed`].
const NONE_FAILED: usize = usize::MAX;

/// Run `f` on `n` thread ranks and return each rank's outcome, in rank order: `Ok(value)`, or
/// `Err(payload)` when that rank panicked. Waits use [`DEFAULT_TIMEOUT`].
pub fn run<T, F>(n: usize, f: F) -> Vec<thread::Result<T>>
where
    T: Send,
    F: Fn(&dyn Communicator) -> T + Sync,
{
    run_with_timeout(n, DEFAULT_TIMEOUT, f)
}

/// [`run`], with waits that give up with [`CommError::Timeout`] after `timeout`.
pub fn run_with_timeout<T, F>(n: usize, timeout: Duration, f: F) -> Vec<thread::Result<T>>
where
    T: Send,
    F: Fn(&dyn Communicator) -> T + Sync,
{
    let world = Arc::new(World::new(n, timeout));
    let group = Arc::new(Group::new(world.new_group_id(), (0..n).collect()));
    let f = &f;
    thread::scope(|scope| {
        let mut handles = Vec::with_capacity(n);
        for rank in 0..n {
            let comm = ThreadComm::new(rank, Arc::clone(&group), Arc::clone(&world));
            let spawned = thread::Builder::new()
                .name(format!("rank-{rank}"))
                .stack_size(STACK_SIZE)
                .spawn_scoped(scope, move || {
                    let out = catch_unwind(AssertUnwindSafe(|| f(&comm)));
                    if out.is_err() {
                        comm.world.fail(rank);
                    }
                    comm.world.done[rank].store(true, Ordering::SeqCst);
                    out
                });
            handles.push(spawned.inspect_err(|_| {
                world.fail(rank);
                world.done[rank].store(true, Ordering::SeqCst);
            }));
        }
        handles
            .into_iter()
            .enumerate()
            .map(|(rank, h)| match h {
                Ok(h) => h.join().and_then(|out| out),
                Err(e) => Err(
                    Box::new(format!("cannot start thread for rank {rank}: {e}"))
                        as Box<dyn std::any::Any + Send>,
                ),
            })
            .collect()
    })
}

/// [`run`], then the values of all ranks; if any rank panicked, re-raises the lowest panicking
/// rank's panic here (for tests that expect every rank to succeed).
pub fn run_ok<T, F>(n: usize, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(&dyn Communicator) -> T + Sync,
{
    let mut values = Vec::with_capacity(n);
    for out in run(n, f) {
        match out {
            Ok(v) => values.push(v),
            Err(payload) => std::panic::resume_unwind(payload),
        }
    }
    values
}

/// Identifies one group made by `split`: (parent group id, split number, colour).
type SplitKey = (u64, u64, u32);

/// The messages waiting for one rank, by (source rank, tag).
type Queues = HashMap<(usize, u32), VecDeque<Vec<u8>>>;

/// State shared by all ranks of one [`run`], and by every communicator split from its world.
struct World {
    /// The first rank to fail (panic or abort), or [`NONE_FAILED`].
    failed: AtomicUsize,
    /// `done[r]`: world rank `r` has returned (or failed).
    done: Vec<AtomicBool>,
    /// Groups being created by `split`, keyed by (parent group, split number, colour), with the
    /// number of members that have not picked theirs up yet.
    pending_groups: Mutex<HashMap<SplitKey, (Arc<Group>, usize)>>,
    next_group: AtomicU64,
    timeout: Duration,
}

impl World {
    fn new(n: usize, timeout: Duration) -> World {
        World {
            failed: AtomicUsize::new(NONE_FAILED),
            done: (0..n).map(|_| AtomicBool::new(false)).collect(),
            pending_groups: Mutex::new(HashMap::new()),
            next_group: AtomicU64::new(0),
            timeout,
        }
    }

    fn new_group_id(&self) -> u64 {
        self.next_group.fetch_add(1, Ordering::Relaxed)
    }

    /// Record that world rank `rank` failed (the first failure wins).
    fn fail(&self, rank: usize) {
        let _ = self
            .failed
            .compare_exchange(NONE_FAILED, rank, Ordering::SeqCst, Ordering::SeqCst);
    }

    fn failed(&self) -> Option<usize> {
        match self.failed.load(Ordering::SeqCst) {
            NONE_FAILED => None,
            r => Some(r),
        }
    }

    /// The group made by split number `seq` of group `parent` for `color`: the first member to
    /// arrive creates it, the others share it.
    fn join_group(&self, key: SplitKey, members: Vec<usize>) -> Arc<Group> {
        let mut pending = lock(&self.pending_groups);
        let size = members.len();
        let entry = pending
            .entry(key)
            .or_insert_with(|| (Arc::new(Group::new(self.new_group_id(), members)), size));
        let group = Arc::clone(&entry.0);
        entry.1 -= 1;
        if entry.1 == 0 {
            pending.remove(&key);
        }
        group
    }
}

/// One communicator's ranks and mailboxes.
struct Group {
    id: u64,
    /// World rank of each rank of this group.
    members: Vec<usize>,
    /// `boxes[d]`: messages waiting for rank `d` of this group.
    boxes: Vec<Mailbox>,
}

impl Group {
    fn new(id: u64, members: Vec<usize>) -> Group {
        let boxes = members.iter().map(|_| Mailbox::default()).collect();
        Group { id, members, boxes }
    }
}

#[derive(Default)]
struct Mailbox {
    queues: Mutex<Queues>,
    arrived: Condvar,
}

/// Lock a mutex, ignoring poisoning: a panicking rank never leaves a queue half-updated.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// One thread rank's handle on a communicator.
pub struct ThreadComm {
    rank: usize,
    group: Arc<Group>,
    world: Arc<World>,
    /// How many times this rank has split this communicator (the same on every rank, since
    /// `split` is collective).
    splits: AtomicU64,
}

impl ThreadComm {
    fn new(rank: usize, group: Arc<Group>, world: Arc<World>) -> ThreadComm {
        ThreadComm {
            rank,
            group,
            world,
            splits: AtomicU64::new(0),
        }
    }

    fn world_rank(&self) -> usize {
        self.group.members[self.rank]
    }

    /// Queue a message for `dest` (any tag, internal ones included). Never blocks.
    fn post(&self, dest: usize, tag: u32, data: Vec<u8>) -> Result<()> {
        if let Some(f) = self.world.failed() {
            return Err(CommError::PeerFailed(f));
        }
        let mailbox = &self.group.boxes[dest];
        lock(&mailbox.queues)
            .entry((self.rank, tag))
            .or_default()
            .push_back(data);
        mailbox.arrived.notify_all();
        Ok(())
    }

    /// Wait for the next message from `src` with `tag` (any tag, internal ones included).
    fn take(&self, src: usize, tag: u32) -> Result<Vec<u8>> {
        let mailbox = &self.group.boxes[self.rank];
        let src_world = self.group.members[src];
        let start = Instant::now();
        let mut queues = lock(&mailbox.queues);
        loop {
            if let Some(msg) = queues.get_mut(&(src, tag)).and_then(VecDeque::pop_front) {
                return Ok(msg);
            }
            if let Some(f) = self.world.failed() {
                return Err(CommError::PeerFailed(f));
            }
            if self.world.done[src_world].load(Ordering::SeqCst) {
                return Err(CommError::PeerFailed(src_world));
            }
            if start.elapsed() >= self.world.timeout {
                return Err(CommError::Timeout(src));
            }
            queues = mailbox
                .arrived
                .wait_timeout(queues, POLL)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

impl Communicator for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.group.members.len()
    }

    fn barrier(&self) -> Result<()> {
        collective::barrier(self)
    }

    fn send(&self, dest: usize, tag: u32, data: &[u8]) -> Result<()> {
        self.send_vec(dest, tag, data.to_vec())
    }

    fn send_vec(&self, dest: usize, tag: u32, data: Vec<u8>) -> Result<()> {
        check_rank(dest, self.size())?;
        check_user_tag(tag)?;
        self.post(dest, tag, data)
    }

    fn recv(&self, src: usize, tag: u32) -> Result<Vec<u8>> {
        check_rank(src, self.size())?;
        check_user_tag(tag)?;
        self.take(src, tag)
    }

    fn exchange(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Vec<u8>>> {
        check_exchange(sends, recvs, self.size())?;
        for &(dest, tag, data) in sends {
            self.post(dest, tag, data.to_vec())?;
        }
        recvs
            .iter()
            .map(|&(src, tag)| self.take(src, tag))
            .collect()
    }

    fn broadcast(&self, root: usize, data: &mut Vec<u8>) -> Result<()> {
        check_rank(root, self.size())?;
        collective::broadcast(self, root, data)
    }

    fn gather(&self, root: usize, data: &[u8]) -> Result<Option<Vec<Vec<u8>>>> {
        check_rank(root, self.size())?;
        collective::gather(self, root, data)
    }

    fn allgather(&self, data: &[u8]) -> Result<Vec<Vec<u8>>> {
        collective::allgather(self, collective::TAG_ALLGATHER, data)
    }

    fn alltoallv(&self, sends: &[Vec<u8>]) -> Result<Vec<Vec<u8>>> {
        check_alltoallv_len(sends.len(), self.size())?;
        collective::alltoallv(self, sends)
    }

    fn allreduce_u64(&self, values: &mut [u64], op: ReduceOp) -> Result<()> {
        collective::allreduce(self, values, op)
    }

    fn allreduce_f64(&self, values: &mut [f64], op: ReduceOp) -> Result<()> {
        collective::allreduce(self, values, op)
    }

    fn split(&self, color: Option<u32>, key: usize) -> Result<Option<Box<dyn Communicator>>> {
        check_split_args(color, key)?;
        let seq = self.splits.fetch_add(1, Ordering::Relaxed);
        let all = collective::allgather(
            self,
            collective::TAG_SPLIT,
            &collective::encode_split(color, key),
        )?;
        let Some(color) = color else {
            return Ok(None);
        };
        let mut chosen = Vec::new();
        for (rank, bytes) in all.iter().enumerate() {
            let (c, k) = collective::decode_split(bytes)?;
            if c == Some(color) {
                chosen.push((k, rank));
            }
        }
        chosen.sort_unstable();
        let new_rank = chosen
            .iter()
            .position(|&(_, r)| r == self.rank)
            .ok_or_else(|| CommError::Invalid("split lost this rank".into()))?;
        let members = chosen.iter().map(|&(_, r)| self.group.members[r]).collect();
        let group = self.world.join_group((self.group.id, seq, color), members);
        Ok(Some(Box::new(ThreadComm::new(
            new_rank,
            group,
            Arc::clone(&self.world),
        ))))
    }

    fn abort(&self, code: i32) -> ! {
        let rank = self.world_rank();
        self.world.fail(rank);
        panic!("rank {rank} aborted the run with code {code}");
    }
}
