// Draws one frame with WebGPU. `vertex` and `fragment` are `{ code, layout }` from
// `sdfc compile --target wgsl --stage vertex|fragment --layout`. Returns the device and
// the frame's texture (the canvas allows copying from it, to read the pixels back).
async function drawWebGPU(canvas, vertex, fragment) {
  const adapter = await navigator.gpu.requestAdapter();
  const device = await adapter.requestDevice();
  const format = navigator.gpu.getPreferredCanvasFormat();
  const context = canvas.getContext('webgpu');
  context.configure({ device, format, alphaMode: 'opaque',
                      usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.COPY_SRC });
  const layout = fragment.layout;
  // One bind group layout per group, one uniform buffer per binding, as the layout says.
  const groups = [];
  for (const b of layout.buffers) (groups[b.group] ||= []).push(b);
  const bindGroupLayouts = [], bindGroups = [];
  for (const [g, members] of groups.entries()) {
    bindGroupLayouts[g] = device.createBindGroupLayout({ entries: (members || []).map((b) => (
      { binding: b.binding, visibility: GPUShaderStage.FRAGMENT, buffer: { type: 'uniform' } })) });
    bindGroups[g] = device.createBindGroup({ layout: bindGroupLayouts[g], entries: (members || []).map((b) => {
      const buffer = device.createBuffer({ size: b.size, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
      device.queue.writeBuffer(buffer, 0, uniformData(layout, b, canvas.width, canvas.height));
      return { binding: b.binding, resource: { buffer } };
    }) });
  }
  const pipeline = device.createRenderPipeline({
    layout: device.createPipelineLayout({ bindGroupLayouts }),
    vertex: { module: device.createShaderModule({ code: vertex.code }), entryPoint: vertex.layout.entry_point },
    fragment: { module: device.createShaderModule({ code: fragment.code }), entryPoint: layout.entry_point,
                targets: [{ format }] },
    primitive: { topology: layout.invocation.topology },
  });
  const texture = context.getCurrentTexture();
  const encoder = device.createCommandEncoder();
  const pass = encoder.beginRenderPass({ colorAttachments: [
    { view: texture.createView(), loadOp: 'clear', storeOp: 'store', clearValue: [0, 0, 0, 1] }] });
  pass.setPipeline(pipeline);
  bindGroups.forEach((group, g) => pass.setBindGroup(g, group));
  pass.draw(layout.invocation.vertices);
  pass.end();
  device.queue.submit([encoder.finish()]);
  return { device, texture };
}
