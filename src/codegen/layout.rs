//! The machine-readable description of a compiled shader: everything a host program needs to
//! bind and fill its buffers and draw it, without reading the code (`sdfc compile --layout`,
//! [`super::Output::layout`]). The header comment says the same in words.

use serde::Serialize;

use super::entry;
use crate::ir::Scene;

/// How a host uses one compiled shader.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShaderLayout {
    /// `"wgsl"` or `"glsl"`.
    pub target: &'static str,
    /// `"fragment"`, `"vertex"` or `"compute"`.
    pub stage: &'static str,
    /// The entry point's name (`main` in GLSL).
    pub entry_point: &'static str,
    /// The GLSL `#version` (`"300 es"` or `"450"`); `None` for WGSL.
    pub glsl_version: Option<&'static str>,
    /// `2` or `3`.
    pub dim: usize,
    /// The uniform and storage buffers this shader declares.
    pub buffers: Vec<Buffer>,
    /// Every `param` of the scene, in declaration order, with its slot in `Params` (a param
    /// this shader does not read has none, and the later offsets leave no room for it).
    pub params: Vec<Param>,
    /// The `Frame` uniform's members (fragment stage only).
    pub frame: Vec<FrameField>,
    /// The `Frame` values that reproduce `sdfc render` (fragment stage only).
    pub defaults: Option<FrameDefaults>,
    /// The scene's bounds: the box the default framing shows and the tracer clips rays to.
    pub bounds: Option<Bounds>,
    /// How to run the shader.
    pub invocation: Invocation,
    /// What the fragment stage writes (fragment stage only).
    pub output: Option<ColorOutput>,
    /// The sphere tracer's settings (3D fragment stage only).
    pub tracing: Option<Tracing>,
}

/// One buffer binding.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Buffer {
    /// The WGSL global's name (`params`, `frame`, `points`, `distances`).
    pub name: &'static str,
    /// The WGSL struct's name (`Params`, `Frame`), or the element type of a storage array.
    pub ty: &'static str,
    /// `"uniform"` or `"storage"`.
    pub kind: &'static str,
    /// `"read"` or `"read_write"` for storage buffers.
    pub access: Option<&'static str>,
    pub group: u32,
    /// The binding number (WGSL); GLSL ES has none, so WebGL binds by `glsl_block`.
    pub binding: u32,
    /// Size in bytes (std140 / WGSL uniform layout); `None` for runtime-sized arrays.
    pub size: Option<u32>,
    /// The GLSL uniform or storage block's name, which changes with the scene (GLSL only).
    pub glsl_block: Option<String>,
}

/// One `param`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Param {
    pub name: String,
    /// `f32`, `vec2<f32>`, ...
    pub ty: &'static str,
    /// Whether this shader reads it (only those have a slot).
    pub used: bool,
    /// Byte offset in `Params`.
    pub offset: Option<u32>,
    /// Bytes the value occupies (4 per component).
    pub size: u32,
    pub default: Vec<f32>,
    /// The declared range, applying to every component.
    pub range: Option<[f32; 2]>,
}

/// One member of `Frame`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameField {
    pub name: &'static str,
    pub ty: &'static str,
    pub offset: u32,
    /// What the value means (for this scene's dimension).
    pub meaning: String,
}

/// The `Frame` values `sdfc render` uses (resolution aside), as the f32 the buffer holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameDefaults {
    pub fov: f32,
    pub eye: [f32; 3],
    pub look_at: [f32; 3],
    /// Where the defaults come from: `"scene camera"`, `"framing of the bounds"`,
    /// `"fallback camera"`, `"2D region of the bounds"` or `"fallback 2D region"`.
    pub source: &'static str,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Bounds {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

/// A draw or a dispatch.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Invocation {
    /// `"draw"` (vertex and fragment stages) or `"dispatch"` (compute).
    pub kind: &'static str,
    /// Vertices of one draw: a full-screen triangle made from the vertex index alone.
    pub vertices: Option<u32>,
    /// `"triangle-list"`.
    pub topology: Option<&'static str>,
    /// Vertex buffers or attributes the draw needs: none.
    pub vertex_buffers: Option<u32>,
    /// The compute workgroup size: dispatch `ceil(n / 64)` workgroups for `n` points.
    pub workgroup_size: Option<[u32; 3]>,
}

/// What the fragment stage writes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ColorOutput {
    /// `@location(0)` (WGSL) / the one `out vec4` (GLSL).
    pub location: u32,
    /// `"rgba"`, alpha always 1.
    pub channels: &'static str,
    /// The colours are already display-encoded (3D: `c^(1/gamma)`; 2D: written as they
    /// are): render into a plain unorm target, not an sRGB one, or they are encoded twice.
    pub encoding: &'static str,
    /// The gamma 3D colours are encoded with.
    pub gamma: Option<f32>,
    /// `resolution` is the framebuffer's size in device pixels (CSS size times the device
    /// pixel ratio in a browser); `frag_coord` is in the same pixels.
    pub resolution_units: &'static str,
    /// Whether framebuffer y points down in this target (WGSL) or up (GLSL); the shader
    /// accounts for it, so the picture is upright in both.
    pub y_down: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tracing {
    pub max_steps: u32,
    pub hit_epsilon: f32,
    pub max_distance: f32,
}

