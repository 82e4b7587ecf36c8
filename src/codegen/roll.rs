//! Rolled unions: a field whose top union has many operands of one shape (the same
//! operations on the same inputs, differing only in their constants) is written as one loop
//! over tables of those constants that calls one function, instead of one copy of the code
//! per operand. A software renderer inlines every call, so a hundred copies of an object
//! compile a hundred times; the loop compiles one.
//!
//! The value is the plain field's: `min` returns one of its operands exactly, so folding the
//! same operands in another order changes nothing (only which of two equal zeros, or what a
//! NaN operand gives, which `min` leaves to the implementation anyway), and each operand
//! computes the same operations on the same `f32` values, its constants read from a table
//! rather than written as literals.

use naga::{
    AddressSpace, ArraySize, BinaryOperator as B, Expression, Function, FunctionArgument,
    FunctionResult, GlobalVariable, Handle, MathFunction as M, Module, Span, Statement, Type,
    TypeInner,
};

use super::builder::{FnBuilder, Types};
use super::lower::{lower_into, Env};
use super::CodegenError;
use crate::ir::hash::{FastBuild, FastMap, FastSet};
use crate::ir::{Body, Graph, MathFn, Node, NodeId, Op, Ty};

/// The fewest operands of one shape that are rolled into a loop.
pub(crate) const MIN_MEMBERS: usize = 4;

/// The most entries the operands' shapes may hold together; a larger field is left plain
/// rather than compared at length.
const MAX_WORK: usize = 4_000_000;

/// Operands of one shape: the function they share and the table of their constants.
pub(crate) struct Group {
    /// The operand as a function of the point and its varying constants (`k0`, `k1`, ...).
    pub body: Body,
    /// Per varying constant, its value in each operand (operand order).
    pub tables: Vec<Vec<f32>>,
}

impl Group {
    pub fn members(&self) -> usize {
        self.tables.first().map_or(0, Vec::len)
    }
}

/// How the field is written: the operands of no group folded as the plain field would (if
/// any), then one loop per group.
pub(crate) struct Rolled {
    pub rest: Option<Body>,
    pub groups: Vec<Group>,
}

/// The `min` of two scalars, and its operands.
fn union_of(g: &Graph, id: NodeId) -> Option<[NodeId; 2]> {
    let node = g.node(id);
    match &node.op {
        Op::Math(MathFn::Min, args) if node.ty == Ty::F32 && args.len() == 2 => {
            let [a, b] = [args[0], args[1]];
            (g.node(a).ty == Ty::F32 && g.node(b).ty == Ty::F32).then_some([a, b])
        }
        _ => None,
    }
}

/// `op` with each argument replaced by `f(argument)`.
fn map_args(op: &Op, mut f: impl FnMut(NodeId) -> NodeId) -> Op {
    match op {
        Op::Neg(a) => Op::Neg(f(*a)),
        Op::Not(a) => Op::Not(f(*a)),
        Op::Binary(o, a, b) => Op::Binary(*o, f(*a), f(*b)),
        Op::Math(m, args) => Op::Math(*m, args.iter().map(|a| f(*a)).collect()),
        Op::Compose(args) => Op::Compose(args.iter().map(|a| f(*a)).collect()),
        Op::Swizzle(a, s) => Op::Swizzle(f(*a), *s),
        Op::Select(c, a, b) => Op::Select(f(*c), f(*a), f(*b)),
        Op::Call(func, args) => Op::Call(*func, args.iter().map(|a| f(*a)).collect()),
        leaf => leaf.clone(),
    }
}

/// Per node, a hash of its expression tree with every constant alike: equal for operands of
/// one shape (and, rarely, for others; it only steers where the union is cut).
fn shape_hashes(g: &Graph) -> Vec<u64> {
    use std::hash::{BuildHasher, Hash, Hasher};
    let mut h = vec![0u64; g.len()];
    for (id, node) in g.nodes() {
        let mut s = FastBuild::default().build_hasher();
        node.ty.hash(&mut s);
        match node.op {
            Op::Const(_) => 0xc0_u8.hash(&mut s),
            _ => {
                map_args(&node.op, |_| NodeId(0)).hash(&mut s);
                node.op
                    .each_arg(|a| h.get(a.index()).copied().unwrap_or(0).hash(&mut s));
            }
        }
        h[id.index()] = s.finish();
    }
    h
}

