// penwalk's page: the floor plan under the fingers.  Pointer Events of touch and pen
// (W3C Pointer Events, https://www.w3.org/TR/pointerevents3/) go to the engine over one
// WebSocket with every coalesced sample and the page's high-resolution time: moves batched
// per animation frame, a down or a lift sent at once; committed footprints come back and are
// drawn where they were made as soon as they arrive.
// Message formats: docs/web.md (and penwalk/web/messages.py, which checks them).
"use strict";

(function () {
  const PROTOCOL_VERSION = 1;
  const LEFT = "rgb(40,110,230)", RIGHT = "rgb(240,140,20)", UNBOUND = "rgb(150,150,150)";
  const WARNING = "rgb(220,20,30)", PAPER = "rgb(250,250,246)", GRID = "rgb(205,208,214)";
  const GRID_MAJOR = "rgb(150,156,168)", BACKGROUND = "rgb(48,50,56)", NUMBER = "rgb(15,15,20)";
  const BAR_HEIGHT = 48, MARGIN = 8, PING_MS = 2000;
  // On connecting, a burst of pings gives the engine's clock estimate (penwalk/web/clock.py:
  // the fastest message's delay) a good minimum before the first touch.
  const WARMUP_PINGS = 10, WARMUP_MS = 30;
  const EVENT_TYPES = { pointerdown: "down", pointermove: "move", pointerup: "up", pointercancel: "cancel",
                        pointerleave: "leave" };

  const canvas = document.getElementById("floor");
  const ctx = canvas.getContext("2d");
  const statusEl = document.getElementById("status");
  const overlay = document.getElementById("overlay");
  const overlayText = document.getElementById("overlay-text");
  const overlayButton = document.getElementById("overlay-button");
  const contactLayer = document.getElementById("contacts");
  const pauseButton = document.getElementById("pause");

  // What tests and `penwalk bench` read back (Runtime.evaluate): the page's view of the take.
  const state = window.penwalk = {
    connected: false, config: null, footprints: [], warnings: {}, recording: true, closed: null,
    contacts: {}, roundTripsMs: [], arrivalsMs: [], liftToDrawnMs: [], shownMs: [], drawnFrames: 0, sentMessages: 0, sentEvents: 0, busy: false, ready: false, floorplanLoaded: false,
  };

  const now = () => performance.timeOrigin + performance.now();   // the page's clock, ms
  // The latest lift: when its message was sent and the pointerup's own time (penwalk bench).
  let ws = null, queue = [], lastUp = null, pendingRoundTrip = [], plan = null, image = null;
  let audio = null, dirty = true, pingId = 0;

  // -- geometry: the plan fitted to the screen with the tablet's aspect -------------------
  function layout() {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(window.innerWidth * dpr);
    canvas.height = Math.round(window.innerHeight * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const cfg = state.config;
    const aspect = cfg ? cfg.width_mm / cfg.height_mm : 304.8 / 240.6;
    const w = window.innerWidth - 2 * MARGIN, h = window.innerHeight - BAR_HEIGHT - 2 * MARGIN;
    const pw = Math.min(w, h * aspect), ph = pw / aspect;
    plan = state.plan = { x: MARGIN + (w - pw) / 2, y: MARGIN + (h - ph) / 2, w: pw, h: ph };
    background = null;
    dirty = true;
  }

  function toScreen(xmm, ymm) {
    return [plan.x + xmm / state.config.width_mm * plan.w, plan.y + ymm / state.config.height_mm * plan.h];
  }

  // -- drawing ---------------------------------------------------------------------------
  function drawGrid() {
    const cfg = state.config;
    ctx.fillStyle = PAPER;
    ctx.fillRect(plan.x, plan.y, plan.w, plan.h);
    if (!cfg) return;
    const mmPerMetre = 1000 / cfg.scale;                 // 1 tablet mm = scale world mm
    const px = mmPerMetre / cfg.width_mm * plan.w;       // screen px per world metre
    const step = px >= 24 ? 1 : px >= 6 ? 5 : 10;
    ctx.lineWidth = 1;
    for (let i = 0, x = plan.x + plan.w / 2; ; i++) {    // world origin at the plan's centre
      const off = i * step * px;
      if (off > plan.w / 2 && off > plan.h / 2) break;
      ctx.strokeStyle = i % 5 === 0 ? GRID_MAJOR : GRID;
      for (const s of i === 0 ? [1] : [1, -1]) {
        const gx = x + s * off, gy = plan.y + plan.h / 2 + s * off;
        if (gx >= plan.x && gx <= plan.x + plan.w) line(gx, plan.y, gx, plan.y + plan.h);
        if (gy >= plan.y && gy <= plan.y + plan.h) line(plan.x, gy, plan.x + plan.w, gy);
      }
    }
  }

  function line(x0, y0, x1, y1) {
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
  }

  function footColor(foot) { return foot === "left" ? LEFT : foot === "right" ? RIGHT : UNBOUND; }

  function drawFootprint(fp) {
    const [x, y] = toScreen(fp.x_mm, fp.y_mm);
    const cfg = state.config;
    // A sole 26 cm long in the world, but never smaller than a fingertip on the screen.
    const length = Math.max(18, 260 / cfg.scale / cfg.width_mm * plan.w);
    // Heading 0 = toes toward the top edge, counterclockwise positive (penwalk's convention).
    const a = -fp.heading_deg * Math.PI / 180;
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(a);
    ctx.fillStyle = state.warnings[fp.index] ? WARNING : footColor(fp.foot);
    ctx.beginPath();
    ctx.ellipse(0, 0, length * 0.2, length * 0.5, 0, 0, 2 * Math.PI);
    ctx.fill();
    ctx.fillStyle = "rgba(255,255,255,0.85)";                 // the toe: which way it points
    ctx.beginPath();
    ctx.moveTo(0, -length * 0.48); ctx.lineTo(length * 0.12, -length * 0.28); ctx.lineTo(-length * 0.12, -length * 0.28);
    ctx.closePath(); ctx.fill();
    ctx.restore();
    ctx.fillStyle = NUMBER;
    ctx.font = "bold 12px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.fillText(String(fp.index + 1), x + length * 0.45, y - length * 0.3);
  }

  // The plan (image or grid) is drawn once per layout into an offscreen canvas; each frame
  // copies it (one blit) and draws the footprints and contacts over it.
  let background = null;

  function drawBackground() {
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.setTransform(window.devicePixelRatio || 1, 0, 0, window.devicePixelRatio || 1, 0, 0);
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, window.innerWidth, window.innerHeight);
    if (image && image.complete && image.naturalWidth) {
      ctx.fillStyle = PAPER;
      ctx.fillRect(plan.x, plan.y, plan.w, plan.h);
      ctx.drawImage(image, plan.x, plan.y, plan.w, plan.h);
    } else {
      drawGrid();
    }
    background = document.createElement("canvas");
    background.width = canvas.width;
    background.height = canvas.height;
    background.getContext("2d").drawImage(canvas, 0, 0);
  }

  function draw() {
    if (!background || background.width !== canvas.width || background.height !== canvas.height) drawBackground();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(background, 0, 0);
    ctx.setTransform(window.devicePixelRatio || 1, 0, 0, window.devicePixelRatio || 1, 0, 0);
    if (state.config) for (const fp of state.footprints) drawFootprint(fp);
    if (!state.recording) {
      ctx.fillStyle = "rgba(220,20,30,0.9)";
      ctx.font = "bold 18px system-ui, sans-serif";
      ctx.textAlign = "left";
      ctx.fillText("PAUSED", plan.x + 10, plan.y + 26);
    }
    state.drawnFrames++;
  }

  function setStatus(text, warning) {
    statusEl.textContent = text;
    statusEl.classList.toggle("warning", !!warning);
  }

  function showOverlay(text, button, action) {
    overlayText.textContent = text;
    overlayButton.textContent = button;
    overlayButton.onclick = action;
    overlay.hidden = false;
  }

  // -- stride feedback: red and a tone (WebAudio; the context starts on the first touch) --
  function tone() {
    if (!audio) return;
    const osc = audio.createOscillator(), gain = audio.createGain();
    osc.frequency.value = 880;
    gain.gain.setValueAtTime(0.2, audio.currentTime);
    gain.gain.exponentialRampToValueAtTime(0.001, audio.currentTime + 0.25);
    osc.connect(gain).connect(audio.destination);
    osc.start();
    osc.stop(audio.currentTime + 0.25);
  }

  function unlockAudio() {
    if (audio) return;
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (Ctx) { try { audio = new Ctx(); } catch (e) { audio = null; } }
  }

  // -- the WebSocket -------------------------------------------------------------------
  function send(payload) {
    if (!ws || ws.readyState !== WebSocket.OPEN) return false;
    ws.send(JSON.stringify(payload));
    state.sentMessages++;
    return true;
  }

  function connect(takeover) {
    const params = new URLSearchParams(location.search);
    const query = new URLSearchParams();
    if (params.get("token")) query.set("token", params.get("token"));
    if (takeover) query.set("takeover", "1");
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    ws = new WebSocket(`${scheme}//${location.host}/ws?${query}`);
    setStatus("connecting…");
    ws.onopen = () => {
      overlay.hidden = true;
      send({ type: "hello", v: PROTOCOL_VERSION, t: now(), ua: navigator.userAgent.slice(0, 500) });
    };
    ws.onmessage = (event) => receive(JSON.parse(event.data));
    ws.onclose = (event) => {
      state.connected = false;
      state.ready = false;
      state.closed = { code: event.code, reason: event.reason };
      for (const key of Object.keys(state.contacts)) hideContact(key);
      if (state.busy) return;
      if (event.code === 1001) {
        setStatus("take finished");
        showOverlay("The take is finished and saved on the computer.", "Close", () => { overlay.hidden = true; });
      } else {
        setStatus("disconnected");
        showOverlay(`Disconnected${event.reason ? ": " + event.reason : ""}.`, "Reconnect", () => connect(false));
      }
    };
  }

  function receive(msg) {
    switch (msg.type) {
      case "welcome":
        state.connected = true;
        warmUp(WARMUP_PINGS);
        state.config = msg;
        state.recording = msg.recording;
        state.footprints = msg.footprints.slice();
        if (msg.floorplan && !image) {
          image = new Image();
          image.onload = () => { state.floorplanLoaded = true; background = null; dirty = true; };
          image.src = "/floorplan";
        }
        layout();
        updateStatus();
        break;
      case "footprint": {
        state.footprints = state.footprints.filter((f) => f.index !== msg.fp.index);
        state.footprints.push(msg.fp);
        if (lastUp !== null) {
          pendingRoundTrip.push(lastUp);
          state.arrivalsMs.push(now() - lastUp.sent);
        }
        // Drawn at once, not at the next animation frame: the footprint appears under the
        // finger as soon as the engine has made it (the screen shows it at its next refresh).
        render();
        updateStatus();
        break;
      }
      case "removed":
        state.footprints = state.footprints.filter((f) => f.index !== msg.index);
        delete state.warnings[msg.index];
        dirty = true;
        updateStatus();
        break;
      case "stride":
        state.warnings[msg.index] = msg;
        setStatus(`step ${msg.stride_m.toFixed(2)} m: outside ${msg.low_m.toFixed(2)}–${msg.high_m.toFixed(2)} m`, true);
        document.body.classList.add("stride-warning");
        setTimeout(() => document.body.classList.remove("stride-warning"), 600);
        tone();
        dirty = true;
        break;
      case "state":
        state.recording = msg.recording;
        dirty = true;
        updateStatus();
        break;
      case "busy":
        state.busy = true;
        showOverlay("Another device is performing this take.", "Take over", () => { state.busy = false; connect(true); });
        break;
      case "saved":
        setStatus(`saved on the computer · ${state.footprints.length} footprints`);
        break;
      case "finished":
        setStatus("take finished");
        break;
      default:
        break;   // pong, foot_down: nothing to draw
    }
  }

  function warmUp(left) {
    if (!state.connected) return;
    if (left <= 0) { state.ready = true; updateStatus(); return; }
    send({ type: "ping", t: now(), id: ++pingId });
    setTimeout(() => warmUp(left - 1), WARMUP_MS);
  }

  function updateStatus() {
    pauseButton.textContent = state.recording ? "Pause" : "Resume";
    pauseButton.classList.toggle("on", !state.recording);
    const what = !state.ready ? "syncing clock…" : state.recording ? "recording" : "paused";
    setStatus(`${what} · ${state.footprints.length} footprints`);
  }

  // -- pointers: every coalesced sample, stamped with the page's clock --------------------
  function onPointer(e) {
    e.preventDefault();
    unlockAudio();
    if (!plan) return;
    const type = EVENT_TYPES[e.type];
    const pointerType = e.pointerType === "pen" || e.pointerType === "mouse" ? e.pointerType : "touch";
    if (type === "down") canvas.setPointerCapture(e.pointerId);
    if (pointerType !== "pen" && type === "move" && e.buttons === 0) return;   // a hovering mouse
    if (pointerType !== "pen" && type === "leave") return;                     // touch: up came first
    // getCoalescedEvents is for secure contexts only (localhost is one; a LAN http:// address is not).
    const samples = type === "move" && e.getCoalescedEvents ? e.getCoalescedEvents() : [];
    const rect = canvas.getBoundingClientRect();
    for (const s of samples.length ? samples : [e]) {
      const u = (s.clientX - rect.left - plan.x) / plan.w, v = (s.clientY - rect.top - plan.y) / plan.h;
      queue.push([type, e.pointerId, pointerType, performance.timeOrigin + s.timeStamp,
                  clamp(u, -1, 2), clamp(v, -1, 2), clamp(s.pressure, 0, 1),
                  clamp(s.tiltX || 0, -90, 90), clamp(s.tiltY || 0, -90, 90)]);
    }
    const key = pointerType + e.pointerId;
    if (type === "up" || type === "cancel" || type === "leave") hideContact(key);
    else if (type === "down" || state.contacts[key] || pointerType === "pen")
      if (type === "down" || e.buttons) showContact(key, pointerType, e.clientX, e.clientY);
    if (type !== "move") {
      // A down or a lift goes now, with the moves queued before it: the lift is what commits a
      // footprint, so it does not wait up to a frame for the next animation frame.
      flush(type === "up" || type === "cancel" ? performance.timeOrigin + e.timeStamp : null);
    }
  }

  // The rings under the fingers are elements moved by a CSS transform, not drawn into the
  // canvas: a moving finger then costs no canvas redraw (the compositor moves them), and the
  // canvas (the plan and the footprints) is drawn only when a footprint or the state changes.
  const contactRings = {};

  function showContact(key, pointerType, x, y) {
    let ring = contactRings[key];
    if (!ring) {
      ring = contactRings[key] = document.createElement("div");
      ring.className = pointerType === "pen" ? "contact pen" : "contact";
      contactLayer.appendChild(ring);
    }
    ring.style.transform = `translate(${x}px, ${y}px)`;
    state.contacts[key] = { type: pointerType, x: x, y: y };
  }

  function hideContact(key) {
    if (contactRings[key]) { contactRings[key].remove(); delete contactRings[key]; }
    delete state.contacts[key];
  }

  function clamp(value, lo, hi) { return Math.min(hi, Math.max(lo, Number.isFinite(value) ? value : 0)); }

  // One "pointers" message with the queued events (liftAt: the time of a lift among them).
  function flush(liftAt) {
    if (!queue.length) return;
    const events = queue;
    queue = [];
    const t = now();
    if (send({ type: "pointers", t: t, ev: events })) {
      state.sentEvents += events.length;
      if (liftAt !== null) lastUp = { sent: t, lift: liftAt };
    }
  }

  function frame() {
    flush(null);                                     // the moves of this frame
    if (dirty) render();
    requestAnimationFrame(frame);
  }

  function render() {
    dirty = false;
    draw();
    // The footprints that arrived since the last drawing are now drawn into the canvas, and on
    // the screen from the next frame on (penwalk bench reads these).
    const drawn = now();
    const done = pendingRoundTrip;
    pendingRoundTrip = [];
    for (const up of done) {
      state.roundTripsMs.push(drawn - up.sent);
      state.liftToDrawnMs.push(drawn - up.lift);
    }
    if (done.length) requestAnimationFrame(() => { for (const up of done) state.shownMs.push(now() - up.sent); });
  }

  for (const name of Object.keys(EVENT_TYPES)) canvas.addEventListener(name, onPointer, { passive: false });
  // No scrolling, zooming, long-press menus or double-tap zoom under the fingers.
  for (const name of ["touchstart", "touchmove", "gesturestart", "dblclick"])
    document.addEventListener(name, (e) => { if (e.target === canvas) e.preventDefault(); }, { passive: false });
  document.addEventListener("contextmenu", (e) => e.preventDefault());

  const control = (action) => () => send({ type: "control", t: now(), action: action });
  document.getElementById("pause").onclick = control("pause");
  document.getElementById("undo").onclick = control("undo");
  document.getElementById("swap").onclick = control("swap");
  document.getElementById("save").onclick = control("save");
  document.getElementById("finish").onclick = control("finish");
  document.getElementById("fullscreen").onclick = () => {
    const el = document.documentElement;
    const request = el.requestFullscreen || el.webkitRequestFullscreen;
    const result = request ? request.call(el) : null;                // Safari's webkit one returns nothing
    if (result && result.catch) result.catch(() => setStatus("full screen refused by the browser", true));
  };
  // Keep the clock estimate fresh while nobody walks (penwalk/web/clock.py).
  setInterval(() => send({ type: "ping", t: now(), id: ++pingId }), PING_MS);
  window.addEventListener("resize", layout);
  layout();
  connect(false);
  requestAnimationFrame(frame);
})();
