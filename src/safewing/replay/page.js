// safewing replay page. Data: the JSON in #safewing-meta and the zlib + base64 typed arrays in
// #safewing-data. No network access (the page's CSP forbids it); strings only via textContent.
(function () {
  "use strict";
  const meta = JSON.parse(document.getElementById("safewing-meta").textContent);
  const N = meta.count;
  const F = meta.frameCount;
  const STATUS_COLOURS = ["#4ea1ff", "#ffb020", "#c77dff", "#ff3b3b", "#3ddc97"];
  const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 64];
  const state = {
    ready: false,
    error: null,
    frame: 0,
    frameCount: F,
    time: 0,
    playing: false,
    speed: 4,
    loop: false,
    selected: -1,
    neighbourLines: [],
    events: meta.events,
    notes: meta.notes,
    meta: meta,
    drawCount: 0,
    view: { cx: 0, cy: 0, scale: 1 },
    regions: meta.regions || [],
    regionLabels: [],
  };
  window.safewingReplay = state;
  let data = null;
  let dirty = true;
  let chartsDirty = true;
  const $ = (id) => document.getElementById(id);

  // ------------------------------------------------------------------ data
  let halfTable = null;
  function halfToFloat(bits) {
    if (!halfTable) {
      halfTable = new Float32Array(65536);
      for (let h = 0; h < 65536; h++) {
        const sign = h & 0x8000 ? -1 : 1;
        const exponent = (h >> 10) & 0x1f;
        const fraction = h & 0x3ff;
        let value;
        if (exponent === 0) value = fraction * Math.pow(2, -24);
        else if (exponent === 31) value = fraction ? NaN : Infinity;
        else value = (1 + fraction / 1024) * Math.pow(2, exponent - 15);
        halfTable[h] = sign * value;
      }
    }
    const out = new Float32Array(bits.length);
    for (let k = 0; k < bits.length; k++) out[k] = halfTable[bits[k]];
    return out;
  }

  async function decode() {
    const text = document.getElementById("safewing-data").textContent.trim();
    const binary = atob(text);
    const bytes = new Uint8Array(binary.length);
    for (let k = 0; k < binary.length; k++) bytes[k] = binary.charCodeAt(k);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    const buffer = await new Response(stream).arrayBuffer();
    const views = {};
    for (const [name, spec] of Object.entries(meta.arrays)) {
      const { type, offset, length } = spec;
      if (type === "f8") views[name] = new Float64Array(buffer, offset, length);
      else if (type === "f4") views[name] = new Float32Array(buffer, offset, length);
      else if (type === "f2") views[name] = halfToFloat(new Uint16Array(buffer, offset, length));
      else if (type === "i1") views[name] = new Int8Array(buffer, offset, length);
      else if (type === "u1") views[name] = new Uint8Array(buffer, offset, length);
      else if (type === "u2") views[name] = new Uint16Array(buffer, offset, length);
      else if (type === "u4") views[name] = new Uint32Array(buffer, offset, length);
      else throw new Error("unknown array type " + type);
    }
    return views;
  }

  // ------------------------------------------------------------------ helpers
  function frameAt(t) {
    const times = data.times;
    let lo = 0;
    let hi = F - 1;
    if (t <= times[0]) return 0;
    if (t >= times[hi]) return hi;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (times[mid] <= t) lo = mid;
      else hi = mid;
    }
    return t - times[lo] < times[hi] - t ? lo : hi;
  }
  function fmt(value, digits) {
    if (value === null || value === undefined || !isFinite(value)) return "n/a";
    const a = Math.abs(value);
    if (a !== 0 && (a < 1e-3 || a >= 1e6)) return value.toExponential(2);
    return value.toFixed(digits === undefined ? 2 : digits);
  }
  function significant(value) {
    // two significant digits, never rounded to 0 (a colour scale of 0.3 m reads ">= 0.3 m")
    if (value === null || value === undefined || !isFinite(value)) return "n/a";
    return Number(value.toPrecision(2)).toString();
  }
  function hColour(h) {
    if (!isFinite(h)) return "#8894a0";
    if (h <= 0) return "#ff2020";
    const r = Math.min(1, h / meta.hScale);
    // red (0) -> yellow (0.5) -> green (1)
    const red = r < 0.5 ? 255 : Math.round(255 * (1 - (r - 0.5) * 2));
    const green = r < 0.5 ? Math.round(70 + 185 * r * 2) : 230;
    return "rgb(" + red + "," + green + ",60)";
  }
  function el(tag, text, cls) {
    const node = document.createElement(tag);
    if (text !== undefined) node.textContent = text;
    if (cls) node.className = cls;
    return node;
  }

  // ------------------------------------------------------------------ view
  const map = $("map");
  const ctx = map.getContext("2d", { alpha: false });
  let width = 1;
  let height = 1;
  let dpr = 1;
  function resize() {
    dpr = window.devicePixelRatio || 1;
    const box = map.getBoundingClientRect();
    width = Math.max(1, box.width);
    height = Math.max(1, box.height);
    map.width = Math.round(width * dpr);
    map.height = Math.round(height * dpr);
    for (const canvas of document.querySelectorAll("canvas.chart")) {
      const b = canvas.getBoundingClientRect();
      canvas.width = Math.max(1, Math.round(b.width * dpr));
      canvas.height = Math.max(1, Math.round(b.height * dpr));
    }
    dirty = chartsDirty = true;
  }
  function fit() {
    const [x0, y0, x1, y1] = meta.bounds;
    const span = Math.max(x1 - x0, y1 - y0, 2 * meta.dSafe);
    state.view.cx = 0.5 * (x0 + x1);
    state.view.cy = 0.5 * (y0 + y1);
    state.view.scale = (0.9 * Math.min(width, height)) / span;
    dirty = true;
  }
  function toScreen(x, y) {
    const v = state.view;
    return [width / 2 + (x - v.cx) * v.scale, height / 2 - (y - v.cy) * v.scale];
  }
  function toWorld(sx, sy) {
    const v = state.view;
    return [v.cx + (sx - width / 2) / v.scale, v.cy - (sy - height / 2) / v.scale];
  }
  function zoomAt(sx, sy, factor) {
    const [wx, wy] = toWorld(sx, sy);
    const v = state.view;
    v.scale = Math.min(1e5, Math.max(1e-5, v.scale * factor));
    v.cx = wx - (sx - width / 2) / v.scale;
    v.cy = wy + (sy - height / 2) / v.scale;
    dirty = true;
  }
  function focus(x, y, span) {
    state.view.cx = x;
    state.view.cy = y;
    state.view.scale = Math.min(width, height) / span;
    dirty = true;
  }

  // ------------------------------------------------------------------ state of a frame
  function positions(frame) {
    const f = frame === undefined ? state.frame : frame;
    const xy = data.xy;
    const out = new Array(N);
    for (let i = 0; i < N; i++) out[i] = [xy[2 * (f * N + i)], xy[2 * (f * N + i) + 1]];
    return out;
  }
  function linesOf(i, f) {
    const lines = [];
    if (i < 0) return lines;
    const start = data.pair_offsets[f];
    const end = data.pair_offsets[f + 1];
    const pairs = data.pairs;
    const xy = data.xy;
    for (let p = start; p < end; p++) {
      const a = pairs[2 * p];
      const b = pairs[2 * p + 1];
      if (a !== i && b !== i) continue;
      const j = a === i ? b : a;
      const bits = data.active ? data.active[p] : 0;
      const own = a === i ? bits & 1 : bits & 2;
      const theirs = a === i ? bits & 2 : bits & 1;
      const dx = xy[2 * (f * N + i)] - xy[2 * (f * N + j)];
      const dy = xy[2 * (f * N + i) + 1] - xy[2 * (f * N + j) + 1];
      lines.push({
        neighbour: j,
        h: data.h ? data.h[p] : null,
        active: !!own,
        neighbourActive: !!theirs,
        distance: Math.hypot(dx, dy, data.z[f * N + i] - data.z[f * N + j]),
      });
    }
    return lines;
  }

  // Aircraft out of the airspace (not yet spawned, removed on arrival) are not drawn.
  const flying = (f, i) => !data.airborne || data.airborne[f * N + i] === 1;

  // ------------------------------------------------------------------ drawing the map
  function niceStep(span) {
    const power = Math.pow(10, Math.floor(Math.log10(span)));
    for (const m of [1, 2, 5, 10]) if (m * power >= span) return m * power;
    return 10 * power;
  }
  // Geofences: the keep-in area outlined (dashed green), keep-out zones filled (red), each with
  // its name drawn on the canvas as text (fillText: a name is never markup).
  function regionPath(region, ox, oy, s) {
    ctx.beginPath();
    if (region.circle) {
      const [x, y, r] = region.circle;
      ctx.arc(ox + x * s, oy - y * s, Math.max(0, r * s), 0, 2 * Math.PI);
      return [x, y + r];
    }
    const points = region.polygon;
    let top = points[0];
    points.forEach(([x, y], k) => {
      if (k === 0) ctx.moveTo(ox + x * s, oy - y * s);
      else ctx.lineTo(ox + x * s, oy - y * s);
      if (y > top[1]) top = [x, y];
    });
    ctx.closePath();
    return top;
  }
  function drawRegions(ox, oy, s) {
    const labels = [];
    for (const region of state.regions) {
      if (!region.circle && !region.polygon) continue; // altitude bounds only
      const keepIn = region.kind === "keep_in";
      const anchor = regionPath(region, ox, oy, s);
      if (keepIn) {
        ctx.strokeStyle = "rgba(61,220,151,0.85)";
        ctx.lineWidth = 1.5;
        ctx.setLineDash([8, 5]);
        ctx.stroke();
        ctx.setLineDash([]);
      } else {
        ctx.fillStyle = "rgba(255,80,80,0.22)";
        ctx.fill();
        ctx.strokeStyle = "rgba(255,110,110,0.9)";
        ctx.lineWidth = 1.2;
        ctx.stroke();
      }
      const text = String(region.label);
      ctx.fillStyle = keepIn ? "rgba(61,220,151,0.9)" : "rgba(255,150,150,0.95)";
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(text, ox + anchor[0] * s + 4, oy - anchor[1] * s - 4);
      labels.push(text);
    }
    state.regionLabels = labels;
  }
  function drawMap() {
    const f = state.frame;
    const xy = data.xy;
    const v = state.view;
    const s = v.scale;
    const ox = width / 2 - v.cx * s;
    const oy = height / 2 + v.cy * s;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#0f141a";
    ctx.fillRect(0, 0, width, height);
    const margin = 40;
    const visible = (sx, sy) => sx > -margin && sx < width + margin && sy > -margin && sy < height + margin;

    drawRegions(ox, oy, s);
    // goals
    ctx.strokeStyle = "rgba(160,170,185,0.45)";
    ctx.lineWidth = 1;
    ctx.beginPath();
    const goals = data.goals;
    for (let i = 0; i < N; i++) {
      const gx = ox + goals[2 * i] * s;
      const gy = oy - goals[2 * i + 1] * s;
      if (!visible(gx, gy)) continue;
      ctx.moveTo(gx - 3, gy - 3);
      ctx.lineTo(gx + 3, gy + 3);
      ctx.moveTo(gx + 3, gy - 3);
      ctx.lineTo(gx - 3, gy + 3);
    }
    ctx.stroke();

    // fading trails over the last ~15 s: at most trailPoints segments per aircraft (about
    // TRAIL_BUDGET segments in all), one path per age, older segments fainter
    const back = Math.min(f, trailFrames);
    const hop = Math.max(1, Math.ceil(back / trailPoints));
    const segments = Math.ceil(back / hop);
    ctx.lineWidth = 1;
    for (let age = segments; age >= 1; age--) {
      const a = Math.max(0, f - age * hop);
      const b = f - (age - 1) * hop;
      ctx.strokeStyle = "rgba(150,190,230," + (0.6 * (1 - (age - 1) / segments)).toFixed(3) + ")";
      ctx.beginPath();
      for (let i = 0; i < N; i++) {
        if (!flying(a, i) || !flying(b, i)) continue;
        const k0 = 2 * (a * N + i);
        const k1 = 2 * (b * N + i);
        const x0 = ox + xy[k0] * s;
        const y0 = oy - xy[k0 + 1] * s;
        const x1 = ox + xy[k1] * s;
        const y1 = oy - xy[k1 + 1] * s;
        if (!visible(x0, y0) && !visible(x1, y1)) continue;
        ctx.moveTo(x0, y0);
        ctx.lineTo(x1, y1);
      }
      ctx.stroke();
    }

    // events: losses of separation (red rings) and the closest approach (magenta diamond)
    const t = data.times[f];
    for (const loss of meta.events.losses) {
      if (loss.x === null) continue;
      const [ex, ey] = toScreen(loss.x, loss.y);
      if (!visible(ex, ey)) continue;
      const now = t >= loss.start - 1e-9 && t <= loss.end + 1e-9;
      ctx.strokeStyle = now ? "#ff3b3b" : "rgba(255,59,59,0.45)";
      ctx.lineWidth = now ? 2.5 : 1.2;
      ctx.beginPath();
      ctx.arc(ex, ey, Math.max(9, 0.5 * meta.dSafe * s), 0, 2 * Math.PI);
      ctx.stroke();
    }
    const closest = meta.events.closest;
    if (closest && closest.x !== null) {
      const [cx, cy] = toScreen(closest.x, closest.y);
      if (visible(cx, cy)) {
        ctx.strokeStyle = "#e040fb";
        ctx.lineWidth = 1.5;
        ctx.beginPath();
        ctx.moveTo(cx, cy - 8);
        ctx.lineTo(cx + 8, cy);
        ctx.lineTo(cx, cy + 8);
        ctx.lineTo(cx - 8, cy);
        ctx.closePath();
        ctx.stroke();
        ctx.fillStyle = "#e040fb";
        ctx.font = "11px system-ui, sans-serif";
        ctx.fillText("closest " + fmt(closest.distance, 3) + " m", cx + 10, cy - 6);
      }
    }

    // selected aircraft: sensing circle, D_s circle, neighbour lines coloured by h~
    const sel = state.selected;
    state.neighbourLines = linesOf(sel, f);
    if (sel >= 0) {
      const [sx, sy] = toScreen(xy[2 * (f * N + sel)], xy[2 * (f * N + sel) + 1]);
      if (meta.sensingRange !== null) {
        ctx.fillStyle = "rgba(78,161,255,0.07)";
        ctx.strokeStyle = "rgba(120,190,255,0.9)";
        ctx.lineWidth = 1.5;
        ctx.setLineDash([6, 4]);
        ctx.beginPath();
        ctx.arc(sx, sy, meta.sensingRange * s, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
        ctx.setLineDash([]);
      }
      ctx.strokeStyle = "rgba(255,120,120,0.9)";
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.arc(sx, sy, meta.dSafe * s, 0, 2 * Math.PI);
      ctx.stroke();
      for (const line of state.neighbourLines) {
        const j = line.neighbour;
        const [jx, jy] = toScreen(xy[2 * (f * N + j)], xy[2 * (f * N + j) + 1]);
        ctx.strokeStyle = hColour(line.h === null ? NaN : line.h);
        ctx.lineWidth = line.active ? 3.5 : 1.5;
        ctx.setLineDash(line.active ? [] : [4, 3]);
        ctx.beginPath();
        ctx.moveTo(sx, sy);
        ctx.lineTo(jx, jy);
        ctx.stroke();
      }
      ctx.setLineDash([]);
      const gx = ox + goals[2 * sel] * s;
      const gy = oy - goals[2 * sel + 1] * s;
      ctx.strokeStyle = "rgba(255,255,255,0.35)";
      ctx.lineWidth = 1;
      ctx.setLineDash([2, 4]);
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.lineTo(gx, gy);
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(gx - 6, gy - 6);
      ctx.lineTo(gx + 6, gy + 6);
      ctx.moveTo(gx + 6, gy - 6);
      ctx.lineTo(gx - 6, gy + 6);
      ctx.stroke();
    }

    // aircraft: a triangle along the heading, one path per status colour
    const theta = data.theta;
    const status = data.status;
    const size = 7;
    const bodyRadius = 0.5 * meta.dSafe * s;
    for (let code = 0; code < STATUS_COLOURS.length; code++) {
      ctx.fillStyle = STATUS_COLOURS[code];
      ctx.beginPath();
      let any = false;
      for (let i = 0; i < N; i++) {
        if (status[f * N + i] !== code || !flying(f, i)) continue;
        const px = ox + xy[2 * (f * N + i)] * s;
        const py = oy - xy[2 * (f * N + i) + 1] * s;
        if (!visible(px, py)) continue;
        const c = Math.cos(theta[f * N + i]);
        const n = Math.sin(theta[f * N + i]);
        ctx.moveTo(px + size * c, py - size * n);
        ctx.lineTo(px - 0.6 * size * c + 0.5 * size * n, py + 0.6 * size * n + 0.5 * size * c);
        ctx.lineTo(px - 0.6 * size * c - 0.5 * size * n, py + 0.6 * size * n - 0.5 * size * c);
        ctx.closePath();
        any = true;
      }
      if (any) ctx.fill();
    }
    if (bodyRadius > 3) {
      // zoomed in: each aircraft's D_s / 2 disc (two touching discs = a separation of D_s)
      ctx.strokeStyle = "rgba(220,230,240,0.5)";
      ctx.lineWidth = 1;
      ctx.beginPath();
      for (let i = 0; i < N; i++) {
        if (!flying(f, i)) continue;
        const px = ox + xy[2 * (f * N + i)] * s;
        const py = oy - xy[2 * (f * N + i) + 1] * s;
        if (px < -bodyRadius || px > width + bodyRadius || py < -bodyRadius || py > height + bodyRadius) continue;
        ctx.moveTo(px + bodyRadius, py);
        ctx.arc(px, py, bodyRadius, 0, 2 * Math.PI);
      }
      ctx.stroke();
    }
    if (sel >= 0) {
      const [sx, sy] = toScreen(xy[2 * (f * N + sel)], xy[2 * (f * N + sel) + 1]);
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(sx, sy, 11, 0, 2 * Math.PI);
      ctx.stroke();
    }

    // scale bar
    const bar = niceStep(120 / s);
    ctx.strokeStyle = "#d8dee6";
    ctx.fillStyle = "#d8dee6";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(16, height - 16);
    ctx.lineTo(16 + bar * s, height - 16);
    ctx.stroke();
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillText(bar >= 1000 ? bar / 1000 + " km" : bar >= 1 ? bar + " m" : bar * 100 + " cm", 16, height - 22);
  }

  // ------------------------------------------------------------------ panel and clock
  function updatePanel() {
    const f = state.frame;
    const t = data.times[f];
    $("clock").textContent =
      "t = " + t.toFixed(2) + " s  frame " + (f + 1) + "/" + F + (state.playing ? "  x" + state.speed : "");
    $("play").textContent = state.playing ? "pause" : "play";
    const sel = state.selected;
    const body = $("rows-body");
    body.replaceChildren();
    if (sel < 0) {
      $("sel-title").textContent = "no aircraft selected";
      $("sel-info").textContent = "click an aircraft on the map";
      return;
    }
    const k = f * N + sel;
    const code = data.status[k];
    $("sel-title").textContent = "aircraft " + sel + " \u2014 " + (meta.statusLabels[code] || "status " + code);
    const un = data.u_nominal;
    const us = data.u_safe;
    $("sel-info").textContent =
      "x, y, z  " + fmt(data.xy[2 * k], 2) + ", " + fmt(data.xy[2 * k + 1], 2) + ", " + fmt(data.z[k], 1) + " m\n" +
      "heading  " + fmt((data.theta[k] * 180) / Math.PI, 1) + " deg\n" +
      "v        " + fmt(un[3 * k], 2) + " -> " + fmt(us[3 * k], 2) + " m/s\n" +
      "omega    " + fmt(un[3 * k + 1], 4) + " -> " + fmt(us[3 * k + 1], 4) + " rad/s\n" +
      "zeta     " + fmt(un[3 * k + 2], 3) + " -> " + fmt(us[3 * k + 2], 3) + " m/s\n" +
      "senses   " + state.neighbourLines.length + " aircraft" +
      (f === F - 1 && F > 1 ? "\n(final state: no filter call; status and\n commands of the last step)" : "");
    const shown = state.neighbourLines.slice().sort((a, b) => a.distance - b.distance).slice(0, 40);
    for (const line of shown) {
      const row = document.createElement("tr");
      row.appendChild(el("td", String(line.neighbour)));
      row.appendChild(el("td", fmt(line.distance, 1)));
      row.appendChild(el("td", line.h === null ? "n/a" : fmt(line.h, 1)));
      row.appendChild(el("td", meta.hasRecorder ? (line.active ? "active" : "-") : "n/a", line.active ? "on" : ""));
      row.appendChild(
        el("td", meta.hasRecorder ? (line.neighbourActive ? "active" : "-") : "n/a", line.neighbourActive ? "on" : "")
      );
      body.appendChild(row);
    }
  }

  // ------------------------------------------------------------------ strip charts
  function chartFrame(canvas) {
    const w = canvas.width / dpr;
    const h = canvas.height / dpr;
    return { w, h, left: 46, right: w - 6, top: 14, bottom: h - 16 };
  }
  function xOf(box, t) {
    const end = data.times[F - 1] || 1;
    return box.left + ((box.right - box.left) * t) / end;
  }
  function drawSeries(c, box, ts, values, lo, hi, transform, colour) {
    c.strokeStyle = colour;
    c.lineWidth = 1.2;
    c.beginPath();
    let pen = false;
    for (let k = 0; k < values.length; k++) {
      const v = values[k];
      if (!isFinite(v)) {
        pen = false;
        continue;
      }
      const y = box.bottom - ((transform(v) - lo) / (hi - lo || 1)) * (box.bottom - box.top);
      const x = xOf(box, ts[k]);
      if (pen) c.lineTo(x, Math.max(box.top, Math.min(box.bottom, y)));
      else c.moveTo(x, Math.max(box.top, Math.min(box.bottom, y)));
      pen = true;
    }
    c.stroke();
  }
  function axes(c, box, title, ticks) {
    c.fillStyle = "#131a22";
    c.fillRect(0, 0, box.w, box.h);
    c.strokeStyle = "#34414f";
    c.lineWidth = 1;
    c.strokeRect(box.left, box.top, box.right - box.left, box.bottom - box.top);
    c.fillStyle = "#9aa7b4";
    c.font = "10px system-ui, sans-serif";
    c.fillText(title, box.left, 10);
    for (const [y, label] of ticks) {
      c.fillText(label, 2, y + 3);
      c.strokeStyle = "#1e2731";
      c.beginPath();
      c.moveTo(box.left, y);
      c.lineTo(box.right, y);
      c.stroke();
    }
    c.fillText("t [s] " + fmt(data.times[F - 1], 1), box.right - 60, box.h - 3);
  }
  function renderStatic(canvas, draw) {
    const c = canvas.getContext("2d");
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    draw(c, chartFrame(canvas));
  }
  function logRange(values, extra) {
    let lo = Infinity;
    let hi = -Infinity;
    for (const v of values) if (v > 0 && isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    for (const v of extra) if (v > 0) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo)) return [0, 1];
    return [Math.log10(lo) - 0.1, Math.log10(hi) + 0.1];
  }
  const symlog = (v) => Math.sign(v) * Math.log10(1 + Math.abs(v));
  function staticCharts() {
    const ts = data.chart_t;
    renderStatic($("chart-separation"), (c, box) => {
      const [lo, hi] = logRange(data.chart_separation, [meta.dSafe]);
      const y = (v) => box.bottom - ((Math.log10(v) - lo) / (hi - lo)) * (box.bottom - box.top);
      const ticks = [];
      for (let p = Math.ceil(lo); p <= Math.floor(hi); p++) ticks.push([y(Math.pow(10, p)), fmt(Math.pow(10, p), 0)]);
      axes(c, box, "min separation [m] (log), D_s dashed", ticks);
      for (const loss of meta.events.losses) {
        c.fillStyle = "rgba(255,59,59,0.25)";
        c.fillRect(xOf(box, loss.start), box.top, Math.max(2, xOf(box, loss.end) - xOf(box, loss.start)), box.bottom - box.top);
      }
      c.strokeStyle = "#ff3b3b";
      c.setLineDash([4, 3]);
      c.beginPath();
      c.moveTo(box.left, y(meta.dSafe));
      c.lineTo(box.right, y(meta.dSafe));
      c.stroke();
      c.setLineDash([]);
      drawSeries(c, box, ts, data.chart_separation, lo, hi, Math.log10, "#7fd1ff");
    });
    renderStatic($("chart-barrier"), (c, box) => {
      let lo = Infinity;
      let hi = -Infinity;
      for (const v of data.chart_barrier) if (isFinite(v)) { lo = Math.min(lo, symlog(v)); hi = Math.max(hi, symlog(v)); }
      if (!isFinite(lo)) { lo = -1; hi = 1; }
      lo = Math.min(lo, 0) - 0.1;
      hi = Math.max(hi, 0) + 0.1;
      const y = (v) => box.bottom - ((symlog(v) - lo) / (hi - lo)) * (box.bottom - box.top);
      const ticks = [[y(0), "0"]];
      for (let p = 1; p <= 6; p++) {
        const v = Math.pow(10, p);
        if (symlog(v) < hi) ticks.push([y(v), fmt(v, 0)]);
        if (-symlog(v) > lo) ticks.push([y(-v), fmt(-v, 0)]);
      }
      axes(c, box, "min barrier h~ over sensed pairs [m] (symlog)", ticks);
      c.strokeStyle = "#ff3b3b";
      c.beginPath();
      c.moveTo(box.left, y(0));
      c.lineTo(box.right, y(0));
      c.stroke();
      drawSeries(c, box, ts, data.chart_barrier, lo, hi, symlog, "#9be37a");
    });
    renderStatic($("chart-commands"), (c, box) => {
      const sel = state.selected;
      c.fillStyle = "#131a22";
      c.fillRect(0, 0, box.w, box.h);
      c.fillStyle = "#9aa7b4";
      c.font = "10px system-ui, sans-serif";
      if (sel < 0) {
        c.fillText("commands of the selected aircraft (nominal grey, safe coloured): click an aircraft", box.left, 12);
        return;
      }
      const names = ["v [m/s]", "omega [rad/s]", "zeta [m/s]"];
      const colours = ["#7fd1ff", "#ffb020", "#9be37a"];
      const rowHeight = (box.h - 14) / 3;
      const times = data.times;
      for (let m = 0; m < 3; m++) {
        const sub = { w: box.w, h: box.h, left: 70, right: box.w - 6, top: 12 + m * rowHeight + 2, bottom: 12 + (m + 1) * rowHeight - 4 };
        const lo = meta.lower[m];
        const hi = meta.upper[m];
        const span = hi - lo;
        const low = lo - 0.2 * span;
        const high = hi + 0.2 * span;
        c.strokeStyle = "#34414f";
        c.strokeRect(sub.left, sub.top, sub.right - sub.left, sub.bottom - sub.top);
        c.fillStyle = "#9aa7b4";
        c.fillText(names[m], 2, (sub.top + sub.bottom) / 2 + 3);
        const y = (v) => sub.bottom - ((v - low) / (high - low)) * (sub.bottom - sub.top);
        c.strokeStyle = "rgba(255,59,59,0.7)";
        c.setLineDash([4, 3]);
        c.beginPath();
        c.moveTo(sub.left, y(lo));
        c.lineTo(sub.right, y(lo));
        c.moveTo(sub.left, y(hi));
        c.lineTo(sub.right, y(hi));
        c.stroke();
        c.setLineDash([]);
        const nominal = new Float32Array(F);
        const safe = new Float32Array(F);
        for (let f = 0; f < F; f++) {
          nominal[f] = data.u_nominal[3 * (f * N + sel) + m];
          safe[f] = data.u_safe[3 * (f * N + sel) + m];
        }
        const clip = (v) => Math.max(low, Math.min(high, v));
        drawSeries(c, sub, times, nominal.map(clip), low, high, (v) => v, "#8894a0");
        drawSeries(c, sub, times, safe, low, high, (v) => v, colours[m]);
      }
      c.fillStyle = "#9aa7b4";
      c.fillText("commands of aircraft " + sel + " (nominal grey, safe coloured; bounds dashed)", 70, 10);
    });
    chartsDirty = false;
  }
  function chartBox(canvas) {
    return canvas.id === "chart-commands" ? { ...chartFrame(canvas), left: 70, top: 12 } : chartFrame(canvas);
  }
  function drawCharts() {
    // The cursors are DOM lines moved by a transform: the charts themselves are drawn once.
    const t = data.times[state.frame];
    for (const canvas of document.querySelectorAll("canvas.chart")) {
      const cursor = canvas.nextElementSibling;
      const box = chartBox(canvas);
      cursor.style.top = box.top + "px";
      cursor.style.height = box.bottom - box.top + "px";
      cursor.style.transform = "translateX(" + xOf(box, t).toFixed(1) + "px)";
    }
  }

  // ------------------------------------------------------------------ timeline
  function buildTimeline() {
    const end = data.times[F - 1] || 1;
    const marks = $("marks");
    marks.replaceChildren();
    for (const loss of meta.events.losses) {
      const mark = el("div", undefined, "mark loss");
      mark.style.left = (100 * loss.start) / end + "%";
      mark.style.width = (100 * Math.max(0, loss.end - loss.start)) / end + "%";
      mark.title = "loss of separation: " + fmt(loss.distance, 3) + " m at t = " + fmt(loss.time, 3) + " s";
      mark.addEventListener("click", () => goToEvent(loss));
      marks.appendChild(mark);
    }
    const closest = meta.events.closest;
    if (closest) {
      const mark = el("div", undefined, "mark closest");
      mark.style.left = (100 * closest.time) / end + "%";
      mark.title = "closest approach: " + fmt(closest.distance, 3) + " m at t = " + fmt(closest.time, 3) + " s";
      mark.addEventListener("click", () => goToEvent(closest));
      marks.appendChild(mark);
    }
  }
  function goToEvent(event) {
    seekTime(event.time);
    if (event.x !== null && event.x !== undefined) focus(event.x, event.y, Math.max(12 * meta.dSafe, 4 * event.distance));
    if (event.i >= 0) select(event.i);
  }

  // ------------------------------------------------------------------ actions
  function seek(frame) {
    const f = Math.max(0, Math.min(F - 1, Math.round(frame)));
    state.frame = f;
    state.time = data.times[f];
    $("scrub").value = String(f);
    dirty = true;
  }
  function seekTime(t) {
    seek(frameAt(t));
    state.time = t;
  }
  function select(i) {
    state.selected = i >= 0 && i < N ? i : -1;
    chartsDirty = dirty = true;
    draw();
  }
  function play() {
    if (state.frame >= F - 1) seek(0);
    state.playing = true;
    lastTick = null;
    dirty = true;
  }
  function pause() {
    state.playing = false;
    dirty = true;
  }
  function pick(sx, sy) {
    const xy = data.xy;
    const f = state.frame;
    let best = -1;
    let bestDistance = 12;
    for (let i = 0; i < N; i++) {
      if (!flying(f, i)) continue;
      const [px, py] = toScreen(xy[2 * (f * N + i)], xy[2 * (f * N + i) + 1]);
      const d = Math.hypot(px - sx, py - sy);
      if (d < bestDistance) {
        bestDistance = d;
        best = i;
      }
    }
    return best;
  }

  // ------------------------------------------------------------------ loop
  let lastTick = null;
  let trailFrames = 1;
  let trailPoints = 1;
  const TRAIL_BUDGET = 6000;
  let panelAt = -Infinity;
  function draw(now) {
    const t0 = performance.now();
    if (chartsDirty) staticCharts();
    const t1 = performance.now();
    drawMap();
    const t2 = performance.now();
    // While playing, the text panel follows at about 8 Hz (its layout is the page's dearest part).
    if (!state.playing || now === undefined || now - panelAt > 120) {
      updatePanel();
      panelAt = now === undefined ? -Infinity : now;
    }
    const t3 = performance.now();
    drawCharts();
    const t4 = performance.now();
    state.drawMs = { staticCharts: t1 - t0, map: t2 - t1, panel: t3 - t2, charts: t4 - t3 };
    state.drawCount++;
    dirty = false;
  }
  function tick(now) {
    if (state.playing) {
      if (lastTick !== null) {
        state.time += ((now - lastTick) / 1000) * state.speed;
        const end = data.times[F - 1];
        if (state.time >= end) {
          state.time = state.loop ? data.times[0] : end;
          state.playing = state.loop;
          dirty = true;
        }
        const frame = frameAt(state.time);
        if (frame !== state.frame) {
          state.frame = frame;
          $("scrub").value = String(frame);
          dirty = true;
        }
      }
      lastTick = now;
    }
    if (dirty) draw(now);
    requestAnimationFrame(tick);
  }

  function wire() {
    const speed = $("speed");
    for (const value of SPEEDS) {
      const option = el("option", "x" + value);
      option.value = String(value);
      if (value === state.speed) option.selected = true;
      speed.appendChild(option);
    }
    speed.addEventListener("change", () => {
      state.speed = Number(speed.value);
      dirty = true;
    });
    $("play").addEventListener("click", () => (state.playing ? pause() : play()));
    $("back").addEventListener("click", () => { pause(); seek(state.frame - 1); });
    $("fwd").addEventListener("click", () => { pause(); seek(state.frame + 1); });
    $("fit").addEventListener("click", fit);
    $("loop").addEventListener("change", () => { state.loop = $("loop").checked; });
    const scrub = $("scrub");
    scrub.max = String(F - 1);
    scrub.addEventListener("input", () => { pause(); seek(Number(scrub.value)); });
    let drag = null;
    map.addEventListener("mousedown", (e) => {
      drag = { x: e.offsetX, y: e.offsetY, cx: state.view.cx, cy: state.view.cy, moved: false };
      map.focus();
    });
    window.addEventListener("mousemove", (e) => {
      if (!drag) return;
      const box = map.getBoundingClientRect();
      const dx = e.clientX - box.left - drag.x;
      const dy = e.clientY - box.top - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
      if (drag.moved) {
        state.view.cx = drag.cx - dx / state.view.scale;
        state.view.cy = drag.cy + dy / state.view.scale;
        dirty = true;
      }
    });
    window.addEventListener("mouseup", (e) => {
      if (drag && !drag.moved && e.target === map) select(pick(e.offsetX, e.offsetY));
      drag = null;
    });
    map.addEventListener("wheel", (e) => {
      e.preventDefault();
      zoomAt(e.offsetX, e.offsetY, Math.exp(-e.deltaY * 0.0015));
    }, { passive: false });
    window.addEventListener("keydown", (e) => {
      if (e.target && e.target.tagName === "SELECT") return;
      if (e.key === " ") { e.preventDefault(); state.playing ? pause() : play(); }
      else if (e.key === "ArrowRight") { pause(); seek(state.frame + 1); }
      else if (e.key === "ArrowLeft") { pause(); seek(state.frame - 1); }
      else if (e.key === "f") fit();
      else if (e.key === "+" || e.key === "=") zoomAt(width / 2, height / 2, 1.5);
      else if (e.key === "-") zoomAt(width / 2, height / 2, 1 / 1.5);
    });
    for (const canvas of document.querySelectorAll("canvas.chart")) {
      canvas.addEventListener("click", (e) => {
        const box = chartBox(canvas);
        const end = data.times[F - 1] || 1;
        pause();
        seekTime(Math.max(0, Math.min(end, ((e.offsetX - box.left) / (box.right - box.left)) * end)));
      });
    }
    new ResizeObserver(() => { resize(); draw(); }).observe($("map-box"));
  }

  function describe() {
    document.title = "safewing replay: " + meta.name;
    $("title").textContent = meta.name;
    $("title").title = meta.name;  // the whole name on hover when the header shortens it
    const range = meta.sensingRange === null ? "unlimited" : meta.sensingRange + " m";
    $("info").textContent =
      N + " aircraft, " + fmt(meta.steps * meta.dt, 1) + " s, dt " + meta.dt + " s, R " + range + ", D_s " +
      meta.dSafe + " m, min separation " + fmt(meta.minSeparation, 3) + " m, " +
      meta.events.lossCount + " loss" + (meta.events.lossCount === 1 ? "" : "es") + " of separation";
    $("notes").textContent = meta.notes.join("; ");
    const legend = $("legend");
    legend.replaceChildren(el("div", "status (colour of the aircraft)"));
    meta.statusLabels.forEach((label, code) => {
      const key = el("div", undefined, "key");
      const swatch = el("span", undefined, "swatch");
      swatch.style.background = STATUS_COLOURS[code];
      key.appendChild(swatch);
      key.appendChild(el("span", label));
      legend.appendChild(key);
    });
    legend.appendChild(el("div", "lines: h~ red (unsafe, <= 0) to green (>= " + significant(meta.hScale) + " m); thick = own row active"));
  }

  Object.assign(state, {
    positions: positions,
    airborne: (frame) => {
      const f = frame === undefined ? state.frame : frame;
      return Array.from({ length: N }, (_, i) => flying(f, i));
    },
    linesOf: (i, f) => linesOf(i, f === undefined ? state.frame : f),
    seek: (frame) => { pause(); seek(frame); draw(); },
    seekTime: (t) => { pause(); seekTime(t); draw(); },
    select: select,
    play: play,
    pause: pause,
    fit: () => { fit(); draw(); },
    focus: (x, y, span) => { focus(x, y, span); draw(); },
    setSpeed: (value) => { state.speed = value; },
    setLoop: (value) => { state.loop = !!value; $("loop").checked = state.loop; },
    screenPosition: (i) => {
      const f = state.frame;
      const [sx, sy] = toScreen(data.xy[2 * (f * N + i)], data.xy[2 * (f * N + i) + 1]);
      const box = map.getBoundingClientRect();
      return [box.left + sx, box.top + sy];
    },
  });

  describe();
  decode()
    .then((views) => {
      data = views;
      const frameSpan = F > 1 ? (data.times[F - 1] - data.times[0]) / (F - 1) : 1;
      trailFrames = Math.max(1, Math.round(15 / Math.max(frameSpan, 1e-9)));
      trailPoints = Math.max(2, Math.min(40, Math.floor(TRAIL_BUDGET / Math.max(N, 1))));
      wire();
      resize();
      fit();
      buildTimeline();
      seek(0);
      draw();
      state.loadMs = performance.now();
      state.ready = true;
      requestAnimationFrame(tick);
    })
    .catch((error) => {
      state.error = String(error);
      $("notes").textContent = "could not read the replay data: " + error;
      throw error;
    });
})();
