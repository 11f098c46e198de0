//! Test bodies that every [`Communicator`] implementation must pass, written once.
//!
//! Each body is a collective `fn(&dyn Communicator) -> Result<(), String>` that computes the
//! expected results independently (from ranks and a byte pattern) and returns `Err` naming the
//! first mismatch. The thread communicator's unit tests run them for 1..=33 ranks; the MPI
//! self-checking program `comm_check` (crate `tests`) runs all of them in one `mpirun` launch
//! per rank count.

use crate::{CommError, Communicator, ReduceOp, MAX_USER_TAG, RESERVED_TAG_BASE};

/// A test body: collective, `Err` describes the first failed check.
pub type Body = fn(&dyn Communicator) -> Result<(), String>;

/// Every body, with its name, in the order `comm_check` runs them.
pub const BODIES: &[(&str, Body)] = &[
    ("ring_exchange", ring_exchange),
    ("exchange_uneven", exchange_uneven),
    ("alltoallv_uneven", alltoallv_uneven),
    ("gather_allgather", gather_allgather),
    ("broadcast", broadcast),
    ("allreduce_u64", allreduce_u64),
    ("allreduce_f64", allreduce_f64),
    ("split_parity", split_parity),
    ("split_thirds", split_thirds),
    ("sendrecv_shifts", sendrecv_shifts),
    ("lent_messages", lent_messages),
    ("written_messages", written_messages),
    ("argument_errors", argument_errors),
];

/// Run every body in order; `Err((name, message))` for the first that fails.
pub fn run_all(comm: &dyn Communicator) -> Result<usize, (&'static str, String)> {
    for &(name, body) in BODIES {
        body(comm).map_err(|e| (name, e))?;
    }
    Ok(BODIES.len())
}

/// The bytes rank `from` sends to rank `to` in message `salt`, of length `len`.
pub fn pattern(from: usize, to: usize, salt: usize, len: usize) -> Vec<u8> {
    (0..len)
        .map(|i| ((from * 131 + to * 31 + salt * 17 + i * 7) % 251) as u8)
        .collect()
}

/// Turn a communication error into the body's error, naming the step.
fn step<T>(what: &str, r: crate::Result<T>) -> Result<T, String> {
    r.map_err(|e| format!("{what}: {e}"))
}

fn expect<T: PartialEq + std::fmt::Debug>(what: &str, got: &T, want: &T) -> Result<(), String> {
    if got == want {
        Ok(())
    } else {
        Err(format!("{what}: got {got:?}, want {want:?}"))
    }
}

/// Length of a large ring message: well past MPI's eager limits, so a blocking `send` would
/// deadlock the ring.
const LARGE: usize = 70_000;

/// Send two messages on each of three tags to the right neighbour, receive from the left one
/// (sends first: `send` must not block, also for the large messages of tag 7); checks per-tag
/// FIFO order.
pub fn ring_exchange(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let (right, left) = ((r + 1) % n, (r + n - 1) % n);
    let tags = [0u32, 7, MAX_USER_TAG];
    let len = |from: usize, tag: u32, k: usize| {
        let small = (from * 13 + tag as usize % 5 * 3 + k * 11) % 40;
        if tag == 7 {
            LARGE + small
        } else {
            small
        }
    };
    for tag in tags {
        for k in 0..2 {
            let data = pattern(r, right, k, len(r, tag, k));
            step("ring send", c.send(right, tag, &data))?;
        }
    }
    // Receive the tags in the reverse order: queues are per tag.
    for tag in tags.iter().rev() {
        for k in 0..2 {
            let got = step("ring recv", c.recv(left, *tag))?;
            let want = pattern(left, r, k, len(left, *tag, k));
            expect(
                &format!("ring message {k} on tag {tag} from {left}"),
                &got,
                &want,
            )?;
        }
    }
    step("barrier", c.barrier())
}

/// Whether rank `a` sends to rank `b` in [`exchange_uneven`] (not symmetric; some self-sends).
fn talks(a: usize, b: usize) -> bool {
    (a * 3 + b) % 4 != 1
}

fn uneven_len(a: usize, b: usize) -> usize {
    (a * 7 + b * 5) % 23
}

