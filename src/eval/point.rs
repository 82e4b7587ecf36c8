//! A straightforward evaluator: every node of a body in index order, one point at a time.

use crate::ir::value::{lanes32, lanes64};
use crate::ir::{Body, Op, Scene};

macro_rules! evaluator {
    ($name:ident, $lanes:ident, $R:ty) => {
        /// Evaluates a scene's bodies at single points, reusing its buffers between calls.
        pub struct $name<'s> {
            scene: &'s Scene,
            params: Vec<$lanes::V4>,
            /// One scratch buffer per library function (they never recurse) and one more
            /// for the entry body being evaluated.
            bufs: Vec<Vec<$lanes::V4>>,
            entry_buf: Vec<$lanes::V4>,
        }

        impl<'s> $name<'s> {
            /// An evaluator of `scene`, which must verify (`crate::ir::verify`: every
            /// scene the front end makes does); a malformed one gives unspecified values
            /// or a panic. [`Self::try_new`] checks first.
            pub fn new(scene: &'s Scene) -> Self {
                let params = scene
                    .params
                    .iter()
                    .map(|p| $lanes::from_f64(p.default, p.ty))
                    .collect();
                $name {
                    scene,
                    params,
                    bufs: vec![Vec::new(); scene.functions.len()],
                    entry_buf: Vec::new(),
                }
            }

            /// [`Self::new`] for a scene that verifies; a malformed one is an error.
            pub fn try_new(scene: &'s Scene) -> Result<Self, super::EvalError> {
                super::verified(scene)?;
                Ok(Self::new(scene))
            }

            /// Sets parameter `index` (its unused components are ignored).
            pub fn set_param(&mut self, index: usize, value: [f64; 4]) {
                if let (Some(slot), Some(p)) =
                    (self.params.get_mut(index), self.scene.params.get(index))
                {
                    *slot = $lanes::from_f64(value, p.ty);
                }
            }

            /// The field at `p` (2 or 3 coordinates, as the scene's dimension).
            pub fn field(&mut self, p: &[$R]) -> $R {
                let point = Self::point_of(p);
                let mut buf = std::mem::take(&mut self.entry_buf);
                let v = self.body(&self.scene.field, &[point], &mut buf);
                self.entry_buf = buf;
                v.x
            }

            /// The `color` function at `p` with normal `n`, if the scene has one.
            pub fn color(&mut self, p: [$R; 3], n: [$R; 3]) -> Option<[$R; 3]> {
                let body = self.scene.color.as_ref()?;
                let args = [Self::point_of(&p), Self::point_of(&n)];
                let mut buf = std::mem::take(&mut self.entry_buf);
                let v = self.body(body, &args, &mut buf);
                self.entry_buf = buf;
                Some([v.x, v.y, v.z])
            }

            fn point_of(p: &[$R]) -> $lanes::V4 {
                let c = |i: usize| p.get(i).copied().unwrap_or(0.0);
                <$lanes::V4>::new(c(0), c(1), c(2), 0.0)
            }

            fn body(
                &mut self,
                body: &Body,
                args: &[$lanes::V4],
                buf: &mut Vec<$lanes::V4>,
            ) -> $lanes::V4 {
                let g = &body.graph;
                buf.clear();
                buf.reserve(g.len());
                for (_, node) in g.nodes() {
                    let v = match &node.op {
                        Op::Const(x) => $lanes::scalar(x.0 as $R),
                        Op::Bool(b) => $lanes::boolean(*b),
                        Op::Arg(i) => args.get(*i as usize).copied().unwrap_or_default(),
                        Op::Param(i) => self.params.get(*i as usize).copied().unwrap_or_default(),
                        Op::Neg(a) => -buf[a.index()],
                        Op::Not(a) => $lanes::boolean(!$lanes::truth(buf[a.index()])),
                        Op::Binary(op, a, b) => {
                            $lanes::binary(*op, buf[a.index()], buf[b.index()], node.ty)
                        }
                        Op::Math(f, a) => {
                            let mut vals = [(<$lanes::V4>::ZERO, crate::ir::Ty::F32); 3];
                            for (slot, id) in vals.iter_mut().zip(a.iter()) {
                                *slot = (buf[id.index()], g.node(*id).ty);
                            }
                            $lanes::math(*f, &vals[..a.len().min(3)], node.ty)
                        }
                        Op::Compose(parts) => {
                            let mut vals = [(<$lanes::V4>::ZERO, crate::ir::Ty::F32); 4];
                            for (slot, id) in vals.iter_mut().zip(parts.iter()) {
                                *slot = (buf[id.index()], g.node(*id).ty);
                            }
                            $lanes::compose(&vals[..parts.len().min(4)], node.ty)
                        }
                        Op::Swizzle(a, s) => $lanes::swizzle(buf[a.index()], *s, node.ty),
                        Op::Select(c, a, b) => {
                            $lanes::select(buf[c.index()], buf[a.index()], buf[b.index()])
                        }
                        Op::Call(f, a) => {
                            let mut vals = [<$lanes::V4>::ZERO; 8];
                            for (slot, id) in vals.iter_mut().zip(a.iter()) {
                                *slot = buf[id.index()];
                            }
                            let func = self.scene.function(*f);
                            let mut inner = std::mem::take(&mut self.bufs[f.0 as usize]);
                            let r = self.body(&func.body, &vals[..a.len().min(8)], &mut inner);
                            self.bufs[f.0 as usize] = inner;
                            r
                        }
                    };
                    buf.push(v);
                }
                buf.get(body.result.index()).copied().unwrap_or_default()
            }
        }
    };
}

evaluator!(Evaluator64, lanes64, f64);
evaluator!(Evaluator32, lanes32, f32);
