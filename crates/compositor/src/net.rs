//! Image messages over the communicator: encoding, counting bytes and messages, timing, and
//! turning a bad message into a deferred error (the frame finishes, then fails everywhere).
//! Received images are read in place where the wire layout allows ([`decode_view`]).

use crate::image::ColorFormat;
use crate::pool;
use crate::sparse::{Op, Sparse, View};
use crate::stats::FrameStats;
use crate::wire::{decode_view, encode_full_into, encode_into, encode_view, encoded_len, full_len};
use crate::CompositeError;
use comm::Communicator;
use std::time::Instant;

thread_local! {
    /// Seconds spent writing messages inside the current communicator call.
    static ENCODE_S: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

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

    /// Send one image (buffered; never waits for the receiver). Without lz4 the message is
    /// written once, where the communicator sends it from.
    pub(crate) fn send(
        &mut self,
        dest: usize,
        tag: u32,
        s: &View<'_>,
    ) -> Result<(), CompositeError> {
        if self.lz4 {
            let b = self.encode(s);
            let t = Instant::now();
            self.comm.send_vec(dest, tag, b)?;
            self.stats.comm_s += t.elapsed().as_secs_f64();
        } else {
            ENCODE_S.with(|c| c.set(0.0));
            let t = Instant::now();
            let (len, mut write) = self.writer(s);
            self.comm.send_written(dest, tag, len, &mut write)?;
            self.take_encode_time(t);
        }
        Ok(())
    }

    /// Split the time since `t` into the writers' (compression) and the communicator's.
    fn take_encode_time(&mut self, t: Instant) {
        let encode = ENCODE_S.with(std::cell::Cell::take);
        self.stats.compress_s += encode;
        self.stats.comm_s += (t.elapsed().as_secs_f64() - encode).max(0.0);
    }

    /// The length of `s`'s message without lz4 and a writer that fills it (counted and
    /// timed as compression, at the time it runs).
    fn writer<'s>(&mut self, s: &'s View<'_>) -> (usize, impl FnMut(&mut [u8]) + 's) {
        let len = encoded_len(s, self.format);
        self.stats.bytes_sent += len as u64;
        self.stats.messages_sent += 1;
        let format = self.format;
        (len, move |out: &mut [u8]| {
            let t = Instant::now();
            encode_into(s, format, out);
            ENCODE_S.with(|c| c.set(c.get() + t.elapsed().as_secs_f64()));
        })
    }

    /// Post `sends` and the receives `recvs` at once; the messages in `recvs` order (read them
    /// with [`Net::decode_all`]). Without lz4 each message is written once, where the
    /// communicator sends it from; with lz4 the buffers go back to the pool once sent.
    pub(crate) fn exchange(
        &mut self,
        sends: &[(usize, u32, &View<'_>)],
        recvs: &[Recv],
    ) -> Result<Messages, CompositeError> {
        let want: Vec<(usize, u32)> = recvs.iter().map(|&(s, t, _)| (s, t)).collect();
        ENCODE_S.with(|c| c.set(0.0));
        let t = Instant::now();
        let got = if sends.is_empty() && want.is_empty() {
            Vec::new()
        } else if self.lz4 {
            let bufs: Vec<(usize, u32, Vec<u8>)> = sends
                .iter()
                .map(|&(d, t, s)| (d, t, self.encode(s)))
                .collect();
            let out: Vec<comm::Outgoing<'_>> = bufs
                .iter()
                .map(|(d, t, b)| (*d, *t, b.as_slice()))
                .collect();
            let got = self.comm.exchange_lent(&out, &want)?;
            bufs.into_iter().for_each(|(_, _, b)| pool::give_bytes(b));
            got
        } else {
            let mut writers: Vec<_> = sends
                .iter()
                .map(|&(d, t, s)| {
                    let (len, w) = self.writer(s);
                    (d, t, len, w)
                })
                .collect();
            let mut out: Vec<comm::Written<'_>> = writers
                .iter_mut()
                .map(|(d, t, len, w)| (*d, *t, *len, w as comm::Writer<'_>))
                .collect();
            self.comm.exchange_written(&mut out, &want)?
        };
        self.take_encode_time(t);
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

    /// [`Net::decode_all`] for messages decoded (and counted) once already.
    pub(crate) fn decode_again<'b>(&mut self, bufs: &'b Messages, recvs: &[Recv]) -> Vec<View<'b>> {
        let stats = self.stats;
        let views = self.decode_all(bufs, recvs);
        let compress_s = self.stats.compress_s;
        self.stats = FrameStats {
            compress_s,
            ..stats
        };
        views
    }

    /// Receive one image from each of `recvs` and blend each behind `front`, in order.
    pub(crate) fn receive_behind<'f>(
        &mut self,
        front: View<'f>,
        recvs: &[Recv],
        op: Op,
    ) -> Result<View<'f>, CompositeError> {
        let bufs = self.exchange(&[], recvs)?;
        let mut acc = front;
        for back in self.decode_all(&bufs, recvs) {
            acc = self.blend(&acc, &back, op).into();
        }
        Ok(acc)
    }

    /// Send the blend of `layers` (front to back) to `dest` as it is computed, straight into
    /// the message, when every layer is full (every pixel active) and lz4 is off: `true`
    /// then; else `false` and nothing is sent (blend and send the usual way).
    pub(crate) fn send_blended(
        &mut self,
        dest: usize,
        tag: u32,
        layers: &[&View<'_>],
        op: Op,
    ) -> Result<bool, CompositeError> {
        let z = op == Op::Z;
        let Some(n) = layers.first().map(|v| v.len) else {
            return Ok(false);
        };
        if self.lz4 || !layers.iter().all(|v| v.len == n && v.is_full(z)) {
            return Ok(false);
        }
        let format = self.format;
        let len = full_len(n, format, z);
        self.stats.bytes_sent += len as u64;
        self.stats.messages_sent += 1;
        ENCODE_S.with(|c| c.set(0.0));
        let t = Instant::now();
        let mut write = |out: &mut [u8]| {
            let t = Instant::now();
            encode_full_into(n, format, z, out, |at, c, d| {
                View::blend_full_into(layers, at, op, c, d);
            });
            ENCODE_S.with(|c| c.set(c.get() + t.elapsed().as_secs_f64()));
        };
        self.comm.send_written(dest, tag, len, &mut write)?;
        // The writer's time is blending (and writing the message as it goes).
        let blend = ENCODE_S.with(std::cell::Cell::take);
        self.stats.blend_s += blend;
        self.stats.comm_s += (t.elapsed().as_secs_f64() - blend).max(0.0);
        Ok(true)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runs::Builder;

    /// A full image of `n` pixels (with depth for `z`), varied by `salt`.
    fn full(n: usize, z: bool, salt: u32) -> Sparse {
        let mut b = Builder::new(z);
        for k in 0..n as u32 {
            let a = ((k * 7 + salt) % 13 + 1) as f32 / 16.0;
            let d = ((k * 5 + salt * 3) % 11) as f32 / 12.0;
            b.push_one([a * 0.5, a * 0.25, a * 0.125, a], d);
        }
        b.finish()
    }

    #[test]
    fn blended_messages_equal_blend_then_encode() {
        for (z, format) in [(false, ColorFormat::Rgba32F), (true, ColorFormat::Rgba16F)] {
            let op = if z { Op::Z } else { Op::Over };
            let n = 150;
            let imgs = [full(n, z, 1), full(n, z, 2), full(n, z, 3)];
            let views: Vec<View<'_>> = imgs.iter().map(Sparse::view).collect();
            let layers: Vec<&View<'_>> = views.iter().collect();
            let mut want = views[0].clone();
            for v in &views[1..] {
                want = View::blend(&want, v, op).into();
            }
            let want = encode_view(&want, format, false);
            let got = comm::threads::run_ok(2, |c| {
                let mut net = Net::new(c, format, false, z);
                if c.rank() == 0 {
                    // Not every layer full, or lz4 on: nothing is sent.
                    let mut holes = imgs[1].clone();
                    holes.runs = vec![[1, n as u32 - 1]];
                    holes.color.pop();
                    if let Some(d) = &mut holes.depth {
                        d.pop();
                    }
                    let partial = [&views[0], &holes.view()];
                    assert!(!net.send_blended(1, 5, &partial[..], op).unwrap());
                    net.lz4 = true;
                    assert!(!net.send_blended(1, 5, &layers, op).unwrap());
                    net.lz4 = false;
                    assert!(net.send_blended(1, 5, &layers, op).unwrap());
                    assert_eq!(net.stats.messages_sent, 1);
                    assert_eq!(net.stats.bytes_sent, want.len() as u64);
                    Vec::new()
                } else {
                    c.recv(0, 5).unwrap()
                }
            });
            assert_eq!(got[1], want, "z {z}");
        }
    }
}