pub(crate) fn stage_name(stage: super::Stage) -> &'static str {
    match stage {
        super::Stage::Fragment => "fragment",
        super::Stage::Vertex => "vertex",
        super::Stage::Compute => "compute",
    }
}

/// Where the default `Frame` values come from.
fn defaults_source(scene: &Scene) -> &'static str {
    let finite = scene
        .bounds
        .is_some_and(|b| b.min.iter().chain(&b.max).all(|x| x.is_finite()));
    match (scene.dim, scene.camera.is_some(), finite) {
        (2, _, true) => "2D region of the bounds",
        (2, _, false) => "fallback 2D region",
        (_, true, _) => "scene camera",
        (_, false, true) => "framing of the bounds",
        _ => "fallback camera",
    }
}

/// The layout of one output. `glsl_block` maps a global's name to its GLSL block name.
pub(crate) fn describe(
    scene: &Scene,
    options: &super::Options,
    live: &[(usize, u32)],
    params_size: u32,
    has: &dyn Fn(&str) -> bool,
    glsl_block: &dyn Fn(&str) -> Option<String>,
) -> ShaderLayout {
    use super::{Stage, Target};
    let glsl = options.target == Target::Glsl;
    let stage = options.stage;
    let block = |name: &str| if glsl { glsl_block(name) } else { None };
    let mut buffers = Vec::new();
    if has("params") {
        buffers.push(Buffer {
            name: "params",
            ty: "Params",
            kind: "uniform",
            access: None,
            group: 0,
            binding: 0,
            size: Some(params_size),
            glsl_block: block("params"),
        });
    }
    if has("frame") {
        buffers.push(Buffer {
            name: "frame",
            ty: "Frame",
            kind: "uniform",
            access: None,
            group: 0,
            binding: 1,
            size: Some(entry::FRAME_SIZE),
            glsl_block: block("frame"),
        });
    }
    if has("points") {
        buffers.push(Buffer {
            name: "points",
            ty: "array<vec4<f32>>",
            kind: "storage",
            access: Some("read"),
            group: 0,
            binding: 1,
            size: None,
            glsl_block: block("points"),
        });
        buffers.push(Buffer {
            name: "distances",
            ty: "array<f32>",
            kind: "storage",
            access: Some("read_write"),
            group: 0,
            binding: 2,
            size: None,
            glsl_block: block("distances"),
        });
    }
    let params = scene
        .params
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let offset = live
                .iter()
                .find(|(k, _)| *k == i && has("params"))
                .map(|(_, o)| *o);
            let width = p.ty.width();
            Param {
                name: p.name.clone(),
                ty: super::wgsl_type(p.ty),
                used: offset.is_some(),
                offset,
                size: 4 * width as u32,
                default: p.default[..width].iter().map(|&x| x as f32).collect(),
                range: p.range.map(|(lo, hi)| [lo as f32, hi as f32]),
            }
        })
        .collect();
    let fragment = stage == Stage::Fragment;
    let camera = crate::look::frame_camera(scene);
    let frame = if fragment {
        entry::FRAME_FIELDS
            .iter()
            .map(|&(name, ty, offset)| FrameField {
                name,
                ty,
                offset,
                meaning: super::frame_meaning(name, scene.dim),
            })
            .collect()
    } else {
        Vec::new()
    };
    let defaults = fragment.then(|| FrameDefaults {
        fov: camera.fov as f32,
        eye: camera.eye.map(|x| x as f32),
        look_at: camera.target.map(|x| x as f32),
        source: defaults_source(scene),
    });
    let invocation = match stage {
        Stage::Compute => Invocation {
            kind: "dispatch",
            vertices: None,
            topology: None,
            vertex_buffers: None,
            workgroup_size: Some([64, 1, 1]),
        },
        _ => Invocation {
            kind: "draw",
            vertices: Some(3),
            topology: Some("triangle-list"),
            vertex_buffers: Some(0),
            workgroup_size: None,
        },
    };
    let output = fragment.then(|| ColorOutput {
        location: 0,
        channels: "rgba",
        encoding: if scene.dim == 3 {
            "display-encoded (gamma); use a unorm target, not sRGB"
        } else {
            "display values as written; use a unorm target, not sRGB"
        },
        gamma: (scene.dim == 3).then_some(crate::look::GAMMA as f32),
        resolution_units: "device pixels",
        y_down: !glsl,
    });
    let tracing = (fragment && scene.dim == 3).then_some(Tracing {
        max_steps: entry::MAX_STEPS,
        hit_epsilon: entry::HIT_EPSILON,
        max_distance: entry::MAX_DISTANCE,
    });
    ShaderLayout {
        target: if glsl { "glsl" } else { "wgsl" },
        stage: stage_name(stage),
        entry_point: match (glsl, stage) {
            (true, _) => "main",
            (false, Stage::Fragment) => entry::FRAGMENT_ENTRY,
            (false, Stage::Vertex) => entry::VERTEX_ENTRY,
            (false, Stage::Compute) => entry::COMPUTE_ENTRY,
        },
        glsl_version: match (glsl, stage) {
            (false, _) => None,
            (true, Stage::Compute) => Some("450"),
            (true, _) => Some("300 es"),
        },
        dim: scene.dim,
        buffers,
        params,
        frame,
        defaults,
        bounds: scene.bounds.map(|b| Bounds {
            min: b.min.map(|x| x as f32),
            max: b.max.map(|x| x as f32),
        }),
        invocation,
        output,
        tracing,
    }
}