/// A batched exchange with uneven, empty and missing messages, a second message on one pair
/// (FIFO) and receives listed in a different order from the sends.
pub fn exchange_uneven(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let mut bufs = Vec::new();
    for d in (0..n).filter(|&d| talks(r, d)) {
        bufs.push((d, 3, pattern(r, d, 0, uneven_len(r, d))));
        bufs.push((d, 4, Vec::new()));
        if d == (r + 1) % n {
            bufs.push((d, 3, pattern(r, d, 1, uneven_len(d, r) + 1)));
        }
    }
    let sends: Vec<_> = bufs
        .iter()
        .map(|(d, t, b)| (*d, *t, b.as_slice()))
        .collect();
    let mut recvs = Vec::new();
    let mut want = Vec::new();
    for s in (0..n).rev().filter(|&s| talks(s, r)) {
        recvs.push((s, 4));
        want.push(Vec::new());
        recvs.push((s, 3));
        want.push(pattern(s, r, 0, uneven_len(s, r)));
        if r == (s + 1) % n {
            recvs.push((s, 3));
            want.push(pattern(s, r, 1, uneven_len(r, s) + 1));
        }
    }
    let got = step("exchange", c.exchange(&sends, &recvs))?;
    expect("exchange results", &got, &want)?;
    let none = step("empty exchange", c.exchange(&[], &[]))?;
    expect("empty exchange", &none.len(), &0)
}

/// All-to-all-v with uneven sizes, many empty messages and one rank that sends nothing, then
/// one where every message is empty.
pub fn alltoallv_uneven(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let silent = n - 1;
    let len = |from: usize, to: usize| {
        if from == silent && n > 1 {
            0
        } else {
            (from * 5 + to * 3) % 7
        }
    };
    let sends: Vec<Vec<u8>> = (0..n).map(|d| pattern(r, d, 2, len(r, d))).collect();
    let got = step("alltoallv", c.alltoallv(&sends))?;
    let want: Vec<Vec<u8>> = (0..n).map(|s| pattern(s, r, 2, len(s, r))).collect();
    expect("alltoallv results", &got, &want)?;
    let empty = step("empty alltoallv", c.alltoallv(&vec![Vec::new(); n]))?;
    expect("empty alltoallv", &empty, &vec![Vec::new(); n])
}

/// Gather of variable sizes (empty ones included) at the first and the last rank, then
/// all-gather.
pub fn gather_allgather(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    for root in [0, n - 1] {
        let got = step("gather", c.gather(root, &pattern(r, root, 3, r % 4 * 3)))?;
        let want = (r == root).then(|| (0..n).map(|s| pattern(s, root, 3, s % 4 * 3)).collect());
        expect(&format!("gather at {root}"), &got, &want)?;
    }
    let got = step("allgather", c.allgather(&pattern(r, 0, 4, (n - r) % 3)))?;
    let want: Vec<Vec<u8>> = (0..n).map(|s| pattern(s, 0, 4, (n - s) % 3)).collect();
    expect("allgather", &got, &want)
}

/// Broadcast from three roots over buffers of other lengths, and an empty broadcast.
pub fn broadcast(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    for root in [0, n / 2, n - 1] {
        let want = pattern(root, 99, 5, root * 3 + 1);
        let mut data = if r == root {
            want.clone()
        } else {
            vec![0xAB; r + 5]
        };
        step("broadcast", c.broadcast(root, &mut data))?;
        expect(&format!("broadcast from {root}"), &data, &want)?;
    }
    let mut data = if r == 0 { Vec::new() } else { vec![1, 2, 3] };
    step("empty broadcast", c.broadcast(0, &mut data))?;
    expect("empty broadcast", &data, &Vec::new())
}

/// Sum, min and max of u64 (a wrapping sum included), and an empty reduction.
pub fn allreduce_u64(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size() as u64, c.rank() as u64);
    let mine = [r, 1, r * r, n - r, u64::MAX - r];
    let sum_sq: u64 = (0..n).map(|k| k * k).sum();
    let wrapped = (0..n).fold(0u64, |a, k| a.wrapping_add(u64::MAX - k));
    let cases = [
        (
            ReduceOp::Sum,
            [n * (n - 1) / 2, n, sum_sq, n * (n + 1) / 2, wrapped],
        ),
        (ReduceOp::Min, [0, 1, 0, 1, u64::MAX - (n - 1)]),
        (ReduceOp::Max, [n - 1, 1, (n - 1) * (n - 1), n, u64::MAX]),
    ];
    for (op, want) in cases {
        let mut v = mine;
        step("allreduce_u64", c.allreduce_u64(&mut v, op))?;
        expect(&format!("allreduce_u64 {op:?}"), &v, &want)?;
    }
    let mut empty: [u64; 0] = [];
    step(
        "empty allreduce_u64",
        c.allreduce_u64(&mut empty, ReduceOp::Sum),
    )
}

