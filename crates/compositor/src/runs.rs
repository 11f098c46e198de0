//! Run bookkeeping shared by sparse images: a cursor over (inactive, active) runs and
//! builders that append runs (and pixels) left to right, merging adjacent runs.

use crate::sparse::Sparse;

/// Walks a list of (inactive, active) runs.
pub(crate) struct Cursor<'a> {
    runs: &'a [[u32; 2]],
    run: usize,
    /// Inactive and active pixels left in the current run.
    inactive: usize,
    active: usize,
    /// Index of the next active pixel.
    pub(crate) px: usize,
}

impl<'a> Cursor<'a> {
    pub(crate) fn new(runs: &'a [[u32; 2]]) -> Self {
        let (inactive, active) = runs
            .first()
            .map_or((0, 0), |r| (r[0] as usize, r[1] as usize));
        Cursor {
            runs,
            run: 0,
            inactive,
            active,
            px: 0,
        }
    }

    /// The current state and how many pixels it lasts (0 only past the end).
    pub(crate) fn peek(&mut self) -> (bool, usize) {
        while self.inactive == 0 && self.active == 0 && self.run + 1 < self.runs.len() {
            self.run += 1;
            let r = self.runs[self.run];
            self.inactive = r[0] as usize;
            self.active = r[1] as usize;
        }
        if self.inactive > 0 {
            (false, self.inactive)
        } else {
            (true, self.active)
        }
    }

    /// Consume `n` pixels of the current state (at most what [`Cursor::peek`] said).
    pub(crate) fn advance(&mut self, n: usize) {
        if self.inactive > 0 {
            self.inactive -= n;
        } else {
            self.active -= n;
            self.px += n;
        }
    }
}

/// Appends runs left to right, merging adjacent ones. Lengths stay below 2^32 (layouts check
/// the tile size).
#[derive(Default)]
pub(crate) struct Runs {
    pub(crate) len: usize,
    runs: Vec<[u32; 2]>,
    cur: [u32; 2],
}

impl Runs {
    /// `n` inactive pixels.
    pub(crate) fn skip(&mut self, n: usize) {
        if n == 0 {
            return;
        }
        if self.cur[1] > 0 {
            self.runs.push(self.cur);
            self.cur = [0, 0];
        }
        self.cur[0] += n as u32;
        self.len += n;
    }

    /// `n` active pixels.
    pub(crate) fn active(&mut self, n: usize) {
        self.cur[1] += n as u32;
        self.len += n;
    }

    pub(crate) fn finish(mut self) -> Vec<[u32; 2]> {
        if self.cur != [0, 0] {
            self.runs.push(self.cur);
        }
        self.runs
    }
}

/// Builds a sparse image left to right.
pub(crate) struct Builder {
    runs: Runs,
    pub(crate) color: Vec<[f32; 4]>,
    depth: Option<Vec<f32>>,
}

impl Builder {
    pub(crate) fn new(with_depth: bool) -> Self {
        Builder::with_capacity(with_depth, 0)
    }

    pub(crate) fn with_capacity(with_depth: bool, active: usize) -> Self {
        Builder {
            runs: Runs::default(),
            color: crate::pool::take_colors(active),
            depth: with_depth.then(|| Vec::with_capacity(active)),
        }
    }

    /// `n` inactive pixels.
    pub(crate) fn skip(&mut self, n: usize) {
        self.runs.skip(n);
    }

    /// Record `n` active pixels whose colours were appended to `color` directly.
    pub(crate) fn active_run(&mut self, n: usize) {
        self.runs.active(n);
    }

    #[cfg(test)]
    pub(crate) fn push_one(&mut self, c: [f32; 4], d: f32) {
        self.color.push(c);
        if let Some(dv) = &mut self.depth {
            dv.push(d);
        }
        self.runs.active(1);
    }

    /// Append `n` active pixels, the `k`-th being `pick(k)` (colour, depth).
    pub(crate) fn push_each(&mut self, n: usize, pick: impl Fn(usize) -> ([f32; 4], f32)) {
        self.color.reserve(n);
        match &mut self.depth {
            Some(dv) => {
                dv.reserve(n);
                for k in 0..n {
                    let (c, d) = pick(k);
                    self.color.push(c);
                    dv.push(d);
                }
            }
            None => self.color.extend((0..n).map(|k| pick(k).0)),
        }
        self.runs.active(n);
    }

    pub(crate) fn push_slice(&mut self, c: &[[f32; 4]], d: Option<&[f32]>) {
        self.color.extend_from_slice(c);
        if let Some(dv) = &mut self.depth {
            match d {
                Some(d) => dv.extend_from_slice(d),
                None => dv.extend(std::iter::repeat_n(0.0, c.len())),
            }
        }
        self.runs.active(c.len());
    }

    /// Append `c` (with depths `d` in z mode), keeping the pixels whose `keys` entry passes
    /// `on` (`keys` is `c` itself or the depths) and skipping the rest, in runs.
    pub(crate) fn push_filtered<T>(
        &mut self,
        c: &[[f32; 4]],
        d: Option<&[f32]>,
        keys: &[T],
        on: impl Fn(&T) -> bool,
    ) {
        let n = c.len().min(keys.len());
        let mut j = 0;
        while j < n {
            let off = keys[j..n].iter().position(&on).unwrap_or(n - j);
            self.skip(off);
            j += off;
            let run = keys[j..n].iter().position(|k| !on(k)).unwrap_or(n - j);
            if run > 0 {
                self.push_slice(&c[j..j + run], d.map(|d| &d[j..j + run]));
            }
            j += run;
        }
    }

    pub(crate) fn finish(self) -> Sparse {
        let Builder { runs, color, depth } = self;
        Sparse {
            len: runs.len,
            runs: runs.finish(),
            color,
            depth,
        }
    }
}
