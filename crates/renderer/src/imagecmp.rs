//! Image comparison for tests: RGBA8 images from rendered tiles, error statistics (max and mean
//! channel error, PSNR), PNG input/output, diff images, and checks against committed
//! reference PNGs.
//!
//! Committed references are (re)made by running the test with `TESSERA_BLESS=1` in the
//! environment, which writes the reference instead of comparing. On a failed check the actual
//! image and a diff image are written to `$TESSERA_DIFF_DIR` (default: the system temporary
//! folder's `tessera-diffs/`) and the error names both files.

use std::path::{Path, PathBuf};

/// An RGBA8 image, rows top-down.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rgba8Image {
    pub width: u32,
    pub height: u32,
    /// `width·height·4` bytes.
    pub data: Vec<u8>,
}

/// Errors of image comparison and PNG input/output.
#[derive(Debug, thiserror::Error)]
pub enum ImageCmpError {
    #[error("images differ in size: {0}x{1} vs {2}x{3}")]
    Size(u32, u32, u32, u32),
    #[error("{path}: {msg}")]
    Io { path: String, msg: String },
    #[error(
        "{reference}: max channel error {max}/255 (allowed {max_allowed}), mean {mean:.4}/255 \
         (allowed {mean_allowed}), PSNR {psnr:.2} dB; actual image {actual}, diff {diff}"
    )]
    Mismatch {
        reference: String,
        max: u8,
        max_allowed: u8,
        mean: f64,
        mean_allowed: f64,
        psnr: f64,
        actual: String,
        diff: String,
    },
}

fn q(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

impl Rgba8Image {
    /// Quantizes premultiplied RGBA (0..1) as it is, channel by channel.
    pub fn from_premultiplied(width: u32, height: u32, px: &[[f32; 4]]) -> Rgba8Image {
        Rgba8Image {
            width,
            height,
            data: px.iter().flat_map(|p| p.map(q)).collect(),
        }
    }

    /// Composites premultiplied RGBA over an opaque background (C + (1 − α)·bg), alpha 255.
    pub fn over_background(width: u32, height: u32, px: &[[f32; 4]], bg: [f32; 3]) -> Rgba8Image {
        let data = px
            .iter()
            .flat_map(|p| {
                let k = 1.0 - p[3];
                [
                    q(p[0] + k * bg[0]),
                    q(p[1] + k * bg[1]),
                    q(p[2] + k * bg[2]),
                    255,
                ]
            })
            .collect();
        Rgba8Image {
            width,
            height,
            data,
        }
    }

    /// Rebuilds premultiplied RGBA8 from two opaque renders of one image, over black and over
    /// white: RGB is the black one's (C + (1 − α)·0), α is 255 minus the white one's excess
    /// (C + (1 − α)·1 − C), averaged over the three channels; exact within 1/255 of rounding.
    pub fn from_black_and_white(
        black: &Rgba8Image,
        white: &Rgba8Image,
    ) -> Result<Rgba8Image, ImageCmpError> {
        same_size(black, white)?;
        let data = black
            .data
            .chunks_exact(4)
            .zip(white.data.chunks_exact(4))
            .flat_map(|(b, w)| {
                let excess: u32 = (0..3).map(|k| u32::from(w[k].saturating_sub(b[k]))).sum();
                // round(excess / 3) ≤ 255
                let clear = ((excess + 1) / 3).min(255) as u8;
                [b[0], b[1], b[2], 255 - clear]
            })
            .collect();
        Ok(Rgba8Image {
            width: black.width,
            height: black.height,
            data,
        })
    }

    /// Reads an 8-bit PNG (any colour type, converted to RGBA8).
    pub fn read_png(path: &Path) -> Result<Rgba8Image, ImageCmpError> {
        let img = image::open(path).map_err(|e| ImageCmpError::Io {
            path: path.display().to_string(),
            msg: e.to_string(),
        })?;
        let rgba = img.to_rgba8();
        Ok(Rgba8Image {
            width: rgba.width(),
            height: rgba.height(),
            data: rgba.into_raw(),
        })
    }

    /// Writes an RGBA8 PNG, creating the parent folder.
    pub fn write_png(&self, path: &Path) -> Result<(), ImageCmpError> {
        let err = |msg: String| ImageCmpError::Io {
            path: path.display().to_string(),
            msg,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        image::save_buffer(
            path,
            &self.data,
            self.width,
            self.height,
            image::ColorType::Rgba8,
        )
        .map_err(|e| err(e.to_string()))
    }
}

/// Channel error statistics between two images, in 1/255 units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffStats {
    /// Largest absolute channel difference.
    pub max: u8,
    /// Mean absolute channel difference over all channels of all pixels.
    pub mean: f64,
    /// 10·log10(255²/MSE) over all channels (infinite for equal images).
    pub psnr: f64,
    /// (x, y) of the first pixel with the largest channel difference.
    pub worst: (u32, u32),
}

/// Allowed errors, in 1/255 units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    pub max: u8,
    pub mean: f64,
}

