// The built-in live view: a Foxglove WebSocket client of the bridge that serves it. Every sample
// is kept (up to kMaxPoints per series) and the plots are decimated when drawn (min/max per pixel
// column), so 10 Hz and 250 Hz runs draw alike and nothing is dropped for the page's sake.
"use strict";

const kMaxPoints = 1 << 18;
const kLegendBand = 20;  // CSS pixels above the plot area, for the series' labels
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];

class Series {
  constructor(label, color, dashed) { this.label = label; this.color = color; this.dashed = !!dashed; this.clear(); }
  clear() { this.x = new Float64Array(1024); this.y = new Float64Array(1024); this.n = 0; }
  push(x, y) {
    if (this.n === this.x.length) {
      if (this.n >= kMaxPoints) {  // keep the newest half
        const h = this.n >> 1; this.x.copyWithin(0, h, this.n); this.y.copyWithin(0, h, this.n); this.n -= h;
      } else {
        const nx = new Float64Array(this.x.length * 2); nx.set(this.x); this.x = nx;
        const ny = new Float64Array(this.y.length * 2); ny.set(this.y); this.y = ny;
      }
    }
    this.x[this.n] = x; this.y[this.n] = y; this.n++;
  }
  last() { return this.n ? { x: this.x[this.n - 1], y: this.y[this.n - 1] } : null; }
}

// The y axis's end labels with as many digits as it takes for them to differ (a settled tail
// spans a few 1e-5 around 0.6: "0.600" at both ends would say nothing).
function axisLabels(ymin, ymax) {
  for (let p = 3; p < 12; p++) {
    const a = ymax.toPrecision(p), b = ymin.toPrecision(p);
    if (a !== b) return [a, b];
  }
  return [ymax.toPrecision(12), ymin.toPrecision(12)];
}

