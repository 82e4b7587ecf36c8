//! A hash-consed arena of nodes.

use std::collections::hash_map::Entry;
use std::hash::BuildHasher;

use super::hash::{FastBuild, FastMap};
use super::{fold, Node, NodeId, Op};
use crate::span::Span;

/// The most nodes one graph may hold; lowering reports an error past it.
pub const MAX_NODES: usize = 1_000_000;

/// No node, no name: ends a chain in `Graph::same_hash`, marks a node without a name.
const NONE: u32 = u32::MAX;

/// Nodes in creation order, deduplicated: adding a node equal to an existing one returns
/// the existing id. Adding also folds constants and simple identities, so the graph never
/// holds `1.0 + 2.0` or `x * 1.0`.
///
/// The deduplication index holds ids, not copies of the nodes: it maps a node's hash to the
/// newest node with that hash, and `same_hash` chains each node to the previous one with
/// the same hash (a chain longer than one means two different nodes collided). A compacted
/// graph is unique by construction and builds its index only if a node is added to it.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    spans: Vec<Span>,
    /// Per node, its index in `name_text`, or `NONE`.
    name_of: Vec<u32>,
    name_text: Vec<Box<str>>,
    by_hash: FastMap<u64, u32>,
    same_hash: Vec<u32>,
    /// Whether `by_hash` and `same_hash` cover every node.
    indexed: bool,
}

impl Graph {
    pub fn new() -> Graph {
        Graph {
            indexed: true,
            ..Graph::default()
        }
    }

    /// Adds a node (or finds its equal, or a simpler equivalent) and returns its id.
    pub fn add(&mut self, node: Node, span: Span) -> NodeId {
        let node = match fold::fold(self, node, span) {
            fold::Folded::Existing(id) => return id,
            fold::Folded::Node(node) => node,
        };
        self.insert(node, span)
    }

    fn hash(node: &Node) -> u64 {
        FastBuild::default().hash_one(node)
    }

    /// Builds the deduplication index of a graph made without one.
    fn index(&mut self) {
        self.by_hash = FastMap::default();
        self.by_hash.reserve(self.nodes.len());
        self.same_hash.clear();
        self.same_hash.reserve(self.nodes.len());
        for (i, node) in self.nodes.iter().enumerate() {
            let newest = self.by_hash.insert(Self::hash(node), i as u32);
            self.same_hash.push(newest.unwrap_or(NONE));
        }
        self.indexed = true;
    }

    /// Adds without folding (still deduplicated).
    pub(crate) fn insert(&mut self, node: Node, span: Span) -> NodeId {
        if !self.indexed {
            self.index();
        }
        let id = u32::try_from(self.nodes.len()).unwrap_or(NONE);
        let newest = match self.by_hash.entry(Self::hash(&node)) {
            Entry::Vacant(e) => {
                e.insert(id);
                NONE
            }
            Entry::Occupied(mut e) => {
                let mut at = *e.get();
                while at != NONE {
                    if self.nodes[at as usize] == node {
                        return NodeId(at);
                    }
                    at = self.same_hash[at as usize];
                }
                e.insert(id)
            }
        };
        self.nodes.push(node);
        self.spans.push(span);
        self.name_of.push(NONE);
        self.same_hash.push(newest);
        NodeId(id)
    }

    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.index()]
    }

    pub fn span(&self, id: NodeId) -> Span {
        self.spans[id.index()]
    }

    /// The `let` name first bound to this node, for readable output.
    pub fn name(&self, id: NodeId) -> Option<&str> {
        let k = *self.name_of.get(id.index())?;
        self.name_text.get(k as usize).map(|s| &**s)
    }

    pub fn set_name(&mut self, id: NodeId, name: &str) {
        if matches!(self.node(id).op, Op::Const(_) | Op::Bool(_) | Op::Arg(_)) {
            return;
        }
        if let Some(slot) = self.name_of.get_mut(id.index()) {
            if *slot == NONE {
                *slot = self.name_text.len() as u32;
                self.name_text.push(name.into());
            }
        }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn nodes(&self) -> impl Iterator<Item = (NodeId, &Node)> {
        self.nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (NodeId(i as u32), n))
    }

    /// A copy holding only the nodes `root` depends on, in the same order, and the id of
    /// `root` in it. Lowering leaves dead nodes behind (the parts of folded constants);
    /// every finished body is compacted so consumers see only what the result needs.
    pub fn compact(&self, root: NodeId) -> (Graph, NodeId) {
        let live = self.live(root);
        let n_live = live.iter().filter(|&&l| l).count();
        let mut map: Vec<u32> = vec![NONE; self.nodes.len()];
        // The live nodes of a deduplicated graph, renumbered, are still pairwise distinct,
        // so they are pushed as they are; the index is built if a node is added later.
        let mut out = Graph {
            nodes: Vec::with_capacity(n_live),
            spans: Vec::with_capacity(n_live),
            name_of: Vec::with_capacity(n_live),
            ..Graph::default()
        };
        for (i, node) in self.nodes.iter().enumerate() {
            if !live[i] {
                continue;
            }
            let remap = |id: &NodeId| match map[id.index()] {
                NONE => *id,
                new => NodeId(new),
            };
            let op = match &node.op {
                Op::Neg(a) => Op::Neg(remap(a)),
                Op::Not(a) => Op::Not(remap(a)),
                Op::Binary(o, a, b) => Op::Binary(*o, remap(a), remap(b)),
                Op::Math(f, args) => Op::Math(*f, args.iter().map(remap).collect()),
                Op::Compose(args) => Op::Compose(args.iter().map(remap).collect()),
                Op::Swizzle(a, s) => Op::Swizzle(remap(a), *s),
                Op::Select(c, a, b) => Op::Select(remap(c), remap(a), remap(b)),
                Op::Call(f, args) => Op::Call(*f, args.iter().map(remap).collect()),
                leaf => leaf.clone(),
            };
            let id = out.nodes.len() as u32;
            out.nodes.push(Node { op, ty: node.ty });
            out.spans.push(self.spans[i]);
            out.name_of.push(match self.name_of[i] {
                NONE => NONE,
                k => {
                    out.name_text.push(self.name_text[k as usize].clone());
                    (out.name_text.len() - 1) as u32
                }
            });
            map[i] = id;
        }
        let root = match map.get(root.index()) {
            Some(&new) if new != NONE => NodeId(new),
            _ => root,
        };
        (out, root)
    }

    /// The nodes `root` depends on (itself included), as a mask over the graph.
    pub fn live(&self, root: NodeId) -> Vec<bool> {
        let mut live = vec![false; self.nodes.len()];
        if root.index() < live.len() {
            live[root.index()] = true;
        }
        for i in (0..self.nodes.len()).rev() {
            if live[i] {
                self.nodes[i].op.each_arg(|a| live[a.index()] = true);
            }
        }
        live
    }
}
