//! The entry points: a compute kernel over a point buffer, a full-screen triangle and a
//! small sphere tracer (or a distance-field view for 2D scenes).

use naga::{
    AddressSpace, ArraySize, BinaryOperator as B, Binding, BuiltIn, EntryPoint, Expression,
    Function, FunctionArgument, FunctionResult, GlobalVariable, Handle, MathFunction as M, Module,
    ResourceBinding, ShaderStage, Span, Statement, StorageAccess, Type, TypeInner, VectorSize,
};

use super::builder::{FnBuilder, Types, H};
use crate::look;

/// An f64 vector of the look as f32.
fn f3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// The sphere tracer's settings, written into the output so they can be read in one place.
pub(crate) const MAX_STEPS: u32 = 256;
pub(crate) const MAX_DISTANCE: f32 = 1000.0;
pub(crate) const HIT_EPSILON: f32 = 0.001;
const NORMAL_EPSILON: f32 = 0.0005;

/// Members of the `Frame` uniform, in order: name, type, byte offset.
pub(crate) const FRAME_FIELDS: [(&str, &str, u32); 4] = [
    ("resolution", "vec2<f32>", 0),
    ("fov", "f32", 8),
    ("eye", "vec3<f32>", 16),
    ("look_at", "vec3<f32>", 32),
];
pub(crate) const FRAME_SIZE: u32 = 48;

pub(crate) const FRAGMENT_ENTRY: &str = "fs_main";
pub(crate) const VERTEX_ENTRY: &str = "vs_main";
pub(crate) const COMPUTE_ENTRY: &str = "eval_points";

fn entry(
    name: &str,
    stage: ShaderStage,
    workgroup_size: [u32; 3],
    function: Function,
) -> EntryPoint {
    EntryPoint {
        name: name.to_string(),
        stage,
        early_depth_test: None,
        workgroup_size,
        workgroup_size_overrides: None,
        function,
        mesh_info: None,
        task_payload: None,
        incoming_ray_payload: None,
    }
}

fn global(
    module: &mut Module,
    name: &str,
    space: AddressSpace,
    binding: u32,
    ty: Handle<Type>,
) -> Handle<GlobalVariable> {
    module.global_variables.append(
        GlobalVariable {
            name: Some(name.to_string()),
            space,
            binding: Some(ResourceBinding { group: 0, binding }),
            ty,
            init: None,
            memory_decorations: Default::default(),
        },
        Span::UNDEFINED,
    )
}

/// `eval_points`: `distances[i] = scene_sdf(points[i].xyz)` (`.xy` in 2D).
pub(crate) fn compute(module: &mut Module, t: &Types, sdf: Handle<Function>, dim: usize) {
    let array = |module: &mut Module, base, stride| {
        module.types.insert(
            Type {
                name: None,
                inner: TypeInner::Array {
                    base,
                    size: ArraySize::Dynamic,
                    stride,
                },
            },
            Span::UNDEFINED,
        )
    };
    let points_ty = array(module, t.vec4, 16);
    let distances_ty = array(module, t.f32, 4);
    let points = global(
        module,
        "points",
        AddressSpace::Storage {
            access: StorageAccess::LOAD,
        },
        1,
        points_ty,
    );
    let distances = global(
        module,
        "distances",
        AddressSpace::Storage {
            access: StorageAccess::LOAD | StorageAccess::STORE,
        },
        2,
        distances_ty,
    );

    let mut fb = FnBuilder::new(COMPUTE_ENTRY);
    fb.func.arguments.push(FunctionArgument {
        name: Some("gid".into()),
        ty: t.uvec3,
        binding: Some(Binding::BuiltIn(BuiltIn::GlobalInvocationId)),
    });
    let gid = fb.expr(Expression::FunctionArgument(0));
    let index = fb.index(gid, 0);
    fb.name(index, "index");
    let points_ptr = fb.expr(Expression::GlobalVariable(points));
    let distances_ptr = fb.expr(Expression::GlobalVariable(distances));
    let n_in = fb.expr(Expression::ArrayLength(points_ptr));
    let n_out = fb.expr(Expression::ArrayLength(distances_ptr));
    let past_in = fb.bin(B::GreaterEqual, index, n_in);
    let past_out = fb.bin(B::GreaterEqual, index, n_out);
    let past = fb.bin(B::LogicalOr, past_in, past_out);
    fb.open();
    fb.stmt(Statement::Return { value: None });
    let accept = fb.close();
    fb.stmt(Statement::If {
        condition: past,
        accept,
        reject: Default::default(),
    });
    let elem = fb.expr(Expression::Access {
        base: points_ptr,
        index,
    });
    let q = fb.load(elem);
    let p = if dim == 2 {
        fb.swizzle(q, &[0, 1])
    } else {
        fb.swizzle(q, &[0, 1, 2])
    };
    let d = fb.call(sdf, vec![p]);
    let out = fb.expr(Expression::Access {
        base: distances_ptr,
        index,
    });
    fb.store(out, d);
    fb.stmt(Statement::Return { value: None });
    module.entry_points.push(entry(
        COMPUTE_ENTRY,
        ShaderStage::Compute,
        [64, 1, 1],
        fb.finish(),
    ));
}