/// Sum, min and max of f64 on values whose sums are exact in binary floating point.
pub fn allreduce_f64(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let (nf, rf) = (n as f64, r as f64);
    let inf = if r == 0 { f64::NEG_INFINITY } else { rf };
    let mine = [rf + 0.5, -rf, rf * 0.25, inf];
    let tri = (n * (n - 1) / 2) as f64;
    let cases = [
        (
            ReduceOp::Sum,
            [tri + nf * 0.5, -tri, tri * 0.25, f64::NEG_INFINITY],
        ),
        (ReduceOp::Min, [0.5, -(nf - 1.0), 0.0, f64::NEG_INFINITY]),
        (
            ReduceOp::Max,
            [
                nf - 0.5,
                0.0,
                (nf - 1.0) * 0.25,
                if n == 1 { f64::NEG_INFINITY } else { nf - 1.0 },
            ],
        ),
    ];
    for (op, want) in cases {
        let mut v = mine;
        step("allreduce_f64", c.allreduce_f64(&mut v, op))?;
        expect(&format!("allreduce_f64 {op:?}"), &v, &want)?;
    }
    Ok(())
}

/// The world ranks of a communicator's members, in its rank order, learnt by all-gather.
fn members(c: &dyn Communicator, world_rank: usize) -> Result<Vec<usize>, String> {
    let all = step(
        "allgather ranks",
        c.allgather(&(world_rank as u64).to_le_bytes()),
    )?;
    all.iter()
        .map(|b| {
            <[u8; 8]>::try_from(b.as_slice())
                .map(|a| u64::from_le_bytes(a) as usize)
                .map_err(|_| format!("allgather gave {} bytes, want 8", b.len()))
        })
        .collect()
}

/// A ring of `sendrecv` inside `c`, checked against the members' world ranks.
fn sub_ring(c: &dyn Communicator, world: &[usize]) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let (right, left) = ((r + 1) % n, (r + n - 1) % n);
    let got = step(
        "sub sendrecv",
        c.sendrecv(
            right,
            21,
            &pattern(world[r], world[right], 6, r + 2),
            left,
            21,
        ),
    )?;
    expect(
        "sub ring",
        &got,
        &pattern(world[left], world[r], 6, left + 2),
    )
}

/// Split by parity with keys that reverse the order; collectives inside.
pub fn split_parity(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let sub = step("split", c.split(Some((r % 2) as u32), n - r))?
        .ok_or("split by parity returned no communicator")?;
    let want: Vec<usize> = (0..n).rev().filter(|k| k % 2 == r % 2).collect();
    expect("parity sub size", &sub.size(), &want.len())?;
    let pos = want.iter().position(|&k| k == r);
    expect("parity sub rank", &Some(sub.rank()), &pos)?;
    expect("parity members", &members(sub.as_ref(), r)?, &want)?;
    let mut sum = [r as u64];
    step("sub allreduce", sub.allreduce_u64(&mut sum, ReduceOp::Sum))?;
    expect("parity sum", &sum[0], &want.iter().map(|&k| k as u64).sum())?;
    sub_ring(sub.as_ref(), &want)?;
    step("sub barrier", sub.barrier())?;
    step("world barrier", c.barrier())
}

/// Split into groups of three consecutive ranks, leaving every rank ≡ 4 (mod 5) out; then
/// split each group again by sub-rank parity.
pub fn split_thirds(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let color = (r % 5 != 4).then_some((r / 3) as u32);
    let sub = step("split", c.split(color, 0))?;
    let Some(sub) = sub else {
        return if color.is_none() {
            step("world barrier", c.barrier())
        } else {
            Err("split by thirds returned no communicator".into())
        };
    };
    if color.is_none() {
        return Err("a rank without colour got a communicator".into());
    }
    let want: Vec<usize> = (r / 3 * 3..(r / 3 * 3 + 3).min(n))
        .filter(|k| k % 5 != 4)
        .collect();
    expect("thirds members", &members(sub.as_ref(), r)?, &want)?;
    let (m, s) = (sub.size(), sub.rank());
    let sends: Vec<Vec<u8>> = (0..m)
        .map(|d| pattern(want[s], want[d], 7, s + d))
        .collect();
    let got = step("sub alltoallv", sub.alltoallv(&sends))?;
    let expected: Vec<Vec<u8>> = (0..m)
        .map(|k| pattern(want[k], want[s], 7, k + s))
        .collect();
    expect("thirds alltoallv", &got, &expected)?;
    let nested = step("nested split", sub.split(Some((s % 2) as u32), 0))?
        .ok_or("nested split returned no communicator")?;
    let nested_want: Vec<usize> = want.iter().copied().skip(s % 2).step_by(2).collect();
    expect(
        "nested members",
        &members(nested.as_ref(), r)?,
        &nested_want,
    )?;
    let mut data = if nested.rank() == 0 {
        vec![r as u8; 3]
    } else {
        Vec::new()
    };
    step("nested broadcast", nested.broadcast(0, &mut data))?;
    expect("nested broadcast", &data, &vec![nested_want[0] as u8; 3])?;
    drop(nested);
    drop(sub);
    step("world barrier", c.barrier())
}

