// The live page of `ironcal live` (docs/live.md): one WebSocket brings the state and the cloud several times
// a second; the buttons are POSTs to the API. The token in the page's URL goes with every request.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const $ = id => document.getElementById(id);
const page = {client: null, control: false, cells: null, state: null, cloud: null, busy: false, queued: null, ws: null};
// The cloud is redrawn at most every 2x its own drawing time (a third of the time at most), so that a slow
// machine keeps the page responsive
// (the numbers are updated with every message). Exposed for the benchmark (bench/live.py).
const draws = {count: 0, skipped: 0, lastMs: 0, next: 0, fresh: false};
window.ironcalDraws = draws;

const fmt = (v, digits = 2) => (v === null || v === undefined ? "–" : Number(v).toFixed(digits));
const withToken = path => `${path}${path.includes("?") ? "&" : "?"}token=${encodeURIComponent(TOKEN)}`;

function say(text, error = false) {
  $("message").textContent = text;
  $("message").className = error ? "error" : "";
}

// ---------------------------------------------------------------- the connection

function connect() {
  const ws = new WebSocket(withToken(`ws://${location.host}/ws`));
  page.ws = ws;
  ws.onmessage = event => {
    const msg = JSON.parse(event.data);
    if (msg.type === "hello") {
      page.client = msg.client;
      page.cells = msg.cells;
      setRole(msg.role);
      drawCells();
      setupExport(msg.export_formats);
    } else if (msg.type === "role") {
      setRole(msg.role);
    } else if (msg.type === "update") {
      onUpdate(msg);
    }
  };
  ws.onclose = () => {
    $("port").textContent = "the connection to ironcal live was lost: reconnecting…";
    setTimeout(connect, 1000);
  };
}

// Render one update at a time; while one renders, only the newest waiting update is kept.
function onUpdate(msg) {
  if (page.busy) { page.queued = msg; return; }
  page.busy = true;
  render(msg)
    .then(() => { if (page.ws.readyState === WebSocket.OPEN) page.ws.send(JSON.stringify({type: "ack", seq: msg.seq, t: Date.now()})); })
    .catch(err => say(`drawing failed: ${err}`, true))
    .finally(() => {
      page.busy = false;
      if (page.queued) { const next = page.queued; page.queued = null; setTimeout(() => onUpdate(next), 0); }
    });
}

function setRole(role) {
  page.control = role === "control";
  $("role").hidden = page.control;
  if (page.state) buttons(page.state);
}

// ---------------------------------------------------------------- rendering

function render(msg) {
  const s = msg.state;
  page.state = s;
  portLine(s);
  $("n").textContent = s.n_samples + (s.session_full ? " (session full: Clear to go on)" : "");
  $("rate").textContent = `${fmt(s.rate_hz, 1)} Hz`;
  $("lost").textContent = s.lost;
  $("corrupt").textContent = s.corrupt;
  const r = s.recording;
  $("recording").textContent = r.active ? `${r.rows} rows → ${r.path}`
    : r.error ? `stopped: ${r.error}` : r.path ? `stopped (${r.path})` : "off";
  $("coverage").textContent = fmt(s.coverage_percent, 0);
  $("turn").textContent = s.turn_next || "keep turning";
  coverageMap(s);
  fitPanel(s);
  motioncalPanel(s.motioncal);
  headingDial(s.heading);
  $("events").replaceChildren(...s.events.map(text => item(text)));
  buttons(s);
  if (msg.cloud) { page.cloud = msg.cloud; draws.fresh = true; }  // the cloud comes with every few updates
  return page.cloud && draws.fresh ? drawCloud(page.cloud, s) : Promise.resolve();
}

function portLine(s) {
  const p = s.port;
  const what = {streaming: "streaming", lost: "LOST: the port went away; reconnecting (samples so far are kept)",
                waiting: `waiting for the port: ${p.waiting || ""}`, stopped: `stopped: ${p.error || "not reading"}`}[p.status];
  $("port").textContent = `${p.name}: ${what}` + (p.format ? ` · ${p.format}` : "") +
    (p.firmware ? ` · firmware ${p.firmware}` : "") + (p.reconnects ? ` · reconnected ${p.reconnects}×` : "");
  $("port").className = p.status === "streaming" ? "" : "warn";
}

function item(text, cls) {
  const li = document.createElement("li");
  li.textContent = text;
  if (cls) li.className = cls;
  return li;
}