/// `vs_main`: one triangle covering the viewport, from `vertex_index` alone (draw 3 vertices).
pub(crate) fn vertex(module: &mut Module, t: &Types) {
    let mut fb = FnBuilder::new(VERTEX_ENTRY);
    fb.func.arguments.push(FunctionArgument {
        name: Some("vertex_index".into()),
        ty: t.u32,
        binding: Some(Binding::BuiltIn(BuiltIn::VertexIndex)),
    });
    fb.func.result = Some(FunctionResult {
        ty: t.vec4,
        binding: Some(Binding::BuiltIn(BuiltIn::Position { invariant: false })),
    });
    let vi = fb.expr(Expression::FunctionArgument(0));
    let one_u = fb.u(1);
    let two_u = fb.u(2);
    let shifted = fb.bin(B::ShiftLeft, vi, one_u);
    let xu = fb.bin(B::And, shifted, two_u);
    let yu = fb.bin(B::And, vi, two_u);
    let to_f32 = |fb: &mut FnBuilder, e| {
        fb.expr(Expression::As {
            expr: e,
            kind: naga::ScalarKind::Float,
            convert: Some(4),
        })
    };
    let x = to_f32(&mut fb, xu);
    let y = to_f32(&mut fb, yu);
    let two = fb.f(2.0);
    let one = fb.f(1.0);
    let x2 = fb.bin(B::Multiply, x, two);
    let x = fb.bin(B::Subtract, x2, one);
    let y2 = fb.bin(B::Multiply, y, two);
    let y = fb.bin(B::Subtract, y2, one);
    let zero = fb.f(0.0);
    let pos = fb.compose(t.vec4, vec![x, y, zero, one]);
    fb.stmt(Statement::Return { value: Some(pos) });
    module.entry_points.push(entry(
        VERTEX_ENTRY,
        ShaderStage::Vertex,
        [0; 3],
        fb.finish(),
    ));
}

/// The `Frame` uniform's struct type.
fn frame_type(module: &mut Module, t: &Types) -> Handle<Type> {
    let tys = [t.vec2, t.f32, t.vec3, t.vec3];
    let members = FRAME_FIELDS
        .iter()
        .zip(tys)
        .map(|(&(name, _, offset), ty)| naga::StructMember {
            name: Some(name.to_string()),
            ty,
            binding: None,
            offset,
        })
        .collect();
    module.types.insert(
        Type {
            name: Some("Frame".into()),
            inner: TypeInner::Struct {
                members,
                span: FRAME_SIZE,
            },
        },
        Span::UNDEFINED,
    )
}

