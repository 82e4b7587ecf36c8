//! Shader lowering: the scene IR to WGSL or GLSL through a hand-built `naga::Module`.
//!
//! Every library function the scene uses becomes one naga function (callees first), the
//! field becomes `scene_sdf(p) -> f32` (and a `color` item `scene_color(p, n) -> vec3`),
//! and one entry point drives them: a compute kernel over a point buffer, a full-screen
//! triangle, or a small sphere tracer. The module is validated, compacted and validated
//! again before a naga backend writes it; the output starts with a comment that lists the
//! uniforms and their byte layout.

mod builder;
mod entry;
mod html;
pub mod layout;
mod lower;
mod roll;
mod shadertoy;
mod skip;

pub use html::{html, html_with};
pub use shadertoy::shadertoy;

use std::fmt::Write as _;

use naga::{AddressSpace, Module, ResourceBinding, Span, StructMember, Type, TypeInner};

use crate::ir::{Op, Scene, Ty};
use builder::Types;

/// The shading language to write.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Target {
    #[default]
    Wgsl,
    Glsl,
}

/// The pipeline stage whose entry point the output holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Stage {
    /// `fs_main`: sphere-traces the scene (or shows a 2D field) into `@location(0)`.
    #[default]
    Fragment,
    /// `vs_main`: a full-screen triangle from `vertex_index` (draw 3 vertices).
    Vertex,
    /// `eval_points`: `distances[i] = scene_sdf(points[i])`, 64 invocations a workgroup.
    Compute,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Options {
    pub target: Target,
    pub stage: Stage,
}

/// Options beyond [`Options`], off by default (`Default` gives the usual output).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Extras {
    /// Guard the field's top union operands with `if dist_to_box < best { ... }` (rule K1;
    /// intersections dually), from the analysis' boxes: the value stays a distance bound, and
    /// equals the plain field where the skipped operands are exact outside. A scene without
    /// a bounded operand, or with a parameter without a declared range, is compiled plain and
    /// the header says why. The boxes assume params stay within their declared ranges.
    pub skip_bounded: bool,
    /// Write every operand of the field's top union as its own code, as the scene spells it.
    /// By default operands of one shape (the same operations, differing only in their
    /// constants), when at least four, are rolled into one loop over tables of their
    /// constants calling one function: the same values, and a shader that software
    /// renderers, which inline every call, compile in a fraction of the time.
    pub unrolled: bool,
}

/// Shader source text.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    pub code: String,
    /// `code.len()`.
    pub bytes: usize,
    /// How many library functions the output contains (after dead-code removal).
    pub functions: usize,
    /// Where the uniforms live, so a host program can fill them without reading `code`.
    pub uniforms: UniformLayout,
    /// Everything a host needs to bind, fill and draw the shader (what `sdfc compile
    /// --layout` writes as JSON): buffers with their GLSL block names, every param's slot,
    /// default and range, the `Frame` defaults that reproduce `sdfc render`, the bounds, the
    /// draw call and the colour encoding.
    pub layout: layout::ShaderLayout,
}

/// The uniform buffers of a compiled scene (std140-compatible layouts, little-endian f32).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UniformLayout {
    /// `Params` at `@group(0) @binding(0)`: for each live parameter, its index in
    /// `Scene::params` and its byte offset. Empty when the scene uses no parameter.
    pub params: Vec<(usize, u32)>,
    /// Size of the `Params` buffer in bytes (0 when there is none).
    pub params_size: u32,
    /// Size of the `Frame` buffer at `@group(0) @binding(1)` (fragment stage), whose fields
    /// are `resolution: vec2` at 0, `fov: f32` at 8, `eye: vec3` at 16, `look_at: vec3` at 32.
    pub frame_size: u32,
}

