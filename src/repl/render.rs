//! `:render`: the field as a map of characters, one per sample, for a terminal.
//!
//! This is a distance map, not a picture: each character shows the sign of the field and
//! how far the sample is from the surface, in rings. A 2D scene is drawn as it is; a 3D
//! scene is drawn as its slice at `z = 0`. The window is the scene's `bounds` when it has
//! them, else the square from -2 to 2. Nothing here traces rays.

use crate::ir::Scene;

/// The default size of a map, in characters.
pub const DEFAULT_WIDTH: usize = 64;
pub const DEFAULT_HEIGHT: usize = 32;
/// The largest size accepted, to keep a typo from printing megabytes.
pub const MAX_SIDE: usize = 400;

/// A field over a batch of points: `field(xs, ys, zs, out)` sets `out[i]` to the field at
/// `(xs[i], ys[i], zs[i])` (`zs` is ignored for a 2D scene).
pub(crate) type BatchField<'a> = dyn FnMut(&[f64], &[f64], &[f64], &mut [f64]) + 'a;

/// Rings are this many cells wide.
const RING_CELLS: f64 = 4.0;

/// Draws `field` over the scene's window on a `width` × `height` grid of characters.
///
/// A terminal cell is about twice as tall as it is wide, so each row spans twice the
/// distance of a column, and shapes keep their proportions.
pub(crate) fn distance_map(
    scene: &Scene,
    field: &mut BatchField,
    width: usize,
    height: usize,
    tolerance: f64,
    color: bool,
) -> String {
    let (lo, hi) = match scene.bounds {
        Some(b) => ([b.min[0], b.min[1]], [b.max[0], b.max[1]]),
        None => ([-2.0, -2.0], [2.0, 2.0]),
    };
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let cell = ((hi[0] - lo[0]) / width as f64).max((hi[1] - lo[1]) / (2.0 * height as f64));
    let surface = tolerance.max(cell);
    let ring = RING_CELLS * cell;
    // Every sample's point, then the field at all of them in one call.
    let n = width * height;
    let (mut xs, mut ys) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for row in 0..height {
        let y = centre[1] + (height as f64 / 2.0 - row as f64 - 0.5) * 2.0 * cell;
        for col in 0..width {
            xs.push(centre[0] + (col as f64 + 0.5 - width as f64 / 2.0) * cell);
            ys.push(y);
        }
    }
    let zs = vec![0.0; n];
    let mut values = vec![0.0; n];
    field(&xs, &ys, &zs, &mut values);
    let mut out = String::new();
    for row in 0..height {
        for col in 0..width {
            let d = values[row * width + col];
            let (ch, shade) = classify(d, surface, ring);
            if color {
                out.push_str(&format!("\x1b[38;5;{shade}m{ch}"));
            } else {
                out.push(ch);
            }
        }
        if color {
            out.push_str("\x1b[0m");
        }
        // Plain maps end rows without trailing spaces, so they survive copy and paste.
        if !color {
            let trimmed = out.trim_end_matches(' ').len();
            out.truncate(trimmed);
        }
        out.push('\n');
    }
    let x0 = centre[0] - cell * width as f64 / 2.0;
    let x1 = centre[0] + cell * width as f64 / 2.0;
    let y0 = centre[1] - cell * height as f64;
    let y1 = centre[1] + cell * height as f64;
    let slice = if scene.dim == 2 { "" } else { "slice z = 0, " };
    out.push_str(&format!(
        "{slice}x {} to {}, y {} to {}; `#` surface, `+`/`=` inside, `.`/` ` outside, rings {} apart\n",
        num(x0),
        num(x1),
        num(y0),
        num(y1),
        num(ring)
    ));
    out
}

/// The character and 256-colour shade of one sample.
fn classify(d: f64, surface: f64, ring: f64) -> (char, u8) {
    const INSIDE: [u8; 4] = [208, 202, 166, 130];
    const OUTSIDE: [u8; 4] = [39, 33, 27, 25];
    if !d.is_finite() {
        return ('?', 196);
    }
    if d.abs() < surface {
        return ('#', 15);
    }
    let band = (d.abs() / ring).floor().min(1e6) as usize;
    let shade = band.min(3);
    if d < 0.0 {
        (
            if band.is_multiple_of(2) { '+' } else { '=' },
            INSIDE[shade],
        )
    } else {
        (
            if band.is_multiple_of(2) { '.' } else { ' ' },
            OUTSIDE[shade],
        )
    }
}

/// A window coordinate, short.
fn num(x: f64) -> String {
    let r = (x * 1e4).round() / 1e4;
    let r = if r == 0.0 { 0.0 } else { r };
    format!("{r}")
}
