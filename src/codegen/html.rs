//! `sdfc export --html`: one self-contained page (nothing is fetched) that draws the scene's
//! GLSL ES shaders on a WebGL2 canvas, driven by the shader's [`super::layout`]: orbit and
//! zoom with the mouse (pan and zoom in 2D), a slider per param within its declared range, a
//! param called `time` following the clock, and a panel with the scene's facts and lint
//! findings. At its defaults the page draws what `sdfc render` draws.
//!
//! Opened as `page.html#readback=WxH`, the page draws one frame at the defaults into a
//! `W` x `H` canvas and writes the canvas as a PNG data URL into `<pre id="readback">`, so
//! a headless browser's DOM dump carries the picture.

use super::{compile, CodegenError, Options, Stage, Target};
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
    let glsl = |stage| {
        compile(
            scene,
            &Options {
                target: Target::Glsl,
                stage,
            },
        )
    };
    let fs = glsl(Stage::Fragment)?;
    let vs = glsl(Stage::Vertex)?;
    let layout = serde_json::to_string(&fs.layout).map_err(|e| CodegenError::Backend {
        target: "HTML",
        message: e.to_string(),
    })?;
    let panel: String = panel
        .iter()
        .map(|l| format!("<li>{}</li>\n", escape(l)))
        .collect();
    let mut page = String::with_capacity(fs.code.len() + 8192);
    page.push_str(PAGE_HEAD);
    page = page.replace("{{TITLE}}", &escape(title));
    page.push_str(&format!(
        "<ul id=\"facts\">\n{panel}</ul>\n</div>\n\
         <script id=\"vs\" type=\"x-shader/x-vertex\">\n{}</script>\n\
         <script id=\"fs\" type=\"x-shader/x-fragment\">\n{}</script>\n\
         <script>\nconst LAYOUT = {};\n{PAGE_SCRIPT}</script>\n</body>\n</html>\n",
        escape_script(&vs.code),
        escape_script(&fs.code),
        script_json(&layout)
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
<div id="error"></div>
<div id="params"></div>
<label><input type="checkbox" id="animate" checked> time runs</label>
<p>Drag to orbit (2D: pan), wheel to zoom, double-click to reset.</p>
<pre id="readback"></pre>
<h4>Facts and findings</h4>
"#;

const PAGE_SCRIPT: &str = r#"(function () {
  const canvas = document.getElementById('view');
  const errors = document.getElementById('error');
  const hash = /#readback=(\d+)x(\d+)/.exec(location.hash);
  const gl = canvas.getContext('webgl2', { antialias: false, preserveDrawingBuffer: true });
  if (!gl) { errors.textContent = 'This page needs WebGL2.'; return; }
  function shader(type, id) {
    const s = gl.createShader(type);
    gl.shaderSource(s, document.getElementById(id).textContent.trim());
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(id + ': ' + gl.getShaderInfoLog(s));
    return s;
  }
  let program;
  try {
    program = gl.createProgram();
    gl.attachShader(program, shader(gl.VERTEX_SHADER, 'vs'));
    gl.attachShader(program, shader(gl.FRAGMENT_SHADER, 'fs'));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
  } catch (e) {
    errors.textContent = String(e);
    if (hash) document.getElementById('readback').textContent = 'error: ' + e;
    return;
  }
  gl.useProgram(program);
  // Uniform blocks are bound by their GLSL names, which the layout gives.
  const buffers = {};
  for (const b of LAYOUT.buffers) {
    if (b.kind !== 'uniform' || !b.glsl_block) continue;
    const index = gl.getUniformBlockIndex(program, b.glsl_block);
    if (index === gl.INVALID_INDEX) continue;
    gl.uniformBlockBinding(program, index, b.binding);
    const buf = gl.createBuffer();
    gl.bindBuffer(gl.UNIFORM_BUFFER, buf);
    gl.bufferData(gl.UNIFORM_BUFFER, b.size, gl.DYNAMIC_DRAW);
    gl.bindBufferBase(gl.UNIFORM_BUFFER, b.binding, buf);
    buffers[b.name] = { buf: buf, data: new Float32Array(b.size / 4) };
  }
  const d = LAYOUT.defaults;
  const is3d = LAYOUT.dim === 3;
  const values = {};
  const panel = document.getElementById('params');
  for (const p of LAYOUT.params) {
    values[p.name] = p.default.slice();
    if (!p.used) continue;
    for (let k = 0; k < p.default.length; k++) {
      const label = document.createElement('label');
      const name = p.default.length > 1 ? p.name + '.' + 'xyzw'[k] : p.name;
      const lo = p.range ? p.range[0] : Math.min(p.default[k] - 1, 2 * p.default[k] - 1, -1);
      const hi = p.range ? p.range[1] : Math.max(p.default[k] + 1, 2 * p.default[k] + 1, 1);
      const input = document.createElement('input');
      input.type = 'range'; input.min = lo; input.max = hi; input.step = (hi - lo) / 1000;
      input.value = p.default[k];
      const out = document.createElement('span');
      out.textContent = ' ' + p.default[k];
      input.addEventListener('input', function () {
        values[p.name][k] = parseFloat(input.value);
        out.textContent = ' ' + input.value;
        if (p.name === 'time') document.getElementById('animate').checked = false;
        dirty = true;
      });
      label.textContent = name + (p.range ? '' : ' (no declared range)');
      label.appendChild(out);
      label.appendChild(input);
      panel.appendChild(label);
    }
  }
  // The view: the default camera orbited about its target (3D), or the region panned (2D).
  let view;
  function reset() {
    const off = [d.eye[0] - d.look_at[0], d.eye[1] - d.look_at[1], d.eye[2] - d.look_at[2]];
    const r = Math.hypot(off[0], off[1], off[2]);
    view = { zoom: 1, yaw: Math.atan2(off[0], off[2]),
             pitch: Math.asin(Math.max(-1, Math.min(1, off[1] / Math.max(r, 1e-30)))),
             r: r, pan: [0, 0], moved: false };
  }
  reset();
  function frameValues() {
    if (!view.moved) return { eye: d.eye, look_at: d.look_at };
    if (!is3d) {
      return { eye: [d.eye[0] + view.pan[0], d.eye[1] + view.pan[1], 0],
               look_at: [d.look_at[0] * view.zoom, d.look_at[1] * view.zoom, 0] };
    }
    const r = view.r * view.zoom, c = Math.cos(view.pitch);
    return { eye: [d.look_at[0] + r * c * Math.sin(view.yaw), d.look_at[1] + r * Math.sin(view.pitch),
                   d.look_at[2] + r * c * Math.cos(view.yaw)], look_at: d.look_at };
  }
  let dirty = true;
  const start = performance.now();
  function draw(now) {
    const animate = document.getElementById('animate').checked && !hash;
    const timeParam = LAYOUT.params.find(function (p) { return p.name === 'time' && p.used && p.ty === 'f32'; });
    if (animate && timeParam) {
      const t = (now - start) / 1000;
      const lo = timeParam.range ? timeParam.range[0] : 0;
      const span = timeParam.range ? timeParam.range[1] - lo : 0;
      values.time[0] = span > 0 ? lo + (t % span) : t;
      dirty = true;
    }
    if (!dirty) return;
    dirty = false;
    if (!hash) {
      const dpr = window.devicePixelRatio || 1;
      canvas.width = Math.max(1, Math.round(canvas.clientWidth * dpr));
      canvas.height = Math.max(1, Math.round(canvas.clientHeight * dpr));
    }
    gl.viewport(0, 0, canvas.width, canvas.height);
    if (buffers.frame) {
      const f = buffers.frame.data, v = frameValues();
      f[0] = canvas.width; f[1] = canvas.height; f[2] = d.fov;
      f.set(v.eye, 4); f.set(v.look_at, 8);
      gl.bindBuffer(gl.UNIFORM_BUFFER, buffers.frame.buf);
      gl.bufferSubData(gl.UNIFORM_BUFFER, 0, f);
    }
    if (buffers.params) {
      const f = buffers.params.data;
      for (const p of LAYOUT.params) if (p.used) f.set(values[p.name], p.offset / 4);
      gl.bindBuffer(gl.UNIFORM_BUFFER, buffers.params.buf);
      gl.bufferSubData(gl.UNIFORM_BUFFER, 0, f);
    }
    gl.drawArrays(gl.TRIANGLES, 0, LAYOUT.invocation.vertices);
  }
  if (hash) {
    canvas.style.width = hash[1] + 'px'; canvas.style.height = hash[2] + 'px';
    canvas.width = parseInt(hash[1], 10); canvas.height = parseInt(hash[2], 10);
    draw(start);
    document.getElementById('readback').textContent = canvas.toDataURL('image/png');
    return;
  }
  let drag = null;
  canvas.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY]; });
  window.addEventListener('mouseup', function () { drag = null; });
  window.addEventListener('mousemove', function (e) {
    if (!drag) return;
    const dx = e.clientX - drag[0], dy = e.clientY - drag[1];
    drag = [e.clientX, e.clientY];
    if (is3d) {
      view.yaw -= dx * 0.01;
      view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + dy * 0.01));
    } else {
      const px = 2 * Math.max(d.look_at[0], d.look_at[1]) * view.zoom / Math.min(canvas.clientWidth, canvas.clientHeight);
      view.pan[0] -= dx * px; view.pan[1] += dy * px;
    }
    view.moved = true; dirty = true;
  });
  canvas.addEventListener('wheel', function (e) {
    e.preventDefault();
    view.zoom *= Math.exp(e.deltaY * 0.001);
    view.moved = true; dirty = true;
  }, { passive: false });
  canvas.addEventListener('dblclick', function () { reset(); dirty = true; });
  window.addEventListener('resize', function () { dirty = true; });
  (function loop(now) { draw(now); requestAnimationFrame(loop); })(start);
})();
"#;