class Plot {
  constructor(canvas, series) { this.canvas = canvas; this.series = series; }
  draw(xmax) {
    const c = this.canvas, dpr = window.devicePixelRatio || 1;
    const w = Math.max(100, Math.floor(c.clientWidth * dpr)), h = Math.max(60, Math.floor(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    const g = c.getContext("2d");
    g.clearRect(0, 0, w, h);
    // The legend has a band of its own above the plot area (the top kLegendBand pixels), so no
    // series runs under it.
    const L = 48 * dpr, R = 8 * dpr, T = kLegendBand * dpr, B = 18 * dpr, pw = w - L - R, ph = h - T - B;
    let ymin = Infinity, ymax = -Infinity;
    for (const s of this.series) for (let i = 0; i < s.n; i++) { const v = s.y[i]; if (v < ymin) ymin = v; if (v > ymax) ymax = v; }
    if (!isFinite(ymin)) { ymin = -1; ymax = 1; }
    // The zero line only where the data have both signs: drawn at the floor of data that never go
    // below 0 (the counts, the memberships: the axis padded below it), it would lie under every
    // series resting at 0, whose antialiased 1.5-pixel line it tints grey in every row.
    const zeroLine = ymin < 0 && ymax > 0;
    if (ymax - ymin < 1e-9) { ymin -= 0.5; ymax += 0.5; }
    const pad = 0.05 * (ymax - ymin); ymin -= pad; ymax += pad;
    const X = (x) => L + (x / xmax) * pw, Y = (y) => T + (1 - (y - ymin) / (ymax - ymin)) * ph;
    g.strokeStyle = "#ccc"; g.lineWidth = 1; g.strokeRect(L, T, pw, ph);
    g.fillStyle = "#555"; g.font = `${11 * dpr}px sans-serif`;
    const [top, bottom] = axisLabels(ymin, ymax);
    g.fillText(top, 2, T + 10 * dpr); g.fillText(bottom, 2, T + ph);
    g.fillText("0", L, h - 4 * dpr); g.fillText(`${xmax.toPrecision(3)} s`, L + pw - 40 * dpr, h - 4 * dpr);
    if (zeroLine) { g.strokeStyle = "#eee"; g.beginPath(); g.moveTo(L, Y(0)); g.lineTo(L + pw, Y(0)); g.stroke(); }
    let lx = L + 6 * dpr;
    for (const s of this.series) {
      g.strokeStyle = s.color; g.lineWidth = 1.5 * dpr; g.setLineDash(s.dashed ? [5 * dpr, 4 * dpr] : []);
      g.beginPath();
      // Decimation: per pixel column, the first, min, max and last point.
      let col = -1, mn = 0, mx = 0, lastY = 0, started = false;
      const flush = () => {
        if (col < 0) return;
        const px = L + col + 0.5;
        if (!started) { g.moveTo(px, Y(mn === mx ? lastY : mn)); started = true; }
        g.lineTo(px, Y(mn)); g.lineTo(px, Y(mx)); g.lineTo(px, Y(lastY));
      };
      for (let i = 0; i < s.n; i++) {
        const cx = Math.floor(X(s.x[i]) - L), v = s.y[i];
        if (cx !== col) { flush(); col = cx; mn = mx = v; }
        if (v < mn) mn = v; if (v > mx) mx = v; lastY = v;
      }
      flush();
      g.stroke(); g.setLineDash([]);
      g.fillStyle = s.color; g.fillText(s.label, lx, (kLegendBand - 5) * dpr); lx += g.measureText(s.label).width + 12 * dpr;
    }
  }
}

const view = (() => {
  const state = { connected: false, closed: false, runId: "", mode: "", steps: 0, ts: 0, step: -1, t: 0,
                  misses: 0, degraded: 0, commands: 0, samples: 0, regions: {}, owners: {}, statuses: [] };
  // The panels follow the run's model: one per output (y_i and y_des,i), u(k) with one series per
  // input and the memberships with one per vertex, sized by RunInfo (the model's channels) or, for
  // a page that has none yet, by the first samples; titled with the model's names and units.
  const y = [], u = [], mu = [];
  const faults = [new Series("missed", COLORS[1]), new Series("degraded", COLORS[4])];
  const all = () => [...y.flat(), ...u, ...mu, ...faults];
  const outputPlots = [];
  const fixedPlots = [new Plot(document.getElementById("u"), u), new Plot(document.getElementById("mu"), mu),
                      new Plot(document.getElementById("faults"), faults)];
  let model = null;  // RunInfo's model, states, inputs, outputs, premises, vertices
  const label = (c) => (c.unit ? `${c.name} (${c.unit})` : c.name);
  function titles() {
    y.forEach((_, i) => {
      const c = model && model.outputs[i];
      document.getElementById(`y${i + 1}-title`).textContent = `${c ? label(c) + ": " : ""}y${i + 1} and y_des,${i + 1}`;
    });
    const ins = model ? model.inputs.map(label).join(", ") : "";
    document.getElementById("u-title").textContent = `u(k)${ins ? ": " + ins : ""}`;
    document.getElementById("mu-title").textContent = `memberships mu_1..${mu.length || "V"}` +
      (model ? ` (${model.vertices} vertices of ${model.model})` : "");
  }
  function sized(ny, nu, nv) {
    const grew = y.length < ny || u.length < nu || mu.length < nv;
    while (y.length < ny) {
      const i = y.length, pair = [new Series(`y${i + 1}`, COLORS[0]), new Series(`y_des${i + 1}`, COLORS[1], true)];
      const sec = document.createElement("section"), h2 = document.createElement("h2"), c = document.createElement("canvas");
      sec.className = "plot"; h2.id = `y${i + 1}-title`; c.id = `y${i + 1}`;
      sec.append(h2, c);
      document.getElementById("u-panel").before(sec);
      y.push(pair); outputPlots.push(new Plot(c, pair));
    }
    while (u.length < nu) u.push(new Series(`u${u.length + 1}`, COLORS[u.length % COLORS.length]));
    while (mu.length < nv) mu.push(new Series(`mu${mu.length + 1}`, COLORS[mu.length % COLORS.length]));
    if (grew) titles();
  }
  titles();
  let dirty = true, types = null, resolveSubscribed, resolveClosed;
  const subscribed = new Promise((r) => { resolveSubscribed = r; });
  const closed = new Promise((r) => { resolveClosed = r; });
  const channels = {};  // subscription id -> {topic, schemaName}
  const timeOf = (step) => (state.ts > 0 ? step * state.ts : step);

  function message(text, cls) {
    const li = document.createElement("li"); li.textContent = text; if (cls) li.className = cls;
    const ul = document.getElementById("messages"); ul.appendChild(li);
    while (ul.children.length > 200) ul.removeChild(ul.firstChild);
    ul.scrollTop = ul.scrollHeight;
  }
  function reset(runId) { for (const s of all()) s.clear(); Object.assign(state, { runId, step: -1, misses: 0, degraded: 0, commands: 0, regions: {}, owners: {} }); }
  function ownRun(id) {
    if (!state.runId && id) reset(id);
    return !id || id === state.runId;
  }

  const handlers = {
    "tsmpc/run_info": (m) => {
      if (m.run_id !== state.runId) reset(m.run_id);
      Object.assign(state, { mode: m.mode, steps: m.steps, ts: m.ts });
      model = m;
      sized(m.outputs.length, m.inputs.length, m.vertices);
      titles();
    },
    "tsmpc/plant_state": (m) => {
      if (!ownRun(m.run_id)) return;
      sized(m.y.length, m.u_prev.length, 0);
      for (let i = 0; i < m.y.length; i++) { y[i][0].push(m.t, m.y[i]); y[i][1].push(m.t, m.y_des[i]); }
      if (m.step > state.step) { state.step = m.step; state.t = m.t; }
    },
    "tsmpc/command": (m) => {
      if (!ownRun(m.run_id)) return;
      const t = timeOf(m.step);
      sized(0, m.u.length, 0);
      for (let i = 0; i < m.u.length; i++) u[i].push(t, m.u[i]);
      state.commands++; if (m.degraded) state.degraded++;
      faults[1].push(t, state.degraded); faults[0].push(t, state.misses);
    },
    "tsmpc/membership": (m) => {
      if (!ownRun(m.run_id)) return;
      sized(0, 0, m.mu.length);
      for (let i = 0; i < m.mu.length; i++) mu[i].push(timeOf(m.step), m.mu[i]);
    },
    "tsmpc/local_control": (m) => {
      if (!ownRun(m.run_id)) return;
      state.regions[m.region] = { controller: m.controller_id, strength: m.strength, step: m.step, qp: m.qp_status, solve: m.solve_us };
    },
    "tsmpc/run_event": (m) => {
      if (m.kind === "EVENT_CONTROLLER_CHANGE") state.owners[m.region] = { controller: m.to_controller, strength: m.strength, since: m.step };
      if (m.kind === "EVENT_STOP" || m.kind === "EVENT_FAULT" || m.kind === "EVENT_INTRUSION") message(`${m.source}: ${m.kind.slice(6).toLowerCase()} ${m.text}`, m.kind === "EVENT_STOP" ? "" : "warn");
    },
    "tsmpc/run_diagnostic": (m) => {
      if (!ownRun(m.run_id)) return;
      if (m.kind === "EVENT_DEADLINE_MISS" && m.source === "plant") state.misses++;  // plotted at the next command
    },
  };

  function connect() {
    const ws = new WebSocket(`ws://${location.host}/`, ["foxglove.websocket.v1"]);
    ws.binaryType = "arraybuffer";
    ws.onopen = () => { state.connected = true; dirty = true; };
    ws.onclose = () => { state.connected = false; state.closed = true; dirty = true; draw(); resolveClosed(); };
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") {
        const m = JSON.parse(ev.data);
        if (m.op === "advertise") {
          const subs = [];
          for (const c of m.channels) {
            if (!handlers[c.topic]) continue;
            if (!types) types = parseIdl(c.schema);
            channels[c.id] = { topic: c.topic, schemaName: c.schemaName };
            subs.push({ id: c.id, channelId: c.id });
          }
          ws.send(JSON.stringify({ op: "subscribe", subscriptions: subs }));
          resolveSubscribed(subs.length);
        } else if (m.op === "status") {
          state.statuses.push(m); message(m.message, m.level >= 2 ? "error" : m.level === 1 ? "warn" : "");
        } else if (m.op === "serverInfo" && m.metadata && m.metadata.run_id) {
          if (!state.runId) state.runId = m.metadata.run_id;
          state.mode = m.metadata.mode || state.mode;
        }
        return;
      }
      const bytes = new Uint8Array(ev.data);
      if (bytes[0] !== 1) return;
      const dv = new DataView(ev.data);
      const c = channels[dv.getUint32(1, true)];
      if (!c) return;
      handlers[c.topic](decodeCdr(types, c.schemaName, bytes.subarray(13)));
      state.samples++; dirty = true;
    };
  }

  function status() {
    const conn = state.connected ? "live" : state.closed ? "ended (disconnected)" : "connecting";
    return `run ${state.runId || "-"} | mode ${state.mode || "-"} | step ${state.step < 0 ? "-" : state.step}` +
      `${state.steps ? " / " + state.steps : ""} | missed periods ${state.misses} | degraded commands ${state.degraded} | ${conn}`;
  }
  function drawTable() {
    const body = document.querySelector("#regions tbody"); body.textContent = "";
    const regions = Math.max(mu.length, ...Object.keys(state.regions).map(Number), ...Object.keys(state.owners).map(Number));
    for (let r = 1; r <= regions; r++) {
      const l = state.regions[r] || {}, o = state.owners[r] || {};
      const tr = document.createElement("tr");
      for (const v of [r, o.controller || l.controller || "-", o.strength ?? l.strength ?? "-", l.step ?? "-", l.qp ?? "-",
                       l.solve !== undefined ? l.solve.toFixed(1) : "-"]) {
        const td = document.createElement("td"); td.textContent = String(v); tr.appendChild(td);
      }
      body.appendChild(tr);
    }
  }
  let lastDrawn = null;
  function draw() {
    const xmax = Math.max(state.steps && state.ts ? state.steps * state.ts : 0, state.t, 1e-3);
    for (const p of [...outputPlots, ...fixedPlots]) p.draw(xmax);
    document.getElementById("status").textContent = status();
    drawTable();
    const lp = (s) => (s.last() ? s.last().y : null);
    lastDrawn = { step: state.step, t: state.t, y: y.map((p) => lp(p[0])), y_des: y.map((p) => lp(p[1])), u: u.map(lp),
                  mu: mu.map(lp), misses: state.misses, degraded: state.degraded };
    dirty = false;
  }
  function frame() { if (dirty) draw(); requestAnimationFrame(frame); }

  connect();
  requestAnimationFrame(frame);
  // For tests and the console: the page's own state, and the values its plots end with.
  return { state, whenSubscribed: () => subscribed, whenClosed: () => closed,
           lastPlotted: () => { draw(); return lastDrawn; }, status };
})();
window.tsmpcView = view;
