// The studio page: live plots (uPlot), controls, the spec editor (CodeMirror 5), the 3D view.
"use strict";
(async () => {
  const HISTORY = 500;  // points per plot: 10 s at 50 frames per simulated second
  const $ = id => document.getElementById(id);
  const post = (path, body) => fetch(path, { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body) }).then(r => r.json());
  const info = await (await fetch("api/describe")).json();
  const stats = window.studioStats = { frames: 0, plotUpdates: 0, draws: 0, started: performance.now(), info };
  $("title").textContent = `taskdsl studio: ${info.spec}`;
  // ?view=off, ?view=half or ?plots=off: without the 3D view or the plots (for a slow machine; the benchmark's split)
  const options = new URLSearchParams(location.search);
  // ?view=half: the 3D view at half resolution (a quarter of the pixels, for software WebGL).
  const view = options.get("view") === "off" ? null : StudioView.create($("view"), options.get("view") === "half" ? 0.5 : 1);
  if (view) { view.setGeometry(info.geometry); $("view-note").textContent = "drag: rotate, wheel: zoom"; }
  else $("view-note").textContent = "no WebGL in this browser: 3D view off";

  // --- plots: one per task (value and bounds per row), the slacks, the joints within limits
  const palette = ["#1565c0", "#c62828", "#2e7d32", "#6a1b9a", "#ef6c00", "#00838f", "#4e342e"];
  const plots = [];
  function addPlot(title, labels, withBounds, id) {
    const box = document.createElement("div"); box.className = "plot"; box.id = id;
    box.innerHTML = `<h4></h4>`; box.querySelector("h4").textContent = `${title} [${labels.join(", ")}]`; $("plots").appendChild(box);
    const series = [{}];
    labels.forEach((l, i) => {
      const c = palette[i % palette.length];
      series.push({ label: l, stroke: c, width: 1.5 });
      if (withBounds) { series.push({ label: l + " min", stroke: c, dash: [4, 4], width: 1 }); series.push({ label: l + " max", stroke: c, dash: [1, 3], width: 1 }); }
    });
    const width = Math.max(300, $("plots").clientWidth - 12);
    const u = new uPlot({ width, height: 130, series, legend: { show: false }, cursor: { show: false }, scales: { x: { time: false } },
      hooks: { draw: [u => { drawCursor(u); if (u === plots[0]?.u) stats.draws++; }] } }, [[], ...series.slice(1).map(() => [])], box);
    const plot = { u, data: [[], ...series.slice(1).map(() => [])] };
    plots.push(plot);
    return plot;
  }
  let cursorT = null;
  function drawCursor(u) {
    if (cursorT === null) return;
    const x = u.valToPos(cursorT, "x", true), ctx = u.ctx;
    ctx.save(); ctx.strokeStyle = "#000"; ctx.beginPath(); ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height); ctx.stroke(); ctx.restore();
  }
  const taskPlots = {};
  for (const t of info.tasks) taskPlots[t.name] = addPlot(`${t.name} (priority ${t.priority ?? "?"}): value, min, max`, t.rows, true, "plot-" + t.name);
  const slackPlot = addPlot("slacks: sum of |slack| per level", info.levels.map(l => `level ${l.index + 1}`), false, "plot-slacks");
  const jointPlot = addPlot("joints: (q - lower) / (upper - lower), 0 and 1 are the limits", info.joints, false, "plot-joints");

  function pushRow(plot, t, values) {
    const d = plot.data; d[0].push(t); values.forEach((v, i) => d[i + 1].push(v));
    if (d[0].length > HISTORY) d.forEach(a => a.splice(0, a.length - HISTORY));
  }
  function taskRow(v) {  // [value, lower, upper] per row, interleaved as the series are
    const out = []; v[0].forEach((x, i) => out.push(x, v[1][i], v[2][i])); return out;
  }
  const norm = (x, lo, hi) => (hi > lo ? (x - lo) / (hi - lo) : null);
  // One redraw (plots, 3D view, header) at most every REDRAW_MS, and none while nothing
  // arrives: up to 40 Hz on screen from 50 frames per second, and an idle page costs nothing.
  const REDRAW_MS = 25, VIEW_MS = 50;
  let dirty = false, latest = null, lastView = -1e9, viewed = null;
  const replaying = info.mode === "replay";
  function redraw() {
    dirty = false;
    const began = performance.now();
    if (options.get("plots") !== "off") for (const p of plots) p.u.setData(p.data);
    if (latest) {
      const f = latest;
      // The 3D view at most every VIEW_MS: with software WebGL it costs more than all plots.
      if (view && f.poses && (began - lastView >= VIEW_MS || replaying)) { view.setPoses(f.poses); lastView = began; viewed = f; }
      else if (view && f !== viewed) setTimeout(markDirty, VIEW_MS);  // the last pose is drawn too
      $("clock").textContent = `t = ${f.t.toFixed(3)} s`;
      if (f.tasks !== undefined) {
        const status = f.error ? f.error : (f.status !== 0 ? `controller status ${f.status}` : (f.pushing ? "pushing" : "ok"));
        if ($("status").textContent !== status) { $("status").textContent = status; $("status").className = status === "ok" || status === "pushing" ? "" : "bad"; }
      }
    }
    stats.plotUpdates++;
    stats.drawMs = performance.now() - began;
  }
  function markDirty() { if (!dirty) { dirty = true; setTimeout(redraw, REDRAW_MS); } }

  function showFrame(f) {
    stats.frames++; stats.last = f;
    for (const [name, v] of Object.entries(f.tasks)) if (taskPlots[name]) pushRow(taskPlots[name], f.t, taskRow(v));
    pushRow(slackPlot, f.t, f.slacks.map(s => s.reduce((a, b) => a + Math.abs(b ?? 0), 0)));
    pushRow(jointPlot, f.t, f.q.map((q, i) => norm(q, f.q_lower[i], f.q_upper[i])));
    latest = f;
    markDirty();
  }
  setInterval(() => {  // the page's update rate over the last second
    const now = performance.now();
    // Plot draws per second (the canvas actually redrawn, counted on the first plot).
    stats.rate = (stats.draws - (stats.prevDraws || 0)) / ((now - (stats.prevTime || stats.started)) / 1000);
    stats.prevDraws = stats.draws; stats.prevTime = now;
    $("rate").textContent = `${stats.rate.toFixed(0)} updates/s`;
  }, 1000);

  if (info.mode === "replay") return replay();

  // --- live: buttons, websocket, controls, editor
  let playing = true;
  $("play").onclick = async () => { playing = !playing; $("play").textContent = playing ? "pause" : "play"; await post("api/control", { action: playing ? "play" : "pause" }); };
  $("step").onclick = async () => { playing = false; $("play").textContent = "play"; await post("api/control", { action: "step" }); };
  $("reset").onclick = async () => { plots.forEach(p => p.data.forEach(a => a.length = 0)); await post("api/control", { action: "reset" }); };
  $("push").onclick = () => post("api/control", { action: "push", index: 0 });
  $("push").title = info.pushes.join("\n");
  const state = await (await fetch("api/state")).json();
  playing = state.playing; $("play").textContent = playing ? "pause" : "play";

  function connect() {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    ws.onmessage = e => { const m = JSON.parse(e.data); if (m.type === "frames") m.frames.forEach(showFrame); };
    ws.onclose = () => setTimeout(connect, 1000);
  }
  connect();

  function buildControls(controls) {
    const root = $("controls"); root.innerHTML = "";
    const general = c => c.name.startsWith("controller.") || c.name.startsWith("limits.");
    for (const c of [...controls.filter(c => !general(c)), ...controls.filter(general)]) {  // the tasks' first
      const box = document.createElement("div"); box.className = "control"; box.dataset.name = c.name;
      const head = document.createElement("div"); head.className = "name";
      head.textContent = `${c.name}${c.unit ? " [" + c.unit + "]" : ""}${c.kind === "diagonal" ? " (diagonal)" : ""}`;
      box.appendChild(head);
      if (c.kind === "matrix") { const n = document.createElement("div"); n.textContent = "a matrix: set it in the spec"; box.appendChild(n); }
      for (const e of c.elements) {
        const row = document.createElement("div"); row.className = "element";
        const label = document.createElement("span"); label.textContent = e.label + (e.unit && !c.unit ? ` [${e.unit}]` : "");
        row.appendChild(label);
        if (!e.tunable) { const s = document.createElement("span"); s.textContent = "unbounded"; row.appendChild(s); box.appendChild(row); continue; }
        const range = document.createElement("input"); range.type = "range";
        range.min = e.min; range.max = e.max; range.step = (e.max - e.min) / 400 || 0.001; range.value = e.value;
        range.dataset.name = c.name; range.dataset.index = e.index;
        const num = document.createElement("input"); num.type = "number"; num.step = "any"; num.value = +e.value.toPrecision(6);
        let timer = null;
        const send = v => { clearTimeout(timer); timer = setTimeout(() => post("api/parameter", { name: c.name, index: e.index, value: +v }), 50); };
        range.addEventListener("input", () => { num.value = +(+range.value).toPrecision(6); send(range.value); });
        range.addEventListener("change", () => { num.value = +(+range.value).toPrecision(6); send(range.value); });
        num.addEventListener("change", () => { range.value = num.value; send(num.value); });
        row.appendChild(range); row.appendChild(num); box.appendChild(row);
      }
      root.appendChild(box);
    }
  }
  buildControls(info.controls);

  // --- editor: located errors as you type (the messages of `taskdsl validate`), save = swap
  $("spec-path").textContent = info.path;
  function showDiagnostics(list) {
    $("errors").className = list.length ? "" : "ok";
    $("errors").textContent = list.length ? list.map(d => d.text).join("\n") : "valid";
  }
  const editor = CodeMirror.fromTextArea($("editor"), { mode: "yaml", lineNumbers: true, gutters: ["CodeMirror-lint-markers"],
    lint: { async: true, delay: 400, getAnnotations: (text, update) => {
      post("api/check", { text }).then(r => {
        showDiagnostics(r.diagnostics);
        update(r.diagnostics.map(d => {
          const line = Math.max(d.line - 1, 0), col = Math.max(d.col - 1, 0);
          return { from: CodeMirror.Pos(line, col), to: CodeMirror.Pos(line, col + 1e4), message: d.message, severity: "error" };
        }));
      });
    } } });
  editor.setValue(info.text);
  window.studioEditor = editor;
  async function save() {
    $("save-result").textContent = "saving and compiling...";
    const r = await post("api/save", { text: editor.getValue() });
    if (r.ok) {
      $("save-result").textContent = `swapped to ${r.digest.slice(0, 12)}`;
      const fresh = await (await fetch("api/describe")).json();
      buildControls(fresh.controls);
      showDiagnostics([]);
    } else {
      $("save-result").textContent = r.error ? `not swapped: ${r.error}` : "saved; not swapped (errors below)";
      if (r.diagnostics) showDiagnostics(r.diagnostics);
    }
  }
  $("save").onclick = save;
  editor.setOption("extraKeys", { "Ctrl-S": save, "Cmd-S": save });

  // --- replay: the whole log in the plots, a timeline that poses the 3D view
  async function replay() {
    $("live-buttons").hidden = true; $("editor-box").hidden = true; $("controls-box").hidden = true;
    $("replay-bar").hidden = false;
    const s = info.series;
    s.t.forEach((t, k) => {
      for (const [name, v] of Object.entries(s.tasks)) {
        const row = []; v.value.forEach((col, i) => row.push(col[k], v.lower[i][k], v.upper[i][k]));
        taskPlots[name].data[0].push(t); row.forEach((x, i) => taskPlots[name].data[i + 1].push(x));
      }
      slackPlot.data[0].push(t); s.slacks.forEach((lv, i) => slackPlot.data[i + 1].push(lv.reduce((a, col) => a + Math.abs(col[k] ?? 0), 0)));
      jointPlot.data[0].push(t); s.q.forEach((col, i) => jointPlot.data[i + 1].push(norm(col[k], s.q_lower[i], s.q_upper[i])));
    });
    const tl = $("timeline"); tl.max = info.duration; tl.step = info.duration / 2000 || 0.001;
    let busy = false, wanted = null;
    async function seek(t) {
      if (busy) { wanted = t; return; }
      busy = true;
      const f = await (await fetch(`api/replay?t=${t}`)).json();
      cursorT = f.t; stats.last = f; latest = f;
      $("replay-time").textContent = `${f.t.toFixed(3)} s`;
      markDirty(); busy = false;
      if (wanted !== null) { const w = wanted; wanted = null; seek(w); }
    }
    tl.addEventListener("input", () => seek(+tl.value));
    seek(0);
  }
})();