function fitPanel(s) {
  const f = s.fit, st = s.fit_status;
  let status = f ? `fit ${f.id}: ${f.method}, model ${f.model || "–"}, ${f.n_samples} of ${f.n_session} samples, ` +
    `${fmt(f.age_s, 0)} s ago` : "no fit yet";
  if (st.running) status += " · fitting…";
  if (st.error) status += ` · the last fit failed: ${st.error}` + (st.hint ? ` (${st.hint})` : "");
  $("fit-status").textContent = status;
  $("fit-status").className = st.error ? "note error" : "note";
  $("spread").textContent = f ? fmt(f.spread_percent, 2) : "–";
  $("heading-unc").textContent = f ? fmt(f.heading_deg_rms, 2) : "–";
  $("norm").textContent = f ? `${fmt(f.field_norm, 3)} ${f.units.output}` : "–";
  $("offset").textContent = f ? f.offset.map(v => fmt(v, 2)).join("  ") + ` ${f.units.input}` : "–";
  $("matrix").textContent = f ? f.matrix.map(row => row.map(v => fmt(v, 3)).join(" ")).join(" | ") : "–";
  $("quality").replaceChildren(...(f ? f.quality : []).map(q =>
    item(`${q.passed ? "ok" : "FAIL"} ${q.check}: ${typeof q.value === "number" ? fmt(q.value, 3) : q.value} ${q.unit}`,
         q.passed ? "pass" : "fail")));
  $("warnings").replaceChildren(...(f ? f.warnings : []).map(w => item(w)));
}

function motioncalPanel(mc) {
  for (const name of ["gaps", "variance", "wobble", "fit_error"]) {
    const cell = $(`mc-${name}`);
    cell.textContent = mc ? `${fmt(mc[name], 1)} %` : "–";
    cell.className = mc ? (mc.passed[name] ? "pass" : "fail") : "";
  }
  $("mc-note").textContent = !mc ? "" : (mc.all_passed ? "MotionCal would enable Send Cal" : "MotionCal would not enable Send Cal yet") +
    (mc.basis === "fit" ? " (samples calibrated by the live fit)" : " (samples about the least-squares sphere, before a fit)");
}

function headingDial(h) {
  $("needle").setAttribute("transform", h ? `rotate(${h.magnetic_deg} 50 50)` : "");
  $("heading").textContent = h ? `magnetic heading ${fmt(h.magnetic_deg, 1)}° ± ${fmt(h.uncertainty_deg_rms, 2)}° ` +
    `(roll ${fmt(h.roll_deg, 0)}°, pitch ${fmt(h.pitch_deg, 0)}°; ${h.axes})` : "needs a fit and an accelerometer";
}

// The 98 cells drawn once, on an equal-area map: longitude across (360), z = sin(latitude) down (180).
function drawCells() {
  const svg = $("coverage-map"), ns = "http://www.w3.org/2000/svg", {z_edges: z, sectors} = page.cells;
  svg.replaceChildren();
  sectors.forEach((n, zone) => {
    for (let j = 0; j < n; j++) {
      const r = document.createElementNS(ns, "rect");
      r.setAttribute("x", 360 * j / n); r.setAttribute("width", 360 / n);
      r.setAttribute("y", 90 * (1 - z[zone + 1])); r.setAttribute("height", 90 * (z[zone + 1] - z[zone]));
      r.setAttribute("class", "empty");
      svg.appendChild(r);
    }
  });
  const dot = document.createElementNS(ns, "circle");
  dot.setAttribute("r", 4); dot.id = "direction"; dot.setAttribute("visibility", "hidden");
  svg.appendChild(dot);
}

function coverageMap(s) {
  const rects = $("coverage-map").querySelectorAll("rect");
  if (s.cell_counts) rects.forEach((r, i) => r.setAttribute("class", s.cell_counts[i] > 0 ? "covered" : "empty"));
  const dot = $("direction"), d = s.direction;
  if (!dot) return;
  dot.setAttribute("visibility", d ? "visible" : "hidden");
  if (d) {
    const lon = (Math.atan2(d[1], d[0]) * 180 / Math.PI + 360) % 360;
    dot.setAttribute("cx", lon); dot.setAttribute("cy", 90 * (1 - d[2]));
  }
  $("coverage-note").firstChild.textContent = `field directions in the ${s.coverage_frame}` +
    (s.coverage_basis ? ` (${s.coverage_basis})` : "") + "; rows +z (top) to −z, columns longitude from +x via +y; ";
}

