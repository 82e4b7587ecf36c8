//! How a scene looks, in one place: the default camera and framing, the camera basis, the
//! field-of-view clamp, the light, the palettes and the display gamma.
//!
//! The CPU renderer (`render`) calls these functions, and the shader entry points
//! (`codegen::entry`) write the same formulas from the same constants, so `sdfc render` and
//! an emitted shader fed the defaults this module gives draw the same picture.

use crate::ir::{Camera, Scene};

/// The vertical field of view, in degrees, of a scene without a camera.
pub const DEFAULT_FOV: f64 = 45.0;
/// The field of view is clamped to this range (degrees); a non-finite one becomes
/// [`DEFAULT_FOV`].
pub const FOV_RANGE: (f64, f64) = (1.0, 170.0);
/// The camera of a 3D scene with neither a camera nor finite bounds.
pub const FALLBACK_CAMERA: Camera = Camera {
    eye: [0.0, 0.0, 5.0],
    target: [0.0, 0.0, 0.0],
    fov: DEFAULT_FOV,
};
/// The direction, from the bounds' centre, of the eye of a framed 3D scene (before
/// normalising): in front, a little above and to the right.
pub const FRAMING_DIRECTION: [f64; 3] = [0.45, 0.4, 1.0];
/// The region a 2D scene without finite bounds shows: centre and half extents.
pub const FALLBACK_REGION_2D: ([f64; 2], [f64; 2]) = ([0.0, 0.0], [2.0, 2.0]);

/// "Up" for the camera basis, unless the view direction is within [`VERTICAL`] of it.
pub const WORLD_UP: [f64; 3] = [0.0, 1.0, 0.0];
/// "Up" for a camera looking (almost) straight up or down.
pub const VERTICAL_UP: [f64; 3] = [0.0, 0.0, -1.0];
/// `|forward.y|` above which the camera basis uses [`VERTICAL_UP`].
pub const VERTICAL: f64 = 0.999;
/// The view direction when eye and target coincide.
pub const FORWARD_FALLBACK: [f64; 3] = [0.0, 0.0, -1.0];
/// "Right" when `forward` and "up" are parallel.
pub const RIGHT_FALLBACK: [f64; 3] = [1.0, 0.0, 0.0];

/// The light direction (before normalising) and the shading terms:
/// `light = AMBIENT + SKY * (0.5 + 0.5 * n.y) + DIFFUSE * max(n . l, 0)`.
pub const LIGHT: [f64; 3] = [0.48, 0.75, 0.45];
pub const AMBIENT: f64 = 0.12;
pub const SKY: f64 = 0.08;
pub const DIFFUSE: f64 = 0.8;
/// The albedo of a scene without a `color` function.
pub const NEUTRAL: [f64; 3] = [0.80, 0.78, 0.74];
/// The sky behind 3D scenes: from `BACKGROUND_LOW` (ray pointing down) to
/// `BACKGROUND_HIGH` (up).
pub const BACKGROUND_LOW: [f64; 3] = [0.30, 0.33, 0.38];
pub const BACKGROUND_HIGH: [f64; 3] = [0.66, 0.74, 0.84];
/// 3D colours are written as `max(c, 0)^(1 / GAMMA)`: already encoded for display.
pub const GAMMA: f64 = 2.2;

/// The 2D view: warm outside, cool inside, darker near the contour, isolines every
/// `1 / ISOLINES` of the view's extent, the zero contour in white, about `CONTOUR_PIXELS`
/// wide. The colours are written as they are (no gamma).
pub const OUTSIDE: [f64; 3] = [0.90, 0.60, 0.30];
pub const INSIDE: [f64; 3] = [0.40, 0.65, 0.90];
pub const ISOLINES: f64 = 20.0;
pub const CONTOUR_PIXELS: f64 = 1.5;
/// `shade = 1 - FADE_DEPTH * exp(-FADE * |d| / extent)`.
pub const FADE: f64 = 12.0;
pub const FADE_DEPTH: f64 = 0.6;
/// `iso = ISO_BASE + ISO_DEPTH * cos(TAU * ISOLINES * |d| / extent)`.
pub const ISO_BASE: f64 = 0.85;
pub const ISO_DEPTH: f64 = 0.15;