/// `fs_main`: a sphere tracer for 3D scenes, a distance-field view for 2D ones.
pub(crate) fn fragment(
    module: &mut Module,
    t: &Types,
    sdf: Handle<Function>,
    color: Option<Handle<Function>>,
    dim: usize,
    y_down: bool,
    bounds: Option<crate::ir::Aabb>,
) {
    let frame_ty = frame_type(module, t);
    let frame = global(module, "frame", AddressSpace::Uniform, 1, frame_ty);

    let mut fb = FnBuilder::new(FRAGMENT_ENTRY);
    fb.func.arguments.push(FunctionArgument {
        name: Some("frag_coord".into()),
        ty: t.vec4,
        binding: Some(Binding::BuiltIn(BuiltIn::Position { invariant: false })),
    });
    fb.func.result = Some(FunctionResult {
        ty: t.vec4,
        binding: Some(Binding::Location {
            location: 0,
            interpolation: None,
            sampling: None,
            blend_src: None,
            per_primitive: false,
        }),
    });
    let frag = fb.expr(Expression::FunctionArgument(0));
    let frame_ptr = fb.expr(Expression::GlobalVariable(frame));
    let field = |fb: &mut FnBuilder, i: u32, name: &str| {
        let ptr = fb.index(frame_ptr, i);
        let v = fb.load(ptr);
        fb.name(v, name);
        v
    };
    let res = field(&mut fb, 0, "resolution");
    let fov = field(&mut fb, 1, "fov");
    let eye = field(&mut fb, 2, "eye");
    let look_at = field(&mut fb, 3, "look_at");

    // uv: y up, the vertical side spanning [-1, 1].
    let xy = fb.swizzle(frag, &[0, 1]);
    let two = fb.f(2.0);
    let xy2 = fb.bin(B::Multiply, xy, two);
    let centred = fb.bin(B::Subtract, xy2, res);
    let res_y = fb.index(res, 1);
    let res_y2 = fb.splat(VectorSize::Bi, res_y);
    let uv0 = fb.bin(B::Divide, centred, res_y2);
    fb.name(uv0, "uv");
    let u = fb.index(uv0, 0);
    let v0 = fb.index(uv0, 1);
    let v = if y_down { fb.neg(v0) } else { v0 };

    let rgb = if dim == 2 {
        distance_view(&mut fb, t, sdf, [u, v], eye, look_at, res)
    } else {
        // The field of view clamped as `look::fov` does (a non-finite one is the default).
        let lo = fb.f(look::FOV_RANGE.0 as f32);
        let hi = fb.f(look::FOV_RANGE.1 as f32);
        let clamped = fb.m3(M::Clamp, fov, lo, hi);
        let afov = fb.m1(M::Abs, fov);
        let max = fb.f(f32::MAX);
        let finite = fb.bin(B::LessEqual, afov, max);
        let default = fb.f(look::DEFAULT_FOV as f32);
        let fov = fb.select(finite, clamped, default);
        let half = fb.f(0.5);
        let rad = fb.m1(M::Radians, fov);
        let half_fov = fb.bin(B::Multiply, rad, half);
        let tan_half = fb.m1(M::Tan, half_fov);
        fb.name(tan_half, "tan_half_fov");
        sphere_trace(
            &mut fb,
            t,
            sdf,
            color,
            [u, v],
            eye,
            look_at,
            tan_half,
            bounds,
        )
    };
    let one = fb.f(1.0);
    let out = fb.compose(t.vec4, vec![rgb, one]);
    fb.stmt(Statement::Return { value: Some(out) });
    module.entry_points.push(entry(
        FRAGMENT_ENTRY,
        ShaderStage::Fragment,
        [0; 3],
        fb.finish(),
    ));
}

