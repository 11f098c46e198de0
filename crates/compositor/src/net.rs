//! Image messages over the communicator: encoding, counting bytes and messages, timing, and
//! turning a bad message into a deferred error (the frame finishes, then fails everywhere).
//! Received images are read in place where the wire layout allows ([`decode_view`]).

use crate::image::ColorFormat;
use crate::pool;
use crate::sparse::{Op, Sparse, View};
use crate::stats::FrameStats;
use crate::wire::{decode_view, encode_view};
use crate::CompositeError;
use comm::Communicator;
use std::time::Instant;

/// A receive: `(source rank, tag, pixel count)`.
pub(crate) type Recv = (usize, u32, usize);

/// Received messages, in the order asked for; owned buffers go back to the thread's pool
/// (to carry the next messages sent) when dropped, lent ones (a same-host sender's shared
/// memory, read in place) back to their sender.
pub(crate) struct Messages(Vec<comm::Received>);

impl Drop for Messages {
    fn drop(&mut self) {
        self.0
            .drain(..)
            .filter_map(comm::Received::into_owned)
            .for_each(pool::give_bytes);
    }
}

pub(crate) struct Net<'a> {
    pub(crate) comm: &'a dyn Communicator,
    pub(crate) format: ColorFormat,
    pub(crate) lz4: bool,
    pub(crate) z: bool,
    pub(crate) stats: FrameStats,
    /// The first bad message seen; reported after the frame's last collective.
    pub(crate) deferred: Option<CompositeError>,
}

impl<'a> Net<'a> {
    pub(crate) fn new(comm: &'a dyn Communicator, format: ColorFormat, lz4: bool, z: bool) -> Self {
        Net {
            comm,
            format,
            lz4,
            z,
            stats: FrameStats::default(),
            deferred: None,
        }
    }

    fn encode(&mut self, s: &View<'_>) -> Vec<u8> {
        let t = Instant::now();
        let b = encode_view(s, self.format, self.lz4);
        self.stats.compress_s += t.elapsed().as_secs_f64();
        self.stats.bytes_sent += b.len() as u64;
        self.stats.messages_sent += 1;
        b
    }

    fn decode<'b>(&mut self, from: usize, bytes: &'b [u8], len: usize) -> View<'b> {
        let t = Instant::now();
        self.stats.bytes_received += bytes.len() as u64;
        self.stats.messages_received += 1;
        let s = match decode_view(bytes, len, self.z) {
            Ok(s) => s,
            Err(msg) => {
                self.deferred
                    .get_or_insert(CompositeError::Decode { from, msg });
                Sparse::empty(len, self.z).into()
            }
        };
        self.stats.compress_s += t.elapsed().as_secs_f64();
        s
    }

    /// Send one image (buffered; never waits for the receiver; the message is not copied).
    pub(crate) fn send(
        &mut self,
        dest: usize,
        tag: u32,
        s: &View<'_>,
    ) -> Result<(), CompositeError> {
        let b = self.encode(s);
        let t = Instant::now();
        self.comm.send_vec(dest, tag, b)?;
        self.stats.comm_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Post `sends` and the receives `recvs` at once; the messages in `recvs` order (read them
    /// with [`Net::decode_all`]). The send buffers go back to the pool once sent.
    pub(crate) fn exchange(
        &mut self,
        sends: &[(usize, u32, &View<'_>)],
        recvs: &[Recv],
    ) -> Result<Messages, CompositeError> {
        let bufs: Vec<(usize, u32, Vec<u8>)> = sends
            .iter()
            .map(|&(d, t, s)| (d, t, self.encode(s)))
            .collect();
        let out: Vec<comm::Outgoing<'_>> = bufs
            .iter()
            .map(|(d, t, b)| (*d, *t, b.as_slice()))
            .collect();
        let want: Vec<(usize, u32)> = recvs.iter().map(|&(s, t, _)| (s, t)).collect();
        let t = Instant::now();
        let got = if out.is_empty() && want.is_empty() {
            Vec::new()
        } else {
            self.comm.exchange_lent(&out, &want)?
        };
        self.stats.comm_s += t.elapsed().as_secs_f64();
        bufs.into_iter().for_each(|(_, _, b)| pool::give_bytes(b));
        if got.len() != recvs.len() {
            return Err(CompositeError::Comm(comm::CommError::Invalid(format!(
                "{} messages for {} receives",
                got.len(),
                recvs.len()
            ))));
        }
        Ok(Messages(got))
    }

    /// The images in messages `bufs` received for `recvs`.
    pub(crate) fn decode_all<'b>(&mut self, bufs: &'b Messages, recvs: &[Recv]) -> Vec<View<'b>> {
        bufs.0
            .iter()
            .zip(recvs)
            .map(|(b, &(src, _, len))| self.decode(src, b, len))
            .collect()
    }

    /// Receive one image from each of `recvs` and blend each behind `front`, in order.
    pub(crate) fn receive_behind(
        &mut self,
        front: Sparse,
        recvs: &[Recv],
        op: Op,
    ) -> Result<Sparse, CompositeError> {
        let bufs = self.exchange(&[], recvs)?;
        let mut acc = front;
        for back in self.decode_all(&bufs, recvs) {
            let next = self.blend(&acc.view(), &back, op);
            acc = next;
        }
        Ok(acc)
    }

    /// Blend, timed.
    pub(crate) fn blend(&mut self, front: &View<'_>, back: &View<'_>, op: Op) -> Sparse {
        let t = Instant::now();
        let r = View::blend(front, back, op);
        self.stats.blend_s += t.elapsed().as_secs_f64();
        r
    }

    /// Blend a front-to-back list of optional images (`None`: known empty).
    pub(crate) fn blend_all<'b>(
        &mut self,
        imgs: impl IntoIterator<Item = Option<View<'b>>>,
        op: Op,
    ) -> Option<View<'b>> {
        let mut acc: Option<View<'b>> = None;
        for img in imgs.into_iter().flatten() {
            acc = Some(match acc {
                None => img,
                Some(a) => self.blend(&a, &img, op).into(),
            });
        }
        acc
    }
}