fn same_size(a: &Rgba8Image, b: &Rgba8Image) -> Result<(), ImageCmpError> {
    if a.width != b.width || a.height != b.height || a.data.len() != b.data.len() {
        return Err(ImageCmpError::Size(a.width, a.height, b.width, b.height));
    }
    Ok(())
}

/// Compares two images of the same size.
pub fn compare(a: &Rgba8Image, b: &Rgba8Image) -> Result<DiffStats, ImageCmpError> {
    same_size(a, b)?;
    let mut max = 0u8;
    let mut at = 0usize;
    let mut sum = 0u64;
    let mut sq = 0u64;
    for (i, (x, y)) in a.data.iter().zip(&b.data).enumerate() {
        let d = x.abs_diff(*y);
        if d > max {
            max = d;
            at = i / 4;
        }
        sum += u64::from(d);
        sq += u64::from(d) * u64::from(d);
    }
    let w = a.width.max(1) as usize;
    let n = a.data.len().max(1) as f64;
    let mse = sq as f64 / n;
    let psnr = if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0 * 255.0 / mse).log10()
    };
    Ok(DiffStats {
        max,
        mean: sum as f64 / n,
        psnr,
        worst: ((at % w) as u32, (at / w) as u32),
    })
}

/// The number of pixels with some channel differing by more than `limit`.
pub fn count_over(a: &Rgba8Image, b: &Rgba8Image, limit: u8) -> Result<usize, ImageCmpError> {
    same_size(a, b)?;
    Ok(a.data
        .chunks_exact(4)
        .zip(b.data.chunks_exact(4))
        .filter(|(p, r)| p.iter().zip(r.iter()).any(|(x, y)| x.abs_diff(*y) > limit))
        .count())
}

/// Writes a diff image: per pixel, the largest channel difference times 16 (saturating) in
/// red and green, black where equal, opaque.
pub fn write_diff(a: &Rgba8Image, b: &Rgba8Image, path: &Path) -> Result<(), ImageCmpError> {
    same_size(a, b)?;
    let data = a
        .data
        .chunks_exact(4)
        .zip(b.data.chunks_exact(4))
        .flat_map(|(p, r)| {
            let d = (0..4).map(|k| p[k].abs_diff(r[k])).max().unwrap_or(0);
            let v = d.saturating_mul(16);
            [v, if d > 0 { v / 2 } else { 0 }, 0, 255]
        })
        .collect();
    Rgba8Image {
        width: a.width,
        height: a.height,
        data,
    }
    .write_png(path)
}

