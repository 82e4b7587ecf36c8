//! Evaluating every node of the scene's field graph at a point, in f64 (what the sampled
//! estimates, rule S2 and Theorem 1's witnesses, and the reference distance read) and in
//! f32 (what the soundness tests compare constants and ranges with).
//!
//! A sampled rule that needs a few nodes evaluates only their [`Cone`] (the nodes they
//! depend on), with the same operations in the same order as a whole-graph evaluation, so
//! the values are the same to the bit and the cost of a site is the size of its operands,
//! not of the scene.

use std::cell::RefCell;

use crate::ir::value::{lanes32, lanes64};
use crate::ir::{Body, Node, NodeId, Op, Scene, Ty};

/// The nodes of the field graph some roots depend on, in index (topological) order.
#[derive(Clone, Debug)]
pub struct Cone {
    nodes: Vec<NodeId>,
}

macro_rules! node_eval {
    ($name:ident, $lanes:ident, $R:ty) => {
        /// Evaluates bodies of one scene at single points with the parameters at their
        /// defaults (or as set).
        pub struct $name<'s> {
            scene: &'s Scene,
            params: Vec<$lanes::V4>,
            /// Buffers for library bodies, reused from call to call (a stack: bodies nest).
            spare: RefCell<Vec<Vec<$lanes::V4>>>,
        }

        impl<'s> $name<'s> {
            /// An evaluator of `scene`, which must verify (`crate::ir::verify`); a
            /// malformed one gives unspecified values or a panic. [`Self::try_new`] checks.
            pub fn new(scene: &'s Scene) -> $name<'s> {
                let params = scene
                    .params
                    .iter()
                    .map(|p| $lanes::from_f64(p.default, p.ty))
                    .collect();
                $name {
                    scene,
                    params,
                    spare: RefCell::new(Vec::new()),
                }
            }

            /// [`Self::new`] for a scene that verifies; a malformed one is an error.
            pub fn try_new(scene: &'s Scene) -> Result<$name<'s>, super::EvalError> {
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

            /// The values of every node of the field graph at `p`.
            pub fn field_nodes(&self, p: &[$R]) -> Vec<$lanes::V4> {
                let c = |i: usize| p.get(i).copied().unwrap_or(0.0);
                let point = $lanes::V4::new(c(0), c(1), c(2), 0.0);
                let mut out = Vec::new();
                self.body(&self.scene.field, &[point], &mut out);
                out
            }

            /// The nodes of the field graph that `roots` depend on (the roots included). Costs the
            /// size of the cone, not of the graph.
            pub fn cone(&self, roots: &[NodeId]) -> Cone {
                let g = &self.scene.field.graph;
                let mut seen = crate::ir::hash::FastSet::default();
                let mut stack: Vec<NodeId> = roots
                    .iter()
                    .copied()
                    .filter(|id| id.index() < g.len())
                    .collect();
                let mut nodes = Vec::new();
                while let Some(id) = stack.pop() {
                    if !seen.insert(id) {
                        continue;
                    }
                    nodes.push(id);
                    g.node(id).op.each_arg(|a| stack.push(a));
                }
                nodes.sort_unstable();
                Cone { nodes }
            }

            /// Evaluates the nodes of `cone` at `p` into `buf` (indexed by [`NodeId`]; the entries
            /// of nodes outside the cone are left as they are). `buf` is grown to the graph's size.
            pub fn eval_cone(&self, cone: &Cone, p: &[$R], buf: &mut Vec<$lanes::V4>) {
                let g = &self.scene.field.graph;
                if buf.len() < g.len() {
                    buf.resize(g.len(), <$lanes::V4>::ZERO);
                }
                let c = |i: usize| p.get(i).copied().unwrap_or(0.0);
                let point = $lanes::V4::new(c(0), c(1), c(2), 0.0);
                for &id in &cone.nodes {
                    let v = self.node(g, g.node(id), &[point], buf);
                    buf[id.index()] = v;
                }
            }

            /// The field at `p`.
            pub fn field(&self, p: &[$R]) -> $R {
                let v = self.field_nodes(p);
                v.get(self.scene.field.result.index())
                    .map(|v| v.x)
                    .unwrap_or(<$R>::NAN)
            }

            fn body(
                &self,
                body: &Body,
                args: &[$lanes::V4],
                buf: &mut Vec<$lanes::V4>,
            ) -> $lanes::V4 {
                let g = &body.graph;
                buf.clear();
                for (_, node) in g.nodes() {
                    let v = self.node(g, node, args, buf);
                    buf.push(v);
                }
                buf.get(body.result.index()).copied().unwrap_or_default()
            }

            /// The value of one node of `g`, its arguments' values read from `buf`.
            fn node(
                &self,
                g: &crate::ir::Graph,
                node: &Node,
                args: &[$lanes::V4],
                buf: &[$lanes::V4],
            ) -> $lanes::V4 {
                match &node.op {
                    Op::Const(x) => $lanes::scalar(x.0 as $R),
                    Op::Bool(b) => $lanes::boolean(*b),
                    Op::Arg(i) => args.get(*i as usize).copied().unwrap_or_default(),
                    Op::Param(i) => self.params.get(*i as usize).copied().unwrap_or_default(),
                    Op::Neg(a) => -buf[a.index()],
                    Op::Not(a) => $lanes::boolean(!$lanes::truth(buf[a.index()])),
                    Op::Binary(op, a, b) => {
                        $lanes::binary(*op, buf[a.index()], buf[b.index()], node.ty)
                    }
                    Op::Math(f, a) => with_args(a, buf, g, |vals| $lanes::math(*f, vals, node.ty)),
                    Op::Compose(parts) => {
                        with_args(parts, buf, g, |vals| $lanes::compose(vals, node.ty))
                    }
                    Op::Swizzle(a, s) => $lanes::swizzle(buf[a.index()], *s, node.ty),
                    Op::Select(c, a, b) => {
                        $lanes::select(buf[c.index()], buf[a.index()], buf[b.index()])
                    }
                    Op::Call(f, a) => {
                        let mut inner = self.spare.borrow_mut().pop().unwrap_or_default();
                        let mut vals = [<$lanes::V4>::ZERO; 8];
                        let v = if a.len() <= vals.len() {
                            for (slot, id) in vals.iter_mut().zip(a.iter()) {
                                *slot = buf[id.index()];
                            }
                            self.body(&self.scene.function(*f).body, &vals[..a.len()], &mut inner)
                        } else {
                            let vals: Vec<$lanes::V4> =
                                a.iter().map(|id| buf[id.index()]).collect();
                            self.body(&self.scene.function(*f).body, &vals, &mut inner)
                        };
                        self.spare.borrow_mut().push(inner);
                        v
                    }
                }
            }
        }
    };
}

node_eval!(NodeEval, lanes64, f64);
node_eval!(NodeEval32, lanes32, f32);

/// Calls `k` with the argument values and types of a node, on the stack for up to four
/// arguments (the common case: no allocation per node and point). `V` is a lane vector of
/// either precision.
fn with_args<V: Copy + Default>(
    ids: &[crate::ir::NodeId],
    buf: &[V],
    g: &crate::ir::Graph,
    k: impl FnOnce(&[(V, Ty)]) -> V,
) -> V {
    if ids.len() <= 4 {
        let mut vals = [(V::default(), Ty::F32); 4];
        for (slot, id) in vals.iter_mut().zip(ids) {
            *slot = (buf[id.index()], g.node(*id).ty);
        }
        k(&vals[..ids.len()])
    } else {
        let vals: Vec<(V, Ty)> = ids
            .iter()
            .map(|id| (buf[id.index()], g.node(*id).ty))
            .collect();
        k(&vals)
    }
}