impl UniformLayout {
    /// The bytes of the `Params` buffer for the given parameter values (`Scene::params`
    /// order, as [`Scene::default_params`] gives them).
    pub fn params_bytes(&self, scene: &Scene, values: &[[f64; 4]]) -> Vec<u8> {
        let mut bytes = vec![0u8; self.params_size as usize];
        for &(index, offset) in &self.params {
            let (Some(p), Some(v)) = (scene.params.get(index), values.get(index)) else {
                continue;
            };
            for (k, x) in v.iter().enumerate().take(p.ty.width()) {
                let at = offset as usize + 4 * k;
                if let Some(slot) = bytes.get_mut(at..at + 4) {
                    slot.copy_from_slice(&(*x as f32).to_le_bytes());
                }
            }
        }
        bytes
    }

    /// The bytes of the `Frame` buffer.
    pub fn frame_bytes(resolution: [u32; 2], camera: &crate::ir::Camera) -> Vec<u8> {
        let mut f = [0f32; 12];
        f[0] = resolution[0] as f32;
        f[1] = resolution[1] as f32;
        f[2] = camera.fov as f32;
        for k in 0..3 {
            f[4 + k] = camera.eye[k] as f32;
            f[8 + k] = camera.target[k] as f32;
        }
        f.iter().flat_map(|x| x.to_le_bytes()).collect()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CodegenError {
    /// The scene uses something the shader lowering cannot express.
    #[error("cannot compile this scene to a shader: {0}")]
    Unsupported(String),
    /// The IR broke one of its own invariants (a compiler bug): what `ir::verify` says.
    #[error("internal compiler error: {0}")]
    Malformed(crate::ir::verify::VerifyError),
    /// The generated module failed naga's validation (a compiler bug); the text is the
    /// whole `source()` chain of naga's error.
    #[error("internal compiler error: the generated shader module is invalid: {0}")]
    Validation(String),
    #[error("internal compiler error: naga's {target} writer failed: {message}")]
    Backend {
        target: &'static str,
        message: String,
    },
}

/// Compiles a scene to shader source.
pub fn compile(scene: &Scene, options: &Options) -> Result<Output, CodegenError> {
    compile_with(scene, options, &Extras::default())
}

/// [`compile`] with [`Extras`].
pub fn compile_with(
    scene: &Scene,
    options: &Options,
    extras: &Extras,
) -> Result<Output, CodegenError> {
    let (mut module, layout) = build_module(scene, options, extras)?;
    validate(&module)?;
    naga::compact::compact(&mut module, naga::compact::KeepUnused::No);
    let info = validate(&module)?;
    let functions = module
        .functions
        .iter()
        .filter(|(_, f)| !matches!(f.name.as_deref(), Some(SDF_NAME | COLOR_NAME)))
        .filter(|(_, f)| {
            !f.name
                .as_deref()
                .is_some_and(|n| n.starts_with(PART_PREFIX) || n.starts_with(SHAPE_PREFIX))
        })
        .count();
    let (mut code, blocks): (String, std::collections::HashMap<String, String>) =
        match options.target {
            Target::Wgsl => {
                let text = naga::back::wgsl::write_string(
                    &module,
                    &info,
                    naga::back::wgsl::WriterFlags::empty(),
                )
                .map_err(|e| CodegenError::Backend {
                    target: "WGSL",
                    message: error_chain(&e),
                })?;
                let header = header(&module, &layout, options, None);
                (format!("{header}\n{text}"), Default::default())
            }
            Target::Glsl => write_glsl(&module, &info, &layout, options)?,
        };
    if !code.ends_with('\n') {
        code.push('\n');
    }
    let uniforms = UniformLayout {
        params: layout
            .param_index
            .iter()
            .copied()
            .zip(layout.params.iter().map(|(_, o)| *o))
            .collect(),
        params_size: if layout.params.is_empty() {
            0
        } else {
            layout.params_size
        },
        frame_size: if options.stage == Stage::Fragment {
            entry::FRAME_SIZE
        } else {
            0
        },
    };
    let layout = layout::describe(
        scene,
        options,
        &uniforms.params,
        uniforms.params_size,
        &|name| has_global(&module, name),
        &|name| blocks.get(name).cloned(),
    );
    Ok(Output {
        bytes: code.len(),
        code,
        functions,
        uniforms,
        layout,
    })
}

const SDF_NAME: &str = "scene_sdf";
const COLOR_NAME: &str = "scene_color";
/// The operand functions of the `skip_bounded` option: `scene_part_0`, ...
const PART_PREFIX: &str = "scene_part_";
/// The functions of rolled operands (`roll`): `scene_shape_0`, ...
const SHAPE_PREFIX: &str = "scene_shape_";

/// What the header comment reports besides the module itself.
struct Layout {
    /// Per live `Params` member: its header line (without the offset) and byte offset.
    params: Vec<(String, u32)>,
    /// Per live `Params` member: its index in `Scene::params`.
    param_index: Vec<usize>,
    params_size: u32,
    camera: crate::ir::Camera,
    dim: usize,
    bounds: Option<crate::ir::Aabb>,
    /// The names of the params no included body reads.
    unused: Vec<String>,
    /// What the `skip_bounded` option did, when asked for.
    skip: Option<String>,
    /// How `scene_sdf` rolls operands of one shape into loops, when it does.
    roll: Option<String>,
}

fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let s = c.to_string();
        if !text.contains(&s) {
            text.push_str(": ");
            text.push_str(&s);
        }
        cause = c.source();
    }
    text
}

