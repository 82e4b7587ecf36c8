// Draws one frame with WebGL2. `vertex` and `fragment` are `{ code, layout }` from
// `sdfc compile --target glsl --stage vertex|fragment --layout`.
function drawWebGL2(canvas, vertex, fragment) {
  const gl = canvas.getContext('webgl2');
  const program = gl.createProgram();
  for (const [type, stage] of [[gl.VERTEX_SHADER, vertex], [gl.FRAGMENT_SHADER, fragment]]) {
    const shader = gl.createShader(type);
    gl.shaderSource(shader, stage.code);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(shader));
    gl.attachShader(program, shader);
  }
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
  gl.useProgram(program);
  const layout = fragment.layout;
  for (const b of layout.buffers) {
    // GLSL ES has no binding numbers: bind each block by the name the layout gives.
    gl.uniformBlockBinding(program, gl.getUniformBlockIndex(program, b.glsl_block), b.binding);
    const buffer = gl.createBuffer();
    gl.bindBuffer(gl.UNIFORM_BUFFER, buffer);
    gl.bufferData(gl.UNIFORM_BUFFER, uniformData(layout, b, canvas.width, canvas.height), gl.STATIC_DRAW);
    gl.bindBufferBase(gl.UNIFORM_BUFFER, b.binding, buffer);
  }
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.drawArrays(gl.TRIANGLES, 0, layout.invocation.vertices);
}
