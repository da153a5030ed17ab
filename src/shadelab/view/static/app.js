// shadelab view: the page.  Every pixel of the image comes from the server; this script only sends
// the whole state (never deltas), shows the frames and draws overlays from the data sent with them.
// At most one frame is in flight: a change made meanwhile waits in one slot (the newest wins).
"use strict";
(() => {
  const IDLE_MS = 80;                 // no input for this long: ask for the final (PNG) frame
  const $ = (id) => document.getElementById(id);
  const V = window.__viewer = {
    ready: false, state: null, features: {}, scene: null,
    stats: { sent: 0, framesShown: 0, inFlight: 0, maxInFlight: 0, latencies: [], finalLatencies: [],
             errors: [], renderMs: [], encodeMs: [], decodeMs: [], serverMs: [], roundTrips: [], lastFormat: null, lastSeq: -1, lastHeader: null, server: null, exports: 0 },
  };
  let ws = null;
  let ver = 0;                 // state version, bumped by every change
  let sentAt = 0;              // when the state in flight was sent
  let sentVer = -1, sentFinal = false, inFlightSeq = null;
  let wantFinal = true;
  let finalShownVer = -1;
  let idleTimer = null, urlTimer = null;
  let inputs = [];             // [version, time of the input] waiting for pixels
  let stopTime = null;         // when the input stopped (final-frame latency)
  let decodeChain = Promise.resolve();
  const shown = { a: { seq: -1, final: false, header: null, edges: null, png: null },
                  b: { seq: -1, final: false, header: null, edges: null, png: null } };
  let probeResult = null;
  let lastError = [-1, ""];           // [version, message] of the newest error answering a state
  const openDetails = new Set();      // <details> kept open across rebuilds of the panel
  const exportWaiters = [];

  // ------------------------------------------------------------------ small vector helpers
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const len = (a) => Math.sqrt(dot(a, a));
  const norm = (a) => { const l = len(a); return l > 0 ? mul(a, 1 / l) : a; };
  function rotate(v, axis, ang) {     // Rodrigues: v about the unit axis by ang radians
    const c = Math.cos(ang), s = Math.sin(ang);
    return add(add(mul(v, c), mul(cross(axis, v), s)), mul(axis, dot(axis, v) * (1 - c)));
  }
  function project(m, p) {           // m: clip_from_world, 16 numbers row-major -> [sx, sy, zndc, w]
    const x = m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3];
    const y = m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7];
    const z = m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11];
    const w = m[12] * p[0] + m[13] * p[1] + m[14] * p[2] + m[15];
    return [x / w, y / w, z / w, w];
  }
  function invert4(m) {              // inverse of a row-major 4x4 (Gauss-Jordan)
    const a = [];
    for (let i = 0; i < 4; i++) a.push([m[4 * i], m[4 * i + 1], m[4 * i + 2], m[4 * i + 3],
                                          i === 0 ? 1 : 0, i === 1 ? 1 : 0, i === 2 ? 1 : 0, i === 3 ? 1 : 0]);
    for (let c = 0; c < 4; c++) {
      let p = c;
      for (let r = c + 1; r < 4; r++) if (Math.abs(a[r][c]) > Math.abs(a[p][c])) p = r;
      [a[c], a[p]] = [a[p], a[c]];
      const d = a[c][c];
      if (d === 0) return null;
      for (let k = 0; k < 8; k++) a[c][k] /= d;
      for (let r = 0; r < 4; r++) if (r !== c) {
        const f = a[r][c];
        for (let k = 0; k < 8; k++) a[r][k] -= f * a[c][k];
      }
    }
    const out = [];
    for (let i = 0; i < 4; i++) for (let j = 4; j < 8; j++) out.push(a[i][j]);
    return out;
  }
  function unproject(m, sx, sy, zndc, W, H) {   // image pixel + NDC depth -> world point
    const inv = invert4(m);
    if (!inv) return null;
    const x = sx / W * 2 - 1, y = 1 - sy / H * 2;
    const r = [0, 1, 2, 3].map((i) => inv[4 * i] * x + inv[4 * i + 1] * y + inv[4 * i + 2] * zndc + inv[4 * i + 3]);
    return [r[0] / r[3], r[1] / r[3], r[2] / r[3]];
  }

  // ------------------------------------------------------------------ state in the URL
  function encodeState(st) {
    const bytes = new TextEncoder().encode(JSON.stringify(st));
    let bin = "";
    for (const b of bytes) bin += String.fromCharCode(b);
    return btoa(bin).replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, "");
  }
  function decodeState(text) {
    const b64 = text.replace(/-/g, "+").replace(/_/g, "/");
    const bin = atob(b64 + "===".slice((b64.length + 3) % 4));
    return JSON.parse(new TextDecoder().decode(Uint8Array.from(bin, (c) => c.charCodeAt(0))));
  }
  function stateFromUrl() {
    const m = /(?:^#|&)s=([A-Za-z0-9_-]+)/.exec(location.hash);
    if (!m) return null;
    try { return decodeState(m[1]); } catch (e) { showError("the link's state could not be read: " + e); return null; }
  }
  function linkUrl() { return location.href.split("#")[0] + "#s=" + encodeState(V.state); }
  function scheduleUrl() {
    if (urlTimer) return;
    urlTimer = setTimeout(() => { urlTimer = null; history.replaceState(null, "", "#s=" + encodeState(V.state)); }, 150);
  }

  // ------------------------------------------------------------------ sending states
  function changed(final) {
    ver += 1;
    inputs.push([ver, performance.now()]);
    if (inputs.length > 2000) inputs.splice(0, inputs.length - 2000);
    clearTimeout(idleTimer);
    if (final) finish();
    else {
      wantFinal = false;
      idleTimer = setTimeout(finish, IDLE_MS);
    }
    scheduleUrl();
    pump();
  }
  function finish() {                 // the input stopped: the newest state goes final
    clearTimeout(idleTimer);
    if (!wantFinal) { wantFinal = true; stopTime = performance.now(); }
    else if (stopTime === null) stopTime = performance.now();
    pump();
  }
  function pump() {
    if (!ws || ws.readyState !== 1 || V.stats.inFlight > 0) return;
    if (sentVer === ver && (sentFinal || !wantFinal)) return;
    sentVer = ver; sentFinal = wantFinal; inFlightSeq = ver;
    V.stats.inFlight = 1;
    V.stats.maxInFlight = Math.max(V.stats.maxInFlight, V.stats.inFlight);
    V.stats.sent += 1;
    sentAt = performance.now();
    ws.send(JSON.stringify({ type: "state", seq: ver, final: wantFinal, state: V.state }));
  }
  function frameDone(seq) {
    if (seq === inFlightSeq) { V.stats.inFlight = 0; inFlightSeq = null; pump(); }
  }

  // ------------------------------------------------------------------ receiving
  function connect() {
    const url = new URL("ws", location.href);
    url.protocol = url.protocol === "https:" ? "wss:" : "ws:";
    url.hash = "";
    ws = new WebSocket(url.href);
    ws.binaryType = "arraybuffer";
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") onText(JSON.parse(ev.data));
      else onFrame(ev.data);
    };
    ws.onclose = () => { setStatus("disconnected: reload the page (the server may have stopped)"); V.stats.closed = true; };
  }
  function onText(msg) {
    if (msg.type === "init") return onInit(msg);
    if (msg.type === "error") {
      V.stats.errors.push(msg.message);
      if (V.stats.errors.length > 200) V.stats.errors.shift();
      showError(msg.message);
      if (msg.seq === ver) lastError = [ver, msg.message];
      if (msg.seq !== null && msg.seq !== undefined) frameDone(msg.seq);
      const w = exportWaiters.find((x) => x.seq === msg.seq);
      if (w) { exportWaiters.splice(exportWaiters.indexOf(w), 1); w.reject(new Error(msg.message)); }
      return;
    }
    if (msg.type === "export") {
      V.stats.exports += 1;
      showExport(msg);
      const w = exportWaiters.find((x) => x.seq === msg.seq);
      if (w) { exportWaiters.splice(exportWaiters.indexOf(w), 1); w.resolve(msg); }
      return;
    }
    if (msg.type === "probe") { probeResult = msg; V.lastProbe = msg; showProbe(msg); drawOverlay("a"); }
  }
  function onFrame(buf) {
    const dv = new DataView(buf);
    const hlen = dv.getUint32(0, false);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, hlen)));
    const start = 4 + hlen;
    const image = new Uint8Array(buf, start, header.image_bytes);
    const edges = header.extra_bytes ? new Float32Array(buf.slice(start + header.image_bytes,
                                                                  start + header.image_bytes + header.extra_bytes)) : null;
    const arrived = performance.now();
    if (header.last && header.seq === inFlightSeq) {
      V.stats.roundTrips.push(arrived - sentAt);
      if (V.stats.roundTrips.length > 20000) V.stats.roundTrips.splice(0, 10000);
    }
    header.arrived = arrived;
    if (header.last) frameDone(header.seq);
    V.stats.server = header.server;
    decodeChain = decodeChain.then(() => show(header, image, edges)).catch((e) => showError("could not show a frame: " + e));
  }
  async function show(header, image, edges) {
    const side = header.side;
    const s = shown[side];
    if (header.seq < s.seq || (header.seq === s.seq && s.final && !header.final)) return;   // older than what is shown
    const blob = new Blob([image], { type: header.format === "png" ? "image/png" : "image/jpeg" });
    const bmp = await createImageBitmap(blob, { colorSpaceConversion: "none", premultiplyAlpha: "none" });
    const view = $("view-" + side);
    const cv = view.querySelector("canvas.img"), ov = view.querySelector("canvas.ovl");
    if (cv.width !== header.width || cv.height !== header.height) {
      cv.width = ov.width = header.width; cv.height = ov.height = header.height;
    }
    cv.getContext("2d").drawImage(bmp, 0, 0);
    bmp.close();
    Object.assign(s, { seq: header.seq, final: header.final, header, edges });
    if (header.final) s.png = image.slice();
    drawOverlay(side);
    if (side === "a" || !V.state.b) {
      const now = performance.now();
      if (side === "a") {
        V.stats.renderMs.push(header.render_ms);
        V.stats.decodeMs.push(performance.now() - header.arrived);
        V.stats.serverMs.push(header.server_ms);
        V.stats.encodeMs.push(header.encode_ms);
        if (V.stats.renderMs.length > 20000) { for (const k of ["renderMs", "encodeMs", "decodeMs", "serverMs"]) V.stats[k].splice(0, 10000); }
        const keep = [];
        for (const [v, t] of inputs) { if (v <= header.seq) V.stats.latencies.push(now - t); else keep.push([v, t]); }
        inputs = keep;
        if (V.stats.latencies.length > 20000) V.stats.latencies.splice(0, 10000);
      }
    }
    if (header.last) {
      V.stats.framesShown += 1;
      V.stats.lastFormat = header.format;
      V.stats.lastSeq = header.seq;
      V.stats.lastHeader = header;
      if (header.final && header.seq === ver) {
        if (stopTime !== null) { V.stats.finalLatencies.push(performance.now() - stopTime); stopTime = null; }
        finalShownVer = ver;
      }
      hideError();
      const lat = V.stats.latencies.length ? V.stats.latencies[V.stats.latencies.length - 1] : 0;
      setStatus(`frame ${header.seq} · ${header.format} · ${header.width}×${header.height} · render ` +
                `${header.render_ms.toFixed(1)} ms · encode ${header.encode_ms.toFixed(1)} ms · input→pixels ` +
                `${lat.toFixed(0)} ms · in flight ≤ ${V.stats.maxInFlight}`);
    }
  }

  // ------------------------------------------------------------------ overlays
  function handles(header) {          // light handles in image pixels: [{i, x, y, z, kind}]
    const m = header.clip_from_world, W = header.width, H = header.height, out = [];
    const c = V.scene.center, R = V.scene.radius;
    (V.state.lights || []).forEach((lt, i) => {
      let p = null, kind = lt.type;
      if ((lt.type === "point" || lt.type === "spot") && lt.position) p = lt.position;
      else if (lt.type === "directional" && lt.direction) p = sub(c, mul(norm(lt.direction), R));   // on the bounding sphere: in view when framed
      if (!p) return;
      const q = project(m, p);
      if (!(q[3] > 0)) return;
      out.push({ i, kind, p, x: (q[0] + 1) * W / 2, y: (1 - q[1]) * H / 2, z: q[2] });
    });
    return out;
  }
  function drawOverlay(side) {
    const s = shown[side];
    if (!s.header) return;
    const ov = $("view-" + side).querySelector("canvas.ovl");
    const g = ov.getContext("2d");
    g.clearRect(0, 0, ov.width, ov.height);
    const header = s.header, m = header.clip_from_world, W = header.width, H = header.height;
    if (V.state.wire && s.edges) {
      g.strokeStyle = "rgba(80, 220, 255, 0.55)"; g.lineWidth = 1; g.beginPath();
      const e = s.edges;
      for (let k = 0; k + 3 < e.length; k += 4) { g.moveTo(e[k], e[k + 1]); g.lineTo(e[k + 2], e[k + 3]); }
      g.stroke();
    }
    if (V.state.gizmo !== false) {
      const c = V.scene.center;
      for (const h of handles(header)) {
        const lt = V.state.lights[h.i];
        g.strokeStyle = "#ffd21f"; g.fillStyle = "rgba(255, 210, 31, 0.35)"; g.lineWidth = 2;
        let tip = null;
        if (h.kind === "directional") tip = c;
        else if (h.kind === "spot" && lt.direction) tip = add(lt.position, mul(norm(lt.direction), 0.5 * V.scene.radius));
        if (tip) {
          const q = project(m, tip);
          if (q[3] > 0) {
            const tx = (q[0] + 1) * W / 2, ty = (1 - q[1]) * H / 2;
            g.beginPath(); g.moveTo(h.x, h.y); g.lineTo(tx, ty); g.stroke();
            const a = Math.atan2(ty - h.y, tx - h.x);
            g.beginPath(); g.moveTo(tx, ty);
            g.lineTo(tx - 9 * Math.cos(a - 0.4), ty - 9 * Math.sin(a - 0.4));
            g.lineTo(tx - 9 * Math.cos(a + 0.4), ty - 9 * Math.sin(a + 0.4)); g.closePath(); g.fill(); g.stroke();
          }
        }
        g.beginPath(); g.arc(h.x, h.y, 7, 0, 2 * Math.PI); g.fill(); g.stroke();
        g.fillStyle = "#ffd21f"; g.font = "11px sans-serif"; g.fillText("L" + h.i, h.x + 9, h.y - 7);
      }
    }
    if (side === "a" && probeResult && probeResult.result) drawProbe(g, header, probeResult);
  }
  function drawProbe(g, header, pr) {  // the probe's world-space vectors at its point (probe.py)
    const r = pr.result, m = header.clip_from_world, W = header.width, H = header.height;
    g.strokeStyle = "#fff"; g.lineWidth = 1; g.beginPath(); g.arc(pr.x + 0.5, pr.y + 0.5, 4, 0, 2 * Math.PI); g.stroke();
    const w = r.world;
    if (!w || !Array.isArray(w.p)) return;
    const arrows = [["n", w.n, "#4f4"], ["v", w.v, "#4cf"]];
    (r.lights || []).forEach((lt, i) => {
      if (!lt.world) return;
      const tag = r.lights.length > 1 ? String(i) : "";
      arrows.push(["l" + tag, lt.world.l, "#ff4"], ["r" + tag, lt.world.r, "#f6f"], ["h" + tag, lt.world.h, "#f84"]);
    });
    const scale = 0.3 * V.scene.radius, a = project(m, w.p);
    if (!(a[3] > 0)) return;
    const ax = (a[0] + 1) * W / 2, ay = (1 - a[1]) * H / 2;
    g.font = "11px sans-serif";
    for (const [name, d, colour] of arrows) {
      if (!Array.isArray(d) || d.length !== 3) continue;
      const b = project(m, add(w.p, mul(norm(d), scale)));
      if (!(b[3] > 0)) continue;
      const bx = (b[0] + 1) * W / 2, by = (1 - b[1]) * H / 2;
      g.strokeStyle = colour; g.lineWidth = 2; g.beginPath(); g.moveTo(ax, ay); g.lineTo(bx, by); g.stroke();
      g.fillStyle = colour; g.fillText(name, bx + 3, by);
    }
  }

  // ------------------------------------------------------------------ pointer: orbit, pan, zoom, gizmo, probe
  function imageXY(ev, ov) {
    const r = ov.getBoundingClientRect();
    return [(ev.clientX - r.left) * ov.width / r.width, (ev.clientY - r.top) * ov.height / r.height];
  }
  function fitClipRange() {            // near/far enclosing the objects' box, as framing.fit_depth does
    const cam = V.state.camera, lo = V.scene.lo, hi = V.scene.hi, f = norm(sub(cam.target, cam.eye));
    const depths = [];
    for (const x of [lo[0], hi[0]]) for (const y of [lo[1], hi[1]]) for (const z of [lo[2], hi[2]])
      depths.push(dot(sub([x, y, z], cam.eye), f));
    const farthest = Math.max(...depths);
    if (!(farthest > 0)) return;
    cam.near = Math.max(Math.min(...depths) * 0.5, farthest * 1e-5);
    cam.far = Math.max(farthest * 1.5, cam.near * 2);
  }
  function orbit(dx, dy) {
    const cam = V.state.camera, up = norm(cam.up);
    let off = sub(cam.eye, cam.target);
    off = rotate(off, up, -dx * 0.008);
    const right = norm(cross(mul(off, -1), up));
    const tilted = rotate(off, right, -dy * 0.008);
    const cosUp = dot(norm(tilted), up);
    if (Math.abs(cosUp) < 0.995) off = tilted;
    cam.eye = add(cam.target, off);
    fitClipRange();
  }
  function pan(dx, dy, H) {
    const cam = V.state.camera, f = norm(sub(cam.target, cam.eye)), right = norm(cross(f, cam.up)), u = cross(right, f);
    const d = len(sub(cam.target, cam.eye));
    const s = cam.projection === "perspective" ? 2 * d * Math.tan(cam.fov_y * Math.PI / 360) / H : cam.height / H;
    const delta = add(mul(right, -dx * s), mul(u, dy * s));
    cam.eye = add(cam.eye, delta); cam.target = add(cam.target, delta);
    fitClipRange();
  }
  function zoom(k) {
    const cam = V.state.camera;
    if (cam.projection === "orthographic") cam.height *= k;
    else cam.eye = add(cam.target, mul(sub(cam.eye, cam.target), k));
    fitClipRange();
  }
  function setupPointer(side) {
    const ov = $("view-" + side).querySelector("canvas.ovl");
    let drag = null;
    ov.addEventListener("contextmenu", (e) => e.preventDefault());
    ov.addEventListener("pointerdown", (ev) => {
      const s = shown[side];
      if (!s.header) return;
      ov.setPointerCapture(ev.pointerId);
      const [x, y] = imageXY(ev, ov);
      let hit = null;
      if (V.state.gizmo !== false)
        for (const h of handles(s.header)) if (Math.hypot(h.x - x, h.y - y) <= 10) hit = h;
      drag = { x, y, x0: x, y0: y, moved: false, mode: hit ? "light" : (ev.button === 2 || ev.shiftKey ? "pan" : "orbit"),
               handle: hit, header: s.header };
      ev.preventDefault();
    });
    ov.addEventListener("pointermove", (ev) => {
      if (!drag) return;
      const [x, y] = imageXY(ev, ov);
      const dx = x - drag.x, dy = y - drag.y;
      if (!drag.moved && Math.hypot(x - drag.x0, y - drag.y0) < 3) return;
      drag.moved = true; drag.x = x; drag.y = y;
      if (drag.mode === "orbit") { orbit(dx, dy); refreshCamera(); }
      else if (drag.mode === "pan") { pan(dx, dy, drag.header.height); refreshCamera(); }
      else {
        const h = drag.handle, lt = V.state.lights[h.i], hd = drag.header;
        const p = unproject(hd.clip_from_world, x, y, h.z, hd.width, hd.height);
        if (!p) return;
        if (h.kind === "directional") lt.direction = norm(sub(V.scene.center, p));
        else lt.position = p;
        refreshLight(h.i);
      }
      changed(false);
    });
    const up = (ev) => {
      if (!drag) return;
      const d = drag; drag = null;
      if (d.moved) finish();
      else if (V.features.probe && d.mode !== "light") {
        const [x, y] = imageXY(ev, ov);
        ws.send(JSON.stringify({ type: "probe", seq: ver, state: V.state, x, y }));
      }
    };
    ov.addEventListener("pointerup", up);
    ov.addEventListener("pointercancel", up);
    ov.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      zoom(Math.exp(Math.max(-0.5, Math.min(0.5, ev.deltaY * 0.0015))));
      refreshCamera();
      changed(false);
    }, { passive: false });
  }

  // ------------------------------------------------------------------ controls
  const el = (tag, attrs = {}, ...kids) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (k === "text") e.textContent = v; else if (v !== undefined && v !== null && v !== false) e.setAttribute(k, v === true ? "" : v);
    }
    for (const k of kids) e.append(k);
    return e;
  };
  const getPath = (path) => path.reduce((o, k) => (o == null ? undefined : o[k]), V.state);
  function setPath(path, value) {
    let o = V.state;
    for (const k of path.slice(0, -1)) o = o[k];
    o[path[path.length - 1]] = value;
  }
  const idOf = (path) => "c-" + path.join("-");
  // a binding: where a control reads and writes its value (a path in the state, or functions)
  const at = (path) => ({ id: idOf(path), get: () => getPath(path), set: (v) => setPath(path, v) });
  const hex = (c) => "#" + c.map((x) => Math.round(Math.max(0, Math.min(1, x)) * 255).toString(16).padStart(2, "0")).join("");
  const unhex = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);
  const fmt = (v) => (Math.abs(v) >= 1000 || v === Math.round(v) ? String(Math.round(v * 1000) / 1000) : String(+v.toPrecision(4)));
  const B = (b) => (Array.isArray(b) ? at(b) : b);

  function row(label, ...kids) { return el("div", { class: "row" }, el("label", { text: label }), ...kids); }
  function select(label, bind, options, rebuild) {
    bind = B(bind);
    const s = el("select", { id: bind.id });
    for (const o of options) s.append(el("option", { value: o, text: o }));
    s.value = bind.get();
    s.addEventListener("change", () => { bind.set(s.value); if (rebuild) rebuild(); changed(true); });
    return row(label, s);
  }
  function checkbox(label, bind, onChange) {
    bind = B(bind);
    const c = el("input", { type: "checkbox", id: bind.id });
    c.checked = !!bind.get();
    c.addEventListener("change", () => { bind.set(c.checked); if (onChange) onChange(); else changed(true); });
    return row(label, c);
  }
  function slider(label, bind, min, max, step, { log = false } = {}) {
    // log: slider t in [0, 1] -> 0 at t = 0, else min * (max / min)^t (shininess)
    bind = B(bind);
    const toT = (v) => (log ? (v <= 0 ? 0 : Math.max(0, Math.min(1, Math.log(v / min) / Math.log(max / min)))) : v);
    const fromT = (t) => (log ? (t <= 0 ? 0 : min * Math.pow(max / min, t)) : t);
    const r = el("input", { type: "range", id: bind.id, min: log ? 0 : min, max: log ? 1 : max, step: log ? 0.001 : step });
    const n = el("input", { type: "number", class: "val", id: bind.id + "-n", step: "any", min: log ? 0 : min,
                            max: log ? undefined : max });
    const cur = bind.get() ?? 0;
    r.value = toT(cur); n.value = fmt(cur);
    r.addEventListener("input", () => { const v = fromT(+r.value); n.value = fmt(v); bind.set(v); changed(false); });
    r.addEventListener("change", () => finish());
    n.addEventListener("change", () => { const v = +n.value; if (Number.isFinite(v)) { r.value = toT(v); bind.set(v); changed(true); } });
    return row(label, r, n);
  }
  function number(label, bind, { min, max, step = "any", integer = false } = {}) {
    bind = B(bind);
    const n = el("input", { type: "number", id: bind.id, min, max, step });
    n.value = bind.get();
    n.addEventListener("change", () => {
      let v = +n.value;
      if (!Number.isFinite(v)) return;
      if (integer) v = Math.round(v);
      bind.set(v); changed(true);
    });
    return row(label, n);
  }
  function color(label, bind) {
    bind = B(bind);
    const c = el("input", { type: "color", id: bind.id });
    c.value = hex(bind.get() || [0, 0, 0]);
    c.addEventListener("input", () => { bind.set(unhex(c.value)); changed(false); });
    c.addEventListener("change", () => finish());
    return row(label, c);
  }
  function vec3(label, path) {
    const box = el("span", { class: "vec" });
    const v = getPath(path) || [0, 0, 0];
    for (let k = 0; k < 3; k++) {
      const n = el("input", { type: "number", step: "any", id: idOf([...path, k]) });
      n.value = fmt(v[k]);
      n.addEventListener("change", () => {
        const x = +n.value;
        if (!Number.isFinite(x)) return;
        const cur = (getPath(path) || [0, 0, 0]).slice(); cur[k] = x; setPath(path, cur); changed(true);
      });
      box.append(n);
    }
    return row(label, box);
  }
  function refreshCamera() {          // the number boxes of the camera after an orbit, pan or zoom
    const cam = V.state.camera;
    for (const key of ["eye", "target"])
      for (let k = 0; k < 3; k++) { const n = $(idOf(["camera", key, k])); if (n) n.value = fmt(cam[key][k]); }
    const h = $(idOf(["camera", "height"]));
    if (h) h.value = fmt(cam.height);
  }
  function refreshLight(i) {           // the number boxes of a light dragged in the view
    const lt = V.state.lights[i];
    for (const key of ["position", "direction"]) {
      if (!lt[key]) continue;
      for (let k = 0; k < 3; k++) { const n = $(idOf(["lights", i, key, k])); if (n) n.value = fmt(lt[key][k]); }
    }
  }

  function renderControls(base, prefix) {     // the [render] table at path prefix (A: ["render"], B: ["b", "render"])
    const f = document.createDocumentFragment();
    f.append(select("shading", [...prefix, "shading"], ["flat", "gouraud", "phong"]));
    f.append(select("lighting", [...prefix, "lighting"], ["phong", "blinn-phong"]));
    f.append(select("blinn_exponent", [...prefix, "blinn_exponent"], ["same", "matched"]));
    f.append(select("viewer", [...prefix, "viewer"], ["local", "infinite"]));
    f.append(select("space", [...prefix, "space"], ["object", "world", "eye", "tangent"]));
    f.append(select("flat_normal", [...prefix, "flat_normal"], ["face", "provoking"]));
    f.append(checkbox("two_sided", [...prefix, "two_sided"]));
    f.append(select("cull", [...prefix, "cull"], ["none", "back", "front"]));
    if (prefix[0] === "render") {
      f.append(checkbox("attenuate_ambient", [...prefix, "attenuate_ambient"]));
      f.append(color("global_ambient", [...prefix, "global_ambient"]));
    }
    const mistakes = V.features.mistakes || [];
    if (mistakes.length) {
      const did = idOf([...prefix, "mistakes"]);
      const d = el("details", { id: did, open: openDetails.has(did) }, el("summary", { text: "classic mistakes" }));
      d.addEventListener("toggle", () => { if (d.open) openDetails.add(did); else openDetails.delete(did); });
      const box = el("div", { class: "checks" });
      const path = [...prefix, "mistakes"];
      for (const name of mistakes) {
        const c = el("input", { type: "checkbox", id: idOf([...path, name]), "data-mistake": name });
        c.checked = (getPath(path) || []).includes(name);
        c.addEventListener("change", () => {
          const cur = new Set(getPath(path) || []);
          if (c.checked) cur.add(name); else cur.delete(name);
          setPath(path, mistakes.filter((m) => cur.has(m)));
          changed(true);
        });
        box.append(el("label", {}, c, " " + name));
      }
      d.append(box); f.append(d);
    }
    const aovs = V.features.aovs || [];
    if (aovs.length) {
      const tpath = prefix[0] === "b" ? ["b", "term"] : ["term"];
      if (getPath(tpath) === undefined) setPath(tpath, "color");
      f.append(select("term", tpath, aovs));
    }
    return f;
  }

  function buildPanel() {
    const st = V.state, box = $("controls");
    box.replaceChildren();
    const fs = (title, ...kids) => el("fieldset", {}, el("legend", { text: title }), ...kids);
    box.append(fs("Render", renderControls(st, ["render"])));
    box.append(fs("Image",
      number("width", ["image", "width"], { min: 1, max: V.limits.max_side, step: 1, integer: true }),
      number("height", ["image", "height"], { min: 1, max: V.limits.max_side, step: 1, integer: true }),
      number("samples", ["image", "samples"], { min: 1, max: 16, step: 1, integer: true })));
    const cam = fs("Camera", select("projection", ["camera", "projection"], ["perspective", "orthographic"], buildPanel));
    if (st.camera.projection === "perspective") cam.append(slider("fov_y", ["camera", "fov_y"], 5, 150, 0.5));
    else cam.append(number("height", ["camera", "height"], { min: 1e-6 }));
    cam.append(vec3("eye", ["camera", "eye"]), vec3("target", ["camera", "target"]));
    box.append(cam);

    const lights = fs("Lights");
    st.lights.forEach((lt, i) => {
      const f = el("fieldset", {}, el("legend", { text: "light " + i }));
      const fixType = () => {
        if ((lt.type === "point" || lt.type === "spot") && !lt.position)
          lt.position = add(V.scene.center, mul(norm(sub(st.camera.eye, V.scene.center)), 2 * V.scene.radius));
        if ((lt.type === "directional" || lt.type === "spot") && !lt.direction)
          lt.direction = lt.position ? norm(sub(V.scene.center, lt.position)) : [-1, -1, -1];
        if (lt.type === "spot" && (lt.spot_cutoff === null || lt.spot_cutoff === undefined)) lt.spot_cutoff = 30;
        buildPanel();
      };
      f.append(select("type", ["lights", i, "type"], ["directional", "point", "spot"], fixType));
      f.append(color("ambient", ["lights", i, "ambient"]), color("diffuse", ["lights", i, "diffuse"]),
               color("specular", ["lights", i, "specular"]));
      if (lt.type !== "directional") f.append(vec3("position", ["lights", i, "position"]));
      if (lt.type !== "point") f.append(vec3("direction", ["lights", i, "direction"]));
      if (lt.type !== "directional") f.append(vec3("attenuation", ["lights", i, "attenuation"]));
      if (lt.type === "spot") {
        f.append(slider("spot_cutoff", ["lights", i, "spot_cutoff"], 1, 180, 0.5));
        f.append(slider("spot_exponent", ["lights", i, "spot_exponent"], 0, 128, 0.5));
      }
      const rm = el("button", { type: "button", class: "small", text: "remove" });
      rm.addEventListener("click", () => { st.lights.splice(i, 1); buildPanel(); changed(true); });
      f.append(rm);
      lights.append(f);
    });
    if (st.lights.length < V.limits.max_lights) {
      const addb = el("button", { type: "button", class: "small", id: "add-light", text: "add a point light" });
      addb.addEventListener("click", () => {
        st.lights.push({ type: "point", position: add(st.camera.eye, [0, V.scene.radius, 0]), direction: null,
                         ambient: [0, 0, 0], diffuse: [1, 1, 1], specular: [1, 1, 1], attenuation: [1, 0, 0],
                         spot_cutoff: null, spot_exponent: 0 });
        buildPanel(); changed(true);
      });
      lights.append(addb);
    }
    box.append(lights);

    const objects = fs("Objects");
    V.scene.objects.forEach((obj, i) => {
      const f = el("fieldset", {}, el("legend", { text: `${i}: ${obj.name}` }));
      // the controls show the object's material; the first edit copies it into the state
      const mat = (k) => ({ id: idOf(["materials", i, k]), get: () => (st.materials[i] || obj.material)[k],
                            set: (v) => { if (!st.materials[i]) st.materials[i] = JSON.parse(JSON.stringify(obj.material));
                                          st.materials[i][k] = v; } });
      for (const k of ["ambient", "diffuse", "specular", "emission"]) f.append(color(k, mat(k)));
      f.append(slider("shininess", mat("shininess"), 1, 4096, 1, { log: true }));
      if (st.materials[i]) {
        const rb = el("button", { type: "button", class: "small", text: "the object's own material" });
        rb.addEventListener("click", () => { st.materials[i] = null; buildPanel(); changed(true); });
        f.append(rb);
      }
      objects.append(f);
    });
    box.append(objects);

    const ab = fs("A/B split", checkbox("split A/B", { id: "c-ab", get: () => !!st.b, set: (on) => {
      st.b = on ? { render: JSON.parse(JSON.stringify(st.render)), term: st.term || "color" } : null; } },
      () => { buildPanel(); changed(true); }));
    if (st.b) ab.append(renderControls(st.b, ["b", "render"]));
    box.append(ab);
    $("view-b").hidden = !st.b;

    box.append(fs("Overlays",
      checkbox("light gizmo", ["gizmo"], () => { drawOverlay("a"); drawOverlay("b"); scheduleUrl(); }),
      checkbox("wireframe", ["wire"])));
  }

  // ------------------------------------------------------------------ export, errors, status
  function requestExport() {
    return new Promise((resolve, reject) => {
      const seq = ver;
      exportWaiters.push({ seq, resolve, reject });
      ws.send(JSON.stringify({ type: "export", seq, state: V.state }));
    });
  }
  function showExport(msg) {
    $("export-out").hidden = false;
    $("export-toml").value = msg.toml + (msg.toml_b ? "\n# ---- B side ----\n" + msg.toml_b.split("\n").map((l) => "# " + l).join("\n") : "");
    $("export-cmd").textContent = msg.command + (msg.command_b ? "\n# B: " + msg.command_b : "") +
      (msg.command.includes("shadelab-view.toml") ? "\n# (after saving the scene file above as shadelab-view.toml)" : "");
    $("export-link").value = linkUrl();
    V.lastExport = msg;
  }
  function showProbe(msg) {
    const out = $("probe-out");
    out.hidden = false;
    out.textContent = `probe at pixel (${msg.x}, ${msg.y}):\n` + (msg.text || JSON.stringify(msg.result, null, 1));
  }
  function showError(text) { const e = $("error"); e.textContent = text; e.hidden = false; }
  function hideError() { $("error").hidden = true; }
  function setStatus(text) { $("status").textContent = text; }

  function onInit(msg) {
    V.features = msg.features || {};
    V.scene = msg.scene;
    V.limits = msg.limits;
    V.initial = msg.state;
    V.state = stateFromUrl() || JSON.parse(JSON.stringify(msg.state));
    if (V.state.gizmo === undefined) V.state.gizmo = true;
    $("scene-name").textContent = msg.scene.name;
    $("probe-hint").hidden = !V.features.probe;
    buildPanel();
    V.ready = true;
    changed(true);
  }

  // ------------------------------------------------------------------ hooks for tests and benchmarks
  V.setState = (st, final = true) => { V.state = st; buildPanel(); changed(final); };
  V.change = (path, value, final = true) => { setPath(path, value); buildPanel(); changed(final); };
  V.finish = () => finish();
  V.version = () => ver;
  V.requestExport = requestExport;
  V.link = linkUrl;
  V.orbit = (dx, dy, final = false) => { orbit(dx, dy); changed(final); };
  V.pngBase64 = (side = "a") => {
    const b = shown[side].png;
    if (!b) return null;
    let bin = "";
    for (let k = 0; k < b.length; k += 0x8000) bin += String.fromCharCode.apply(null, b.subarray(k, k + 0x8000));
    return btoa(bin);
  };
  V.canvasBase64 = (side = "a") => {   // the shown pixels, RGBA bytes
    const cv = $("view-" + side).querySelector("canvas.img");
    const d = cv.getContext("2d").getImageData(0, 0, cv.width, cv.height).data;
    let bin = "";
    for (let k = 0; k < d.length; k += 0x8000) bin += String.fromCharCode.apply(null, d.subarray(k, k + 0x8000));
    return btoa(bin);
  };
  V.probe = (x, y) => new Promise((resolve) => {     // the probe at image pixel (x, y); resolves with its answer
    const before = V.lastProbe;
    ws.send(JSON.stringify({ type: "probe", seq: ver, state: V.state, x, y }));
    const check = () => (V.lastProbe !== before ? resolve(V.lastProbe) : setTimeout(check, 5));
    check();
  });
  V.handles = (side = "a") => (shown[side].header ? handles(shown[side].header) : []);
  V.settled = () => V.ready && V.stats.inFlight === 0 && finalShownVer === ver;
  V.whenSettled = (timeout = 30000) => new Promise((resolve, reject) => {
    const t0 = performance.now();
    const check = () => {
      if (V.settled()) resolve(ver);
      else if (lastError[0] === ver && V.stats.inFlight === 0) reject(new Error(lastError[1]));
      else if (performance.now() - t0 > timeout) reject(new Error("no final frame in time"));
      else setTimeout(check, 5);
    };
    check();
  });

  $("export").addEventListener("click", () => requestExport().catch(() => {}));
  $("reset").addEventListener("click", () => { V.setState(JSON.parse(JSON.stringify(V.initial))); });
  $("download").addEventListener("click", () => {
    if (!V.lastExport) return;
    const a = el("a", { href: URL.createObjectURL(new Blob([V.lastExport.toml], { type: "application/toml" })),
                        download: "shadelab-view.toml" });
    document.body.append(a); a.click(); a.remove();
  });
  setupPointer("a");
  setupPointer("b");
  connect();
})();