fn validate(module: &Module) -> Result<naga::valid::ModuleInfo, CodegenError> {
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(module)
    .map_err(|e| CodegenError::Validation(error_chain(&e)))
}

/// WGSL alignment and size of a uniform member.
fn align_size(ty: Ty) -> (u32, u32) {
    match ty {
        Ty::F32 | Ty::Bool => (4, 4),
        Ty::Vec2 => (8, 8),
        Ty::Vec3 => (16, 12),
        Ty::Vec4 => (16, 16),
    }
}

fn wgsl_type(ty: Ty) -> &'static str {
    match ty {
        Ty::F32 => "f32",
        Ty::Vec2 => "vec2<f32>",
        Ty::Vec3 => "vec3<f32>",
        Ty::Vec4 => "vec4<f32>",
        Ty::Bool => "bool",
    }
}

fn round_up(x: u32, to: u32) -> u32 {
    x.div_ceil(to) * to
}

fn build_module(
    scene: &Scene,
    options: &Options,
    extras: &Extras,
) -> Result<(Module, Layout), CodegenError> {
    // What the lowering below assumes (see `ir::verify`).
    crate::ir::verify::verify(scene).map_err(CodegenError::Malformed)?;
    let stage = options.stage;
    let mut module = Module::default();
    let types = Types::new(&mut module);
    let use_color = stage == Stage::Fragment && scene.dim == 3;
    let color = scene.color.as_ref().filter(|_| use_color);

    // The parameters any included body reads, in declaration order.
    let mut used = vec![false; scene.params.len()];
    let bodies = std::iter::once(&scene.field)
        .chain(color)
        .chain(scene.functions.iter().map(|f| &f.body));
    for body in bodies {
        let live = body.graph.live(body.result);
        for (id, node) in body.graph.nodes() {
            if let Op::Param(i) = node.op {
                if live[id.index()] {
                    let slot = used.get_mut(i as usize).ok_or_else(|| {
                        CodegenError::Malformed(crate::ir::verify::VerifyError {
                            body: "a body".into(),
                            node: id.index(),
                            what: format!("param {i} of {}", scene.params.len()),
                        })
                    })?;
                    *slot = true;
                }
            }
        }
    }
    let mut members = Vec::new();
    let mut slots = vec![None; scene.params.len()];
    let mut layout = Vec::new();
    let mut param_index = Vec::new();
    let mut offset = 0;
    for (i, p) in scene.params.iter().enumerate().filter(|(i, _)| used[*i]) {
        if p.ty == Ty::Bool {
            return Err(CodegenError::Unsupported(format!(
                "parameter `{}` is a bool, which a uniform buffer cannot hold",
                p.name
            )));
        }
        let (align, size) = align_size(p.ty);
        offset = round_up(offset, align);
        slots[i] = Some(members.len() as u32);
        members.push(StructMember {
            name: Some(p.name.clone()),
            ty: types.of(p.ty),
            binding: None,
            offset,
        });
        let mut line = format!(
            "{}: {} (default {}",
            p.name,
            wgsl_type(p.ty),
            fmt_vec(&p.default[..p.ty.width()])
        );
        if let Some((lo, hi)) = p.range {
            let _ = write!(line, ", range [{}, {}]", fmt_num(lo), fmt_num(hi));
        }
        line.push(')');
        layout.push((line, offset));
        param_index.push(i);
        offset += size;
    }
    let params_size = round_up(offset, 16);
    let params = if members.is_empty() {
        None
    } else {
        let ty = module.types.insert(
            Type {
                name: Some("Params".into()),
                inner: TypeInner::Struct {
                    members,
                    span: params_size,
                },
            },
            Span::UNDEFINED,
        );
        Some(module.global_variables.append(
            naga::GlobalVariable {
                name: Some("params".into()),
                space: AddressSpace::Uniform,
                binding: Some(ResourceBinding {
                    group: 0,
                    binding: 0,
                }),
                ty,
                init: None,
                memory_decorations: Default::default(),
            },
            Span::UNDEFINED,
        ))
    };

    let mut functions = Vec::with_capacity(scene.functions.len());
    for f in &scene.functions {
        let env = lower::Env {
            scene,
            types,
            functions: &functions,
            params: params.map(|g| (g, slots.as_slice())),
        };
        let func = lower::lower_body(&env, f.name, &f.body)?;
        functions.push(module.functions.append(func, Span::UNDEFINED));
    }
    let env = lower::Env {
        scene,
        types,
        functions: &functions,
        params: params.map(|g| (g, slots.as_slice())),
    };
    let mut skip_note = None;
    let plan = if extras.skip_bounded {
        match skip::plan(scene) {
            Ok(plan) => Some(plan),
            Err(why) => {
                skip_note = Some(format!("skip_bounded: not applied: {why}."));
                None
            }
        }
    } else {
        None
    };
    let rolled = if plan.is_none() && !extras.unrolled {
        roll::plan(&scene.field)
    } else {
        None
    };
    let mut roll_note = None;
    let sdf = match &plan {
        None => match &rolled {
            None => lower::lower_body(&env, SDF_NAME, &scene.field)?,
            Some(rolled) => {
                let mut shapes = Vec::with_capacity(rolled.groups.len());
                for (k, group) in rolled.groups.iter().enumerate() {
                    let f = lower::lower_body(&env, &format!("{SHAPE_PREFIX}{k}"), &group.body)?;
                    shapes.push(module.functions.append(f, Span::UNDEFINED));
                }
                let counts: Vec<String> = rolled
                    .groups
                    .iter()
                    .enumerate()
                    .map(|(k, g)| format!("{} by `{SHAPE_PREFIX}{k}`", g.members()))
                    .collect();
                roll_note = Some(format!(
                    "`{SDF_NAME}` folds operands of one shape in a loop over tables of their \
                     constants: {}{}.",
                    counts.join(", "),
                    if rolled.rest.is_some() {
                        ", after the other operands"
                    } else {
                        ""
                    }
                ));
                roll::rolled_sdf(&mut module, &env, SDF_NAME, &scene.field, rolled, &shapes)?
            }
        },
        Some(plan) => {
            let mut parts = Vec::with_capacity(plan.leaves.len());
            for (k, id) in plan.leaves.iter().enumerate() {
                let body = crate::analysis::skip::sub_body(scene, *id);
                let part = lower::lower_body(&env, &format!("{PART_PREFIX}{k}"), &body)?;
                parts.push(module.functions.append(part, Span::UNDEFINED));
            }
            skip_note = Some(format!(
                "skip_bounded: `{SDF_NAME}` evaluates {} operand(s) only where their bounding \
                 box is nearer than the best value so far (rule K1); {}. The boxes assume the \
                 params stay within their declared ranges.",
                plan.leaves.len(),
                if plan.exact {
                    "every skipped operand is exact on its side, so values are unchanged"
                } else {
                    "not every skipped operand is proven exact there: values are distance bounds"
                }
            ));
            skip::guarded_sdf(&types, SDF_NAME, scene.dim, plan, &parts)
        }
    };
    let color = color
        .map(|body| lower::lower_body(&env, COLOR_NAME, body))
        .transpose()?;
    let sdf = module.functions.append(sdf, Span::UNDEFINED);
    let color = color.map(|c| module.functions.append(c, Span::UNDEFINED));

    match stage {
        Stage::Compute => entry::compute(&mut module, &types, sdf, scene.dim),
        Stage::Vertex => entry::vertex(&mut module, &types),
        Stage::Fragment => {
            // WGSL's framebuffer y points down, GL's `gl_FragCoord.y` up.
            let y_down = options.target == Target::Wgsl;
            entry::fragment(
                &mut module,
                &types,
                sdf,
                color,
                scene.dim,
                y_down,
                scene.bounds,
            )
        }
    }
    // The defaults are the framing `sdfc render` uses, so a host that keeps them draws
    // what `render` draws.
    let camera = crate::look::frame_camera(scene);
    Ok((
        module,
        Layout {
            params: layout,
            param_index,
            params_size,
            camera,
            dim: scene.dim,
            bounds: scene.bounds,
            unused: scene
                .params
                .iter()
                .zip(&used)
                .filter(|(_, u)| !**u)
                .map(|(p, _)| p.name.clone())
                .collect(),
            skip: skip_note,
            roll: roll_note,
        },
    ))
}

