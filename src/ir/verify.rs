//! The IR verifier: what every consumer of a [`Scene`] may assume, checked in one place.
//!
//! The checks: arguments come before their users (index order is evaluation order); the
//! result is a node of its graph with the body's return type; `Arg` and `Param` indices
//! exist, with their declared types; a math function has its number of arguments; a call
//! names an earlier library function with the right number and types of arguments;
//! swizzles read lanes that exist; a composed vector's widths add up (or it splats one
//! scalar); a select's condition is a `bool` and its branches have its type; a scene's
//! field is a scalar of a 2D or 3D point.
//!
//! One policy for malformed IR, in every back end: a scene is verified where it is made
//! (`sema::lower_file` in debug builds and tests; the scene-to-scene steps, normalisation
//! and sub-bodies, by the tests), and the back ends' fast constructors (`Tape::new`,
//! `Evaluator64::new`, ...) trust it. Each back end also has a checked entry that runs
//! this verifier first and reports a malformed scene as the same [`VerifyError`]:
//! `codegen::compile` (as `CodegenError::Malformed`), `eval::eval_f64` and `eval_f32`,
//! `Tape::try_new`, `Evaluator64::try_new`, `Evaluator32::try_new`, `NodeEval::try_new`
//! and `NodeEval32::try_new` (as `EvalError::Malformed`). `tests/it/verify.rs` feeds
//! broken scenes to each and checks that they agree.

use super::{Body, Node, NodeId, Op, Scene, Ty};

/// Why a scene is malformed: a bug in the step that made it, never a user error.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("malformed IR in {body}, node {node}: {what}")]
pub struct VerifyError {
    /// `field`, `color` or the library function's name.
    pub body: String,
    pub node: usize,
    pub what: String,
}

/// Checks every body of `scene`.
pub fn verify(scene: &Scene) -> Result<(), VerifyError> {
    let point = match scene.dim {
        2 => Ty::Vec2,
        3 => Ty::Vec3,
        d => {
            return Err(VerifyError {
                body: "scene".into(),
                node: 0,
                what: format!("a scene is 2D or 3D, not {d}D"),
            })
        }
    };
    for (i, f) in scene.functions.iter().enumerate() {
        verify_body(scene, &f.body, f.name, i)?;
    }
    let all = scene.functions.len();
    verify_body(scene, &scene.field, "field", all)?;
    let bad = |what: String| VerifyError {
        body: "field".into(),
        node: scene.field.result.index(),
        what,
    };
    if scene.field.ret != Ty::F32 {
        return Err(bad(format!(
            "the field returns {:?}, not f32",
            scene.field.ret
        )));
    }
    if scene.field.args.first().map(|a| a.1) != Some(point) {
        return Err(bad(format!(
            "the field's argument is not the {point:?} point"
        )));
    }
    if let Some(color) = &scene.color {
        verify_body(scene, color, "color", all)?;
    }
    Ok(())
}

/// Checks one body; `callable` is how many library functions it may call (those before it).
pub fn verify_body(
    scene: &Scene,
    body: &Body,
    name: &str,
    callable: usize,
) -> Result<(), VerifyError> {
    let g = &body.graph;
    let n = g.len();
    let err = |node: usize, what: String| VerifyError {
        body: name.to_string(),
        node,
        what,
    };
    let ty_of = |id: NodeId| g.node(id).ty;
    for (id, node) in g.nodes() {
        let i = id.index();
        let mut before = Ok(());
        node.op.each_arg(|a| {
            if a.index() >= i && before.is_ok() {
                before = Err(err(
                    i,
                    format!("reads node {}, which is not before it", a.index()),
                ));
            }
        });
        before?;
        check_node(scene, body, node, callable).map_err(|what| err(i, what))?;
    }
    if body.result.index() >= n {
        return Err(err(
            body.result.index(),
            "the result is not a node of the graph".into(),
        ));
    }
    if ty_of(body.result) != body.ret {
        return Err(err(
            body.result.index(),
            format!(
                "the result is {:?} but the body returns {:?}",
                ty_of(body.result),
                body.ret
            ),
        ));
    }
    Ok(())
}

