//! Dense images: premultiplied RGBA in one of three colour formats, optional f32 depth.

use geom::Rect;
use half::f16;

/// How colour channels are stored (on the wire and in final tiles).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ColorFormat {
    Rgba32F,
    Rgba16F,
    /// 8-bit unsigned normalised, 0–255 for 0–1.
    Rgba8,
}

impl ColorFormat {
    pub const ALL: [ColorFormat; 3] = [
        ColorFormat::Rgba32F,
        ColorFormat::Rgba16F,
        ColorFormat::Rgba8,
    ];

    /// Bytes per pixel of colour.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            ColorFormat::Rgba32F => 16,
            ColorFormat::Rgba16F => 8,
            ColorFormat::Rgba8 => 4,
        }
    }

    pub(crate) const fn code(self) -> u8 {
        match self {
            ColorFormat::Rgba32F => 0,
            ColorFormat::Rgba16F => 1,
            ColorFormat::Rgba8 => 2,
        }
    }

    pub(crate) fn from_code(c: u8) -> Option<ColorFormat> {
        ColorFormat::ALL.into_iter().find(|f| f.code() == c)
    }

    /// Append one pixel in this format (little-endian channels).
    pub(crate) fn put(self, px: [f32; 4], out: &mut Vec<u8>) {
        let mut b = [0u8; 16];
        let n = self.bytes_per_pixel();
        self.write_px(px, &mut b[..n]);
        out.extend_from_slice(&b[..n]);
    }

    /// Write one pixel into exactly `bytes_per_pixel()` bytes.
    #[inline]
    pub(crate) fn write_px(self, px: [f32; 4], dst: &mut [u8]) {
        match self {
            ColorFormat::Rgba32F => {
                for (c, d) in px.iter().zip(dst.chunks_exact_mut(4)) {
                    d.copy_from_slice(&c.to_le_bytes());
                }
            }
            ColorFormat::Rgba16F => {
                for (c, d) in px.iter().zip(dst.chunks_exact_mut(2)) {
                    d.copy_from_slice(&f16::from_f32(*c).to_le_bytes());
                }
            }
            ColorFormat::Rgba8 => {
                for (c, d) in px.iter().zip(dst) {
                    *d = quantize8(*c);
                }
            }
        }
    }

    /// Write `px` into exactly `px.len() · bytes_per_pixel()` bytes (a straight copy for
    /// RGBA32F on little-endian machines).
    pub(crate) fn write_slice(self, px: &[[f32; 4]], dst: &mut [u8]) {
        if self == ColorFormat::Rgba32F && cfg!(target_endian = "little") {
            dst.copy_from_slice(bytemuck::cast_slice(px));
        } else {
            for (p, d) in px.iter().zip(dst.chunks_exact_mut(self.bytes_per_pixel())) {
                self.write_px(*p, d);
            }
        }
    }

    /// Read one pixel from exactly `bytes_per_pixel()` bytes.
    pub(crate) fn get(self, b: &[u8]) -> [f32; 4] {
        let mut px = [0.0f32; 4];
        match self {
            ColorFormat::Rgba32F => {
                for (c, ch) in px.iter_mut().zip(b.chunks_exact(4)) {
                    *c = f32::from_le_bytes([ch[0], ch[1], ch[2], ch[3]]);
                }
            }
            ColorFormat::Rgba16F => {
                for (c, ch) in px.iter_mut().zip(b.chunks_exact(2)) {
                    *c = f16::from_le_bytes([ch[0], ch[1]]).to_f32();
                }
            }
            ColorFormat::Rgba8 => {
                for (c, v) in px.iter_mut().zip(b) {
                    *c = f32::from(*v) / 255.0;
                }
            }
        }
        px
    }

    /// Append many pixels.
    pub(crate) fn put_all(self, px: &[[f32; 4]], out: &mut Vec<u8>) {
        if self == ColorFormat::Rgba32F && cfg!(target_endian = "little") {
            out.extend_from_slice(bytemuck::cast_slice(px));
        } else {
            let start = out.len();
            out.resize(start + px.len() * self.bytes_per_pixel(), 0);
            self.write_slice(px, &mut out[start..]);
        }
    }

    /// Read `bytes.len() / bytes_per_pixel()` pixels.
    pub(crate) fn get_all(self, bytes: &[u8]) -> Vec<[f32; 4]> {
        if self == ColorFormat::Rgba32F && cfg!(target_endian = "little") {
            let mut v = vec![[0.0f32; 4]; bytes.len() / 16];
            let dst: &mut [u8] = bytemuck::cast_slice_mut(&mut v);
            let n = dst.len();
            dst.copy_from_slice(&bytes[..n]);
            v
        } else {
            bytes
                .chunks_exact(self.bytes_per_pixel())
                .map(|c| self.get(c))
                .collect()
        }
    }

    /// The value a channel takes after a round trip through this format.
    pub fn round_trip(self, px: [f32; 4]) -> [f32; 4] {
        let mut b = Vec::with_capacity(16);
        self.put(px, &mut b);
        self.get(&b)
    }
}