/// Where failed checks leave their images.
pub fn diff_dir() -> PathBuf {
    std::env::var_os("TESSERA_DIFF_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("tessera-diffs"))
}

/// Whether references are being (re)made: `TESSERA_BLESS=1`.
pub fn blessing() -> bool {
    std::env::var("TESSERA_BLESS").is_ok_and(|v| v == "1")
}

/// Compares `actual` with `expected` within `th`; on failure writes `<name>-actual.png` and
/// `<name>-diff.png` to [`diff_dir`] and returns [`ImageCmpError::Mismatch`] naming them.
pub fn check(
    name: &str,
    actual: &Rgba8Image,
    expected: &Rgba8Image,
    th: Thresholds,
) -> Result<DiffStats, ImageCmpError> {
    check_in(&diff_dir(), name, actual, expected, th)
}

/// [`check`] writing a failure's images to `dir`.
pub fn check_in(
    dir: &Path,
    name: &str,
    actual: &Rgba8Image,
    expected: &Rgba8Image,
    th: Thresholds,
) -> Result<DiffStats, ImageCmpError> {
    let st = compare(actual, expected)?;
    if st.max <= th.max && st.mean <= th.mean {
        return Ok(st);
    }
    let a = dir.join(format!("{name}-actual.png"));
    let d = dir.join(format!("{name}-diff.png"));
    actual.write_png(&a)?;
    write_diff(actual, expected, &d)?;
    Err(ImageCmpError::Mismatch {
        reference: name.to_string(),
        max: st.max,
        max_allowed: th.max,
        mean: st.mean,
        mean_allowed: th.mean,
        psnr: st.psnr,
        actual: a.display().to_string(),
        diff: d.display().to_string(),
    })
}

/// Checks `actual` against the committed PNG at `reference` (see [`check`]); with
/// `TESSERA_BLESS=1` writes `actual` there instead.
pub fn check_reference(
    actual: &Rgba8Image,
    reference: &Path,
    th: Thresholds,
) -> Result<DiffStats, ImageCmpError> {
    if blessing() {
        actual.write_png(reference)?;
        return compare(actual, actual);
    }
    let expected = Rgba8Image::read_png(reference).map_err(|e| match e {
        ImageCmpError::Io { path, msg } => ImageCmpError::Io {
            path,
            msg: format!("{msg} (make the reference with TESSERA_BLESS=1)"),
        },
        e => e,
    })?;
    let name = reference
        .file_stem()
        .map_or_else(|| "image".to_string(), |s| s.to_string_lossy().into_owned());
    check(&name, actual, &expected, th)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_by_hand() {
        let a = Rgba8Image {
            width: 2,
            height: 1,
            data: vec![0, 0, 0, 0, 10, 20, 30, 40],
        };
        let b = Rgba8Image {
            width: 2,
            height: 1,
            data: vec![0, 4, 0, 0, 10, 20, 30, 44],
        };
        let s = compare(&a, &b).unwrap();
        assert_eq!(s.max, 4);
        assert!((s.mean - 1.0).abs() < 1e-12);
        // MSE = 32/8 = 4 → PSNR = 10·log10(65025/4)
        assert!((s.psnr - 10.0 * (65025.0f64 / 4.0).log10()).abs() < 1e-9);
        assert_eq!(s.worst, (0, 0));
        assert_eq!(count_over(&a, &b, 3).unwrap(), 2);
        assert_eq!(count_over(&a, &b, 4).unwrap(), 0);
        assert!(compare(
            &a,
            &Rgba8Image {
                width: 1,
                height: 2,
                data: a.data.clone()
            }
        )
        .is_err());
    }

    #[test]
    fn worst_pixel_and_count() {
        let a = Rgba8Image {
            width: 3,
            height: 2,
            data: vec![0; 24],
        };
        let mut b = a.clone();
        b.data[4 * 4 + 2] = 9; // pixel 4 = (1, 1), blue
        b.data[2 * 4] = 3; // pixel 2 = (2, 0), red
        let s = compare(&a, &b).unwrap();
        assert_eq!((s.max, s.worst), (9, (1, 1)));
        assert_eq!(count_over(&a, &b, 2).unwrap(), 2);
        assert_eq!(count_over(&a, &b, 8).unwrap(), 1);
    }

    #[test]
    fn black_and_white_give_back_premultiplied() {
        // premultiplied (0.2, 0.1, 0.0, 0.6), a transparent pixel and an opaque one
        let px = [[0.2, 0.1, 0.0, 0.6], [0.0; 4], [0.4, 0.6, 0.8, 1.0]];
        let b = Rgba8Image::over_background(3, 1, &px, [0.0; 3]);
        let w = Rgba8Image::over_background(3, 1, &px, [1.0; 3]);
        let r = Rgba8Image::from_black_and_white(&b, &w).unwrap();
        let want = Rgba8Image::from_premultiplied(3, 1, &px);
        assert_eq!(r.data, want.data);
        assert_eq!(r.data, vec![51, 26, 0, 153, 0, 0, 0, 0, 102, 153, 204, 255]);
        let small = Rgba8Image {
            width: 1,
            height: 1,
            data: vec![0; 4],
        };
        assert!(Rgba8Image::from_black_and_white(&b, &small).is_err());
    }

    #[test]
    fn conversions_and_failed_check_writes_diff() {
        let px = [[0.5, 0.25, 0.0, 0.5]];
        let p = Rgba8Image::from_premultiplied(1, 1, &px);
        assert_eq!(p.data, vec![128, 64, 0, 128]);
        let o = Rgba8Image::over_background(1, 1, &px, [1.0, 1.0, 1.0]);
        assert_eq!(o.data, vec![255, 191, 128, 255]);
        let dir = std::env::temp_dir().join(format!("tessera-imagecmp-{}", std::process::id()));
        let e = check_in(&dir, "unit", &p, &o, Thresholds { max: 2, mean: 0.5 }).unwrap_err();
        assert!(e.to_string().contains("unit-diff.png"), "{e}");
        let d = Rgba8Image::read_png(&dir.join("unit-diff.png")).unwrap();
        // largest channel difference 255 − 0 = 255 → saturates
        assert_eq!(d.data, vec![255, 127, 0, 255]);
        assert!(check("same", &p, &p, Thresholds { max: 0, mean: 0.0 }).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