/// `sendrecv` around the ring by several shifts (0 = to self).
pub fn sendrecv_shifts(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let mut shifts = vec![0, 1, 2 % n, n - 1];
    shifts.dedup();
    for k in shifts {
        let (dest, src) = ((r + k) % n, (r + n - k) % n);
        let tag = 10 + k as u32;
        let got = step(
            "sendrecv",
            c.sendrecv(dest, tag, &pattern(r, dest, 8, (r + k) % 9), src, tag),
        )?;
        expect(
            &format!("sendrecv shift {k}"),
            &got,
            &pattern(src, r, 8, (src + k) % 9),
        )?;
    }
    Ok(())
}

/// Sizes of [`lent_messages`]: around the MPI transport's shared-memory threshold, and large.
pub const LENT_SIZES: [usize; 3] = [
    crate::mpi_comm::shm::MIN_SHM_BYTES - 1,
    crate::mpi_comm::shm::MIN_SHM_BYTES,
    2 * crate::mpi_comm::shm::MIN_SHM_BYTES + 5,
];

/// Messages of [`LENT_SIZES`] to self and both ring neighbours: two rounds of `exchange_lent`
/// whose messages are all held at once (the second round's sends must not reuse memory the
/// first round's messages still occupy), then `send_vec` and `recv`, checking every byte.
pub fn lent_messages(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let mut peers = vec![r, (r + 1) % n, (r + n - 1) % n];
    peers.sort_unstable();
    peers.dedup();
    let round = |salt: usize| -> Result<Vec<(usize, usize, crate::Received)>, String> {
        let mut bufs = Vec::new();
        for &p in &peers {
            for (k, &len) in LENT_SIZES.iter().enumerate() {
                bufs.push((p, k as u32, pattern(r, p, salt + k, len)));
            }
        }
        let sends: Vec<crate::Outgoing<'_>> = bufs
            .iter()
            .map(|(p, t, b)| (*p, *t, b.as_slice()))
            .collect();
        let recvs: Vec<(usize, u32)> = peers
            .iter()
            .flat_map(|&p| (0..LENT_SIZES.len() as u32).map(move |k| (p, k)))
            .collect();
        let got = step("exchange_lent", c.exchange_lent(&sends, &recvs))?;
        expect("exchange_lent count", &got.len(), &recvs.len())?;
        Ok(recvs
            .iter()
            .zip(got)
            .map(|(&(p, k), m)| (p, salt + k as usize, m))
            .collect())
    };
    let check = |held: &[(usize, usize, crate::Received)]| -> Result<(), String> {
        for (p, salt, m) in held {
            let len = LENT_SIZES[salt % 10 % LENT_SIZES.len()];
            if m[..] != pattern(*p, r, *salt, len)[..] {
                return Err(format!("lent message {salt} from {p}: wrong bytes"));
            }
        }
        Ok(())
    };
    let first = round(0)?;
    let second = round(10)?;
    check(&first)?;
    drop(first);
    for &p in &peers {
        step(
            "send_vec",
            c.send_vec(p, 20, pattern(r, p, 20, LENT_SIZES[2])),
        )?;
    }
    for &p in &peers {
        let got = step("recv", c.recv(p, 20))?;
        expect(
            &format!("recv from {p}"),
            &got,
            &pattern(p, r, 20, LENT_SIZES[2]),
        )?;
    }
    check(&second)?;
    drop(second);
    step("barrier", c.barrier())
}