fn quantize8(c: f32) -> u8 {
    // NaN clamps to 0.
    (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// A dense image of `rect` (wall pixels), row-major from the top left.
///
/// `color` holds `rect.w · rect.h` pixels in `format` (premultiplied); `depth`, when present,
/// one f32 per pixel (smaller is nearer; [`crate::FAR_DEPTH`] is the far plane).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub rect: Rect,
    pub format: ColorFormat,
    pub color: Vec<u8>,
    pub depth: Option<Vec<f32>>,
}

impl Image {
    /// An image from f32 pixels, converted to `format`. Errors if the counts do not match.
    pub fn from_rgba_f32(
        rect: Rect,
        format: ColorFormat,
        pixels: &[[f32; 4]],
        depth: Option<Vec<f32>>,
    ) -> Result<Image, String> {
        let n = usize::try_from(rect.area()).map_err(|_| "negative area".to_string())?;
        if pixels.len() != n {
            return Err(format!(
                "{} pixels for a {}x{} rect",
                pixels.len(),
                rect.w,
                rect.h
            ));
        }
        if let Some(d) = &depth {
            if d.len() != n {
                return Err(format!(
                    "{} depths for a {}x{} rect",
                    d.len(),
                    rect.w,
                    rect.h
                ));
            }
        }
        let mut color = Vec::new();
        format.put_all(pixels, &mut color);
        Ok(Image {
            rect,
            format,
            color,
            depth,
        })
    }

    /// The part `region` of a row-major f32 image covering `full` (e.g. a renderer's whole
    /// tile cut to its footprint), converted to `format`.
    pub fn from_region(
        full: Rect,
        pixels: &[[f32; 4]],
        depth: Option<&[f32]>,
        region: Rect,
        format: ColorFormat,
    ) -> Result<Image, String> {
        let n = usize::try_from(full.area()).map_err(|_| "negative area".to_string())?;
        if pixels.len() != n || depth.is_some_and(|d| d.len() != n) {
            return Err(format!(
                "buffers do not match the {}x{} rect",
                full.w, full.h
            ));
        }
        if region.is_empty() || !full.contains_rect(&region) {
            return Err(format!("region {region:?} is not inside {full:?}"));
        }
        let (fw, rw) = (full.w as usize, region.w as usize);
        let rows = (0..region.h as usize).map(|y| (region.y - full.y) as usize + y);
        let at = |y: usize| y * fw + (region.x - full.x) as usize;
        let px: Vec<[f32; 4]> = rows
            .clone()
            .flat_map(|y| pixels[at(y)..at(y) + rw].iter().copied())
            .collect();
        let d = depth.map(|d| {
            rows.flat_map(|y| d[at(y)..at(y) + rw].iter().copied())
                .collect()
        });
        Image::from_rgba_f32(region, format, &px, d)
    }

    /// Number of pixels (`rect.w · rect.h`, 0 for an empty rect).
    pub fn pixel_count(&self) -> usize {
        usize::try_from(self.rect.area()).unwrap_or(0)
    }

    /// Pixel `i` (row-major) as f32. Panics if out of range; see [`Image::validate`].
    pub fn pixel(&self, i: usize) -> [f32; 4] {
        let b = self.format.bytes_per_pixel();
        self.format.get(&self.color[i * b..(i + 1) * b])
    }

    /// All pixels as f32.
    pub fn to_rgba_f32(&self) -> Vec<[f32; 4]> {
        let b = self.format.bytes_per_pixel();
        self.color
            .chunks_exact(b)
            .map(|c| self.format.get(c))
            .collect()
    }

    /// Check that the buffers match the rect.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.pixel_count();
        let want = n
            .checked_mul(self.format.bytes_per_pixel())
            .ok_or("image too large")?;
        if self.color.len() != want {
            return Err(format!(
                "colour buffer of {} bytes for {} pixels of {:?}",
                self.color.len(),
                n,
                self.format
            ));
        }
        if let Some(d) = &self.depth {
            if d.len() != n {
                return Err(format!(
                    "depth buffer of {} values for {} pixels",
                    d.len(),
                    n
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_round_trip() {
        let px = [0.25, 0.5, 1.0, 0.0];
        for f in ColorFormat::ALL {
            let mut b = Vec::new();
            f.put(px, &mut b);
            assert_eq!(b.len(), f.bytes_per_pixel());
            let want = if f == ColorFormat::Rgba8 {
                [64.0 / 255.0, 128.0 / 255.0, 1.0, 0.0]
            } else {
                px
            };
            assert_eq!(f.get(&b), want, "{f:?}");
        }
        assert_eq!(
            ColorFormat::Rgba8.round_trip([0.3, 2.0, -1.0, f32::NAN]),
            [77.0 / 255.0, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn image_checks_sizes() {
        let r = Rect::new(3, 4, 2, 2);
        assert!(Image::from_rgba_f32(r, ColorFormat::Rgba8, &[[0.0; 4]; 3], None).is_err());
        let im = Image::from_rgba_f32(r, ColorFormat::Rgba16F, &[[0.5; 4]; 4], Some(vec![0.1; 4]))
            .unwrap();
        assert_eq!(im.color.len(), 32);
        assert_eq!(im.pixel(3), [0.5; 4]);
        assert!(im.validate().is_ok());
        let full: Vec<[f32; 4]> = (0..12).map(|i| [i as f32, 0.0, 0.0, 1.0]).collect();
        let d: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let sub = Image::from_region(
            Rect::new(0, 0, 4, 3),
            &full,
            Some(&d),
            Rect::new(1, 1, 2, 2),
            ColorFormat::Rgba32F,
        )
        .unwrap();
        assert_eq!(
            sub.to_rgba_f32().iter().map(|p| p[0]).collect::<Vec<_>>(),
            vec![5.0, 6.0, 9.0, 10.0]
        );
        assert_eq!(sub.depth, Some(vec![5.0, 6.0, 9.0, 10.0]));
        assert!(Image::from_region(
            Rect::new(0, 0, 4, 3),
            &full,
            None,
            Rect::new(3, 0, 2, 1),
            ColorFormat::Rgba8
        )
        .is_err());
    }
}
