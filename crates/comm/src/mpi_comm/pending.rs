//! Sends posted by `MpiComm::send` that outlive the call: the request and the copied buffer.

use mpi::request::{Request, StaticScope};
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator as _, Destination as _};

/// A send posted by [`MpiComm::send`]: the request and the buffer it reads (owned here).
pub(super) struct PendingSend {
    request: Request<'static, [u8], StaticScope>,
    /// From `Box::into_raw`; freed once `request` has completed.
    buf: *mut [u8],
}

impl PendingSend {
    pub(super) fn post(
        comm: &SimpleCommunicator,
        dest: usize,
        tag: u32,
        data: Vec<u8>,
    ) -> PendingSend {
        let buf: *mut [u8] = Box::into_raw(data.into_boxed_slice());
        // SAFETY: `buf` stays allocated until the request completes (see `free`), and nothing
        // writes to it meanwhile.
        let shared: &'static [u8] = unsafe { &*buf };
        let request = comm
            .process_at_rank(dest as mpi::Rank)
            .immediate_send_with_tag(StaticScope, shared, tag as mpi::Tag);
        PendingSend { request, buf }
    }

    /// `None` once complete (the buffer freed), else the still pending send.
    pub(super) fn test(self) -> Option<PendingSend> {
        match self.request.test() {
            Ok(_) => {
                Self::free(self.buf);
                None
            }
            Err(request) => Some(PendingSend {
                request,
                buf: self.buf,
            }),
        }
    }

    /// Give up on a send that never completed: forget the request and leak its buffer, which
    /// MPI may still read.
    pub(super) fn abandon(self) {
        std::mem::forget(self.request);
    }

    fn free(buf: *mut [u8]) {
        // SAFETY: the request that read `buf` has completed and was consumed, so this is the
        // only use of the pointer that `Box::into_raw` returned.
        drop(unsafe { Box::from_raw(buf) });
    }
}
