//! The status line drawn into a window: one line of text, white on a darkened band at the top
//! left of the image, blended into the pixels on their way to the GPU.
//!
//! The text is rasterized (ab_glyph, DejaVu Sans Mono) into a coverage mask only when the text
//! or the image size changes; each frame then blends the band's pixels from the caller's image
//! into the upload buffer, so every other pixel reaches the screen unchanged.

use crate::error::DisplayError;
use ab_glyph::{Font, FontVec, ScaleFont};

/// The font file (Debian package fonts-dejavu-core).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf";
/// How much of the picture shows through the band: out = src × (1 − BAND_ALPHA) under the text.
pub const BAND_ALPHA: f32 = 0.6;

/// A rectangle of image pixels, origin top left.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Area {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl Area {
    /// Whether pixel (x, y) lies inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x && y >= self.y && x < self.x + self.w && y < self.y + self.h
    }
}

/// The text's coverage over its band, for one text and image size.
struct Mask {
    text: String,
    image: (u32, u32),
    px: f32,
    area: Area,
    /// Text coverage 0..=255 per band pixel, rows top first.
    cover: Vec<u8>,
}

/// The status line of a window: its text, the font (loaded on first use) and the cached mask.
#[derive(Default)]
pub struct StatusOverlay {
    text: Option<String>,
    font: Option<FontVec>,
    mask: Option<Mask>,
    /// The height the image is shown at, when scaled (None: its own height).
    shown_h: Option<u32>,
}

impl std::fmt::Debug for StatusOverlay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StatusOverlay")
            .field("text", &self.text)
            .finish_non_exhaustive()
    }
}

/// The font size in screen pixels for a window `h` pixels tall: 1/24 of it, 11 to 28.
pub fn font_px(h: u32) -> f32 {
    (h as f32 / 24.0).clamp(11.0, 28.0)
}

/// The font size in image pixels for an image `h` pixels tall shown `shown_h` pixels tall, so
/// that the text keeps its size on the screen (at least 4 image pixels).
fn image_font_px(h: u32, shown_h: u32) -> f32 {
    let shown = shown_h.max(1);
    (font_px(shown) * h as f32 / shown as f32).max(4.0)
}

fn load_font() -> Result<FontVec, DisplayError> {
    let bytes = std::fs::read(FONT_PATH).map_err(|e| DisplayError::Font {
        path: FONT_PATH,
        msg: format!("{e} (install the Debian package fonts-dejavu-core)"),
    })?;
    FontVec::try_from_vec(bytes).map_err(|e| DisplayError::Font {
        path: FONT_PATH,
        msg: format!("not a TrueType font: {e}"),
    })
}

impl StatusOverlay {
    /// Sets the line to show (None hides it). Control characters are shown as spaces.
    pub fn set_text(&mut self, text: Option<String>) {
        self.text = text.map(|t| {
            t.chars()
                .map(|c| if c.is_control() { ' ' } else { c })
                .collect()
        });
    }

    /// The image will be shown scaled to `h` pixels tall (a reduced-resolution frame blown up
    /// to the window): the text is drawn smaller in the image so that it keeps its size on the
    /// screen. None: shown at its own size.
    pub fn set_shown_height(&mut self, h: Option<u32>) {
        self.shown_h = h;
    }

    /// The line shown, if any.
    pub fn text(&self) -> Option<&str> {
        self.text.as_deref()
    }

    /// The band the line covers in a `w`×`h` image (None when hidden). Loads the font.
    pub fn area(&mut self, w: u32, h: u32) -> Result<Option<Area>, DisplayError> {
        Ok(self.mask_for(w, h)?.map(|m| m.area))
    }

    /// Rebuilds the mask when the text or the image size changed.
    fn mask_for(&mut self, w: u32, h: u32) -> Result<Option<&Mask>, DisplayError> {
        let Some(text) = &self.text else {
            return Ok(None);
        };
        let px = image_font_px(h, self.shown_h.unwrap_or(h));
        let fresh = matches!(&self.mask,
            Some(m) if m.text == *text && m.image == (w, h) && m.px == px);
        if !fresh {
            if self.font.is_none() {
                self.font = Some(load_font()?);
            }
            let Some(font) = &self.font else {
                return Ok(None);
            };
            self.mask = Some(rasterize(font, text, w, h, px));
        }
        Ok(self.mask.as_ref())
    }

    /// Copies the `w`×`h` RGBA8 image `src` into `dst` with the line blended in.
    pub fn compose(
        &mut self,
        src: &[u8],
        dst: &mut [u8],
        w: u32,
        h: u32,
    ) -> Result<(), DisplayError> {
        let need = (w as usize) * (h as usize) * 4;
        if src.len() != need || dst.len() != need {
            return Err(DisplayError::BadImage {
                w,
                h,
                len: src.len().min(dst.len()),
                need,
            });
        }
        dst.copy_from_slice(src);
        let Some(m) = self.mask_for(w, h)? else {
            return Ok(());
        };
        let a = m.area;
        let keep = 1.0 - BAND_ALPHA;
        for row in 0..a.h as usize {
            let start = ((a.y as usize + row) * w as usize + a.x as usize) * 4;
            let cover = &m.cover[row * a.w as usize..(row + 1) * a.w as usize];
            let s = &src[start..start + a.w as usize * 4];
            let d = &mut dst[start..start + a.w as usize * 4];
            for ((dp, sp), &c) in d.chunks_exact_mut(4).zip(s.chunks_exact(4)).zip(cover) {
                let t = f32::from(c) / 255.0;
                for k in 0..3 {
                    let under = f32::from(sp[k]) * keep;
                    dp[k] = (under * (1.0 - t) + 255.0 * t).round() as u8;
                }
                dp[3] = 255;
            }
        }
        Ok(())
    }
}

