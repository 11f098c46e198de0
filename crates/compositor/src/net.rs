//! Image messages over the communicator: encoding, counting bytes and messages, timing, and
//! turning a bad message into a deferred error (the frame finishes, then fails everywhere).

use crate::image::ColorFormat;
use crate::sparse::Sparse;
use crate::stats::FrameStats;
use crate::wire::{decode_sparse, encode_sparse};
use crate::CompositeError;
use comm::Communicator;
use std::time::Instant;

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

    fn encode(&mut self, s: &Sparse) -> Vec<u8> {
        let t = Instant::now();
        let b = encode_sparse(s, self.format, self.lz4);
        self.stats.compress_s += t.elapsed().as_secs_f64();
        self.stats.bytes_sent += b.len() as u64;
        self.stats.messages_sent += 1;
        b
    }

    fn decode(&mut self, from: usize, bytes: &[u8], len: usize) -> Sparse {
        let t = Instant::now();
        self.stats.bytes_received += bytes.len() as u64;
        self.stats.messages_received += 1;
        let s = match decode_sparse(bytes, len, self.z) {
            Ok(s) => s,
            Err(msg) => {
                self.deferred
                    .get_or_insert(CompositeError::Decode { from, msg });
                Sparse::empty(len, self.z)
            }
        };
        self.stats.compress_s += t.elapsed().as_secs_f64();
        s
    }

    /// Send one image (buffered; never waits for the receiver).
    pub(crate) fn send(&mut self, dest: usize, tag: u32, s: &Sparse) -> Result<(), CompositeError> {
        let b = self.encode(s);
        Ok(self.comm.send(dest, tag, &b)?)
    }

    /// Post `sends` and receives `(src, tag, pixel count)` at once; images in `recvs` order.
    pub(crate) fn exchange(
        &mut self,
        sends: &[(usize, u32, &Sparse)],
        recvs: &[(usize, u32, usize)],
    ) -> Result<Vec<Sparse>, CompositeError> {
        let bufs: Vec<(usize, u32, Vec<u8>)> = sends
            .iter()
            .map(|&(d, t, s)| (d, t, self.encode(s)))
            .collect();
        let out: Vec<comm::Outgoing<'_>> = bufs
            .iter()
            .map(|(d, t, b)| (*d, *t, b.as_slice()))
            .collect();
        let want: Vec<(usize, u32)> = recvs.iter().map(|&(s, t, _)| (s, t)).collect();
        let got = if out.is_empty() && want.is_empty() {
            Vec::new()
        } else {
            self.comm.exchange(&out, &want)?
        };
        if got.len() != recvs.len() {
            return Err(CompositeError::Comm(comm::CommError::Invalid(format!(
                "{} messages for {} receives",
                got.len(),
                recvs.len()
            ))));
        }
        Ok(got
            .iter()
            .zip(recvs)
            .map(|(b, &(src, _, len))| self.decode(src, b, len))
            .collect())
    }

    /// Blend, timed.
    pub(crate) fn blend(&mut self, front: Sparse, back: Sparse, op: crate::sparse::Op) -> Sparse {
        let t = Instant::now();
        let r = Sparse::blend(&front, &back, op);
        self.stats.blend_s += t.elapsed().as_secs_f64();
        r
    }

    /// Blend a front-to-back list of optional images (`None`: known empty).
    pub(crate) fn blend_all(
        &mut self,
        imgs: impl IntoIterator<Item = Option<Sparse>>,
        op: crate::sparse::Op,
    ) -> Option<Sparse> {
        let mut acc: Option<Sparse> = None;
        for img in imgs.into_iter().flatten() {
            acc = Some(match acc {
                None => img,
                Some(a) => self.blend(a, img, op),
            });
        }
        acc
    }
}
