//! Values and the semantics of each operation, once for `f64` and once for `f32`.
//!
//! A value is four lanes of a glam vector (`DVec4` or `Vec4`): a scalar is splatted across
//! all lanes (so `vec3 * f32` is a plain lane-wise product), a vector keeps its unused lanes
//! at zero (so `dot` and `length` can use all four), and a `bool` is `1.0` or `0.0`. The
//! semantics follow GLSL and WGSL (`mod` floors, `round` ties to even, `sign(0) = 0`), and
//! the same functions fold constants in the lowering, so there is one definition of what an
//! operation means on the CPU.

use crate::ir::{BinaryOp, MathFn, Op, Swizzle, Ty};

macro_rules! lanes {
    ($module:ident, $R:ty, $V4:ty) => {
        pub mod $module {
            use super::*;

            pub type Real = $R;
            pub type V4 = $V4;

            /// Zeroes the lanes a value of type `ty` does not use; splats scalars.
            #[inline]
            pub fn fit(v: V4, ty: Ty) -> V4 {
                match ty.width() {
                    1 => V4::splat(v.x),
                    2 => V4::new(v.x, v.y, 0.0, 0.0),
                    3 => V4::new(v.x, v.y, v.z, 0.0),
                    _ => v,
                }
            }

            #[inline]
            pub fn scalar(x: Real) -> V4 {
                V4::splat(x)
            }

            #[inline]
            pub fn boolean(b: bool) -> V4 {
                V4::splat(if b { 1.0 } else { 0.0 })
            }

            #[inline]
            pub fn truth(v: V4) -> bool {
                v.x != 0.0
            }

            #[inline]
            fn map(v: V4, f: impl Fn(Real) -> Real) -> V4 {
                V4::from_array(v.to_array().map(f))
            }

            #[inline]
            fn map2(a: V4, b: V4, f: impl Fn(Real, Real) -> Real) -> V4 {
                let (a, b) = (a.to_array(), b.to_array());
                V4::new(f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3]))
            }

            #[inline]
            fn sign(x: Real) -> Real {
                if x > 0.0 {
                    1.0
                } else if x < 0.0 {
                    -1.0
                } else {
                    x
                }
            }

            #[inline]
            fn vmin(a: V4, b: V4) -> V4 {
                map2(a, b, |x, y| if y < x { y } else { x })
            }

            #[inline]
            fn vmax(a: V4, b: V4) -> V4 {
                map2(a, b, |x, y| if y > x { y } else { x })
            }

            /// `a op b`; `ty` is the result type.
            #[inline]
            pub fn binary(op: BinaryOp, a: V4, b: V4, ty: Ty) -> V4 {
                match op {
                    BinaryOp::Add => fit(a + b, ty),
                    BinaryOp::Sub => fit(a - b, ty),
                    BinaryOp::Mul => fit(a * b, ty),
                    BinaryOp::Div => fit(a / b, ty),
                    BinaryOp::Lt => boolean(a.x < b.x),
                    BinaryOp::Le => boolean(a.x <= b.x),
                    BinaryOp::Gt => boolean(a.x > b.x),
                    BinaryOp::Ge => boolean(a.x >= b.x),
                    BinaryOp::Eq => boolean(a.x == b.x),
                    BinaryOp::Ne => boolean(a.x != b.x),
                    BinaryOp::And => boolean(truth(a) && truth(b)),
                    BinaryOp::Or => boolean(truth(a) || truth(b)),
                }
            }

            /// A built-in function on arguments with their types; `ty` is the result type.
            pub fn math(f: MathFn, args: &[(V4, Ty)], ty: Ty) -> V4 {
                let a = args.first().map(|x| x.0).unwrap_or(V4::ZERO);
                let a_ty = args.first().map(|x| x.1).unwrap_or(Ty::F32);
                let b = args.get(1).map(|x| x.0).unwrap_or(V4::ZERO);
                let c = args.get(2).map(|x| x.0).unwrap_or(V4::ZERO);
                let len = |v: V4, t: Ty| {
                    if t.is_vector() {
                        v.dot(v).sqrt()
                    } else {
                        v.x.abs()
                    }
                };
                let r = match f {
                    MathFn::Abs => a.abs(),
                    MathFn::Sign => map(a, sign),
                    MathFn::Floor => a.floor(),
                    MathFn::Ceil => a.ceil(),
                    MathFn::Round => map(a, |x| x.round_ties_even()),
                    MathFn::Trunc => a.trunc(),
                    MathFn::Fract => a - a.floor(),
                    MathFn::Sqrt => map(a, |x| x.sqrt()),
                    MathFn::InverseSqrt => map(a, |x| 1.0 / x.sqrt()),
                    MathFn::Exp => map(a, |x| x.exp()),
                    MathFn::Exp2 => map(a, |x| x.exp2()),
                    MathFn::Log => map(a, |x| x.ln()),
                    MathFn::Log2 => map(a, |x| x.log2()),
                    MathFn::Sin => map(a, |x| x.sin()),
                    MathFn::Cos => map(a, |x| x.cos()),
                    MathFn::Tan => map(a, |x| x.tan()),
                    MathFn::Asin => map(a, |x| x.asin()),
                    MathFn::Acos => map(a, |x| x.acos()),
                    MathFn::Atan => map(a, |x| x.atan()),
                    MathFn::Radians => a * (std::f64::consts::PI as Real / 180.0),
                    MathFn::Degrees => a * (180.0 / std::f64::consts::PI as Real),
                    MathFn::Normalize => a / len(a, a_ty),
                    MathFn::Length => scalar(len(a, a_ty)),
                    MathFn::Distance => scalar(len(a - b, a_ty)),
                    MathFn::Dot => scalar(a.dot(b)),
                    MathFn::Cross => V4::new(
                        a.y * b.z - a.z * b.y,
                        a.z * b.x - a.x * b.z,
                        a.x * b.y - a.y * b.x,
                        0.0,
                    ),
                    MathFn::Min => vmin(a, b),
                    MathFn::Max => vmax(a, b),
                    MathFn::Mod => a - b * (a / b).floor(),
                    MathFn::Pow => map2(a, b, |x, y| x.powf(y)),
                    MathFn::Step => map2(a, b, |edge, x| if x < edge { 0.0 } else { 1.0 }),
                    MathFn::Atan2 => map2(a, b, |y, x| y.atan2(x)),
                    MathFn::Clamp => vmin(vmax(a, b), c),
                    MathFn::Mix => a * (V4::ONE - c) + b * c,
                    MathFn::Smoothstep => {
                        let t = vmin(vmax((c - a) / (b - a), V4::ZERO), V4::ONE);
                        t * t * (V4::splat(3.0) - t * 2.0)
                    }
                };
                fit(r, ty)
            }

            /// A vector from parts (scalars contribute one component, vectors their width).
            pub fn compose(parts: &[(V4, Ty)], ty: Ty) -> V4 {
                let mut out = [0.0 as Real; 4];
                if let [(v, Ty::F32)] = parts {
                    return fit(V4::splat(v.x), ty);
                }
                let mut k = 0;
                for (v, t) in parts {
                    let lanes = v.to_array();
                    for &x in lanes.iter().take(t.width()) {
                        if k < 4 {
                            out[k] = x;
                        }
                        k += 1;
                    }
                }
                fit(V4::from_array(out), ty)
            }

            #[inline]
            pub fn swizzle(v: V4, s: Swizzle, ty: Ty) -> V4 {
                let lanes = v.to_array();
                let mut out = [0.0 as Real; 4];
                for (o, &i) in out.iter_mut().zip(s.lanes()) {
                    *o = lanes[(i & 3) as usize];
                }
                fit(V4::from_array(out), ty)
            }

            #[inline]
            pub fn select(c: V4, a: V4, b: V4) -> V4 {
                if truth(c) {
                    a
                } else {
                    b
                }
            }

            /// The value of an operation on argument values given in `op`'s order, for
            /// the operations that compute (not constants, arguments, params or calls).
            pub fn apply(op: &Op, args: &[(V4, Ty)], ty: Ty) -> Option<V4> {
                let a = |i: usize| args.get(i).map(|x| x.0);
                Some(match op {
                    Op::Neg(_) => -a(0)?,
                    Op::Not(_) => boolean(!truth(a(0)?)),
                    Op::Binary(b, _, _) => binary(*b, a(0)?, a(1)?, ty),
                    Op::Math(m, _) => math(*m, args, ty),
                    Op::Compose(_) => compose(args, ty),
                    Op::Swizzle(_, s) => swizzle(a(0)?, *s, ty),
                    Op::Select(..) => select(a(0)?, a(1)?, a(2)?),
                    _ => return None,
                })
            }

            /// A value from f64 components (a constant or a parameter), rounded once.
            pub fn from_f64(v: [f64; 4], ty: Ty) -> V4 {
                fit(
                    V4::new(v[0] as Real, v[1] as Real, v[2] as Real, v[3] as Real),
                    ty,
                )
            }
        }
    };
}

lanes!(lanes64, f64, glam::DVec4);
lanes!(lanes32, f32, glam::Vec4);