/// The field of view a camera is drawn with.
pub fn fov(fov: f64) -> f64 {
    if fov.is_finite() {
        fov.clamp(FOV_RANGE.0, FOV_RANGE.1)
    } else {
        DEFAULT_FOV
    }
}

/// A camera's orthonormal basis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Basis {
    pub forward: [f64; 3],
    pub right: [f64; 3],
    pub up: [f64; 3],
}

/// The basis of a camera at `eye` looking at `target`: `right = forward x up0`, `up = right
/// x forward`, where `up0` is [`WORLD_UP`], or [`VERTICAL_UP`] when `|forward.y| >
/// VERTICAL` (so a camera looking straight down is not rolled by rounding).
pub fn basis(eye: [f64; 3], target: [f64; 3]) -> Basis {
    let forward = unit(sub(target, eye)).unwrap_or(FORWARD_FALLBACK);
    let up0 = if forward[1].abs() > VERTICAL {
        VERTICAL_UP
    } else {
        WORLD_UP
    };
    let right = unit(cross(forward, up0)).unwrap_or(RIGHT_FALLBACK);
    let up = cross(right, forward);
    Basis { forward, right, up }
}

/// The camera `sdfc render` uses: the scene's own, or a framing of its bounds (the sphere on
/// the box's largest extent, seen from [`FRAMING_DIRECTION`] so it fills the field of view),
/// or [`FALLBACK_CAMERA`].
pub fn camera(scene: &Scene) -> Camera {
    if let Some(c) = scene.camera {
        return c;
    }
    match scene.bounds {
        Some(b) if b.min.iter().chain(&b.max).all(|x| x.is_finite()) => {
            let c: [f64; 3] = std::array::from_fn(|i| 0.5 * (b.min[i] + b.max[i]));
            // The sphere inscribed in the box's largest extent: boxes drawn around a ground
            // plane would otherwise push the camera far away.
            let r = 0.5 * (0..3).fold(0.0f64, |m, i| m.max(b.max[i] - b.min[i]));
            let dist = (r / (DEFAULT_FOV.to_radians() / 2.0).sin()).max(1e-30);
            let dir = unit(FRAMING_DIRECTION).unwrap_or([0.0, 0.0, 1.0]);
            Camera {
                eye: std::array::from_fn(|i| c[i] + dir[i] * dist),
                target: c,
                fov: DEFAULT_FOV,
            }
        }
        _ => FALLBACK_CAMERA,
    }
}

/// The region a 2D view must show: its centre and half extents (the bounds, or
/// [`FALLBACK_REGION_2D`]). The view widens it to the image's aspect.
pub fn region_2d(scene: &Scene) -> ([f64; 2], [f64; 2]) {
    match scene.bounds {
        Some(b) if b.min.iter().chain(&b.max).all(|x| x.is_finite()) => (
            [0.5 * (b.min[0] + b.max[0]), 0.5 * (b.min[1] + b.max[1])],
            [0.5 * (b.max[0] - b.min[0]), 0.5 * (b.max[1] - b.min[1])],
        ),
        _ => FALLBACK_REGION_2D,
    }
}

/// The size of one pixel of a `width` x `height` 2D view of a region with half extents
/// `half`: the region fits, widened to the image's aspect.
pub fn pixel_2d(half: [f64; 2], width: usize, height: usize) -> f64 {
    (2.0 * half[0] / width.max(1) as f64)
        .max(2.0 * half[1] / height.max(1) as f64)
        .max(1e-300)
}

/// The `Frame` camera that gives a shader's 2D view the region `centre`, `half`: `eye.xy` is
/// the centre, `look_at.xy` the half extents (`eye.z` and `fov` are unused in 2D).
pub fn camera_2d(centre: [f64; 2], half: [f64; 2]) -> Camera {
    Camera {
        eye: [centre[0], centre[1], 0.0],
        target: [half[0], half[1], 0.0],
        fov: DEFAULT_FOV,
    }
}