function drawCloud(cloud, s, force = false) {
  const started = performance.now();
  if (!force && started < draws.next) { draws.skipped++; return Promise.resolve(); }
  const calibrated = $("calibrated").checked && s.fit !== null;
  const units = calibrated ? s.fit.units.output : (s.units || "");
  $("cloud-note").textContent = `${cloud.x.length} of ${s.n_samples} samples drawn (evenly spaced; the ` +
    `${cloud.trail} newest in red)` + (calibrated ? ", calibrated, with the sphere |B| = F" :
    s.fit ? ", raw, with the fitted ellipsoid" : ", raw") + "; drag to turn, scroll to zoom";
  // the cost of a draw includes the frames it takes to show it (WebGL may be software-rendered)
  const shown = () => new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)));
  return IroncalCloud.draw($("cloud"), cloud, s.fit, calibrated, units, cloud.trail).then(shown).then(() => {
    const now = performance.now();
    draws.count++; draws.fresh = false; draws.lastMs = now - started; draws.next = now + 2 * draws.lastMs;
  });
}

// ---------------------------------------------------------------- the buttons

function buttons(s) {
  const off = !page.control, hasFit = s.fit !== null, streaming = s.port.status !== "waiting";
  $("record").textContent = s.recording.active ? "Stop recording" : "Start recording";
  $("record").disabled = off || !streaming;
  $("clear").disabled = off;
  $("fit").disabled = off || s.n_samples < 10;
  $("save").disabled = off || !hasFit;
  $("send").disabled = off || !hasFit || s.port.format !== "ironcal";
  $("save-recording").disabled = !s.recording.path;
  $("export-button").disabled = off || !hasFit;
  $("calibrated").disabled = !hasFit;
}

async function post(path, busyText) {
  say(busyText);
  const response = await fetch(withToken(path), {method: "POST", headers: {"X-Ironcal-Client": page.client || ""}});
  const json = (response.headers.get("Content-Type") || "").includes("json") ? await response.json() : null;
  if (!response.ok) {
    say(json ? json.error + (json.hint ? ` (${json.hint})` : "") : `${response.status} ${await response.text()}`, true);
    return null;
  }
  return json;
}

function download(url, name = "") {
  const a = document.createElement("a");
  a.href = url; a.download = name;
  document.body.appendChild(a); a.click(); a.remove();
}

function setupExport(formats) {
  $("export").hidden = !formats;
  if (!formats) return;
  $("export-format").replaceChildren(...Object.entries(formats).map(([name, summary]) => {
    const o = document.createElement("option"); o.value = name; o.textContent = name; o.title = summary; return o;
  }));
}

$("record").onclick = async () => {
  const active = page.state && page.state.recording.active;
  const r = await post(active ? "/api/record/stop" : "/api/record/start", active ? "stopping…" : "starting…");
  if (r) say(r.recording.active ? `recording to ${r.recording.path}` : `recording stopped: ${r.recording.path || "nothing recorded"}`);
};
$("clear").onclick = async () => { if (await post("/api/clear", "clearing…")) say("cleared: the cloud, the coverage and the fit start again"); };
$("fit").onclick = async () => {
  const r = await post("/api/fit", "fitting…");
  if (r) say(`fitted: |B| spread ${fmt(r.fit.spread_percent, 2)} %, predicted heading error ${fmt(r.fit.heading_deg_rms, 2)}°`);
};
$("save").onclick = async () => {
  const r = await post("/api/save", "saving…");
  if (r) { say(`saved ${r.path} (and downloaded)`); download(withToken(r.download)); }
};
$("save-recording").onclick = () => download(withToken("/api/download/recording"));
$("send").onclick = async () => {
  const r = await post("/api/send", "sending to the board…");
  if (r) say(`sent to the board (firmware ${r.firmware}) and read back ${r.read_back}; it keeps streaming raw values`);
};
$("export-button").onclick = async () => {
  const name = $("export-format").value;
  say(`exporting as ${name}…`);
  const response = await fetch(withToken(`/api/export?format=${encodeURIComponent(name)}`),
                               {method: "POST", headers: {"X-Ironcal-Client": page.client || ""}});
  if (!response.ok) { const j = await response.json(); say(j.error, true); return; }
  const file = (response.headers.get("Content-Disposition") || "").match(/filename="([^"]+)"/);
  download(URL.createObjectURL(await response.blob()), file ? file[1] : "");
  say(`exported as ${name}`);
};
$("calibrated").onchange = () => { draws.next = 0; draws.fresh = true; };  // redraw with the next update

connect();