/// The 2D view (`look::distance_colour`): the region centred at `eye.xy` with half extents
/// `look_at.xy`, widened to the viewport's aspect; magenta where the field is not finite.
fn distance_view(
    fb: &mut FnBuilder,
    t: &Types,
    sdf: Handle<Function>,
    uv: [H; 2],
    eye: H,
    look_at: H,
    res: H,
) -> H {
    // One pixel: max(2 half.x / res.x, 2 half.y / res.y), as `look::pixel_2d`.
    let half = fb.swizzle(look_at, &[0, 1]);
    let two = fb.f(2.0);
    let two2 = fb.splat(VectorSize::Bi, two);
    let full = fb.bin(B::Multiply, half, two2);
    let per = fb.bin(B::Divide, full, res);
    let (px_x, px_y) = (fb.index(per, 0), fb.index(per, 1));
    let px = fb.m2(M::Max, px_x, px_y);
    let tiny = fb.f(1e-30);
    let px = fb.m2(M::Max, px, tiny);
    fb.name(px, "pixel");
    let (res_x, res_y) = (fb.index(res, 0), fb.index(res, 1));
    let long = fb.m2(M::Max, res_x, res_y);
    let extent = fb.bin(B::Multiply, px, long);
    fb.name(extent, "extent");
    // uv spans [-1, 1] vertically: half the viewport's height is res.y / 2 pixels.
    let halfy = fb.f(0.5);
    let hh = fb.bin(B::Multiply, res_y, halfy);
    let scale = fb.bin(B::Multiply, hh, px);
    let centre = fb.swizzle(eye, &[0, 1]);
    let uv = fb.compose(t.vec2, uv.to_vec());
    let scale2 = fb.splat(VectorSize::Bi, scale);
    let offset = fb.bin(B::Multiply, uv, scale2);
    let p = fb.bin(B::Add, centre, offset);
    fb.name(p, "p");
    let d = fb.call(sdf, vec![p]);
    let zero = fb.f(0.0);
    let outside = fb.bin(B::Greater, d, zero);
    let warm = fb.vec3(t, f3(look::OUTSIDE));
    let cool = fb.vec3(t, f3(look::INSIDE));
    let base = fb.select(outside, warm, cool);
    fb.name(base, "base");
    let ad = fb.m1(M::Abs, d);
    fb.name(ad, "dist");
    let a = fb.bin(B::Divide, ad, extent);
    // shade = 1 - FADE_DEPTH * exp(-FADE * a)
    let k = fb.f(-look::FADE as f32);
    let e = fb.bin(B::Multiply, k, a);
    let ex = fb.m1(M::Exp, e);
    let depth = fb.f(look::FADE_DEPTH as f32);
    let dex = fb.bin(B::Multiply, ex, depth);
    let one = fb.f(1.0);
    let shade = fb.bin(B::Subtract, one, dex);
    // iso = ISO_BASE + ISO_DEPTH * cos(TAU * ISOLINES * a)
    let k = fb.f((std::f64::consts::TAU * look::ISOLINES) as f32);
    let ph = fb.bin(B::Multiply, k, a);
    let cs = fb.m1(M::Cos, ph);
    let amp = fb.f(look::ISO_DEPTH as f32);
    let wave = fb.bin(B::Multiply, amp, cs);
    let lift = fb.f(look::ISO_BASE as f32);
    let iso = fb.bin(B::Add, lift, wave);
    // The zero contour in white: edge = min(|d| / (CONTOUR_PIXELS px), 1).
    let w = fb.f(look::CONTOUR_PIXELS as f32);
    let width = fb.bin(B::Multiply, w, px);
    let q = fb.bin(B::Divide, ad, width);
    let edge = fb.m2(M::Min, q, one);
    fb.name(edge, "contour");
    let k = fb.bin(B::Multiply, shade, iso);
    let k = fb.bin(B::Multiply, k, edge);
    let k3 = fb.splat(VectorSize::Tri, k);
    let c = fb.bin(B::Multiply, base, k3);
    let white = fb.bin(B::Subtract, one, edge);
    let white3 = fb.splat(VectorSize::Tri, white);
    let col = fb.bin(B::Add, c, white3);
    fb.name(col, "col");
    // A field value that is not finite is magenta, as in the CPU renderer: `abs(d) <= MAX`
    // is false for NaN and the infinities (WGSL has no `isnan`).
    let max = fb.f(f32::MAX);
    let finite = fb.bin(B::LessEqual, ad, max);
    let magenta = fb.vec3(t, NON_FINITE);
    fb.select(finite, col, magenta)
}

/// The colour of a 2D pixel whose field value is NaN or infinite (the CPU's `[255, 0, 255]`).
const NON_FINITE: [f32; 3] = [1.0, 0.0, 1.0];

/// `pow(max(c, 0), 1 / GAMMA)`: the display encoding of `look::gamma`.
fn gamma(fb: &mut FnBuilder, c: H) -> H {
    let z = fb.f(0.0);
    let z3 = fb.splat(VectorSize::Tri, z);
    let c = fb.m2(M::Max, c, z3);
    let e = fb.f((1.0 / look::GAMMA) as f32);
    let e3 = fb.splat(VectorSize::Tri, e);
    fb.m2(M::Pow, c, e3)
}

/// `v / max(length(v), tiny)`: a unit vector wherever `v` is not tiny, and never a division
/// by zero or a NaN (a plain `normalize` of a zero vector is undefined).
fn safe_unit(fb: &mut FnBuilder, v: H, tiny: f32) -> H {
    let len = fb.m1(M::Length, v);
    let tiny = fb.f(tiny);
    let den = fb.m2(M::Max, len, tiny);
    let den = fb.splat(naga::VectorSize::Tri, den);
    fb.bin(B::Divide, v, den)
}