/// The `Frame` camera whose defaults reproduce `sdfc render`: [`camera`] in 3D, the
/// [`region_2d`] as [`camera_2d`] in 2D.
pub fn frame_camera(scene: &Scene) -> Camera {
    if scene.dim == 2 {
        let (c, h) = region_2d(scene);
        camera_2d(c, h)
    } else {
        camera(scene)
    }
}

/// The sky colour (linear) seen along the unit direction `dir`.
pub fn background(dir: [f64; 3]) -> [f64; 3] {
    let s = 0.5 + 0.5 * dir[1].clamp(-1.0, 1.0);
    std::array::from_fn(|i| BACKGROUND_LOW[i] + (BACKGROUND_HIGH[i] - BACKGROUND_LOW[i]) * s)
}

/// The unit light direction.
pub fn light_dir() -> [f64; 3] {
    unit(LIGHT).unwrap_or(WORLD_UP)
}

/// The lit colour (linear) of a surface with albedo `albedo` and unit normal `n`.
pub fn shade(albedo: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    let lambert = dot(n, light_dir()).max(0.0);
    let light = AMBIENT + SKY * (0.5 + 0.5 * n[1]) + DIFFUSE * lambert;
    albedo.map(|c| c * light)
}

/// The display encoding of a linear colour.
pub fn gamma(c: [f64; 3]) -> [f64; 3] {
    c.map(|x| x.max(0.0).powf(1.0 / GAMMA))
}

/// The colour of a 2D view's pixel with field value `d`, pixel size `px` and view extent
/// `extent` (the pixel size times the image's longer side).
pub fn distance_colour(d: f64, px: f64, extent: f64) -> [f64; 3] {
    let base = if d > 0.0 { OUTSIDE } else { INSIDE };
    let a = d.abs() / extent.max(1e-300);
    let shade = 1.0 - (-FADE * a).exp() * FADE_DEPTH;
    let iso = ISO_BASE + ISO_DEPTH * (std::f64::consts::TAU * ISOLINES * a).cos();
    let edge = (d.abs() / (CONTOUR_PIXELS * px)).min(1.0);
    base.map(|x| x * shade * iso * edge + (1.0 - edge))
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(v, v).sqrt();
    (n.is_finite() && n > 1e-300).then(|| v.map(|x| x / n))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn len(v: [f64; 3]) -> f64 {
        dot(v, v).sqrt()
    }

    #[test]
    fn the_basis_is_orthonormal_and_continuous_through_the_vertical() {
        // Looking down at angles from 80 degrees to straight down: no roll jump near the
        // pole beyond what the switch of "up" gives, and always orthonormal, right-handed.
        for k in 0..=2000 {
            let a = (80.0 + 10.0 * k as f64 / 2000.0).to_radians();
            let b = basis([0.0, 0.0, 0.0], [0.0, -a.sin(), -a.cos()]);
            for v in [b.forward, b.right, b.up] {
                assert!((len(v) - 1.0).abs() < 1e-9, "{b:?}");
            }
            assert!(dot(b.forward, b.right).abs() < 1e-9);
            assert!(dot(b.forward, b.up).abs() < 1e-9);
            assert!(dot(b.right, b.up).abs() < 1e-9);
            // Looking down the -z side of the pole, "right" stays +x on both sides of the
            // switch: the picture does not roll.
            assert!(
                (b.right[0] - 1.0).abs() < 1e-9,
                "angle {}: right {:?}",
                a.to_degrees(),
                b.right
            );
        }
        let b = basis([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]);
        assert_eq!(b.forward, FORWARD_FALLBACK);
    }

    #[test]
    fn the_fov_is_clamped() {
        assert_eq!(fov(0.0), FOV_RANGE.0);
        assert_eq!(fov(500.0), FOV_RANGE.1);
        assert_eq!(fov(f64::NAN), DEFAULT_FOV);
        assert_eq!(fov(60.0), 60.0);
    }
}
