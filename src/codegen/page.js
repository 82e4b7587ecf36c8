(function () {
  // Filled in by sdfc: LAYOUTS.glsl and LAYOUTS.wgsl describe the fragment shaders,
  // LAYOUTS.wgsl_vertex the WGSL vertex stage; the shader texts are in the <script> elements.
  let canvas = document.getElementById('view');
  const errors = document.getElementById('error');
  const apiLine = document.getElementById('api');
  const hash = /readback=(\d+)x(\d+)/.exec(location.hash);
  const wanted = (/api=(webgl2|webgpu)/.exec(location.hash) || [])[1] || 'auto';
  const text = function (id) { return document.getElementById(id).textContent.trim(); };
  const L = LAYOUTS.glsl;
  const d = L.defaults;
  const is3d = L.dim === 3;

  // The uniform buffers' bytes, placed only by the layout's offsets.
  function fillBuffers(layout, values, frame, width, height) {
    const out = {};
    for (const b of layout.buffers) {
      if (b.kind !== 'uniform') continue;
      const f = new Float32Array(b.size / 4);
      if (b.name === 'frame') {
        for (const m of layout.frame) {
          const v = m.name === 'resolution' ? [width, height] : m.name === 'fov' ? [frame.fov] : frame[m.name];
          f.set(v, m.offset / 4);
        }
      } else if (b.name === 'params') {
        for (const p of layout.params) if (p.used) f.set(values[p.name], p.offset / 4);
      }
      out[b.name] = f;
    }
    return out;
  }

  // WebGL2: GLSL ES has no binding numbers, so each block is bound by its name in the layout.
  function webgl2(canvas) {
    const gl = canvas.getContext('webgl2', { antialias: false, preserveDrawingBuffer: true });
    if (!gl) throw new Error('this browser has no WebGL2');
    function shader(type, id) {
      const s = gl.createShader(type);
      gl.shaderSource(s, text(id));
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(id + ': ' + gl.getShaderInfoLog(s));
      return s;
    }
    const program = gl.createProgram();
    gl.attachShader(program, shader(gl.VERTEX_SHADER, 'vs-glsl'));
    gl.attachShader(program, shader(gl.FRAGMENT_SHADER, 'fs-glsl'));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
    gl.useProgram(program);
    const buffers = {};
    for (const b of L.buffers) {
      if (b.kind !== 'uniform' || !b.glsl_block) continue;
      const index = gl.getUniformBlockIndex(program, b.glsl_block);
      if (index === gl.INVALID_INDEX) continue;
      gl.uniformBlockBinding(program, index, b.binding);
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.UNIFORM_BUFFER, buf);
      gl.bufferData(gl.UNIFORM_BUFFER, b.size, gl.DYNAMIC_DRAW);
      gl.bindBufferBase(gl.UNIFORM_BUFFER, b.binding, buf);
      buffers[b.name] = buf;
    }
    return {
      api: 'webgl2',
      draw: function (values, frame) {
        gl.viewport(0, 0, canvas.width, canvas.height);
        const data = fillBuffers(L, values, frame, canvas.width, canvas.height);
        for (const name in buffers) {
          gl.bindBuffer(gl.UNIFORM_BUFFER, buffers[name]);
          gl.bufferSubData(gl.UNIFORM_BUFFER, 0, data[name]);
        }
        gl.drawArrays(gl.TRIANGLES, 0, L.invocation.vertices);
      },
    };
  }

  // WebGPU: the WGSL shaders, bound at the layout's group and binding.
  async function webgpu(canvas) {
    if (!navigator.gpu) throw new Error('this browser has no WebGPU');
    const adapter = await navigator.gpu.requestAdapter();
    if (!adapter) throw new Error('WebGPU found no adapter');
    const device = await adapter.requestDevice();
    const W = LAYOUTS.wgsl;
    async function module(id) {
      const m = device.createShaderModule({ code: text(id) });
      const info = await m.getCompilationInfo();
      const bad = info.messages.filter(function (x) { return x.type === 'error'; });
      if (bad.length) throw new Error(id + ': ' + bad.map(function (x) { return x.lineNum + ':' + x.linePos + ': ' + x.message; }).join('\n'));
      return m;
    }
    const vs = await module('vs-wgsl');
    const fs = await module('fs-wgsl');
    const uniforms = W.buffers.filter(function (b) { return b.kind === 'uniform'; });
    const groups = Array.from(new Set(uniforms.map(function (b) { return b.group; }))).sort();
    const bgls = [];
    for (let g = 0; g <= (groups.length ? groups[groups.length - 1] : -1); g++) {
      bgls.push(device.createBindGroupLayout({ entries: uniforms.filter(function (b) { return b.group === g; }).map(function (b) {
        return { binding: b.binding, visibility: GPUShaderStage.FRAGMENT, buffer: { type: 'uniform' } };
      }) }));
    }
    const format = navigator.gpu.getPreferredCanvasFormat();
    device.pushErrorScope('validation');
    const pipeline = device.createRenderPipeline({
      layout: device.createPipelineLayout({ bindGroupLayouts: bgls }),
      vertex: { module: vs, entryPoint: LAYOUTS.wgsl_vertex.entry_point },
      fragment: { module: fs, entryPoint: W.entry_point, targets: [{ format: format }] },
      primitive: { topology: W.invocation.topology },
    });
    const buffers = {};
    for (const b of uniforms) buffers[b.name] = device.createBuffer({ size: b.size, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
    const bindGroups = bgls.map(function (layout, g) {
      return device.createBindGroup({ layout: layout, entries: uniforms.filter(function (b) { return b.group === g; }).map(function (b) {
        return { binding: b.binding, resource: { buffer: buffers[b.name] } };
      }) });
    });
    const failure = await device.popErrorScope();
    if (failure) throw new Error('WebGPU pipeline: ' + failure.message);
    const context = canvas.getContext('webgpu');
    if (!context) throw new Error('the canvas gave no WebGPU context');
    context.configure({ device: device, format: format, alphaMode: 'opaque',
                        usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.COPY_SRC });
    let last = null;
    return {
      api: 'webgpu',
      draw: function (values, frame) {
        const data = fillBuffers(W, values, frame, canvas.width, canvas.height);
        for (const name in buffers) device.queue.writeBuffer(buffers[name], 0, data[name]);
        const encoder = device.createCommandEncoder();
        const pass = encoder.beginRenderPass({ colorAttachments: [{
          view: (last = context.getCurrentTexture()).createView(), loadOp: 'clear', storeOp: 'store',
          clearValue: { r: 0, g: 0, b: 0, a: 1 } }] });
        pass.setPipeline(pipeline);
        bindGroups.forEach(function (group, g) { pass.setBindGroup(g, group); });
        pass.draw(W.invocation.vertices);
        pass.end();
        device.queue.submit([encoder.finish()]);
      },
      // The last frame's pixels as RGBA rows, top row first (call right after `draw`).
      read: async function () {
        const w = last.width, h = last.height, row = Math.ceil(w * 4 / 256) * 256;
        const buf = device.createBuffer({ size: row * h, usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ });
        const encoder = device.createCommandEncoder();
        encoder.copyTextureToBuffer({ texture: last }, { buffer: buf, bytesPerRow: row }, [w, h]);
        device.queue.submit([encoder.finish()]);
        await buf.mapAsync(GPUMapMode.READ);
        const src = new Uint8Array(buf.getMappedRange());
        const out = new Uint8ClampedArray(w * h * 4);
        const bgra = format === 'bgra8unorm';
        for (let y = 0; y < h; y++) {
          for (let x = 0; x < w; x++) {
            const i = y * row + x * 4, o = (y * w + x) * 4;
            out[o] = src[i + (bgra ? 2 : 0)]; out[o + 1] = src[i + 1];
            out[o + 2] = src[i + (bgra ? 0 : 2)]; out[o + 3] = 255;
          }
        }
        buf.unmap();
        return new ImageData(out, w, h);
      },
    };
  }

  // WebGPU where the browser has it, WebGL2 otherwise (`#api=webgl2|webgpu` forces one).
  async function renderer() {
    let why = '';
    if (wanted !== 'webgl2') {
      try {
        return await webgpu(canvas);
      } catch (e) {
        if (wanted === 'webgpu') throw e;
        why = ' (WebGPU: ' + e.message + ')';
        // A canvas that gave out a WebGPU context cannot give a WebGL2 one.
        const fresh = canvas.cloneNode(false);
        canvas.parentNode.replaceChild(fresh, canvas);
        canvas = fresh;
      }
    }
    const r = webgl2(canvas);
    r.why = why;
    return r;
  }

  const values = {};
  const panel = document.getElementById('params');
  let dirty = true;
  for (const p of L.params) {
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
    if (!view.moved) return { fov: d.fov, eye: d.eye, look_at: d.look_at };
    if (!is3d) {
      return { fov: d.fov, eye: [d.eye[0] + view.pan[0], d.eye[1] + view.pan[1], 0],
               look_at: [d.look_at[0] * view.zoom, d.look_at[1] * view.zoom, 0] };
    }
    const r = view.r * view.zoom, c = Math.cos(view.pitch);
    return { fov: d.fov, eye: [d.look_at[0] + r * c * Math.sin(view.yaw), d.look_at[1] + r * Math.sin(view.pitch),
                               d.look_at[2] + r * c * Math.cos(view.yaw)], look_at: d.look_at };
  }
  const start = performance.now();
  const timeParam = L.params.find(function (p) { return p.name === 'time' && p.used && p.ty === 'f32'; });
  function draw(r, now) {
    const animate = document.getElementById('animate').checked && !hash;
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
    r.draw(values, frameValues());
  }
  function listen() {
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
  }
  // Opened as `page.html#readback=WxH`, the page draws one frame at the defaults and
  // resolves `window.sdfcReadback` with the API used and the canvas as a PNG data URL.
  window.sdfcReadback = (async function () {
    let r;
    try {
      if (hash) {
        canvas.style.width = hash[1] + 'px'; canvas.style.height = hash[2] + 'px';
        canvas.width = parseInt(hash[1], 10); canvas.height = parseInt(hash[2], 10);
      }
      r = await renderer();
    } catch (e) {
      errors.textContent = String(e.message || e);
      return { api: null, error: String(e.message || e) };
    }
    apiLine.textContent = 'Drawn with ' + (r.api === 'webgpu' ? 'WebGPU' : 'WebGL2') + (r.why || '') + '.';
    if (hash) {
      draw(r, start);
      let png;
      if (r.read) {
        // A WebGPU canvas's texture is gone once presented: copy the pixels out instead.
        const image = await r.read();
        const copy = document.createElement('canvas');
        copy.width = image.width; copy.height = image.height;
        copy.getContext('2d').putImageData(image, 0, 0);
        png = copy.toDataURL('image/png');
      } else {
        png = canvas.toDataURL('image/png');
      }
      // From the script's start to the pixels read back: shader compilation and one frame.
      const result = { api: r.api, png: png, ms: performance.now() - start, why: r.why || '' };
      document.getElementById('readback').textContent = png;
      return result;
    }
    listen();
    (function loop(now) { draw(r, now); requestAnimationFrame(loop); })(start);
    return { api: r.api, why: r.why || '' };
  })();
})();