#[allow(clippy::too_many_arguments)]
fn sphere_trace(
    fb: &mut FnBuilder,
    t: &Types,
    sdf: Handle<Function>,
    color: Option<Handle<Function>>,
    [u, v]: [H; 2],
    eye: H,
    look_at: H,
    tan_half: H,
    bounds: Option<crate::ir::Aabb>,
) -> H {
    // The camera basis of `look::basis`: "up" is WORLD_UP, or VERTICAL_UP for a camera
    // looking (almost) straight up or down; fallbacks where a vector vanishes.
    let to = fb.bin(B::Subtract, look_at, eye);
    let to_len = fb.m1(M::Length, to);
    let tiny = fb.f(1e-30);
    let to_ok = fb.bin(B::Greater, to_len, tiny);
    // Divide by max(|v|, tiny) rather than normalize: no NaN even in the unselected branch.
    let to_n = safe_unit(fb, to, 1e-30);
    let back = fb.vec3(t, f3(look::FORWARD_FALLBACK));
    let forward = fb.select(to_ok, to_n, back);
    fb.name(forward, "forward");
    let fy = fb.index(forward, 1);
    let afy = fb.m1(M::Abs, fy);
    let vertical = fb.f(look::VERTICAL as f32);
    let is_vertical = fb.bin(B::Greater, afy, vertical);
    let world_up = fb.vec3(t, f3(look::WORLD_UP));
    let vertical_up = fb.vec3(t, f3(look::VERTICAL_UP));
    let up0 = fb.select(is_vertical, vertical_up, world_up);
    let r0 = fb.m2(M::Cross, forward, up0);
    let r0_len = fb.m1(M::Length, r0);
    let tiny = fb.f(1e-30);
    let r0_ok = fb.bin(B::Greater, r0_len, tiny);
    let r0_n = safe_unit(fb, r0, 1e-30);
    let x_axis = fb.vec3(t, f3(look::RIGHT_FALLBACK));
    let right = fb.select(r0_ok, r0_n, x_axis);
    fb.name(right, "right");
    let up = fb.m2(M::Cross, right, forward);
    fb.name(up, "up");
    let one = fb.f(1.0);
    let focal = fb.bin(B::Divide, one, tan_half);
    let ru = fb.bin(B::Multiply, right, u);
    let uv_ = fb.bin(B::Multiply, up, v);
    let fwd = fb.bin(B::Multiply, forward, focal);
    let s1 = fb.bin(B::Add, ru, uv_);
    let s2 = fb.bin(B::Add, s1, fwd);
    let rd = fb.m1(M::Normalize, s2);
    fb.name(rd, "rd");

    // March: at most MAX_STEPS steps, until |d| < HIT_EPSILON or t > MAX_DISTANCE (the CPU
    // tracer's defaults, so both backends render alike).
    // With a bounds box, rays are clipped to it (slab test) as on the CPU: marching starts
    // at the entry point, ends at the exit, and a ray that misses the box takes no step.
    let (t_start, t_end, first_i) = match bounds {
        None => {
            let zero = fb.f(0.0);
            let far = fb.f(MAX_DISTANCE);
            let zero_u = fb.u(0);
            (zero, far, zero_u)
        }
        Some(b) => {
            let bmin = fb.vec3(t, b.min.map(|x| x as f32));
            let bmax = fb.vec3(t, b.max.map(|x| x as f32));
            // Zero direction components become tiny ones: no division by zero, no NaN.
            let tiny = fb.vec3(t, [1e-30; 3]);
            let ard = fb.m1(M::Abs, rd);
            let small = fb.bin(B::Less, ard, tiny);
            let rd_safe = fb.select(small, tiny, rd);
            let a = fb.bin(B::Subtract, bmin, eye);
            let b_ = fb.bin(B::Subtract, bmax, eye);
            let t0 = fb.bin(B::Divide, a, rd_safe);
            let t1 = fb.bin(B::Divide, b_, rd_safe);
            let lo = fb.m2(M::Min, t0, t1);
            let hi = fb.m2(M::Max, t0, t1);
            let (lx, ly, lz) = (fb.index(lo, 0), fb.index(lo, 1), fb.index(lo, 2));
            let (hx, hy, hz) = (fb.index(hi, 0), fb.index(hi, 1), fb.index(hi, 2));
            let near = fb.m2(M::Max, lx, ly);
            let near = fb.m2(M::Max, near, lz);
            let far = fb.m2(M::Min, hx, hy);
            let far = fb.m2(M::Min, far, hz);
            let zero = fb.f(0.0);
            let start = fb.m2(M::Max, near, zero);
            let limit = fb.f(MAX_DISTANCE);
            let end = fb.m2(M::Min, far, limit);
            let valid = fb.bin(B::LessEqual, start, end);
            let zero_u = fb.u(0);
            let all_u = fb.u(MAX_STEPS);
            let first = fb.select(valid, zero_u, all_u);
            fb.name(start, "t_enter");
            fb.name(end, "t_exit");
            (start, end, first)
        }
    };
    // One loop with one call of the field: the march, then (after a hit) the four
    // evaluations of the normal. A software renderer inlines every call, so each call site
    // would copy the whole field; with one, a large scene compiles in a fraction of the time.
    let t_ptr = fb.local("t", t.f32, t_start);
    let i_ptr = fb.local("i", t.u32, first_i);
    let no = fb.expr(Expression::Literal(naga::Literal::Bool(false)));
    let hit_ptr = fb.local("hit", t.bool, no);
    // A ray that starts inside the solid looks for the surface ahead of it (as the CPU
    // tracer does): it steps by -d while d < 0, the sign of the field where it starts.
    let plus = fb.f(1.0);
    let side_ptr = fb.local("side", t.f32, plus);
    let zero_u = fb.u(0);
    let k_ptr = fb.local("k", t.u32, zero_u);
    let zero3 = fb.vec3(t, [0.0; 3]);
    let g_ptr = fb.local("gradient", t.vec3, zero3);
    fb.open();
    {
        let hit = fb.load(hit_ptr);
        let i = fb.load(i_ptr);
        let max_steps = fb.u(MAX_STEPS);
        let out_of_steps = fb.bin(B::GreaterEqual, i, max_steps);
        let marching = fb.not(hit);
        let done = fb.bin(B::LogicalAnd, marching, out_of_steps);
        fb.break_if(done);
        // The k-th vertex of the tetrahedron (1,-1,-1), (-1,-1,1), (-1,1,-1), (1,1,1).
        let k = fb.load(k_ptr);
        let (c0, c1, c2, c3) = (fb.u(0), fb.u(1), fb.u(2), fb.u(3));
        let k0 = fb.bin(B::Equal, k, c0);
        let k3 = fb.bin(B::Equal, k, c3);
        let x_pos = fb.bin(B::LogicalOr, k0, k3);
        let y_pos = fb.bin(B::GreaterEqual, k, c2);
        let odd = fb.bin(B::And, k, c1);
        let z_pos = fb.bin(B::Equal, odd, c1);
        let minus = fb.f(-1.0);
        let one = fb.f(1.0);
        let kx = fb.select(x_pos, one, minus);
        let ky = fb.select(y_pos, one, minus);
        let kz = fb.select(z_pos, one, minus);
        let kv = fb.compose(t.vec3, vec![kx, ky, kz]);
        let tt = fb.load(t_ptr);
        let step = fb.bin(B::Multiply, rd, tt);
        let pos = fb.bin(B::Add, eye, step);
        let h = fb.f(NORMAL_EPSILON);
        let h3 = fb.splat(VectorSize::Tri, h);
        let kh = fb.bin(B::Multiply, kv, h3);
        let probe = fb.bin(B::Add, pos, kh);
        let q = fb.select(hit, probe, pos);
        let d = fb.call(sdf, vec![q]);
        // After a hit: the normal by the tetrahedron of differences, as the CPU renderer.
        fb.open();
        {
            let g = fb.load(g_ptr);
            let d3 = fb.splat(VectorSize::Tri, d);
            let term = fb.bin(B::Multiply, kv, d3);
            let g = fb.bin(B::Add, g, term);
            fb.store(g_ptr, g);
            let k1 = fb.bin(B::Add, k, c1);
            fb.store(k_ptr, k1);
            let four = fb.u(4);
            let all = fb.bin(B::GreaterEqual, k1, four);
            fb.break_if(all);
            fb.stmt(Statement::Continue);
        }
        let accept = fb.close();
        fb.stmt(Statement::If {
            condition: hit,
            accept,
            reject: Default::default(),
        });
        // The first step: the side the ray starts on.
        let first = fb.bin(B::Equal, i, c0);
        fb.open();
        {
            let zero = fb.f(0.0);
            let inside = fb.bin(B::Less, d, zero);
            let side = fb.select(inside, minus, one);
            fb.store(side_ptr, side);
        }
        let accept = fb.close();
        fb.stmt(Statement::If {
            condition: first,
            accept,
            reject: Default::default(),
        });
        let ad = fb.m1(M::Abs, d);
        let eps = fb.f(HIT_EPSILON);
        let close = fb.bin(B::Less, ad, eps);
        fb.open();
        let yes = fb.expr(Expression::Literal(naga::Literal::Bool(true)));
        fb.store(hit_ptr, yes);
        fb.stmt(Statement::Continue);
        let accept = fb.close();
        fb.stmt(Statement::If {
            condition: close,
            accept,
            reject: Default::default(),
        });
        let side = fb.load(side_ptr);
        let sd = fb.bin(B::Multiply, side, d);
        let tn = fb.bin(B::Add, tt, sd);
        fb.store(t_ptr, tn);
        let gone = fb.bin(B::Greater, tn, t_end);
        fb.break_if(gone);
    }
    fb.close_counted_loop(i_ptr);

    // Background: a sky gradient on the ray's height, gamma-encoded (as the CPU renderer).
    let lo = fb.vec3(t, f3(look::BACKGROUND_LOW));
    let hi = fb.vec3(t, f3(look::BACKGROUND_HIGH));
    let half = fb.f(0.5);
    let ry = fb.index(rd, 1);
    let m1 = fb.f(-1.0);
    let p1 = fb.f(1.0);
    let ryc = fb.m3(M::Clamp, ry, m1, p1);
    let g = fb.bin(B::Multiply, ryc, half);
    let g = fb.bin(B::Add, g, half);
    let g3 = fb.splat(VectorSize::Tri, g);
    let sky = fb.m3(M::Mix, lo, hi, g3);
    let background = gamma(fb, sky);
    let col_ptr = fb.local("col", t.vec3, background);

    let hit = fb.load(hit_ptr);
    fb.open();
    {
        let tt = fb.load(t_ptr);
        let step = fb.bin(B::Multiply, rd, tt);
        let pos = fb.bin(B::Add, eye, step);
        fb.name(pos, "hit_pos");
        let g = fb.load(g_ptr);
        let glen = fb.m1(M::Length, g);
        let tiny = fb.f(1e-12);
        let ok = fb.bin(B::Greater, glen, tiny);
        let gn = safe_unit(fb, g, 1e-12);
        let back = fb.neg(rd);
        let n = fb.select(ok, gn, back);
        fb.name(n, "normal");
        // look::shade: light = AMBIENT + SKY * sky + DIFFUSE * lambert.
        let light_dir = fb.vec3(t, f3(look::light_dir()));
        let ndl = fb.m2(M::Dot, n, light_dir);
        let zero = fb.f(0.0);
        let lambert = fb.m2(M::Max, ndl, zero);
        fb.name(lambert, "lambert");
        let ny = fb.index(n, 1);
        let half = fb.f(0.5);
        let sky = fb.bin(B::Multiply, ny, half);
        let sky = fb.bin(B::Add, sky, half);
        let c_amb = fb.f(look::AMBIENT as f32);
        let c_sky = fb.f(look::SKY as f32);
        let c_lam = fb.f(look::DIFFUSE as f32);
        let a = fb.bin(B::Multiply, c_sky, sky);
        let b = fb.bin(B::Multiply, c_lam, lambert);
        let shade = fb.bin(B::Add, c_amb, a);
        let shade = fb.bin(B::Add, shade, b);
        let albedo = match color {
            Some(c) => {
                let raw = fb.call(c, vec![pos, n]);
                let z = fb.vec3(t, [0.0; 3]);
                let o = fb.vec3(t, [1.0; 3]);
                fb.m3(M::Clamp, raw, z, o)
            }
            None => fb.vec3(t, f3(look::NEUTRAL)),
        };
        let shade3 = fb.splat(VectorSize::Tri, shade);
        let lit = fb.bin(B::Multiply, albedo, shade3);
        let lit = gamma(fb, lit);
        fb.store(col_ptr, lit);
    }
    let accept = fb.close();
    fb.stmt(Statement::If {
        condition: hit,
        accept,
        reject: Default::default(),
    });
    fb.load(col_ptr)
}
