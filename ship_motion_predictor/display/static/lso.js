// LSO display page: frames arrive over /ws (DisplayState.snapshot, ~10 per second).
// x axis: seconds from the newest data instant (now = 0): measured history to the left,
// forecast to the right, drawn only up to the trust horizon (the frame is cut there; beyond
// it a faint UNTRUSTED span).  The page fails closed: no frame for LINK_TIMEOUT_S -> NO-GO.
"use strict";

const LINK_TIMEOUT_S = 1.0;
const COLORS = {
  measured: "#eef3f8", lagged: "#ffb020", forecast: "#4cc9f0", band: "rgba(76,201,240,0.20)",
  bandEdge: "rgba(76,201,240,0.45)", limit: "#ff3b30", grid: "#17212b", axis: "#7f8fa0",
  now: "#eef3f8", trust: "#4cc9f0", window: "rgba(34,211,107,0.16)",
  untrusted: "rgba(127,143,160,0.08)", untrustedText: "rgba(127,143,160,0.55)",
};
const stats = window.lsoStats = { messages: 0, firstAt: null, lastAt: null, state: null, frame: null };
let frame = null;      // newest frame
let lastMsgAt = 0;     // performance.now() of the newest frame
const charts = {};

function $(id) { return document.getElementById(id); }

function fmt(v, digits = 1) {
  if (v === null || v === undefined) return "--";
  if (v === "inf") return "\u221e";
  return Number(v).toFixed(digits);
}

// ------------------------------------------------------------------ charts
function makeChart(el, key) {
  const overlay = (u) => drawOverlay(u, key);
  const opts = {
    width: el.clientWidth, height: el.clientHeight,
    legend: { show: false }, cursor: { show: false },
    scales: {
      x: { time: false, range: () => frame ? [-frame.history_s, frame.forecast_s] : [-60, 12] },
      y: { range: (u, lo, hi) => yRange(lo, hi, key) },
    },
    axes: [
      { stroke: COLORS.axis, grid: { stroke: COLORS.grid, width: 1 }, ticks: { stroke: COLORS.grid },
        values: (u, vals) => vals.map((v) => (v > 0 ? "+" : "") + v + " s"), size: 36 },
      { stroke: COLORS.axis, grid: { stroke: COLORS.grid, width: 1 }, ticks: { stroke: COLORS.grid },
        size: 56, values: (u, vals) => vals.map((v) => v.toFixed(key === "pitch" ? 1 : 2)) },
    ],
    series: [
      {},
      { label: "measured", stroke: COLORS.measured, width: 2, spanGaps: true, points: { show: false } },
      { label: "predicted earlier", stroke: COLORS.lagged, width: 1.6, dash: [8, 5], spanGaps: true,
        points: { show: false } },
      { label: "forecast", stroke: COLORS.forecast, width: 2.6, spanGaps: true, points: { show: false } },
      { label: "-k sigma", stroke: COLORS.bandEdge, width: 1, spanGaps: true, points: { show: false } },
      { label: "+k sigma", stroke: COLORS.bandEdge, width: 1, spanGaps: true, points: { show: false } },
    ],
    bands: [{ series: [5, 4], fill: COLORS.band }],
    hooks: { drawClear: [(u) => { drawUntrusted(u); drawWindow(u); }], draw: [overlay] },
  };
  const u = new uPlot(opts, [[], [], [], [], [], []], el);
  new ResizeObserver(() => u.setSize({ width: el.clientWidth, height: el.clientHeight })).observe(el);
  return u;
}

function limitsOf(key) {
  if (!frame) return [null, null];
  return key === "pitch" ? frame.limits.pitch_deg : frame.limits.ramp_z_m;
}

function yRange(lo, hi, key) {
  const [a, b] = limitsOf(key);
  let min = Math.min(lo ?? 0, a ?? 0), max = Math.max(hi ?? 0, b ?? 0);
  if (!(max > min)) { min -= 1; max += 1; }
  const pad = 0.08 * (max - min);
  return [min - pad, max + pad];
}

function callOffset() {  // x of the call's data instant (the call may be older than now)
  const w = frame && frame.window;
  return w && w.stamp_s !== null ? w.stamp_s - frame.now_s : 0;
}

function drawWindow(u) {  // announced window: a green span behind the lines
  const w = frame && frame.window;
  if (!w || w.stale || w.time_to_window_s === null || w.time_to_window_s === "inf") return;
  const len = w.window_length_s === null || w.window_length_s === "inf" ? frame.forecast_s : w.window_length_s;
  const x0 = callOffset() + w.time_to_window_s;
  const ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
  const a = u.valToPos(x0, "x", true), b = u.valToPos(x0 + len, "x", true);
  ctx.save();
  ctx.fillStyle = COLORS.window;
  ctx.fillRect(a, top, Math.max(1, b - a), h);
  ctx.restore();
}

