// The bytes of one uniform buffer of an sdfc fragment shader, placed by its layout alone:
// the camera and framing `sdfc render` uses, and every param the shader reads at its default.
function uniformData(layout, buffer, width, height) {
  const data = new Float32Array(buffer.size / 4);
  const d = layout.defaults;
  const frame = { resolution: [width, height], fov: [d.fov], eye: d.eye, look_at: d.look_at };
  if (buffer.name === 'frame') {
    for (const m of layout.frame) data.set(frame[m.name], m.offset / 4);
  }
  if (buffer.name === 'params') {
    for (const p of layout.params) if (p.used) data.set(p.default, p.offset / 4);
  }
  return data;
}
