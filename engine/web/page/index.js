// penwalk's page: the floor plan under the fingers.  Pointer Events of touch and pen
// (W3C Pointer Events, https://www.w3.org/TR/pointerevents3/) go to the engine over one
// WebSocket with every coalesced sample and the page's high-resolution time: moves batched
// per animation frame, a down or a lift sent at once; committed footprints come back and are
// drawn where they were made as soon as they arrive.  This file is the page's main thread
// (input, buttons, status, sound); the WebSocket and the canvas are link.js's, in a worker
// where the browser can hand the canvas to one.
// Message formats: docs/web.md (and penwalk/web/messages.py, which checks them).
"use strict";

(function () {
  const MARGIN = 8, HINT_MS = 2500;
  const EVENT_TYPES = { pointerdown: "down", pointermove: "move", pointerup: "up", pointercancel: "cancel",
                        pointerleave: "leave" };

  const canvas = document.getElementById("floor");
  const statusEl = document.getElementById("status");
  const overlay = document.getElementById("overlay");
  const overlayText = document.getElementById("overlay-text");
  const overlayButton = document.getElementById("overlay-button");
  const contactLayer = document.getElementById("contacts");
  const pauseButton = document.getElementById("pause");
  const noticeEl = document.getElementById("notice");
  const hintEl = document.getElementById("hint");
  const barEl = document.getElementById("bar");
  const safeEl = document.getElementById("safe");

  // What tests and `penwalk bench` read back (Runtime.evaluate): the page's view of the take.
  // The round trips of the lifts (ms): sent -> footprint arrived, sent -> drawn, pointerup -> drawn.
  const state = window.penwalk = {
    connected: false, config: null, footprints: [], warnings: {}, recording: true, closed: null,
    contacts: {}, arrivalsMs: [], roundTripsMs: [], liftToDrawnMs: [], drawnFrames: 0, sentEvents: 0,
    busy: false, ready: false, floorplanLoaded: false, linkInWorker: false, logStopped: null,
    hint: null, offPlan: 0, selecting: false, selected: null, editRefused: null,
  };

  let queue = [], plan = null, audio = null, frameRequested = false, hintTimer = null;

  // -- the link (link.js): in a worker that owns the canvas, else here ----------------------
  const toLink = (function () {
    const inWorker = typeof Worker !== "undefined" && !!canvas.transferControlToOffscreen
      && typeof OffscreenCanvasRenderingContext2D !== "undefined";
    const ua = navigator.userAgent.slice(0, 500);
    if (inWorker) {
      try {
        const worker = new Worker("/link.js");
        const offscreen = canvas.transferControlToOffscreen();
        worker.onmessage = (event) => fromLink(event.data);
        worker.postMessage({ op: "start", canvas: offscreen, ua: ua }, [offscreen]);
        state.linkInWorker = true;
        return (message) => worker.postMessage(message);
      } catch (e) {
        // no worker after all (a canvas transferred already cannot come back): fall through
      }
    }
    const handle = penwalkLink((message) => fromLink(message));
    handle({ op: "start", canvas: canvas, ua: ua });
    return handle;
  })();

  function fromLink(m) {
    switch (m.op) {
      case "open":
        overlay.hidden = true;
        break;
      case "msg":
        receive(m.msg, m.timing);
        break;
      case "drawn":
        state.drawnFrames = m.frames;
        state.numbers = m.numbers;  // [index, x0, y0, x1, y1] of each number shown (screen px; for the tests)
        break;
      case "ready":
        state.ready = true;
        updateStatus();
        break;
      case "floorplan":
        state.floorplanLoaded = true;
        break;
      case "closed":
        closed(m.code, m.reason);
        break;
      default:
        break;
    }
  }

  // -- geometry: the plan fitted to the screen with the tablet's aspect -------------------
  // The plan takes the screen less the bar (index.css puts it at the bottom, or at the right of a
  // low landscape screen) and a phone's notch and rounded corners (the safe area), drawn turned
  // a quarter turn where that makes it larger (a portrait screen: link.js planToScreen).
  function layout() {
    const cfg = state.config;
    const aspect = cfg ? cfg.width_mm / cfg.height_mm : 304.8 / 240.6;
    const screenW = window.innerWidth, screenH = window.innerHeight;
    const safe = safeEl.getBoundingClientRect(), bar = barEl.getBoundingClientRect();
    let right = safe.right, bottom = safe.bottom;
    if (bar.top >= screenH / 2) bottom = Math.min(bottom, bar.top);          // a bar along the bottom
    else if (bar.left >= screenW / 2) right = Math.min(right, bar.left);     // a bar down the right side
    const x0 = safe.left + MARGIN, y0 = safe.top + MARGIN;
    const w = Math.max(0, right - MARGIN - x0), h = Math.max(0, bottom - MARGIN - y0);
    const fit = (a) => { const pw = Math.min(w, h * a); return [pw, pw / a]; };
    const [uw, uh] = fit(aspect), [rw, rh] = fit(1 / aspect);
    const rotated = rw * rh > 1.01 * uw * uh;                             // turned only where clearly larger
    const [pw, ph] = rotated ? [rw, rh] : [uw, uh];
    const before = plan;
    plan = state.plan = { x: x0 + (w - pw) / 2, y: y0 + (h - ph) / 2, w: pw, h: ph, rotated: rotated };
    if (before && ["x", "y", "w", "h", "rotated"].some((k) => before[k] !== plan[k])) liftAll();
    // The canvas is the window's size, as its pixels are (link.js): a phone's 100vh may be taller
    // than the window while the browser shows its address bar.
    canvas.style.width = `${screenW}px`;
    canvas.style.height = `${screenH}px`;
    toLink({ op: "layout", width: screenW, height: screenH, dpr: window.devicePixelRatio || 1, plan: plan });
  }

  // A short line over the plan that goes by itself (a touch off the plan).
  function hint(text) {
    state.hint = text;
    hintEl.textContent = text;
    hintEl.hidden = false;
    clearTimeout(hintTimer);
    hintTimer = setTimeout(() => { hintEl.hidden = true; state.hint = null; }, HINT_MS);
  }

  function setStatus(text, warning) {
    statusEl.textContent = text;
    statusEl.classList.toggle("warning", !!warning);
  }

  // The computer could not write the take's log (a full disk): the take goes on in memory.
  function showLogStopped(stopped) {
    state.logStopped = stopped;
    noticeEl.textContent = `The computer cannot save this take's log (${stopped.reason}): it kept the first `
      + `${stopped.messages} messages. The take goes on; its footprints are saved when you finish.`;
    noticeEl.hidden = false;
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

  // -- the connection ------------------------------------------------------------------
  function connect(takeover) {
    const params = new URLSearchParams(location.search);
    const query = new URLSearchParams();
    if (params.get("token")) query.set("token", params.get("token"));
    if (takeover) query.set("takeover", "1");
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    setStatus("connecting…");
    toLink({ op: "connect", url: `${scheme}//${location.host}/ws?${query}` });
  }

  function closed(code, reason) {
    state.connected = false;
    state.ready = false;
    state.closed = { code: code, reason: reason };
    for (const key of Object.keys(state.contacts)) hideContact(key);
    for (const key of Object.keys(onPlan)) delete onPlan[key];   // the engine lifted them (docs/web.md)
    if (state.busy) return;
    if (code === 1001) {
      setStatus("take finished");
      showOverlay("The take is finished and saved on the computer.", "Close", () => { overlay.hidden = true; });
    } else {
      setStatus("disconnected");
      showOverlay(`Disconnected${reason ? ": " + reason : ""}.`, "Reconnect", () => connect(false));
    }
  }

  // A message from the engine, after the link has drawn what it changes (timing: of a footprint).
  function receive(msg, timing) {
    applyTakeMessage(state, msg);
    keepSelection();
    switch (msg.type) {
      case "welcome":
        state.connected = true;
        if (msg.log_stopped) showLogStopped(msg.log_stopped);
        layout();
        updateStatus();
        break;
      case "log_stopped":
        showLogStopped(msg);
        break;
      case "footprint":
        if (timing) {
          state.arrivalsMs.push(timing.arrived - timing.sent);
          state.roundTripsMs.push(timing.drawn - timing.sent);
          state.liftToDrawnMs.push(timing.drawn - timing.lift);
        }
        updateStatus();
        break;
      case "removed":
      case "state":
        if (!state.selected) updateStatus();
        break;
      case "edit_refused":
        state.editRefused = msg.reason;
        setStatus(msg.reason, true);
        break;
      case "stride":
        setStatus(`step ${msg.stride_m.toFixed(2)} m: outside ${msg.low_m.toFixed(2)}–${msg.high_m.toFixed(2)} m`, true);
        document.body.classList.add("stride-warning");
        setTimeout(() => document.body.classList.remove("stride-warning"), 600);
        tone();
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
        break;   // pong, foot_down: nothing to show
    }
  }

  function updateStatus() {
    pauseButton.textContent = state.recording ? "Pause" : "Resume";
    pauseButton.classList.toggle("on", !state.recording);
    const what = !state.ready ? "syncing clock…" : state.recording ? "recording" : "paused";
    setStatus(`${what}${state.logStopped ? " (disk full: not logged)" : ""} · ${state.footprints.length} footprints`,
              !!state.logStopped);
  }

  // -- pointers: every coalesced sample, stamped with the page's clock --------------------
  // Only the plan is floor: a touch that goes down off it is no contact (the page says so, and
  // nothing is sent), and a contact that slides off it is lifted where it left the plan.  A pen
  // hovering off the plan is out of range.  So every position the engine gets is on the plan.
  const onPlan = {};   // pointer key -> "down" (in contact) or "hover" (a pen in range), as sent
  const lastSent = {}; // pointer key -> [pointerId, pointerType, u, v, pressure, tiltX, tiltY] of its latest event

  // The plan moved under the fingers (the phone turned, the window changed): what is on it is
  // lifted where it was, as the performer's fingers cannot be where the plan now puts them.
  function liftAll() {
    let lift = null;
    for (const key of Object.keys(onPlan)) {
      const [id, pointerType, u, v, , tiltX, tiltY] = lastSent[key];
      const t = performance.timeOrigin + performance.now();
      const kind = onPlan[key] === "down" && pointerType !== "pen" ? "cancel" : "leave";
      queue.push([kind, id, pointerType, t, u, v, 0, tiltX, tiltY]);
      if (kind === "cancel") lift = t;
      delete onPlan[key];
      hideContact(key);
    }
    if (queue.length) flush(lift);
  }

  // -- Select mode: a touch picks the footprint under it instead of stepping ----------------
  // (docs/edits.md, "On the page"): Delete then deletes it through the take's editor, as the
  // window's Delete key does.
  const selectButton = document.getElementById("select"), deleteButton = document.getElementById("delete");

  function setSelecting(on) {
    if (on) liftAll();                             // what is down is lifted where it is: no step is half made
    state.selecting = on;
    selectButton.classList.toggle("on", on);
    selectButton.setAttribute("aria-pressed", String(on));
    if (!on) select(null);
  }

  function select(fp) {
    state.selected = fp ? { index: fp.index, foot: fp.foot, start: fp.start } : null;
    deleteButton.disabled = !fp;
    toLink({ op: "select", index: fp ? fp.index : null });
    if (fp) setStatus(`step ${contactNumber(fp)} selected: Delete deletes it`);
    else updateStatus();
  }

  // The number the plan shows on a footprint (link.js contactNumbers).
  function contactNumber(fp) { return contactNumbers(state.footprints).get(fp.index).number; }

  // The footprint nearest a touch (CSS px), within a sole's length of its centre (link.js soleLength).
  function footprintAt(x, y) {
    const cfg = state.config;
    if (!cfg || !plan) return null;
    const reach = Math.max(18, 260 / cfg.scale / cfg.width_mm * (plan.rotated ? plan.h : plan.w));
    let best = null, bestD = reach;
    for (const fp of state.footprints) {
      const [fx, fy] = planToScreen(plan, fp.x_mm / cfg.width_mm, fp.y_mm / cfg.height_mm);
      const d = Math.hypot(fx - x, fy - y);
      if (d <= bestD) { best = fp; bestD = d; }
    }
    return best;
  }

  function onSelectPointer(e) {
    if (e.type !== "pointerdown") return;
    const rect = canvas.getBoundingClientRect();
    const hit = footprintAt(e.clientX - rect.left, e.clientY - rect.top);
    if (hit) select(hit);
    else { select(null); hint("No footprint there: touch one to select it"); }
  }

  // The selection follows the take: the same footprint (foot and touch-down) after a renumbering, or none.
  function keepSelection() {
    const s = state.selected;
    if (!s) return;
    const fp = state.footprints.find((f) => f.foot === s.foot && f.start === s.start);
    if (!fp) select(null);
    else if (fp.index !== s.index) select(fp);
  }

  function onPointer(e) {
    e.preventDefault();
    unlockAudio();
    if (!plan) return;
    if (state.selecting) { onSelectPointer(e); return; }
    const type = EVENT_TYPES[e.type];
    const pointerType = e.pointerType === "pen" || e.pointerType === "mouse" ? e.pointerType : "touch";
    if (type === "down") canvas.setPointerCapture(e.pointerId);
    if (pointerType !== "pen" && type === "move" && e.buttons === 0) return;   // a hovering mouse
    if (pointerType !== "pen" && type === "leave") return;                     // touch: up came first
    const key = pointerType + e.pointerId;
    // getCoalescedEvents is for secure contexts only (localhost is one; a LAN http:// address is not).
    const samples = type === "move" && e.getCoalescedEvents ? e.getCoalescedEvents() : [];
    const rect = canvas.getBoundingClientRect();
    let lift = null, now = false;   // the time of a lift sent, and whether to send at once
    const send = (kind, s, u, v) => {
      const [tiltX, tiltY] = tiltToPlan(plan, clamp(s.tiltX || 0, -90, 90), clamp(s.tiltY || 0, -90, 90));
      const t = performance.timeOrigin + s.timeStamp;
      const event = [kind, e.pointerId, pointerType, t, clamp(u, 0, 1), clamp(v, 0, 1), clamp(s.pressure, 0, 1),
                     tiltX, tiltY];
      queue.push(event);
      lastSent[key] = [event[1], event[2], ...event.slice(4)];
      if (kind !== "move") now = true;
      if (kind === "up" || kind === "cancel") lift = t;
    };
    for (const s of samples.length ? samples : [e]) {
      const [u, v] = screenToPlan(plan, s.clientX - rect.left, s.clientY - rect.top);
      const inside = u >= 0 && u <= 1 && v >= 0 && v <= 1, was = onPlan[key];
      if (type === "up" || type === "cancel" || type === "leave") {
        if (was && (type !== "up" || was === "down")) send(type, s, u, v);  // a pen hovering: no up
        if (was && (type !== "up" || pointerType !== "pen")) delete onPlan[key];
        else if (was) onPlan[key] = "hover";
      } else if (inside) {
        if (type === "down") { send("down", s, u, v); onPlan[key] = "down"; }
        else if (was || pointerType === "pen") { send("move", s, u, v); onPlan[key] = was || "hover"; }
      } else if (type === "down") {
        state.offPlan++;
        hint("Off the floor plan: no footprint");
      } else if (was === "down") {                 // a contact slid off the plan: lifted at its edge
        send(pointerType === "pen" ? "leave" : "up", s, u, v);
        delete onPlan[key];
        hint("Lifted at the edge of the floor plan");
      } else if (was) {                            // a pen hovering off the plan: out of range
        send("leave", s, u, v);
        delete onPlan[key];
      }
    }
    if (!onPlan[key]) delete lastSent[key];
    if (onPlan[key] === "down") showContact(key, pointerType, e.clientX, e.clientY);
    else hideContact(key);
    if (now) {
      // A down or a lift goes now, with the moves queued before it: the lift is what commits a
      // footprint, so it does not wait up to a frame for the next animation frame.
      flush(lift);
    } else if (queue.length && !frameRequested) {
      frameRequested = true;
      requestAnimationFrame(frame);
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
    state.sentEvents += events.length;
    toLink({ op: "pointers", ev: events, lift: liftAt });
  }

  function frame() {
    frameRequested = false;
    flush(null);                                     // the moves of this frame, one message
  }

  for (const name of Object.keys(EVENT_TYPES)) canvas.addEventListener(name, onPointer, { passive: false });
  // No scrolling, zooming, long-press menus or double-tap zoom under the fingers.
  for (const name of ["touchstart", "touchmove", "gesturestart", "dblclick"])
    document.addEventListener(name, (e) => { if (e.target === canvas) e.preventDefault(); }, { passive: false });
  document.addEventListener("contextmenu", (e) => e.preventDefault());

  const control = (action) => () => toLink({ op: "control", action: action });
  document.getElementById("pause").onclick = control("pause");
  document.getElementById("undo").onclick = control("undo");
  document.getElementById("swap").onclick = control("swap");
  document.getElementById("save").onclick = control("save");
  document.getElementById("finish").onclick = control("finish");
  selectButton.onclick = () => setSelecting(!state.selecting);
  deleteButton.onclick = () => {
    const s = state.selected;
    if (s) toLink({ op: "edit", edit: { op: "delete", foot: s.foot, start: s.start } });
  };
  document.getElementById("fullscreen").onclick = () => {
    const el = document.documentElement;
    const request = el.requestFullscreen || el.webkitRequestFullscreen;
    // An iPhone's Safari has none for a page; a page added to the home screen opens without the
    // browser's bars (the apple-mobile-web-app-capable meta in index.html).
    if (!request) { hint("No full screen in this browser: add the page to the home screen"); return; }
    const result = request.call(el);                                  // Safari's webkit one returns nothing
    if (result && result.catch) result.catch(() => hint("Full screen refused by the browser"));
  };
  window.addEventListener("resize", layout);
  // The bar's size follows its content and the screen (it wraps on a narrow one): the plan too.
  // So does the safe area (a phone's notch, which moves as the phone turns).
  if (typeof ResizeObserver !== "undefined") {
    const observer = new ResizeObserver(layout);
    observer.observe(barEl);
    observer.observe(safeEl);
  }
  layout();
  connect(false);
})();