/// Messages of [`LENT_SIZES`] to self and both ring neighbours written in place by
/// `exchange_written` (each writer called once, with its message's length) and held all at
/// once, then one by `send_written` and `recv`, checking every byte.
pub fn written_messages(c: &dyn Communicator) -> Result<(), String> {
    let (n, r) = (c.size(), c.rank());
    let mut peers = vec![r, (r + 1) % n, (r + n - 1) % n];
    peers.sort_unstable();
    peers.dedup();
    let mut calls: Vec<(usize, usize, usize, usize)> = Vec::new();
    for &p in &peers {
        for (k, &len) in LENT_SIZES.iter().enumerate() {
            calls.push((p, k, len, 0));
        }
    }
    let mut writers: Vec<_> = calls
        .iter_mut()
        .map(|(p, k, len, called)| {
            let (p, k, len) = (*p, *k, *len);
            move |out: &mut [u8]| {
                *called += 1;
                let want = pattern(r, p, 30 + k, len);
                let m = out.len().min(want.len());
                out[..m].copy_from_slice(&want[..m]);
            }
        })
        .collect();
    let mut sends: Vec<crate::Written<'_>> = writers
        .iter_mut()
        .enumerate()
        .map(|(i, w)| {
            let (p, k) = (peers[i / LENT_SIZES.len()], i % LENT_SIZES.len());
            (p, k as u32, LENT_SIZES[k], w as crate::Writer<'_>)
        })
        .collect();
    let recvs: Vec<(usize, u32)> = peers
        .iter()
        .flat_map(|&p| (0..LENT_SIZES.len() as u32).map(move |k| (p, k)))
        .collect();
    let got = step("exchange_written", c.exchange_written(&mut sends, &recvs))?;
    drop(sends);
    drop(writers);
    for &(p, k, _, called) in &calls {
        expect(&format!("writer calls for {p}/{k}"), &called, &1)?;
    }
    expect("exchange_written count", &got.len(), &recvs.len())?;
    for (&(p, k), m) in recvs.iter().zip(&got) {
        let want = pattern(p, r, 30 + k as usize, LENT_SIZES[k as usize]);
        if m[..] != want[..] {
            return Err(format!("written message {k} from {p}: wrong bytes"));
        }
    }
    for &p in &peers {
        let len = LENT_SIZES[2];
        let mut write = |out: &mut [u8]| out.copy_from_slice(&pattern(r, p, 40, len));
        step("send_written", c.send_written(p, 40, len, &mut write))?;
    }
    for &p in &peers {
        let got = step("recv", c.recv(p, 40))?;
        expect(
            &format!("recv from {p}"),
            &got,
            &pattern(p, r, 40, LENT_SIZES[2]),
        )?;
    }
    drop(got);
    step("barrier", c.barrier())
}

/// Bad ranks, reserved tags, wrong buffer counts and unrepresentable colours are errors found
/// locally on every rank, and the communicator still works afterwards.
pub fn argument_errors(c: &dyn Communicator) -> Result<(), String> {
    let n = c.size();
    let bad_rank = |what: &str, r: Result<(), CommError>| match r {
        Err(CommError::BadRank { rank, size }) if rank >= size && size == n => Ok(()),
        other => Err(format!("{what}: got {other:?}, want BadRank")),
    };
    let invalid = |what: &str, r: Result<(), CommError>| match r {
        Err(CommError::Invalid(_)) => Ok(()),
        other => Err(format!("{what}: got {other:?}, want Invalid")),
    };
    bad_rank("send", c.send(n, 0, b"x"))?;
    bad_rank("recv", c.recv(n + 3, 0).map(drop))?;
    bad_rank("broadcast", c.broadcast(n, &mut Vec::new()))?;
    bad_rank("gather", c.gather(n, b"").map(drop))?;
    bad_rank("exchange", c.exchange(&[(0, 1, b"")], &[(n, 1)]).map(drop))?;
    invalid("reserved tag", c.send(0, RESERVED_TAG_BASE, b""))?;
    invalid(
        "reserved sendrecv tag",
        c.sendrecv(0, 0, b"", 0, u32::MAX).map(drop),
    )?;
    invalid(
        "alltoallv count",
        c.alltoallv(&vec![Vec::new(); n + 1]).map(drop),
    )?;
    invalid("split colour", c.split(Some(u32::MAX), 0).map(drop))?;
    invalid("split key", c.split(Some(0), usize::MAX).map(drop))?;
    step("barrier after errors", c.barrier())
}