/// Where an entry of a shape reads an argument from.
const SLOT_BIT: u32 = 1 << 31;

/// An operand's expression in a canonical order (arguments before their users, in argument
/// order): each entry is the node's operation with its arguments renumbered (an earlier
/// entry's index, or `SLOT_BIT | k` for the `k`-th constant read), and the constants read.
struct Shape {
    entries: Vec<(Op, Ty)>,
    /// The original node of each entry.
    ids: Vec<NodeId>,
    consts: Vec<f64>,
}

fn shape(g: &Graph, root: NodeId) -> Shape {
    let mut local: FastMap<NodeId, u32> = FastMap::default();
    let mut out = Shape {
        entries: Vec::new(),
        ids: Vec::new(),
        consts: Vec::new(),
    };
    let mut stack = vec![(root, false)];
    while let Some((id, expanded)) = stack.pop() {
        if local.contains_key(&id) {
            continue;
        }
        let node = g.node(id);
        if !expanded {
            stack.push((id, true));
            let mut args = Vec::new();
            node.op.each_arg(|a| args.push(a));
            for a in args.into_iter().rev() {
                if !matches!(g.node(a).op, Op::Const(_)) && !local.contains_key(&a) {
                    stack.push((a, false));
                }
            }
            continue;
        }
        let op = map_args(&node.op, |a| match g.node(a).op {
            Op::Const(x) => {
                out.consts.push(x.0);
                NodeId(SLOT_BIT | (out.consts.len() as u32 - 1))
            }
            _ => NodeId(local.get(&a).copied().unwrap_or(u32::MAX)),
        });
        local.insert(id, out.entries.len() as u32);
        out.entries.push((op, node.ty));
        out.ids.push(id);
    }
    out
}

/// The operands of the union at the field's top, cut where operands of one shape are many:
/// a `min` is taken apart unless it is itself one of at least [`MIN_MEMBERS`] alike and
/// neither of its operands is one of more (so a row of objects is taken apart into its
/// objects, and an object made of a union stays whole).
fn operands(g: &Graph, root: NodeId) -> Vec<NodeId> {
    let hashes = shape_hashes(g);
    // Every node of the union tree (each once).
    let mut seen: FastSet<NodeId> = FastSet::default();
    let mut stack = vec![root];
    let mut count: FastMap<u64, usize> = FastMap::default();
    while let Some(id) = stack.pop() {
        if !seen.insert(id) {
            continue;
        }
        *count.entry(hashes[id.index()]).or_default() += 1;
        if let Some([a, b]) = union_of(g, id) {
            stack.push(b);
            stack.push(a);
        }
    }
    let class = |id: NodeId| count.get(&hashes[id.index()]).copied().unwrap_or(0);
    let mut leaves = Vec::new();
    let mut done: FastSet<NodeId> = FastSet::default();
    let mut stack = vec![root];
    while let Some(id) = stack.pop() {
        if !done.insert(id) {
            continue;
        }
        match union_of(g, id) {
            Some([a, b])
                if class(id) < MIN_MEMBERS || class(a) > class(id) || class(b) > class(id) =>
            {
                stack.push(b);
                stack.push(a);
            }
            _ => leaves.push(id),
        }
    }
    leaves
}

/// Whether a table may hold `x`: every value the writers print within `f32`'s range.
fn tabled(x: f64) -> bool {
    let f = x as f32;
    f.is_finite() && f.abs() < f32::MAX
}

