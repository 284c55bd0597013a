// Loads the bridge's built-in page in headless Chromium (Debian's chromium) and reads the page's
// own state through the DevTools protocol (over ws, tests/node's pinned package):
//   node page_check.js URL OUT.json SHOT.png
// prints "subscribed N" once the page subscribed, waits until the page saw the bridge close the
// connection (end of run), then writes tsmpcView.lastPlotted(), the status line and the pixels of
// each palette colour drawn on each canvas (in all of its plot area, and in its first tenth) to OUT, and a screenshot of the finished run to SHOT.
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");
const { spawn } = require("child_process");
const WebSocket = require("ws");

const [url, out, shot] = process.argv.slice(2);
if (!url || !out || !shot) { console.error("usage: node page_check.js URL OUT.json SHOT.png"); process.exit(2); }
const profile = fs.mkdtempSync(path.join(os.tmpdir(), "tsmpc-chromium-"));
const browser = spawn(process.env.CHROMIUM || "chromium",
  ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--remote-debugging-port=0",
   `--user-data-dir=${profile}`, "--window-size=1500,1100", "about:blank"], { stdio: ["ignore", "ignore", "pipe"] });
// Chromium's renderer, network and storage processes write to the profile too, and outlive a
// browser process killed alone. They stay in our process group, which the tests' harness leads
// us in (proc::Child, own group: its kill at the end takes them all): the processes of the group
// other than this one are Chromium's. Run from a shell that does not give us a group of our own,
// only the browser process is killed.
const procStat = (pid) => {
  const stat = fs.readFileSync(`/proc/${pid}/stat`, "utf8");
  const f = stat.slice(stat.lastIndexOf(")") + 2).split(" ");  // state, ppid, pgrp, ...
  return { state: f[0], pgrp: Number(f[2]) };
};
const leadsGroup = procStat("self").pgrp === process.pid;
const others = () => fs.readdirSync("/proc").filter((pid) => {
  if (!/^[0-9]+$/.test(pid) || Number(pid) === process.pid) return false;
  try {
    const s = procStat(pid);
    return s.pgrp === process.pid && s.state !== "Z" && s.state !== "X";  // a zombie no longer writes
  } catch { return false; }  // gone meanwhile
}).map(Number);
const killChromium = () => {
  for (const pid of leadsGroup ? others() : [browser.pid]) try { process.kill(pid, "SIGKILL"); } catch { /* gone */ }
};
let finishing = null;
// Every process of the group is stopped and gone before the profile is removed.
const finish = (code) => { finishing = code; killChromium(); };
browser.on("exit", (c) => {
  killChromium();
  // The group's other processes are not our children and send no exit event: read from /proc.
  const until = Date.now() + 10000;
  const removeWhenGone = () => {
    const left = leadsGroup ? others() : [];
    if (left.length && Date.now() < until) { killChromium(); setTimeout(removeWhenGone, 10); return; }
    if (left.length) console.error(`chromium's processes ${left.join(" ")} still run after SIGKILL: ${profile} kept`);
    else fs.rmSync(profile, { recursive: true, force: true });
    if (finishing === null) console.error(`chromium exited (${c})`);
    process.exit(finishing === null ? 1 : finishing);
  };
  removeWhenGone();
});

let stderr = "";
browser.stderr.on("data", (d) => {
  stderr += d.toString();
  const m = stderr.match(/DevTools listening on (ws:\/\/\S+)/);
  if (m && !browser.connected) { browser.connected = true; drive(m[1]).catch((e) => { console.error(e); finish(1); }); }
});

