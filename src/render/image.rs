//! RGB images: the one place pixels become PNG bytes (and back), shared by the CPU renderer
//! and the figures (`report::figure`, drawn with the plotting library). Also what the steps
//! view's legend draws with, kept so renders stay byte for byte as they were: rectangles,
//! colour maps and a 3x5 pixel font for its numbers.
//!
//! No I/O here: [`encode_png`] returns bytes, and the CLI writes them (atomically).

/// An 8-bit RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

/// Why an image could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("PNG encoding failed: {0}")]
    Encode(String),
    #[error("PNG decoding failed: {0}")]
    Decode(String),
    #[error("unsupported PNG layout: {0}")]
    Layout(String),
}

impl Image {
    /// A `width` x `height` image filled with `fill`.
    pub fn new(width: usize, height: usize, fill: [u8; 3]) -> Image {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            rgb.extend_from_slice(&fill);
        }
        Image { width, height, rgb }
    }

    /// An image from its pixels; `None` unless `rgb` has `3 * width * height` bytes.
    pub fn from_rgb(width: usize, height: usize, rgb: Vec<u8>) -> Option<Image> {
        (rgb.len() == width * height * 3).then_some(Image { width, height, rgb })
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }

    pub fn get(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let i = (y * self.width + x) * 3;
            [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
        })
    }

    /// Sets a pixel; coordinates outside the image are ignored.
    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    pub fn fill_rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: [u8; 3]) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x, y, c);
            }
        }
    }

    /// Text in the 3x5 font (digits and `.-+e`; anything else is a space), scaled by
    /// `scale`.
    /// Returns the width drawn in pixels.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: [u8; 3]) -> i64 {
        let mut cx = x;
        for ch in s.chars() {
            let glyph = glyph(ch);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        self.fill_rect(cx + col * scale, y + row as i64 * scale, scale, scale, c);
                    }
                }
            }
            cx += 4 * scale;
        }
        cx - x
    }
}

/// The width in pixels of `s` in the 3x5 font at `scale`.
pub fn text_width(s: &str, scale: i64) -> i64 {
    4 * scale * s.chars().count() as i64
}

/// Rows of a glyph, 3 bits each (bit 2 is the left column).
fn glyph(ch: char) -> [u8; 5] {
    match ch {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 3, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        'e' => [0, 7, 7, 4, 7],
        _ => [0; 5],
    }
}

/// PNG bytes of an image (8-bit RGB, no interlacing), compressed with the encoder's fast
/// setting: a 1024x1024 picture encodes in milliseconds instead of most of a second, for
/// files a little larger.
pub fn encode_png(image: &Image) -> Result<Vec<u8>, ImageError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc
            .write_header()
            .map_err(|e| ImageError::Encode(e.to_string()))?;
        w.write_image_data(&image.rgb)
            .map_err(|e| ImageError::Encode(e.to_string()))?;
        w.finish().map_err(|e| ImageError::Encode(e.to_string()))?;
    }
    Ok(out)
}

/// An image from PNG bytes (8-bit RGB or RGBA; alpha is dropped).
pub fn decode_png(bytes: &[u8]) -> Result<Image, ImageError> {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec
        .read_info()
        .map_err(|e| ImageError::Decode(e.to_string()))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| ImageError::Layout("image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| ImageError::Decode(e.to_string()))?;
    if info.bit_depth != png::BitDepth::Eight {
        return Err(ImageError::Layout(format!(
            "bit depth {:?}",
            info.bit_depth
        )));
    }
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => return Err(ImageError::Layout(format!("colour type {other:?}"))),
    };
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let row = &buf[y * info.line_size..y * info.line_size + w * channels];
        for px in row.chunks_exact(channels) {
            rgb.extend_from_slice(&px[..3]);
        }
    }
    Image::from_rgb(w, h, rgb).ok_or_else(|| ImageError::Layout("short image".into()))
}

/// A float colour in [0, 1] to 8 bits; NaN becomes 0.
pub fn to_u8(c: [f64; 3]) -> [u8; 3] {
    c.map(|x| {
        if x.is_finite() {
            (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
        } else {
            0
        }
    })
}

/// `to_u8(look::gamma(c))`, the same bytes for less: a linear colour channel in (0, 1) is
/// looked up among the 255 values where the encoded byte steps up (found once, by
/// bisection on the encoding itself), and encoded directly where it lies within a
/// relative 1e-9 of one of them (or outside (0, 1)). Away from a step, `x^(1 / GAMMA)`
/// at `x` and at the step differ by far more than the library's sub-ulp error, so the
/// byte is the one between the two steps around `x`.
pub fn gamma_u8(c: [f64; 3]) -> [u8; 3] {
    let steps = gamma_steps();
    c.map(|x| {
        if !(x > 0.0 && x < 1.0) {
            return gamma_byte(x);
        }
        let b = steps.partition_point(|&t| t <= x);
        let near = |t: f64| (x - t).abs() <= 1e-9 * x;
        if (b > 0 && near(steps[b - 1])) || (b < steps.len() && near(steps[b])) {
            return gamma_byte(x);
        }
        b as u8
    })
}

/// One channel, encoded directly.
fn gamma_byte(x: f64) -> u8 {
    to_u8(crate::look::gamma([x; 3]))[0]
}

/// The least value in (0, 1) encoding to each byte from 1 to 255 (ascending).
fn gamma_steps() -> &'static [f64] {
    static STEPS: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    STEPS.get_or_init(|| {
        // Positive floats order as their bits do: bisect the bits.
        (1..=255u8)
            .map(|b| {
                let (mut lo, mut hi) = (0u64, 1.0f64.to_bits());
                while hi - lo > 1 {
                    let mid = lo + (hi - lo) / 2;
                    if gamma_byte(f64::from_bits(mid)) >= b {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                f64::from_bits(hi)
            })
            .collect()
    })
}

/// A heat map from dark blue (0) through red to pale yellow (1); `s` is clamped.
pub fn heat(s: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [0.05, 0.03, 0.25],
        [0.35, 0.10, 0.55],
        [0.80, 0.20, 0.30],
        [0.98, 0.60, 0.10],
        [1.00, 0.98, 0.75],
    ];
    let s = if s.is_finite() {
        s.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = s * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    to_u8(std::array::from_fn(|k| a[k] + (b[k] - a[k]) * f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gamma_table_gives_the_direct_encodings_bytes() {
        let mut xs: Vec<f64> = vec![0.0, -0.0, 1.0, -1.0, 2.0, f64::NAN, f64::INFINITY, 1e-300];
        // Around every step, a few units in the last place and a few 1e-9s either side.
        for &t in gamma_steps() {
            let mut a = t;
            let mut b = t;
            for _ in 0..4 {
                a = a.next_down();
                b = b.next_up();
                xs.extend([a, b]);
            }
            xs.extend([
                t,
                t * (1.0 - 1.1e-9),
                t * (1.0 + 1.1e-9),
                t * (1.0 - 3e-9),
                t * (1.0 + 3e-9),
            ]);
        }
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            xs.push((s >> 11) as f64 / (1u64 << 53) as f64);
        }
        let steps = gamma_steps();
        assert_eq!(steps.len(), 255);
        assert!(steps.windows(2).all(|w| w[0] < w[1]));
        for x in xs {
            assert_eq!(gamma_u8([x; 3])[0], gamma_byte(x), "at {x:e}");
        }
    }
}