fn has_global(module: &Module, name: &str) -> bool {
    module
        .global_variables
        .iter()
        .any(|(_, g)| g.name.as_deref() == Some(name))
}

fn fmt_num(x: f64) -> String {
    format!("{}", x as f32)
}

fn fmt_vec(v: &[f64]) -> String {
    if v.len() == 1 {
        return fmt_num(v[0]);
    }
    let parts: Vec<String> = v.iter().map(|&x| fmt_num(x)).collect();
    format!("({})", parts.join(", "))
}

/// What a `Frame` member means for a scene of dimension `dim`.
pub(crate) fn frame_meaning(name: &str, dim: usize) -> String {
    match (name, dim) {
        ("resolution", _) => "framebuffer size in device pixels (not CSS pixels)".to_string(),
        ("fov", 2) => "unused by 2D scenes".to_string(),
        ("fov", _) => format!(
            "vertical field of view in degrees, clamped to [{}, {}]",
            crate::look::FOV_RANGE.0,
            crate::look::FOV_RANGE.1
        ),
        ("eye", 2) => "xy: the view's centre, z unused".to_string(),
        ("eye", _) => "camera position".to_string(),
        (_, 2) => "xy: half the width and height of the region shown (widened to the \
                   viewport's aspect), z unused"
            .to_string(),
        _ => "point the camera looks at".to_string(),
    }
}

