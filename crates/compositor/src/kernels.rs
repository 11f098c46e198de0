//! Single-core speed of the compositor's memory-bound kernels beside a plain copy, for the
//! benchmark: how far each per-pixel pass is from the copy bandwidth it is bounded by.

use crate::bench::synthetic_image;
use crate::layout::Layout;
use crate::wire::{decode_view, encode_view};
use crate::{ColorFormat, Mode, Options};
use geom::Rect;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Bytes of memory traffic per second (read plus write) of each kernel on one `w × h` dense
/// RGBA32F over-mode image, best of `reps`, on this core alone.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KernelRates {
    /// `copy_from_slice` of the colour bytes: read N·b, write N·b.
    pub copy: f64,
    /// Over of two sparse images into a third: read 2·N·b, write N·b.
    pub blend: f64,
    /// The input image to its sparse form (`Layout::sparse_of`): read N·b, write N·b.
    pub input: f64,
    /// Encoding a message: read N·b, write N·b.
    pub encode: f64,
    /// Reading a message in place (no copy: only the checks): read N·b.
    pub decode: f64,
    /// The final tile over a coloured background (`assemble::assemble`) into a fresh
    /// buffer: read N·b, write N·b.
    pub write_final: f64,
}

fn best_of(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best.max(1e-9)
}

/// Measure [`KernelRates`] for a `w × h` tile (interlaced, as the compositor lays it out).
pub fn kernel_rates(w: usize, h: usize, reps: usize) -> KernelRates {
    let opts = Options {
        mode: Mode::Over { order: vec![0] },
        format: ColorFormat::Rgba32F,
        ..Options::default()
    };
    let n = w * h;
    let nb = (n * 16) as f64;
    let tile = Rect::new(0, 0, w as i64, h as i64);
    let Some(layout) = Layout::new(w, h, true) else {
        return KernelRates::default();
    };
    let (a, b) = (
        synthetic_image(0, w, h, 1.0, &opts),
        synthetic_image(1, w, h, 1.0, &opts),
    );
    let src = a.color.clone();
    let mut dst = vec![0u8; src.len()];
    let copy = best_of(reps, || {
        dst.copy_from_slice(std::hint::black_box(&src));
        std::hint::black_box(&mut dst);
    });
    let (sa, sb) = (
        layout.sparse_of(&tile, &a, false),
        layout.sparse_of(&tile, &b, false),
    );
    let input = best_of(reps, || {
        std::hint::black_box(layout.sparse_of(&tile, &a, false));
    });
    let blend = best_of(reps, || {
        std::hint::black_box(crate::sparse::View::blend(
            &sa.view(),
            &sb.view(),
            crate::sparse::Op::Over,
        ));
    });
    let encode = best_of(reps, || {
        crate::pool::give_bytes(std::hint::black_box(encode_view(
            &sa.view(),
            ColorFormat::Rgba32F,
            false,
        )));
    });
    let msg = encode_view(&sa.view(), ColorFormat::Rgba32F, false);
    let decode = best_of(reps, || {
        let v = decode_view(&msg, n, false);
        std::hint::black_box(v.is_ok());
    });
    let bg = [0.1, 0.2, 0.3, 1.0];
    let write_final = best_of(reps, || {
        let v = sa.view();
        let piece = crate::assemble::Segment {
            lo: 0,
            hi: n,
            img: Some(&v),
        };
        let out = crate::assemble::assemble(&layout, &[piece], bg, ColorFormat::Rgba32F, false);
        // As in a frame, where the input image's pages come back for the next final tile.
        crate::pool::give_bytes(std::hint::black_box(out.0));
    });
    KernelRates {
        copy: 2.0 * nb / copy,
        blend: 3.0 * nb / blend,
        input: 2.0 * nb / input,
        encode: 2.0 * nb / encode,
        decode: nb / decode,
        write_final: 2.0 * nb / write_final,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_kernel_is_timed() {
        let r = super::kernel_rates(64, 48, 2);
        for v in [r.copy, r.blend, r.input, r.encode, r.decode, r.write_final] {
            assert!(v.is_finite() && v > 0.0, "{r:?}");
        }
        // A tile too large for a layout is refused, not measured.
        assert_eq!(
            super::kernel_rates(1 << 16, 1 << 16, 1),
            super::KernelRates::default()
        );
    }
}
