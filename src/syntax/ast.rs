//! The abstract syntax tree, as the parser builds it.
//!
//! The tree is plain data with spans. It may contain `Error` nodes where the parser
//! recovered from a syntax error; later stages skip those silently, since the error has
//! been reported already.

use crate::span::Span;

/// The deepest an expression may nest (operators and calls, not counting brackets, which
/// the lexer limits). Deeper expressions are replaced by an error node.
pub const MAX_EXPR_DEPTH: u32 = 256;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TypeName {
    F32,
    Vec2,
    Vec3,
    Vec4,
    Bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TypeRef {
    /// `None` when the name is not a type; the checker reports it.
    pub ty: Option<TypeName>,
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct File {
    pub items: Vec<Item>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Fn(FnDecl),
    /// `scene(p: vec3) -> f32 { ... }` (`kind` = Scene) or `color(p, n) -> vec3 { ... }`.
    Entry(EntryKind, FnDecl),
    Param(ParamDecl),
    Const(ConstDecl),
    Bounds(BoundsDecl),
    Camera(CameraDecl),
    Error(Span),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntryKind {
    Scene,
    Color,
    /// A misspelt entry; reported by the parser, ignored after.
    Unknown,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FnDecl {
    pub name: Ident,
    pub params: Vec<(Ident, TypeRef)>,
    pub ret: TypeRef,
    pub body: Block,
    /// The signature's span (for "defined here" labels).
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ParamDecl {
    pub name: Ident,
    pub ty: TypeRef,
    pub default: Expr,
    pub range: Option<(Expr, Expr)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ConstDecl {
    pub name: Ident,
    pub ty: Option<TypeRef>,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct BoundsDecl {
    /// The callee, which must be `box`.
    pub shape: Ident,
    pub args: Vec<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct CameraDecl {
    pub fields: Vec<(Ident, Expr)>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub stmts: Vec<Stmt>,
    /// The value of the block when it ends in an expression without `;`.
    pub tail: Option<Box<Expr>>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Stmt {
    Let {
        name: Ident,
        ty: Option<TypeRef>,
        value: Expr,
        /// `const` instead of `let`: the value must be a compile-time constant.
        constant: bool,
        span: Span,
    },
    Return {
        value: Expr,
        span: Span,
    },
    If(IfStmt),
    Error(Span),
}

#[derive(Clone, Debug, PartialEq)]
pub struct IfStmt {
    pub cond: Expr,
    pub then: Block,
    pub els: Option<Else>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Else {
    Block(Block),
    If(Box<IfStmt>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "&&",
            BinOp::Or => "||",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnOp {
    Neg,
    Not,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
    /// Nesting depth of this expression tree (a leaf is 1).
    pub depth: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// The literal's text; the checker turns it into a value and checks its range.
    Number(String),
    Bool(bool),
    Name(String),
    Call {
        callee: Ident,
        args: Vec<Expr>,
    },
    Field {
        base: Box<Expr>,
        field: Ident,
    },
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `if c { a } else { b }` where an expression is expected (`let x = if ...;`).
    If(Box<IfStmt>),
    /// A parenthesised expression, kept for spans.
    Paren(Box<Expr>),
    Error,
}

impl Expr {
    /// Builds a node and computes its depth from its children.
    pub fn new(kind: ExprKind, span: Span) -> Expr {
        let depth = 1 + match &kind {
            ExprKind::Call { args, .. } => args.iter().map(|a| a.depth).max().unwrap_or(0),
            ExprKind::Field { base, .. } => base.depth,
            ExprKind::Unary(_, e) | ExprKind::Paren(e) => e.depth,
            ExprKind::Binary(_, a, b) => a.depth.max(b.depth),
            ExprKind::If(s) => s.cond.depth,
            _ => 0,
        };
        Expr { kind, span, depth }
    }

    pub fn error(span: Span) -> Expr {
        Expr {
            kind: ExprKind::Error,
            span,
            depth: 1,
        }
    }

    pub fn is_too_deep(&self) -> bool {
        self.depth > MAX_EXPR_DEPTH
    }
}

impl TypeName {
    pub fn from_name(name: &str) -> Option<TypeName> {
        Some(match name {
            "f32" => TypeName::F32,
            "vec2" => TypeName::Vec2,
            "vec3" => TypeName::Vec3,
            "vec4" => TypeName::Vec4,
            "bool" => TypeName::Bool,
            _ => return None,
        })
    }
}
