//! Per-frame, per-rank statistics, and the byte bounds compositing is measured against.

use serde::{Deserialize, Serialize};

/// One rank's compositing statistics for one frame. Bytes and messages count image messages
/// (headers included); the frame's two small control collectives are not counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameStats {
    pub total_s: f64,
    pub blend_s: f64,
    /// Encoding, decoding, format conversion and lz4.
    pub compress_s: f64,
    /// Inside the communicator for image messages: transfers and waiting for peers.
    #[serde(default)]
    pub comm_s: f64,
    pub bytes_sent: u64,
    pub bytes_received: u64,
    pub messages_sent: u64,
    pub messages_received: u64,
}

/// Lower and reference byte counts for compositing one dense tile of `n` pixels of `b` bytes
/// on `p` ranks (the goals).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BytesBounds {
    /// Every contribution but one must leave its rank: (P−1)·N·b.
    pub all_but_one: f64,
    /// Binary swap followed by collection: (P−1)(1 + 1/P)·N·b.
    pub bswap_collect: f64,
}

/// The byte bounds for `p` ranks, `n` pixels of `b` bytes.
pub fn bytes_bounds(p: usize, n: usize, b: usize) -> BytesBounds {
    let (p, nb) = (p as f64, n as f64 * b as f64);
    BytesBounds {
        all_but_one: (p - 1.0) * nb,
        bswap_collect: (p - 1.0) * (1.0 + 1.0 / p) * nb,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn bounds() {
        let b = super::bytes_bounds(4, 100, 16);
        assert_eq!(b.all_but_one, 4800.0);
        assert_eq!(b.bswap_collect, 6000.0);
    }
}