// What is drawn, read off the canvases (not the page's state): per canvas, the pixels of each
// colour of the palette (within 24 of it per channel, alpha at least 96) in the plot area: right
// of x = 48 CSS pixels (the axis labels), left of the right margin (8), below the top 20 (the
// legend's band, where the labels are written in the series' colours). `all` counts the whole
// plot area, `head` its first tenth (the run's first tenth of time). Runs in the page.
function countPixels() {
  const palette = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
  const rgb = palette.map((h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)));
  const all = {}, head = {};
  for (const c of document.querySelectorAll("canvas")) {
    const dpr = c.width / Math.max(1, c.clientWidth);
    const x0 = Math.ceil(48 * dpr), x1 = c.width - Math.ceil(8 * dpr), y0 = Math.ceil(20 * dpr);
    const xHead = x0 + Math.floor(0.1 * (x1 - x0));
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    const counts = Object.fromEntries(palette.map((h) => [h, 0]));
    const early = Object.fromEntries(palette.map((h) => [h, 0]));
    for (let y = y0; y < c.height; y++)
      for (let x = x0; x < x1; x++) {
        const i = 4 * (y * c.width + x);
        // The canvas is transparent where nothing is drawn, and getImageData un-premultiplies: a
        // line's antialiased edge keeps its colour at a partial alpha (a 1.5-pixel line across two
        // rows has no opaque pixel at all).
        if (d[i + 3] < 96) continue;
        rgb.forEach((p, k) => {
          if (Math.abs(d[i] - p[0]) <= 24 && Math.abs(d[i + 1] - p[1]) <= 24 && Math.abs(d[i + 2] - p[2]) <= 24) {
            counts[palette[k]]++;
            if (x < xHead) early[palette[k]]++;
          }
        });
      }
    all[c.id] = counts;
    head[c.id] = early;
  }
  return { all, head };
}

async function drive(endpoint) {
  const ws = new WebSocket(endpoint);
  await new Promise((r, j) => { ws.on("open", r); ws.on("error", j); });
  let next = 1;
  const pending = new Map();
  ws.on("message", (data) => {
    const m = JSON.parse(data.toString());
    if (m.id && pending.has(m.id)) { const { resolve, reject } = pending.get(m.id); pending.delete(m.id); m.error ? reject(new Error(JSON.stringify(m.error))) : resolve(m.result); }
  });
  const send = (method, params = {}, sessionId) => new Promise((resolve, reject) => {
    const id = next++; pending.set(id, { resolve, reject }); ws.send(JSON.stringify({ id, method, params, sessionId }));
  });
  const { targetId } = await send("Target.createTarget", { url: "about:blank" });
  const { sessionId } = await send("Target.attachToTarget", { targetId, flatten: true });
  const call = (m, p) => send(m, p, sessionId);
  await call("Page.enable");
  await call("Runtime.enable");
  await call("Emulation.setDeviceMetricsOverride", { width: 1500, height: 1100, deviceScaleFactor: 1, mobile: false });
  const loaded = new Promise((r) => ws.on("message", (d) => { const m = JSON.parse(d.toString()); if (m.method === "Page.loadEventFired") r(); }));
  await call("Page.navigate", { url });
  await loaded;
  const evaluate = async (expression) => {
    const r = await call("Runtime.evaluate", { expression, awaitPromise: true, returnByValue: true });
    if (r.exceptionDetails) throw new Error(`page: ${JSON.stringify(r.exceptionDetails)}`);
    return r.result.value;
  };
  const n = await evaluate("window.tsmpcView.whenSubscribed()");
  process.stdout.write(`subscribed ${n}\n`);
  await evaluate("window.tsmpcView.whenClosed()");
  const result = await evaluate("({ last: window.tsmpcView.lastPlotted(), status: window.tsmpcView.status(), " +
                                "state: { runId: window.tsmpcView.state.runId, mode: window.tsmpcView.state.mode, " +
                                "samples: window.tsmpcView.state.samples, statuses: window.tsmpcView.state.statuses } })");
  // Two animation frames: the last draw is on the canvas before the screenshot.
  await evaluate("new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))");
  const drawn = await evaluate(`(${countPixels.toString()})()`);
  result.pixels = drawn.all;
  result.head = drawn.head;
  const png = await call("Page.captureScreenshot", { format: "png" });
  fs.writeFileSync(shot, Buffer.from(png.data, "base64"));
  fs.writeFileSync(out, JSON.stringify(result));
  process.stdout.write("done\n");
  finish(0);
}