/// The rolled form of `body` (a scalar field of its point), or `None` where no union at its
/// top has [`MIN_MEMBERS`] operands of one shape.
pub(crate) fn plan(body: &Body) -> Option<Rolled> {
    let g = &body.graph;
    if body.result.index() >= g.len() || union_of(g, body.result).is_none() {
        return None;
    }
    let leaves = operands(g, body.result);
    if leaves.len() < MIN_MEMBERS {
        return None;
    }
    let mut shapes = Vec::with_capacity(leaves.len());
    let mut work = 0;
    for &leaf in &leaves {
        if matches!(g.node(leaf).op, Op::Const(_)) {
            shapes.push(None);
            continue;
        }
        let s = shape(g, leaf);
        work += s.entries.len();
        if work > MAX_WORK {
            return None;
        }
        shapes.push(Some(s));
    }
    // Operands of equal shape, in order of their first.
    let mut by_shape: FastMap<&[(Op, Ty)], usize> = FastMap::default();
    let mut members: Vec<Vec<usize>> = Vec::new();
    for (k, s) in shapes.iter().enumerate() {
        let Some(s) = s else { continue };
        let next = members.len();
        let at = *by_shape.entry(&s.entries).or_insert(next);
        if at == next {
            members.push(Vec::new());
        }
        members[at].push(k);
    }
    let mut rolled = vec![false; leaves.len()];
    let mut groups = Vec::new();
    for list in members.iter().filter(|l| l.len() >= MIN_MEMBERS) {
        let first = match shapes[list[0]].as_ref() {
            Some(s) => s,
            None => continue,
        };
        let all = |k: usize| shapes[k].as_ref().map_or(&[][..], |s| &s.consts[..]);
        if list.iter().any(|&k| !all(k).iter().all(|&x| tabled(x))) {
            continue;
        }
        groups.push(group(body, first, list.iter().map(|&k| all(k))));
        for &k in list {
            rolled[k] = true;
        }
    }
    if groups.is_empty() {
        return None;
    }
    let rest: Vec<NodeId> = leaves
        .iter()
        .zip(&rolled)
        .filter(|(_, r)| !**r)
        .map(|(l, _)| *l)
        .collect();
    let rest = rest.split_first().map(|(first, others)| {
        let mut graph = g.clone();
        let mut acc = *first;
        for &leaf in others {
            let span = graph.span(leaf);
            acc = graph.insert(
                Node {
                    op: Op::Math(MathFn::Min, vec![acc, leaf].into_boxed_slice()),
                    ty: Ty::F32,
                },
                span,
            );
        }
        let (graph, result) = graph.compact(acc);
        Body {
            graph,
            args: body.args.clone(),
            ret: Ty::F32,
            result,
        }
    });
    Some(Rolled { rest, groups })
}

/// The function and tables of the operands whose constants `consts` lists (one slice per
/// operand), all of the shape `first`.
fn group<'a>(body: &Body, first: &Shape, consts: impl Iterator<Item = &'a [f64]>) -> Group {
    let consts: Vec<&[f64]> = consts.collect();
    let n_slots = first.consts.len();
    // A constant that differs between operands (in any bit: -0 is not 0) is read from a
    // table.
    let bits = |c: &[f64], k: usize| c.get(k).map(|x| x.to_bits());
    let varying: Vec<bool> = (0..n_slots)
        .map(|k| consts.iter().any(|c| bits(c, k) != bits(&first.consts, k)))
        .collect();
    let n_args = body.args.len() as u32;
    let mut graph = Graph::new();
    let mut args = body.args.clone();
    let mut slot_node = Vec::with_capacity(n_slots);
    let mut tables = Vec::new();
    let span = body
        .graph
        .span(first.ids.last().copied().unwrap_or(body.result));
    for (k, &v) in varying.iter().enumerate() {
        let op = if v {
            let j = tables.len() as u32;
            args.push((format!("k{j}"), Ty::F32));
            tables.push(
                consts
                    .iter()
                    .map(|c| c.get(k).copied().unwrap_or(0.0) as f32)
                    .collect(),
            );
            Op::Arg(n_args + j)
        } else {
            Op::Const(crate::ir::F64(first.consts[k]))
        };
        slot_node.push(graph.insert(Node { op, ty: Ty::F32 }, span));
    }
    let mut new_ids: Vec<NodeId> = Vec::with_capacity(first.entries.len());
    for ((op, ty), id) in first.entries.iter().zip(&first.ids) {
        let op = map_args(op, |a| {
            if a.0 & SLOT_BIT != 0 {
                slot_node[(a.0 & !SLOT_BIT) as usize]
            } else {
                new_ids[a.index()]
            }
        });
        let span = body.graph.span(*id);
        new_ids.push(graph.insert(Node { op, ty: *ty }, span));
    }
    let result = new_ids.last().copied().unwrap_or(NodeId(0));
    Group {
        body: Body {
            graph,
            args,
            ret: Ty::F32,
            result,
        },
        tables,
    }
}