/// Maps a global's name to its GLSL block name.
type GlslNames<'a> = dyn Fn(&str) -> Option<String> + 'a;

/// The comment at the top of the output. `glsl_names` maps a global's name to the name
/// the GLSL writer gave its uniform block instance.
fn header(
    module: &Module,
    layout: &Layout,
    options: &Options,
    glsl_names: Option<&GlslNames>,
) -> String {
    let mut h = String::new();
    let stage = match options.stage {
        Stage::Fragment => "fragment",
        Stage::Vertex => "vertex",
        Stage::Compute => "compute",
    };
    let entry = match options.stage {
        Stage::Fragment => entry::FRAGMENT_ENTRY,
        Stage::Vertex => entry::VERTEX_ENTRY,
        Stage::Compute => entry::COMPUTE_ENTRY,
    };
    let entry = if glsl_names.is_some() { "main" } else { entry };
    let _ = writeln!(
        h,
        "// Generated by sdfc: {stage} stage, entry point `{entry}`."
    );
    let glsl_name = |global: &str| {
        glsl_names
            .and_then(|f| f(global))
            .map(|n| format!(", GLSL block `{n}`"))
            .unwrap_or_default()
    };
    let mut any = false;
    if has_global(module, "params") {
        any = true;
        let _ = writeln!(
            h,
            "// uniform struct Params at @group(0) @binding(0), {} bytes{}:",
            layout.params_size,
            glsl_name("params")
        );
        for (line, offset) in &layout.params {
            let _ = writeln!(h, "//   offset {offset:>3}: {line}");
        }
    }
    if has_global(module, "frame") {
        any = true;
        let c = &layout.camera;
        let _ = writeln!(
            h,
            "// uniform struct Frame at @group(0) @binding(1), {} bytes{}:",
            entry::FRAME_SIZE,
            glsl_name("frame")
        );
        for (name, ty, offset) in entry::FRAME_FIELDS {
            let default = match (name, layout.dim) {
                ("resolution", _) | ("fov", 2) => String::new(),
                ("fov", _) => format!(", default {}", fmt_num(c.fov)),
                ("eye", 2) => format!(", default {}", fmt_vec(&c.eye[..2])),
                ("eye", _) => format!(", default {}", fmt_vec(&c.eye)),
                (_, 2) => format!(", default {}", fmt_vec(&c.target[..2])),
                _ => format!(", default {}", fmt_vec(&c.target)),
            };
            let note = format!("{}{default}", frame_meaning(name, layout.dim));
            let _ = writeln!(h, "//   offset {offset:>3}: {name}: {ty} ({note})");
        }
    }
    if has_global(module, "points") {
        any = true;
        let _ = writeln!(
            h,
            "// storage buffer points at @group(0) @binding(1): array<vec4<f32>>, read (the point in xyz, or xy in 2D){}",
            glsl_name("points")
        );
        let _ = writeln!(
            h,
            "// storage buffer distances at @group(0) @binding(2): array<f32>, written (one distance per point){}",
            glsl_name("distances")
        );
        let _ = writeln!(h, "// dispatch ceil(n / 64) workgroups for n points");
    }
    if !any {
        let _ = writeln!(h, "// no uniforms or buffers");
    }
    if !layout.unused.is_empty() && options.stage != Stage::Vertex {
        let _ = writeln!(
            h,
            "// params this shader does not read (no slot; later offsets leave no room): {}",
            layout.unused.join(", ")
        );
    }
    if options.stage != Stage::Compute {
        let _ = writeln!(
            h,
            "// draw: 3 vertices as a triangle list, no vertex buffers or attributes (`vs_main` makes a full-screen triangle from the vertex index)"
        );
    }
    if options.stage == Stage::Fragment {
        let _ = writeln!(
            h,
            "// output: rgba at location 0, alpha 1, {}: render into a unorm target, not an sRGB one",
            if layout.dim == 3 {
                format!("already gamma-encoded (c^(1/{}))", crate::look::GAMMA)
            } else {
                "display values as written".to_string()
            }
        );
        match layout.bounds {
            Some(b) if layout.dim == 3 => {
                let _ = writeln!(
                    h,
                    "// bounds: {} to {}: rays are clipped to this box, and the default camera frames it",
                    fmt_vec(&b.min),
                    fmt_vec(&b.max)
                );
            }
            Some(b) => {
                let _ = writeln!(
                    h,
                    "// bounds: {} to {}: the default region shown",
                    fmt_vec(&b.min[..2]),
                    fmt_vec(&b.max[..2])
                );
            }
            None => {}
        }
    }
    if let Some(note) = &layout.skip {
        let _ = writeln!(h, "// {note}");
    }
    if let Some(note) = &layout.roll {
        let _ = writeln!(h, "// {note}");
    }
    if options.stage == Stage::Fragment && layout.dim == 2 {
        let _ = writeln!(
            h,
            "// 2D view: outside warm, inside cool, isolines every 1/{} of the view's longer side, the zero contour white",
            crate::look::ISOLINES
        );
    } else if options.stage == Stage::Fragment {
        let _ = writeln!(
            h,
            "// sphere tracing: at most {} steps, hit when |d| < {}, miss past t = {} (or the bounds box)",
            entry::MAX_STEPS,
            entry::HIT_EPSILON,
            entry::MAX_DISTANCE
        );
    }
    h
}

