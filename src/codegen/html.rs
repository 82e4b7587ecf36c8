//! `sdfc export --html`: one self-contained page (nothing is fetched) that draws the scene's
//! WGSL shaders with WebGPU where the browser has it, and its GLSL ES shaders with WebGL2
//! otherwise, bound only through the shaders' [`super::layout`]s: orbit and
//! zoom with the mouse (pan and zoom in 2D), a slider per param within its declared range, a
//! param called `time` following the clock, and a panel with the scene's facts and lint
//! findings. At its defaults the page draws what `sdfc render` draws.
//!
//! Opened as `page.html#readback=WxH`, the page draws one frame at the defaults into a
//! `W` x `H` canvas and resolves the promise `window.sdfcReadback` with
//! `{ api, png, ms, why }` (the API used, the canvas as a PNG data URL, the milliseconds from
//! the script's start to the read-back, why WebGPU was not used) or `{ api: null, error }`;
//! `#readback=WxH&api=webgl2` (or `webgpu`) forces one API, with no fallback.
//! The script is `page.js`, beside this file.

use super::{compile_with, CodegenError, Extras, Options, Stage, Target};
use crate::ir::Scene;

/// Text made safe inside HTML elements.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JSON made safe inside a `<script>` element.
fn script_json(s: &str) -> String {
    s.replace("</", "<\\/")
}

/// The page for a scene: `title` names it, `panel` holds the lines of facts and findings.
pub fn html(scene: &Scene, title: &str, panel: &[String]) -> Result<String, CodegenError> {
    html_with(scene, title, panel, &Extras::default())
}

/// [`html`] with the shaders compiled with [`Extras`].
pub fn html_with(
    scene: &Scene,
    title: &str,
    panel: &[String],
    extras: &Extras,
) -> Result<String, CodegenError> {
    let shader = |target, stage| compile_with(scene, &Options { target, stage }, extras);
    let fs = shader(Target::Glsl, Stage::Fragment)?;
    let vs = shader(Target::Glsl, Stage::Vertex)?;
    let fs_wgsl = shader(Target::Wgsl, Stage::Fragment)?;
    let vs_wgsl = shader(Target::Wgsl, Stage::Vertex)?;
    let layouts = serde_json::json!({
        "glsl": fs.layout,
        "wgsl": fs_wgsl.layout,
        "wgsl_vertex": vs_wgsl.layout,
    });
    let layouts = serde_json::to_string(&layouts).map_err(|e| CodegenError::Backend {
        target: "HTML",
        message: e.to_string(),
    })?;
    let panel: String = panel
        .iter()
        .map(|l| format!("<li>{}</li>\n", escape(l)))
        .collect();
    let mut page = String::with_capacity(2 * (fs.code.len() + fs_wgsl.code.len()) + 16384);
    page.push_str(PAGE_HEAD);
    page = page.replace("{{TITLE}}", &escape(title));
    page.push_str(&format!(
        "<ul id=\"facts\">\n{panel}</ul>\n</div>\n\
         <script id=\"vs-glsl\" type=\"x-shader/x-vertex\">\n{}</script>\n\
         <script id=\"fs-glsl\" type=\"x-shader/x-fragment\">\n{}</script>\n\
         <script id=\"vs-wgsl\" type=\"text/wgsl\">\n{}</script>\n\
         <script id=\"fs-wgsl\" type=\"text/wgsl\">\n{}</script>\n\
         <script>\nconst LAYOUTS = {};\n{PAGE_SCRIPT}</script>\n</body>\n</html>\n",
        escape_script(&vs.code),
        escape_script(&fs.code),
        escape_script(&vs_wgsl.code),
        escape_script(&fs_wgsl.code),
        script_json(&layouts)
    ));
    Ok(page)
}

/// Shader text inside a `<script>` element: only `</` could end it early.
fn escape_script(code: &str) -> String {
    code.replace("</", "< /")
}

const PAGE_HEAD: &str = r#"<!doctype html>
<html>
<head>
<meta charset="utf-8">
<title>{{TITLE}}</title>
<style>
body { margin: 0; display: flex; font: 13px sans-serif; background: #222; color: #ddd; }
#view { width: 70vw; height: 100vh; display: block; cursor: grab; }
#side { width: 30vw; height: 100vh; overflow: auto; padding: 8px; box-sizing: border-box; }
#side label { display: block; margin: 4px 0; }
#side input[type=range] { width: 100%; }
#facts li { margin: 4px 0; white-space: pre-wrap; }
#error { color: #f88; white-space: pre-wrap; }
</style>
</head>
<body>
<canvas id="view"></canvas>
<div id="side">
<h3>{{TITLE}}</h3>
<div id="api"></div>
<div id="error"></div>
<div id="params"></div>
<label><input type="checkbox" id="animate" checked> time runs</label>
<p>Drag to orbit (2D: pan), wheel to zoom, double-click to reset.</p>
<pre id="readback"></pre>
<h4>Facts and findings</h4>
"#;

const PAGE_SCRIPT: &str = include_str!("page.js");
