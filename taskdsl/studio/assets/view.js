// The 3D view: MuJoCo's geoms drawn with plain WebGL at the poses the server sends.
// Shapes are built once from the geometry list; each frame only changes model matrices.
"use strict";
const StudioView = (() => {
  const VS = `attribute vec3 p; attribute vec3 n; uniform mat4 model, viewProj; varying vec3 vn;
    void main() { vn = mat3(model) * n; gl_Position = viewProj * model * vec4(p, 1.0); }`;
  const FS = `precision mediump float; varying vec3 vn; uniform vec4 color;
    void main() { vec3 l = normalize(vec3(0.4, -0.5, 0.9)); float d = abs(dot(normalize(vn), l));
      gl_FragColor = vec4(color.rgb * (0.35 + 0.65 * d), color.a); }`;

  function sphere(rings) {  // unit sphere, positions double as normals
    const p = [], idx = [];
    for (let i = 0; i <= rings; i++) {
      const th = Math.PI * i / rings;
      for (let j = 0; j <= 2 * rings; j++) {
        const ph = Math.PI * j / rings;
        p.push(Math.sin(th) * Math.cos(ph), Math.sin(th) * Math.sin(ph), Math.cos(th));
      }
    }
    const w = 2 * rings + 1;
    for (let i = 0; i < rings; i++) for (let j = 0; j < 2 * rings; j++) {
      const a = i * w + j; idx.push(a, a + w, a + 1, a + 1, a + w, a + w + 1);
    }
    return { p, n: p.slice(), idx };
  }
  function cylinder(seg) {  // radius 1, z in [-1, 1], with caps
    const p = [], n = [], idx = [];
    for (let j = 0; j <= seg; j++) {
      const a = 2 * Math.PI * j / seg, c = Math.cos(a), s = Math.sin(a);
      p.push(c, s, -1, c, s, 1); n.push(c, s, 0, c, s, 0);
    }
    for (let j = 0; j < seg; j++) { const a = 2 * j; idx.push(a, a + 2, a + 1, a + 1, a + 2, a + 3); }
    for (const z of [-1, 1]) {
      const c0 = p.length / 3; p.push(0, 0, z); n.push(0, 0, z);
      for (let j = 0; j <= seg; j++) { const a = 2 * Math.PI * j / seg; p.push(Math.cos(a), Math.sin(a), z); n.push(0, 0, z); }
      for (let j = 0; j < seg; j++) idx.push(c0, c0 + 1 + j, c0 + 2 + j);
    }
    return { p, n, idx };
  }
  function box() {
    const p = [], n = [], idx = [];
    // Six faces, each two triangles; the normal is the axis.
    const normals = [[1,0,0],[-1,0,0],[0,1,0],[0,-1,0],[0,0,1],[0,0,-1]];
    for (const nm of normals) {
      const a = nm.findIndex(v => v !== 0), s = nm[a];
      const u = (a + 1) % 3, v = (a + 2) % 3, base = p.length / 3;
      for (const [du, dv] of [[-1,-1],[1,-1],[1,1],[-1,1]]) {
        const q = [0,0,0]; q[a] = s; q[u] = du; q[v] = dv; p.push(...q); n.push(...nm);
      }
      idx.push(base, base + 1, base + 2, base, base + 2, base + 3);
    }
    return { p, n, idx };
  }
  function mesh(vertices, faces) {  // flat normals: one vertex per corner
    const p = [], n = [], idx = [];
    for (let f = 0; f < faces.length; f += 3) {
      const c = [0, 1, 2].map(k => vertices.slice(3 * faces[f + k], 3 * faces[f + k] + 3));
      const e1 = c[1].map((v, i) => v - c[0][i]), e2 = c[2].map((v, i) => v - c[0][i]);
      const nm = [e1[1]*e2[2]-e1[2]*e2[1], e1[2]*e2[0]-e1[0]*e2[2], e1[0]*e2[1]-e1[1]*e2[0]];
      const len = Math.hypot(...nm) || 1;
      for (const q of c) { p.push(...q); n.push(...nm.map(v => v / len)); idx.push(idx.length); }
    }
    return { p, n, idx };
  }

  function create(canvas, resolution = 1) {  // resolution: canvas pixels per CSS pixel and dpr
    const gl = canvas.getContext("webgl", { antialias: false })  // MSAA costs a software renderer dearly;
    if (!gl) return null;
    const prog = gl.createProgram();
    for (const [type, src] of [[gl.VERTEX_SHADER, VS], [gl.FRAGMENT_SHADER, FS]]) {
      const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s); gl.attachShader(prog, s);
    }
    gl.linkProgram(prog); gl.useProgram(prog);
    const loc = { p: gl.getAttribLocation(prog, "p"), n: gl.getAttribLocation(prog, "n"),
      model: gl.getUniformLocation(prog, "model"), viewProj: gl.getUniformLocation(prog, "viewProj"),
      color: gl.getUniformLocation(prog, "color") };
    gl.enable(gl.DEPTH_TEST); gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.getExtension("OES_element_index_uint");
    const cache = {};
    function upload(shape) {
      const b = { count: shape.idx.length };
      b.p = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b.p); gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(shape.p), gl.STATIC_DRAW);
      b.n = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b.n); gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(shape.n), gl.STATIC_DRAW);
      b.i = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, b.i); gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint32Array(shape.idx), gl.STATIC_DRAW);
      return b;
    }
    function shared(name, make) { return cache[name] || (cache[name] = upload(make())); }
    let parts = [], poses = null;
    // From the robot's back left: the scenes put their obstacles in front of it (+x).
    const cam = { yaw: -2.1, pitch: 0.4, dist: 3.2, target: [0.4, 0.1, 0.4] };
    const DEFAULT_RGBA = "0.5,0.5,0.5,1";  // MuJoCo's default: the page picks colours then

    function setGeometry(geoms) {
      parts = [];
      geoms.forEach((g, i) => {
        const [a, b, c] = g.size;
        let color = g.rgba;
        if (color.join(",") === DEFAULT_RGBA) {
          if (g.type === "plane") color = [0.78, 0.8, 0.8, 1];
          else if (g.static) color = [0.55, 0.6, 0.7, 0.85];
          else if (g.name.startsWith("taskdsl_tool")) color = [0.85, 0.2, 0.15, 1];
          else color = i % 2 ? [0.95, 0.6, 0.2, 1] : [0.9, 0.5, 0.15, 1];
        }
        const add = (buf, scale, offset) => parts.push({ geom: i, buf, scale, offset: offset || [0, 0, 0], color });
        if (g.type === "sphere") add(shared("sphere", () => sphere(16)), [a, a, a]);
        else if (g.type === "ellipsoid") add(shared("sphere", () => sphere(16)), [a, b, c]);
        else if (g.type === "box") add(shared("box", box), [a, b, c]);
        else if (g.type === "cylinder") add(shared("cyl", () => cylinder(24)), [a, a, b]);
        else if (g.type === "capsule") {
          add(shared("cyl", () => cylinder(24)), [a, a, b]);
          add(shared("sphere", () => sphere(16)), [a, a, a], [0, 0, b]);
          add(shared("sphere", () => sphere(16)), [a, a, a], [0, 0, -b]);
        } else if (g.type === "plane") add(shared("box", box), [a || 1.5, b || 1.5, 0.001]);
        else if (g.type === "mesh") add(upload(mesh(g.vertices, g.faces)), [1, 1, 1]);
      });
    }
    function viewProj() {
      const w = canvas.clientWidth, h = canvas.clientHeight, f = 1 / Math.tan(0.4), near = 0.05, far = 50;
      const eye = [cam.target[0] + cam.dist * Math.cos(cam.pitch) * Math.cos(cam.yaw),
        cam.target[1] + cam.dist * Math.cos(cam.pitch) * Math.sin(cam.yaw), cam.target[2] + cam.dist * Math.sin(cam.pitch)];
      const fwd = cam.target.map((v, i) => v - eye[i]), fl = Math.hypot(...fwd); const z = fwd.map(v => -v / fl);
      const up = [0, 0, 1];
      let x = [up[1]*z[2]-up[2]*z[1], up[2]*z[0]-up[0]*z[2], up[0]*z[1]-up[1]*z[0]]; const xl = Math.hypot(...x); x = x.map(v => v / xl);
      const y = [z[1]*x[2]-z[2]*x[1], z[2]*x[0]-z[0]*x[2], z[0]*x[1]-z[1]*x[0]];
      const dot = (a, b) => a[0]*b[0] + a[1]*b[1] + a[2]*b[2];
      const view = [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
      const a = w / Math.max(h, 1);
      const proj = [f / a, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1, 0, 0, 2 * far * near / (near - far), 0];
      const out = new Array(16).fill(0);
      for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) out[c * 4 + r] += proj[k * 4 + r] * view[c * 4 + k];
      return out;
    }
    let pending = false;
    function draw() {
      pending = false;
      const dpr = (window.devicePixelRatio || 1) * resolution;
      const w = Math.round(canvas.clientWidth * dpr), h = Math.round(canvas.clientHeight * dpr);
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
      gl.viewport(0, 0, canvas.width, canvas.height);
      gl.clearColor(0.87, 0.89, 0.9, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      if (!poses) return;
      gl.uniformMatrix4fv(loc.viewProj, false, new Float32Array(viewProj()));
      for (const part of parts) {
        const o = 12 * part.geom, R = poses.slice(o + 3, o + 12), s = part.scale, off = part.offset;
        const pos = [0, 1, 2].map(r => poses[o + r] + R[3 * r] * off[0] + R[3 * r + 1] * off[1] + R[3 * r + 2] * off[2]);
        const m = [R[0]*s[0], R[3]*s[0], R[6]*s[0], 0, R[1]*s[1], R[4]*s[1], R[7]*s[1], 0, R[2]*s[2], R[5]*s[2], R[8]*s[2], 0, pos[0], pos[1], pos[2], 1];
        gl.uniformMatrix4fv(loc.model, false, new Float32Array(m));
        gl.uniform4fv(loc.color, part.color);
        gl.bindBuffer(gl.ARRAY_BUFFER, part.buf.p); gl.vertexAttribPointer(loc.p, 3, gl.FLOAT, false, 0, 0); gl.enableVertexAttribArray(loc.p);
        gl.bindBuffer(gl.ARRAY_BUFFER, part.buf.n); gl.vertexAttribPointer(loc.n, 3, gl.FLOAT, false, 0, 0); gl.enableVertexAttribArray(loc.n);
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, part.buf.i); gl.drawElements(gl.TRIANGLES, part.buf.count, gl.UNSIGNED_INT, 0);
      }
    }
    function request() { if (!pending) { pending = true; requestAnimationFrame(draw); } }
    let drag = null;
    canvas.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; });
    window.addEventListener("mouseup", () => { drag = null; });
    window.addEventListener("mousemove", e => {
      if (!drag) return;
      cam.yaw -= (e.clientX - drag[0]) * 0.01; cam.pitch = Math.max(-1.5, Math.min(1.5, cam.pitch + (e.clientY - drag[1]) * 0.01));
      drag = [e.clientX, e.clientY]; request();
    });
    canvas.addEventListener("wheel", e => { e.preventDefault(); cam.dist *= Math.exp(e.deltaY * 0.001); request(); }, { passive: false });
    window.addEventListener("resize", request);
    return { setGeometry, setPoses(p) { poses = p; request(); } };
  }
  return { create };
})();
