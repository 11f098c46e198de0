//! Messages between two ranks on one host while the shared-memory transport is on: each MPI
//! message ends in one trailer byte, [`INLINE`] (the bytes before it are the message) or
//! [`SHARED`] (they are a descriptor of a block in the sender's segment, see [`super::shm`]).
//! Messages to other hosts, and every message when the transport is off, carry no trailer.

use std::borrow::Cow;

use super::shm::{Arena, MIN_SHM_BYTES};
use crate::{CommError, Received, Result, Writer};

/// The trailer of a message sent inline through MPI.
pub(super) const INLINE: u8 = 0;
/// The trailer of a shared-memory descriptor.
pub(super) const SHARED: u8 = 1;

/// The MPI message that carries `data` to a host peer: a descriptor when it is large and a
/// block is free, else `data` with the inline trailer.
pub(super) fn outgoing<'d>(arena: &Arena, data: Cow<'d, [u8]>) -> Cow<'d, [u8]> {
    if data.len() >= MIN_SHM_BYTES {
        if let Some(desc) = arena.put(&data) {
            let mut m = Vec::with_capacity(desc.len() + 1);
            m.extend_from_slice(&desc);
            m.push(SHARED);
            return Cow::Owned(m);
        }
    }
    let mut m = match data {
        Cow::Owned(v) => v,
        Cow::Borrowed(b) => {
            let mut v = Vec::with_capacity(b.len() + 1);
            v.extend_from_slice(b);
            v
        }
    };
    m.push(INLINE);
    Cow::Owned(m)
}

/// The MPI message that carries a message of `len` bytes, filled by `write`, to a host peer:
/// written straight into a block of the segment (a descriptor goes through MPI) when it is
/// large and a block is free, else into the inline message itself.
pub(super) fn outgoing_written(arena: &Arena, len: usize, write: Writer<'_>) -> Vec<u8> {
    if len >= MIN_SHM_BYTES {
        if let Some(desc) = arena.put_with(len, &mut *write) {
            let mut m = Vec::with_capacity(desc.len() + 1);
            m.extend_from_slice(&desc);
            m.push(SHARED);
            return m;
        }
    }
    let mut m = vec![0u8; len + 1];
    write(&mut m[..len]);
    m[len] = INLINE;
    m
}

/// The message in `raw`, received from host peer `from` (world rank `world`).
pub(super) fn incoming(
    arena: &Arena,
    from: usize,
    world: usize,
    mut raw: Vec<u8>,
) -> Result<Received> {
    match raw.pop() {
        Some(INLINE) => Ok(raw.into()),
        Some(SHARED) => arena
            .take(world, &raw)
            .map_err(|m| CommError::Invalid(format!("message from rank {from}: {m}"))),
        other => Err(CommError::Invalid(format!(
            "message from rank {from}: trailer {other:?} is neither inline nor shared"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::super::shm::DESC_BYTES;
    use super::*;

    fn bytes(len: usize) -> Vec<u8> {
        (0..len).map(|i| (i * 13 % 256) as u8).collect()
    }

    #[test]
    fn small_messages_go_inline_and_large_ones_through_the_segment() {
        let arena = Arena::loopback(1 << 20);
        for len in [0, 1, MIN_SHM_BYTES - 1] {
            let data = bytes(len);
            let wire = outgoing(&arena, Cow::Borrowed(&data)).into_owned();
            assert_eq!(wire.len(), len + 1);
            assert_eq!(wire.last(), Some(&INLINE));
            let got = incoming(&arena, 3, 1, wire).expect("inline message");
            assert!(!got.is_lent());
            assert_eq!(&got[..], &data[..]);
        }
        for len in [MIN_SHM_BYTES, 200_000] {
            let data = bytes(len);
            let wire = outgoing(&arena, Cow::Owned(data.clone())).into_owned();
            assert_eq!((wire.len(), wire.last()), (DESC_BYTES + 1, Some(&SHARED)));
            let got = incoming(&arena, 3, 1, wire).expect("shared message");
            assert!(got.is_lent());
            assert_eq!(&got[..], &data[..]);
        }
    }

    #[test]
    fn written_messages_land_in_the_segment_or_inline() {
        let arena = Arena::loopback(1 << 17);
        let fill = |b: &mut [u8]| {
            b.iter_mut()
                .enumerate()
                .for_each(|(i, x)| *x = (i * 13 % 256) as u8)
        };
        let mut held = Vec::new();
        for (len, trailer) in [(10, INLINE), (MIN_SHM_BYTES, SHARED), (100_000, INLINE)] {
            // The 100 000-byte message no longer fits beside the held 32 KiB one.
            let wire = outgoing_written(&arena, len, &mut |b| fill(b));
            assert_eq!(wire.last(), Some(&trailer), "{len}");
            let want = if trailer == SHARED {
                DESC_BYTES + 1
            } else {
                len + 1
            };
            assert_eq!(wire.len(), want);
            let got = incoming(&arena, 2, 1, wire).expect("a message");
            assert_eq!(got.is_lent(), trailer == SHARED);
            assert_eq!(&got[..], &bytes(len)[..]);
            held.push(got);
        }
    }

    #[test]
    fn a_full_segment_sends_inline() {
        let arena = Arena::loopback(1 << 17);
        let data = bytes(100_000);
        let first = outgoing(&arena, Cow::Borrowed(&data)).into_owned();
        assert_eq!(first.last(), Some(&SHARED));
        let held = incoming(&arena, 0, 1, first).expect("shared message");
        // The first message still occupies most of the 128 KiB segment.
        let second = outgoing(&arena, Cow::Borrowed(&data)).into_owned();
        assert_eq!((second.len(), second.last()), (100_001, Some(&INLINE)));
        assert_eq!(
            &incoming(&arena, 0, 1, second).expect("inline")[..],
            &data[..]
        );
        drop(held);
        let third = outgoing(&arena, Cow::Borrowed(&data)).into_owned();
        assert_eq!(third.last(), Some(&SHARED));
    }

    #[test]
    fn a_message_without_a_trailer_is_an_error_naming_the_sender() {
        let arena = Arena::loopback(1 << 16);
        for (raw, want) in [
            (Vec::new(), "message from rank 5: trailer None"),
            (vec![1, 2, 7], "message from rank 5: trailer Some(7)"),
            (
                vec![9, 9, 9, SHARED],
                "message from rank 5: a shared-memory descriptor of 3 bytes",
            ),
        ] {
            let err = incoming(&arena, 5, 1, raw).expect_err("malformed");
            assert!(err.to_string().contains(want), "{err}");
        }
    }
}