/// The band (text width plus padding, clipped to the image) and the text's coverage in it.
fn rasterize(font: &FontVec, text: &str, w: u32, h: u32, px: f32) -> Mask {
    let sf = font.as_scaled(px);
    let pad = (px * 0.35).ceil();
    let advance: f32 = text.chars().map(|c| sf.h_advance(sf.glyph_id(c))).sum();
    let band_w = ((advance + 2.0 * pad).ceil() as u32).min(w);
    let band_h = ((sf.ascent() - sf.descent() + 2.0 * pad).ceil() as u32).min(h);
    let area = Area {
        x: 0,
        y: 0,
        w: band_w,
        h: band_h,
    };
    let mut cover = vec![0u8; band_w as usize * band_h as usize];
    let baseline = pad + sf.ascent();
    let mut pen = pad;
    for ch in text.chars() {
        let id = sf.glyph_id(ch);
        let glyph = id.with_scale_and_position(px, ab_glyph::point(pen, baseline));
        pen += sf.h_advance(id);
        let Some(og) = font.outline_glyph(glyph) else {
            continue;
        };
        let bb = og.px_bounds();
        og.draw(|gx, gy, c| {
            let x = bb.min.x as i64 + i64::from(gx);
            let y = bb.min.y as i64 + i64::from(gy);
            if x >= 0 && y >= 0 && x < i64::from(band_w) && y < i64::from(band_h) {
                let i = y as usize * band_w as usize + x as usize;
                let v = (c.clamp(0.0, 1.0) * 255.0).round() as u8;
                cover[i] = cover[i].max(v);
            }
        });
    }
    Mask {
        text: text.to_owned(),
        image: (w, h),
        px,
        area,
        cover,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: u32, h: u32, v: u8) -> Vec<u8> {
        (0..w * h).flat_map(|_| [v, v, v, 255]).collect()
    }

    #[test]
    fn hidden_status_copies_the_image_unchanged() {
        let mut o = StatusOverlay::default();
        let src: Vec<u8> = (0..64u32 * 48 * 4).map(|i| (i * 7 % 251) as u8).collect();
        let mut dst = vec![0u8; src.len()];
        o.compose(&src, &mut dst, 64, 48).unwrap();
        assert_eq!(dst, src);
        assert_eq!(o.area(64, 48).unwrap(), None);
        assert!(o.compose(&src, &mut dst, 64, 47).is_err());
    }

    #[test]
    fn status_darkens_its_band_writes_text_and_leaves_the_rest() {
        let (w, h, v) = (320u32, 120u32, 200u8);
        let src = grey(w, h, v);
        let mut dst = vec![0u8; src.len()];
        let mut o = StatusOverlay::default();
        o.set_text(Some("frame 12  40.0 ms  25.0 fps".into()));
        o.compose(&src, &mut dst, w, h).unwrap();
        let a = o.area(w, h).unwrap().unwrap();
        // 11 px font (120/24 < 11): band taller than the font, as wide as 27 advances.
        assert!(a.h >= 11 && a.h < 30, "{a:?}");
        assert!(a.w > 27 * 5 && a.w < w, "{a:?}");
        let dark = (f32::from(v) * (1.0 - BAND_ALPHA)).round() as u8;
        let (mut bg, mut text) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let i = ((y * w + x) * 4) as usize;
                let p = &dst[i..i + 4];
                if !a.contains(x, y) {
                    assert_eq!(p, &src[i..i + 4], "({x},{y}) outside the band changed");
                } else if p[0] == dark {
                    bg += 1;
                } else {
                    assert!(
                        p[0] > dark,
                        "({x},{y}) = {p:?}: text is lighter than the band"
                    );
                    text += 1;
                }
            }
        }
        // Glyphs cover part of the band, never most of it.
        assert!(text > 100 && text < bg, "text {text} band {bg}");
        // Corners of the band are padding: background only.
        assert_eq!(dst[0], dark);
    }

    #[test]
    fn mask_follows_text_and_size_and_clips_to_the_image() {
        let mut o = StatusOverlay::default();
        o.set_text(Some("short".into()));
        let short = o.area(640, 360).unwrap().unwrap();
        o.set_text(Some("a much longer status line".into()));
        let long = o.area(640, 360).unwrap().unwrap();
        assert_eq!(short.h, long.h);
        assert!(long.w > short.w * 4, "{short:?} {long:?}");
        // A narrow image clips the band.
        let narrow = o.area(40, 360).unwrap().unwrap();
        assert_eq!(narrow.w, 40);
        // A taller image gets a bigger font (360/24 = 15 px against 11 px).
        let small = o.area(640, 90).unwrap().unwrap();
        assert!(small.h < long.h, "{small:?} {long:?}");
        // A 320×180 image shown 360 tall: the text keeps its screen size, half the image's
        // pixels (padding rounds up).
        o.set_shown_height(Some(360));
        let scaled = o.area(320, 180).unwrap().unwrap();
        assert!(scaled.h.abs_diff(long.h / 2) <= 2, "{scaled:?} {long:?}");
        assert!(scaled.w.abs_diff(long.w / 2) <= 3, "{scaled:?} {long:?}");
        o.set_text(Some("tab\there".into()));
        assert_eq!(o.text(), Some("tab here"));
    }
}
