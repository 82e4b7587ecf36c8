//! The picture of the paper's Figure 2 as numbers: the field, the reference distance and
//! their ratio on a grid over a 2D scene's bounds. The minimum ratio is a sampled (upper)
//! estimate of the precision; the CLI draws it (`sdfc precision-map`).

use super::eval::NodeEval;
use super::reference::ZeroSet;
use crate::ir::{Aabb, Scene};

/// Field, reference distance and ratio per pixel, row-major from the top row.
#[derive(Clone, Debug)]
pub struct PrecisionMap {
    pub width: usize,
    pub height: usize,
    pub domain: Aabb,
    pub field: Vec<f64>,
    /// Signed reference distance (the sign of the field).
    pub reference: Vec<f64>,
    /// `|f| / d` where `d > 2 h`, else NaN.
    pub ratio: Vec<f64>,
    /// The smallest ratio and its pixel.
    pub min_ratio: f64,
    pub min_at: (usize, usize),
    /// The reference's resolution h.
    pub resolution: f64,
    /// Pixels that entered the minimum.
    pub samples: usize,
}

/// Why a map cannot be drawn.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MapError {
    #[error("precision maps are drawn for 2D scenes")]
    NotTwoD,
    #[error("the scene has no `bounds` to draw")]
    NoBounds,
    #[error("the field has no visible zero set in the bounds")]
    NoSurface,
}

/// Samples the scene on `size` x `size` pixels; the reference uses `3 * size` cells.
pub fn precision_map(scene: &Scene, size: usize) -> Result<PrecisionMap, MapError> {
    if scene.dim != 2 {
        return Err(MapError::NotTwoD);
    }
    let dom = scene.bounds.ok_or(MapError::NoBounds)?;
    let ev = NodeEval::new(scene);
    let f = |p: &[f64]| ev.field(p);
    // The reference covers the bounds grown by a quarter on each side, so zeros just
    // outside the picture still count.
    let mut big = dom;
    for k in 0..2 {
        let m = 0.25 * (dom.max[k] - dom.min[k]);
        big.min[k] -= m;
        big.max[k] += m;
    }
    let zs = ZeroSet::sample(&f, &big, 2, 3 * size);
    if zs.is_empty() {
        return Err(MapError::NoSurface);
    }
    let h = zs.resolution();
    let n = size.max(2);
    let mut field = Vec::with_capacity(n * n);
    let mut reference = Vec::with_capacity(n * n);
    let mut ratio = Vec::with_capacity(n * n);
    let (mut min_ratio, mut min_at, mut samples) = (f64::INFINITY, (0, 0), 0);
    for row in 0..n {
        for col in 0..n {
            let x = dom.min[0] + (dom.max[0] - dom.min[0]) * (col as f64 + 0.5) / n as f64;
            let y = dom.max[1] - (dom.max[1] - dom.min[1]) * (row as f64 + 0.5) / n as f64;
            let v = f(&[x, y]);
            let d = zs.distance(&[x, y]);
            field.push(v);
            reference.push(if v < 0.0 { -d } else { d });
            let r = if d > 2.0 * h { v.abs() / d } else { f64::NAN };
            if r.is_finite() {
                samples += 1;
                if r < min_ratio {
                    min_ratio = r;
                    min_at = (col, row);
                }
            }
            ratio.push(r);
        }
    }
    Ok(PrecisionMap {
        width: n,
        height: n,
        domain: dom,
        field,
        reference,
        ratio,
        min_ratio,
        min_at,
        resolution: h,
        samples,
    })
}