fn check_node(scene: &Scene, body: &Body, node: &Node, callable: usize) -> Result<(), String> {
    let g = &body.graph;
    let ty = |id: &NodeId| g.node(*id).ty;
    match &node.op {
        Op::Const(_) if node.ty != Ty::F32 => Err("a constant that is not f32".into()),
        Op::Bool(_) if node.ty != Ty::Bool => Err("a truth value that is not bool".into()),
        Op::Arg(k) => match body.args.get(*k as usize) {
            None => Err(format!("argument {k} of {}", body.args.len())),
            Some((_, t)) if *t != node.ty => {
                Err(format!("argument {k} is {t:?}, read as {:?}", node.ty))
            }
            _ => Ok(()),
        },
        Op::Param(k) => match scene.params.get(*k as usize) {
            None => Err(format!("param {k} of {}", scene.params.len())),
            Some(p) if p.ty != node.ty => {
                Err(format!("param {k} is {:?}, read as {:?}", p.ty, node.ty))
            }
            _ => Ok(()),
        },
        Op::Math(f, args) if args.len() != f.arity() => Err(format!(
            "`{}` with {} arguments, not {}",
            f.name(),
            args.len(),
            f.arity()
        )),
        Op::Not(a) if ty(a) != Ty::Bool || node.ty != Ty::Bool => {
            Err("`!` of a value that is not bool".into())
        }
        Op::Neg(a) if ty(a) != node.ty => {
            Err(format!("negation of {:?} typed {:?}", ty(a), node.ty))
        }
        Op::Compose(parts) => {
            let w: usize = parts.iter().map(|p| ty(p).width()).sum();
            // One scalar is splatted to every lane (`vec3(1.0)`).
            let splat = parts.len() == 1 && w == 1;
            if !node.ty.is_vector() || (w != node.ty.width() && !splat) {
                Err(format!("a {:?} composed of {w} lanes", node.ty))
            } else if parts.iter().any(|p| ty(p) == Ty::Bool) {
                Err("a vector composed of truth values".into())
            } else {
                Ok(())
            }
        }
        Op::Swizzle(a, s) => {
            let w = ty(a).width();
            if s.lanes().iter().any(|&l| l as usize >= w) {
                Err(format!("a swizzle reads past the {w} lanes of its vector"))
            } else if s.lanes().len() != node.ty.width() {
                Err(format!(
                    "a swizzle of {} lanes typed {:?}",
                    s.lanes().len(),
                    node.ty
                ))
            } else {
                Ok(())
            }
        }
        Op::Select(c, a, b) => {
            if ty(c) != Ty::Bool {
                Err(format!("a select on a {:?} condition", ty(c)))
            } else if ty(a) != node.ty || ty(b) != node.ty {
                Err(format!(
                    "a select of {:?} and {:?} typed {:?}",
                    ty(a),
                    ty(b),
                    node.ty
                ))
            } else {
                Ok(())
            }
        }
        Op::Call(f, args) => {
            let Some(func) = scene.functions.get(f.0 as usize) else {
                return Err(format!(
                    "a call of function {} of {}",
                    f.0,
                    scene.functions.len()
                ));
            };
            if f.0 as usize >= callable {
                return Err(format!(
                    "a call of `{}`, which does not come before",
                    func.name
                ));
            }
            let want = &func.body.args;
            if want.len() != args.len() {
                return Err(format!(
                    "`{}` called with {} arguments, not {}",
                    func.name,
                    args.len(),
                    want.len()
                ));
            }
            for (k, (a, (_, t))) in args.iter().zip(want).enumerate() {
                if ty(a) != *t {
                    return Err(format!(
                        "argument {k} of `{}` is {:?}, not {t:?}",
                        func.name,
                        ty(a)
                    ));
                }
            }
            if node.ty != func.body.ret {
                return Err(format!(
                    "`{}` returns {:?}, typed {:?}",
                    func.name, func.body.ret, node.ty
                ));
            }
            Ok(())
        }
        _ => Ok(()),
    }
}
