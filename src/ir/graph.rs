//! A hash-consed arena of nodes.

use std::collections::HashMap;

use super::{fold, Node, NodeId, Op};
use crate::span::Span;

/// The most nodes one graph may hold; lowering reports an error past it.
pub const MAX_NODES: usize = 1_000_000;

/// Nodes in creation order, deduplicated: adding a node equal to an existing one returns
/// the existing id. Adding also folds constants and simple identities, so the graph never
/// holds `1.0 + 2.0` or `x * 1.0`.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    spans: Vec<Span>,
    names: HashMap<NodeId, String>,
    dedup: HashMap<Node, NodeId>,
}

impl Graph {
    pub fn new() -> Graph {
        Graph::default()
    }

    /// Adds a node (or finds its equal, or a simpler equivalent) and returns its id.
    pub fn add(&mut self, node: Node, span: Span) -> NodeId {
        let node = match fold::fold(self, node, span) {
            fold::Folded::Existing(id) => return id,
            fold::Folded::Node(node) => node,
        };
        self.insert(node, span)
    }

    /// Adds without folding (still deduplicated).
    pub(crate) fn insert(&mut self, node: Node, span: Span) -> NodeId {
        if let Some(&id) = self.dedup.get(&node) {
            return id;
        }
        let id = NodeId(u32::try_from(self.nodes.len()).unwrap_or(u32::MAX));
        self.nodes.push(node.clone());
        self.spans.push(span);
        self.dedup.insert(node, id);
        id
    }

    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.index()]
    }

    pub fn span(&self, id: NodeId) -> Span {
        self.spans[id.index()]
    }

    /// The `let` name first bound to this node, for readable output.
    pub fn name(&self, id: NodeId) -> Option<&str> {
        self.names.get(&id).map(String::as_str)
    }

    pub fn set_name(&mut self, id: NodeId, name: &str) {
        if matches!(self.node(id).op, Op::Const(_) | Op::Bool(_) | Op::Arg(_)) {
            return;
        }
        self.names.entry(id).or_insert_with(|| name.to_string());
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

    /// The nodes `root` depends on (itself included), as a mask over the graph.
    pub fn live(&self, root: NodeId) -> Vec<bool> {
        let mut live = vec![false; self.nodes.len()];
        if root.index() < live.len() {
            live[root.index()] = true;
        }
        for i in (0..self.nodes.len()).rev() {
            if live[i] {
                for a in self.nodes[i].op.args() {
                    live[a.index()] = true;
                }
            }
        }
        live
    }
}
