//! `tessera.stats/1`: what `--stats` writes, and the per-frame collection of each rank's
//! figures (maxima and sums over the ranks, and every rank's own row on rank 0).

use anyhow::Result;
use comm::Communicator;
use serde::Serialize;

/// `tessera.stats/1`.
#[derive(Serialize)]
pub struct Stats {
    pub schema: &'static str,
    pub ranks: usize,
    pub tets_in: u64,
    pub tets_partitioned: u64,
    pub partition_s: f64,
    pub frames: Vec<FrameStats>,
    pub median_frame_s: f64,
    pub tets_per_s: f64,
    pub backend: String,
    /// Rank 0's worker threads (beyond DESIGN.md's schema).
    pub threads: usize,
}

/// One frame: times the slowest rank's, bytes summed over the ranks.
#[derive(Serialize, Clone)]
pub struct FrameStats {
    pub render_s: f64,
    pub composite_s: f64,
    pub frame_s: f64,
    /// The backend's stages, each the slowest rank's.
    pub timings: renderer::RenderTimings,
    pub bytes_sent: u64,
    pub per_rank: Vec<RankStats>,
}

/// One rank's figures for one frame.
#[derive(Serialize, Clone, Copy, Debug, PartialEq)]
pub struct RankStats {
    pub rank: usize,
    /// This rank's own rendering, before it waits for the others.
    pub render_s: f64,
    pub composite_s: f64,
    pub bytes_sent: u64,
    /// Tets in this rank's piece.
    pub tets: u64,
    /// Pixels of this rank's screen footprint, over all tiles.
    pub footprint_px: u64,
}

/// The fields of [`RankStats`] after `rank`, as sent to rank 0.
const RANK_FIELDS: usize = 5;

impl RankStats {
    fn to_bytes(self) -> Vec<u8> {
        [
            self.render_s.to_le_bytes(),
            self.composite_s.to_le_bytes(),
            self.bytes_sent.to_le_bytes(),
            self.tets.to_le_bytes(),
            self.footprint_px.to_le_bytes(),
        ]
        .concat()
    }

    /// Rank `rank`'s row from its bytes; None for a buffer of another length.
    fn from_bytes(rank: usize, b: &[u8]) -> Option<RankStats> {
        if b.len() != RANK_FIELDS * 8 {
            return None;
        }
        let f = |i: usize| <[u8; 8]>::try_from(&b[i * 8..i * 8 + 8]).unwrap_or([0; 8]);
        Some(RankStats {
            rank,
            render_s: f64::from_le_bytes(f(0)),
            composite_s: f64::from_le_bytes(f(1)),
            bytes_sent: u64::from_le_bytes(f(2)),
            tets: u64::from_le_bytes(f(3)),
            footprint_px: u64::from_le_bytes(f(4)),
        })
    }
}

/// What one rank measured in one frame.
#[derive(Clone, Copy, Debug)]
pub struct RankFrame {
    pub row: RankStats,
    /// The backend's stages.
    pub stages: renderer::RenderTimings,
    pub frame_s: f64,
}

/// Every rank's rows (one per frame, `frames` each), on rank 0 as `[frame][rank]` (empty
/// elsewhere). Collective.
fn gather_rows(comm: &dyn Communicator, rows: &[RankStats]) -> Result<Vec<Vec<RankStats>>> {
    let bytes: Vec<u8> = rows.iter().flat_map(|r| r.to_bytes()).collect();
    let all = comm.gather(0, &bytes)?.unwrap_or_default();
    let mut frames = vec![Vec::new(); if all.is_empty() { 0 } else { rows.len() }];
    for (rank, b) in all.iter().enumerate() {
        let chunks = b.chunks_exact(RANK_FIELDS * 8);
        for (f, c) in frames.iter_mut().zip(chunks) {
            f.extend(RankStats::from_bytes(rank, c));
        }
    }
    Ok(frames)
}

/// The statistics of every frame from this rank's `mine` (one per frame, as many on every
/// rank): the maxima and sums over the ranks and (on rank 0) every rank's rows. Three
/// collectives for the whole run, after its frames, so that none runs between two frames.
pub fn frames(comm: &dyn Communicator, mine: &[RankFrame]) -> Result<Vec<FrameStats>> {
    const MAXES: usize = 7;
    let mut maxes: Vec<f64> = mine
        .iter()
        .flat_map(|m| {
            let st = m.stages;
            [
                m.row.render_s,
                m.row.composite_s,
                m.frame_s,
                st.sort_s,
                st.classify_s,
                st.raster_s,
                st.readback_s,
            ]
        })
        .collect();
    comm.allreduce_f64(&mut maxes, comm::ReduceOp::Max)?;
    let mut bytes: Vec<u64> = mine.iter().map(|m| m.row.bytes_sent).collect();
    comm.allreduce_u64(&mut bytes, comm::ReduceOp::Sum)?;
    let rows: Vec<RankStats> = mine.iter().map(|m| m.row).collect();
    let mut per_rank = gather_rows(comm, &rows)?.into_iter();
    Ok(maxes
        .chunks_exact(MAXES)
        .zip(bytes)
        .map(|(m, bytes_sent)| FrameStats {
            render_s: m[0],
            composite_s: m[1],
            frame_s: m[2],
            timings: renderer::RenderTimings {
                sort_s: m[3],
                classify_s: m[4],
                raster_s: m[5],
                readback_s: m[6],
            },
            bytes_sent,
            per_rank: per_rank.next().unwrap_or_default(),
        })
        .collect())
}

/// The median of `v` (NaN when empty).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_frame_gathers_maxima_sums_and_rows_after_the_run() {
        let s = RankStats {
            rank: 3,
            render_s: 0.25,
            composite_s: 0.125,
            bytes_sent: 7,
            tets: 1_080_000,
            footprint_px: 640_000,
        };
        assert_eq!(RankStats::from_bytes(3, &s.to_bytes()), Some(s));
        assert_eq!(RankStats::from_bytes(3, &s.to_bytes()[..32]), None);
        // Two frames on three ranks: rank r renders frame f in (r + 1) * (f + 1) / 8 s.
        let stats = comm::threads::run_ok(3, |c| {
            let r = c.rank();
            let mine: Vec<RankFrame> = (0..2)
                .map(|f| RankFrame {
                    row: RankStats {
                        rank: r,
                        render_s: ((r + 1) * (f + 1)) as f64 / 8.0,
                        tets: 10 * r as u64 + f as u64,
                        bytes_sent: 1 << r,
                        ..s
                    },
                    stages: renderer::RenderTimings {
                        raster_s: r as f64,
                        ..Default::default()
                    },
                    frame_s: 1.0 + f as f64 - r as f64,
                })
                .collect();
            frames(c, &mine).expect("frames")
        });
        let root = &stats[0];
        assert_eq!(root.len(), 2);
        for (f, fr) in root.iter().enumerate() {
            assert_eq!(fr.render_s, (3 * (f + 1)) as f64 / 8.0);
            assert_eq!(fr.frame_s, 1.0 + f as f64);
            assert_eq!(fr.timings.raster_s, 2.0);
            assert_eq!(fr.bytes_sent, 7);
            let tets: Vec<u64> = fr.per_rank.iter().map(|r| r.tets).collect();
            assert_eq!(tets, [f as u64, 10 + f as u64, 20 + f as u64]);
        }
        // The others get the same maxima, no rows.
        assert_eq!(stats[2][1].render_s, 0.75);
        assert!(stats[1].iter().all(|f| f.per_rank.is_empty()));
    }

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}
