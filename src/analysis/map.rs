//! The picture of the paper's Figure 2 as numbers: the field, the reference distance and
//! their ratio on a grid over a 2D scene's bounds, or over a plane slice of a 3D scene's
//! bounds. The minimum ratio is a sampled (upper) estimate of the precision; the CLI draws
//! it (`sdfc precision-map`).
//!
//! For a slice the reference is the 3D distance to the 3D zero set (its nearest point may
//! lie off the slice), not the distance to the curve the slice cuts out.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::reference::ZeroSet;
use crate::eval::nodes::NodeEval;
use crate::eval::Tape;
use crate::ir::{Aabb, Scene};

/// A plane `axis = value` through a 3D scene (axis 0, 1, 2 for x, y, z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slice {
    pub axis: usize,
    pub value: f64,
}

impl Slice {
    /// The default slice of a 3D scene: the plane z = 0.
    pub const Z0: Slice = Slice {
        axis: 2,
        value: 0.0,
    };

    /// Parses `x=V`, `y=V` or `z=V`.
    pub fn parse(text: &str) -> Option<Slice> {
        let (name, value) = text.split_once('=')?;
        let axis = match name.trim() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return None,
        };
        let value: f64 = value.trim().parse().ok()?;
        value.is_finite().then_some(Slice { axis, value })
    }

    /// The picture's axes (right, up): the other two coordinates in order.
    pub fn plane_axes(self) -> (usize, usize) {
        match self.axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        }
    }

    pub fn name(self) -> String {
        format!("{}={}", ["x", "y", "z"][self.axis.min(2)], self.value)
    }
}

/// Field, reference distance and ratio per pixel, row-major from the top row.
#[derive(Clone, Debug)]
pub struct PrecisionMap {
    pub width: usize,
    pub height: usize,
    /// The picture's rectangle in its own (right, up) coordinates, in lanes 0 and 1.
    pub domain: Aabb,
    /// The slice of a 3D scene the picture shows (`None`: a 2D scene).
    pub slice: Option<Slice>,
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
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MapError {
    #[error("a 2D scene is drawn whole: it has no slice")]
    SliceOf2d,
    #[error("the slice {0} lies outside the scene's bounds")]
    SliceOutside(String),
    #[error("the scene has no `bounds` to draw")]
    NoBounds,
    #[error("the field has no visible zero set in the bounds")]
    NoSurface,
}

/// Samples a 2D scene with `size` pixels along the longer side of its bounds (the other
/// side keeps the aspect; the reference uses `3 * size` cells per axis), or a 3D scene on
/// its z = 0 slice ([`precision_map_slice`]).
pub fn precision_map(scene: &Scene, size: usize) -> Result<PrecisionMap, MapError> {
    let slice = (scene.dim == 3).then_some(Slice::Z0);
    precision_map_slice(scene, size, slice)
}

/// Cells per axis of the 3D reference for a picture of `size` pixels.
fn cells_3d(size: usize) -> usize {
    (size / 2).clamp(24, 128)
}

/// As [`precision_map`], on the given slice of a 3D scene (`None` for a 2D scene). The 3D
/// reference samples the whole (grown) bounds on `size / 2` cells per axis, between 24 and
/// 128.
pub fn precision_map_slice(
    scene: &Scene,
    size: usize,
    slice: Option<Slice>,
) -> Result<PrecisionMap, MapError> {
    precision_map_with(scene, size, slice, &|_| {})
}

/// Which evaluator a map samples the field with. Both give the same map to the bit: the
/// tape's f64 values are the reference evaluator's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sampling {
    /// The tape, over batches of points spread over threads (the default).
    #[default]
    Tape,
    /// The reference evaluator, one point at a time (what the tests compare with).
    Reference,
}

/// How far [`precision_map_with`] has got.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapProgress {
    /// The reference zero set is being sampled (the long part for a 3D scene).
    Reference,
    /// `done` of `total` picture rows are measured.
    Rows { done: usize, total: usize },
}

/// [`precision_map_slice`], telling `progress` how far it has got.
pub fn precision_map_with(
    scene: &Scene,
    size: usize,
    slice: Option<Slice>,
    progress: &(dyn Fn(MapProgress) + Sync),
) -> Result<PrecisionMap, MapError> {
    precision_map_by(scene, size, slice, Sampling::Tape, progress)
}