fn write_glsl(
    module: &Module,
    info: &naga::valid::ModuleInfo,
    layout: &Layout,
    options: &Options,
) -> Result<(String, std::collections::HashMap<String, String>), CodegenError> {
    use naga::back::glsl;
    let (version, shader_stage, entry_point) = match options.stage {
        Stage::Fragment => (
            glsl::Version::new_gles(300),
            naga::ShaderStage::Fragment,
            entry::FRAGMENT_ENTRY,
        ),
        Stage::Vertex => (
            glsl::Version::new_gles(300),
            naga::ShaderStage::Vertex,
            entry::VERTEX_ENTRY,
        ),
        Stage::Compute => (
            glsl::Version::Desktop(450),
            naga::ShaderStage::Compute,
            entry::COMPUTE_ENTRY,
        ),
    };
    let mut binding_map = glsl::BindingMap::default();
    for binding in 0..3u8 {
        binding_map.insert(
            ResourceBinding {
                group: 0,
                binding: u32::from(binding),
            },
            binding,
        );
    }
    // The output is for GL itself (WebGL 2, desktop GL), not for wgpu's GL backend, so
    // clip space stays GL's: no y flip or depth remap in the vertex shader.
    let glsl_options = glsl::Options {
        version,
        binding_map,
        writer_flags: glsl::WriterFlags::empty(),
        ..glsl::Options::default()
    };
    let pipeline = glsl::PipelineOptions {
        shader_stage,
        entry_point: entry_point.to_string(),
        multiview: None,
    };
    let backend = |e: glsl::Error| CodegenError::Backend {
        target: "GLSL",
        message: error_chain(&e),
    };
    let mut text = String::new();
    let reflection = glsl::Writer::new(
        &mut text,
        module,
        info,
        &glsl_options,
        &pipeline,
        naga::proc::BoundsCheckPolicies::default(),
    )
    .map_err(backend)?
    .write()
    .map_err(backend)?;
    let instance = |name: &str| -> Option<String> {
        let (handle, _) = module
            .global_variables
            .iter()
            .find(|(_, g)| g.name.as_deref() == Some(name))?;
        reflection.uniforms.get(&handle).cloned()
    };
    let header = header(module, layout, options, Some(&instance));
    // `#version` must stay the first line (GLSL ES 3.00 drivers insist), so the header
    // follows it.
    let (first, rest) = text.split_once('\n').unwrap_or((text.as_str(), ""));
    let blocks = ["params", "frame", "points", "distances"]
        .into_iter()
        .filter_map(|g| Some((g.to_string(), instance(g)?)))
        .collect();
    Ok((format!("{first}\n{header}{rest}"), blocks))
}