function drawUntrusted(u) {  // beyond the trust horizon: no line, no band, a faint span
  if (!frame || frame.trust_end_s === "inf") return;
  const x0 = Math.max(0, frame.trust_end_s ?? 0);
  if (x0 >= frame.forecast_s) return;
  const ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
  const a = u.valToPos(x0, "x", true), b = u.valToPos(frame.forecast_s, "x", true);
  ctx.save();
  ctx.fillStyle = COLORS.untrusted;
  ctx.fillRect(a, top, Math.max(1, b - a), h);
  ctx.fillStyle = COLORS.untrustedText; ctx.font = `${11 * devicePixelRatio}px DejaVu Sans, sans-serif`;
  ctx.textAlign = "right";
  if (ctx.measureText("UNTRUSTED").width + 12 * devicePixelRatio < b - a)
    ctx.fillText("UNTRUSTED", b - 6 * devicePixelRatio, top + h - 8 * devicePixelRatio);
  ctx.restore();
}

function vline(u, x, color, dash, label) {
  const ctx = u.ctx, px = u.valToPos(x, "x", true);
  if (px < u.bbox.left || px > u.bbox.left + u.bbox.width) return;
  ctx.save();
  ctx.strokeStyle = color; ctx.lineWidth = 2 * devicePixelRatio; ctx.setLineDash(dash);
  ctx.beginPath(); ctx.moveTo(px, u.bbox.top); ctx.lineTo(px, u.bbox.top + u.bbox.height); ctx.stroke();
  ctx.fillStyle = color; ctx.font = `${12 * devicePixelRatio}px DejaVu Sans, sans-serif`;
  ctx.fillText(label, px + 5 * devicePixelRatio, u.bbox.top + 14 * devicePixelRatio);
  ctx.restore();
}

function drawOverlay(u, key) {
  if (!frame) return;
  const ctx = u.ctx;
  ctx.save();
  ctx.strokeStyle = COLORS.limit; ctx.lineWidth = 1.6 * devicePixelRatio;
  ctx.setLineDash([10 * devicePixelRatio, 6 * devicePixelRatio]);
  for (const y of limitsOf(key)) {
    if (y === null) continue;
    const py = u.valToPos(y, "y", true);
    ctx.beginPath(); ctx.moveTo(u.bbox.left, py); ctx.lineTo(u.bbox.left + u.bbox.width, py); ctx.stroke();
  }
  ctx.restore();
  vline(u, 0, COLORS.now, [], "NOW");
  if (typeof frame.trust_end_s === "number")
    vline(u, frame.trust_end_s, COLORS.trust, [3 * devicePixelRatio, 4 * devicePixelRatio], "TRUST");
}

function chartData(part) {
  const m = part.measured, l = part.lagged, f = part.forecast;
  return uPlot.join([[m[0], m[1]], [l[0], l[1]], [f[0], f[1], f[2], f[3]]]);
}

// ------------------------------------------------------------------ panel
const WORDS = { green: "GO", amber: "CAUTION", red: "NO-GO" };

function setStoplight(state, stale, reason) {
  $("stoplight").dataset.state = state;
  $("stoplight").dataset.stale = String(stale);
  $("panel").dataset.state = state;
  $("state-word").textContent = WORDS[state] || "NO-GO";
  $("reason").textContent = reason;
  stats.state = state;
}

function countdown(label, value, sub) {
  $("countdown-label").textContent = label;
  $("countdown").innerHTML = value;
  $("countdown-sub").innerHTML = sub || "&nbsp;";
}

function probability(w) {  // "P 0.93" beside the countdown; nothing without a probability
  const p = w && !w.stale ? w.probability : null, el = $("probability");
  el.hidden = p === null || p === undefined;
  if (el.hidden) return;
  const need = w.probability_required;
  $("p-value").textContent = `P ${p.toFixed(2)}`;
  $("p-required").textContent = need === null || need === undefined ? "" : `need ${need.toFixed(2)}`;
  el.classList.toggle("below", need !== null && need !== undefined && p < need);
}