/// [`precision_map_with`], sampling the field with the evaluator `by` names.
pub fn precision_map_by(
    scene: &Scene,
    size: usize,
    slice: Option<Slice>,
    by: Sampling,
    progress: &(dyn Fn(MapProgress) + Sync),
) -> Result<PrecisionMap, MapError> {
    let dom = scene.bounds.ok_or(MapError::NoBounds)?;
    let dim = scene.dim;
    let slice = match (dim, slice) {
        (2, Some(_)) => return Err(MapError::SliceOf2d),
        (2, None) => None,
        (_, s) => Some(s.unwrap_or(Slice::Z0)),
    };
    if let Some(s) = slice {
        if s.value < dom.min[s.axis] || s.value > dom.max[s.axis] {
            return Err(MapError::SliceOutside(s.name()));
        }
    }
    let ev = NodeEval::new(scene);
    let tape = (by == Sampling::Tape).then(|| Tape::new(scene));
    let f = |xs: &[f64], ys: &[f64], zs: &[f64], out: &mut [f64]| match &tape {
        // The slices come in one length, so the tape cannot refuse them.
        Some(t) if t.eval_many(xs, ys, zs, out).is_ok() => {}
        _ => {
            for (i, o) in out.iter_mut().enumerate() {
                *o = ev.field(&[xs[i], ys[i], zs[i]][..dim]);
            }
        }
    };
    // The reference covers the bounds grown by a quarter on each side, so zeros just
    // outside the picture still count.
    let mut big = dom;
    for k in 0..dim {
        let m = 0.25 * (dom.max[k] - dom.min[k]);
        big.min[k] -= m;
        big.max[k] += m;
    }
    let cells = if dim == 2 { 3 * size } else { cells_3d(size) };
    progress(MapProgress::Reference);
    let zs = ZeroSet::sample_batch(&f, &big, dim, cells);
    if zs.is_empty() {
        return Err(MapError::NoSurface);
    }
    let h = zs.resolution();
    let (u, v) = slice.map_or((0, 1), |s| s.plane_axes());
    let mut picture = Aabb {
        min: [0.0; 3],
        max: [0.0; 3],
    };
    picture.min[0] = dom.min[u];
    picture.max[0] = dom.max[u];
    picture.min[1] = dom.min[v];
    picture.max[1] = dom.max[v];
    // The longer side of the picture gets `size` pixels and the other keeps the aspect, so
    // pixels are square in scene units.
    let n = size.max(2);
    let (du, dv) = (dom.max[u] - dom.min[u], dom.max[v] - dom.min[v]);
    let (nw, nh) = if du >= dv {
        (n, ((n as f64 * dv / du).round() as usize).clamp(2, n))
    } else {
        (((n as f64 * du / dv).round() as usize).clamp(2, n), n)
    };
    // Every pixel's point, then the field at all of them in one batched call.
    let point = |col: usize, row: usize| {
        let x = dom.min[u] + du * (col as f64 + 0.5) / nw as f64;
        let y = dom.max[v] - dv * (row as f64 + 0.5) / nh as f64;
        let mut p = [0.0; 3];
        p[u] = x;
        p[v] = y;
        if let Some(s) = slice {
            p[s.axis] = s.value;
        }
        p
    };
    let mut xyz: [Vec<f64>; 3] = Default::default();
    for row in 0..nh {
        for col in 0..nw {
            for (c, x) in xyz.iter_mut().zip(point(col, row)) {
                c.push(x);
            }
        }
    }
    let mut field = vec![0.0; nw * nh];
    f(&xyz[0], &xyz[1], &xyz[2], &mut field);
    drop(xyz);
    progress(MapProgress::Rows { done: 0, total: nh });
    // The reference distances, rows spread over threads.
    let done = AtomicUsize::new(0);
    let reference: Vec<f64> = field
        .par_chunks(nw)
        .enumerate()
        .flat_map_iter(|(row, vals)| {
            let out: Vec<f64> = vals
                .iter()
                .enumerate()
                .map(|(col, &val)| {
                    let p = point(col, row);
                    let d = zs.distance(&p[..dim]);
                    if val < 0.0 {
                        -d
                    } else {
                        d
                    }
                })
                .collect();
            let done = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(MapProgress::Rows { done, total: nh });
            out
        })
        .collect();
    let mut ratio = Vec::with_capacity(nw * nh);
    let (mut min_ratio, mut min_at, mut samples) = (f64::INFINITY, (0, 0), 0);
    for (i, (&val, &sd)) in field.iter().zip(&reference).enumerate() {
        let d = sd.abs();
        let r = if d > 2.0 * h { val.abs() / d } else { f64::NAN };
        if r.is_finite() {
            samples += 1;
            if r < min_ratio {
                min_ratio = r;
                min_at = (i % nw, i / nw);
            }
        }
        ratio.push(r);
    }
    progress(MapProgress::Rows {
        done: nh,
        total: nh,
    });
    Ok(PrecisionMap {
        width: nw,
        height: nh,
        domain: picture,
        slice,
        field,
        reference,
        ratio,
        min_ratio,
        min_at,
        resolution: h,
        samples,
    })
}