/// `scene_sdf(p)`: the rest (if any) folded with one loop per group, each calling its
/// group's function `shapes[g]` with the point and the group's table entries.
pub(crate) fn rolled_sdf(
    module: &mut Module,
    env: &Env,
    name: &str,
    field: &Body,
    rolled: &Rolled,
    shapes: &[Handle<Function>],
) -> Result<Function, CodegenError> {
    let t: Types = env.types;
    let mut tables: Vec<Vec<Handle<GlobalVariable>>> = Vec::new();
    for (gi, group) in rolled.groups.iter().enumerate() {
        let mut list = Vec::new();
        for (j, values) in group.tables.iter().enumerate() {
            list.push(table(module, &t, &format!("scene_table_{gi}_{j}"), values));
        }
        tables.push(list);
    }
    let mut fb = FnBuilder::new(name);
    for (arg, ty) in &field.args {
        fb.func.arguments.push(FunctionArgument {
            name: Some(arg.clone()),
            ty: t.of(*ty),
            binding: None,
        });
    }
    fb.func.result = Some(FunctionResult {
        ty: t.f32,
        binding: None,
    });
    let start = match &rolled.rest {
        Some(rest) => lower_into(env, &mut fb, name, rest)?,
        None => fb.f(0.0),
    };
    let best = fb.local("best", t.f32, start);
    for (gi, (group, &shape_fn)) in rolled.groups.iter().zip(shapes).enumerate() {
        let zero = fb.u(0);
        let i_ptr = fb.local("i", t.u32, zero);
        fb.open();
        {
            let i = fb.load(i_ptr);
            let n = fb.u(group.members() as u32);
            let past = fb.bin(B::GreaterEqual, i, n);
            fb.break_if(past);
            let mut args: Vec<_> = (0..field.args.len() as u32)
                .map(|a| fb.expr(Expression::FunctionArgument(a)))
                .collect();
            for &tab in &tables[gi] {
                let base = fb.expr(Expression::GlobalVariable(tab));
                let at = fb.expr(Expression::Access { base, index: i });
                args.push(fb.load(at));
            }
            let v = fb.call(shape_fn, args);
            let b = fb.load(best);
            let m = fb.m2(M::Min, b, v);
            // With no other operand before it, the first operand starts the fold.
            let next = if gi == 0 && rolled.rest.is_none() {
                let z = fb.u(0);
                let first = fb.bin(B::Equal, i, z);
                fb.select(first, v, m)
            } else {
                m
            };
            fb.store(best, next);
        }
        fb.close_counted_loop(i_ptr);
    }
    let value = fb.load(best);
    fb.stmt(Statement::Return { value: Some(value) });
    Ok(fb.finish())
}

/// A private `array<f32, N>` initialised to `values`.
fn table(module: &mut Module, t: &Types, name: &str, values: &[f32]) -> Handle<GlobalVariable> {
    let len = std::num::NonZeroU32::new(values.len() as u32).unwrap_or(std::num::NonZeroU32::MIN);
    let ty = module.types.insert(
        Type {
            name: None,
            inner: TypeInner::Array {
                base: t.f32,
                size: ArraySize::Constant(len),
                stride: 4,
            },
        },
        Span::UNDEFINED,
    );
    let components = values
        .iter()
        .map(|&x| {
            module
                .global_expressions
                .append(Expression::Literal(naga::Literal::F32(x)), Span::UNDEFINED)
        })
        .collect();
    let init = module
        .global_expressions
        .append(Expression::Compose { ty, components }, Span::UNDEFINED);
    module.global_variables.append(
        GlobalVariable {
            name: Some(name.to_string()),
            space: AddressSpace::Private,
            binding: None,
            ty,
            init: Some(init),
            memory_decorations: Default::default(),
        },
        Span::UNDEFINED,
    )
}