function radarLine(r) {  // one line: newest scan's age, coverage, gain, look-ahead active
  const el = $("radar");
  el.className = "input " + (!r || !r.present ? "none" : r.stale ? "stale" : r.active ? "fresh" : "idle");
  if (!r || !r.present) { $("radar-text").textContent = "no radar"; $("radar-age").textContent = ""; return; }
  const cov = r.coverage === null ? "--" : `${Math.round(100 * r.coverage)} %`;
  const gain = r.gain === null ? "--" : r.gain.toFixed(2);
  $("radar-text").textContent = `radar ${cov} \u00b7 gain ${gain} \u00b7 ${r.active ? "active" : "probe only"}`;
  $("radar-age").textContent = r.age_s === null ? "no scan" : `${r.age_s.toFixed(1)} s`;
  el.title = r.stale ? `newest scan used older than ${r.stale_after_s} s` : "";
}

function seconds(v) {
  if (v === null || v === undefined) return "--";
  if (v === "inf") return "\u221e";
  return `${Math.max(0, v).toFixed(1)}<small>s</small>`;
}

function renderPanel() {
  const w = frame.window;
  const late = Math.max(0, callOffset() * -1);  // how far the call's instant lies behind now
  const left = (v) => (v === null || v === "inf" ? v : v - late);
  setStoplight(w.state, w.stale, w.reason || "");
  if (w.stale) countdown("NO-GO", "STALE", "predictor input lost");
  else if (w.state === "green")
    countdown("WINDOW OPEN \u2013 CLOSES IN", seconds(left(w.time_to_exceedance_s)),
      w.time_to_exceedance_s === "inf" ? "no exceedance within the trusted forecast" :
        `window ${fmt(w.window_length_s)} s`);
  else if (w.state === "amber")
    countdown("CLOSING IN", seconds(left(w.time_to_exceedance_s)), nextWindow(w, left));
  else if (w.time_to_window_s === "inf" || w.time_to_window_s === null)
    countdown("NEXT WINDOW", "NONE", "within the trusted forecast");
  else countdown("NEXT WINDOW IN", seconds(left(w.time_to_window_s)), `length ${fmt(w.window_length_s)} s`);
  probability(w);
  radarLine(frame.radar);
  $("trust").textContent = w.trust_horizon_s === null ? "--" : `${fmt(w.trust_horizon_s)} s`;
  $("ksigma").textContent = w.k_sigma === null ? "--" : `${fmt(w.k_sigma, 1)} \u03c3`;
  $("call-age").textContent = w.stamp_s === null ? "--" : `${fmt(late)} s before now`;
  for (const name of ["window", "trajectory", "imu"]) {
    const age = frame.ages_s[name], el = $(`in-${name}`);
    const fresh = age !== null && age <= frame.stale_after_s;
    el.classList.toggle("fresh", fresh); el.classList.toggle("stale", !fresh);
    el.querySelector(".age").textContent = age === null ? "never" : `${age.toFixed(1)} s`;
  }
  $("lag").textContent = fmt(frame.prediction_lag_s, 0);
  $("band-k").textContent = fmt(frame.band_k, 0);
  $("ramp-unit").textContent = `m, up +  \u00b7  measured: ${frame.ramp_source}`;
  $("clock").textContent = new Date(frame.now_s * 1000).toISOString().slice(11, 21);
}

function nextWindow(w, left) {
  if (w.time_to_window_s === null || w.time_to_window_s === "inf") return "no further window forecast";
  return `next window in ${fmt(left(w.time_to_window_s))} s (${fmt(w.window_length_s)} s)`;
}

// ------------------------------------------------------------------ link
function onFrame(text) {
  const f = JSON.parse(text);
  if (f.error) return;
  frame = f;
  const now = performance.now();
  lastMsgAt = now;
  stats.messages += 1;
  stats.firstAt = stats.firstAt ?? now;
  stats.lastAt = now;
  stats.frame = f.frame;
  setLink(true);
  renderPanel();
  charts.pitch.setData(chartData(f.pitch));
  charts.ramp.setData(chartData(f.ramp));
}

function setLink(ok) {
  const el = $("link");
  el.textContent = ok ? "LIVE" : "LINK LOST";
  el.className = "badge " + (ok ? "ok" : "bad");
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onmessage = (ev) => onFrame(ev.data);
  ws.onclose = () => setTimeout(connect, 1000);
  ws.onerror = () => ws.close();
}

setInterval(() => {  // fail closed when the frames stop
  if ((performance.now() - lastMsgAt) / 1000 > LINK_TIMEOUT_S) {
    setLink(false);
    setStoplight("red", true, "NO-GO: display link lost (no data from the lso_display node)");
    countdown("NO-GO", "LINK", "no frames from the display server");
    probability(null);
  }
}, 250);

charts.pitch = makeChart($("chart-pitch"), "pitch");
charts.ramp = makeChart($("chart-ramp"), "ramp");
window.lsoCharts = charts;
window.lsoFrame = () => frame;
connect();
