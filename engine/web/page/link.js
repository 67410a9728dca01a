// penwalk's link to the engine: the WebSocket and the floor plan's canvas.  It runs in a
// dedicated Worker that owns the canvas (transferControlToOffscreen) where the browser offers
// that, else on the page's main thread (index.js loads this file and calls penwalkLink).
// Why a worker: a browser may hold a main-thread task back after an input event until its next
// frame (Chromium defers them, kDeferRendererTasksAfterInput in its
// third_party/blink/public/common/features.h), so a footprint answering a lift would reach the
// page, and be drawn, a frame late; the worker gets it at once and draws it into the canvas,
// which the compositor shows at its next frame without waiting for the main thread.
// Messages with the engine: docs/web.md; with index.js: the `op` objects below (docs/web.md).
"use strict";

// What a message from the engine changes in a take's view (config, footprints, warnings,
// recording); the link and the page (window.penwalk) both keep one.  True if it was one of those.
function applyTakeMessage(take, msg) {
  switch (msg.type) {
    case "welcome":
      take.config = msg;
      take.recording = msg.recording;
      take.footprints = msg.footprints.slice();
      return true;
    case "footprint":   // committed (new, or replacing its index), or changed: `change` and `before` (below)
      if (msg.change && msg.before !== msg.fp.index) {
        if (msg.before !== null) takeOut(take, msg.before);
        makeRoom(take, msg.fp.index);
      }
      take.footprints = take.footprints.filter((f) => f.index !== msg.fp.index);
      take.footprints.push(msg.fp);
      return true;
    case "removed":
      takeOut(take, msg.index);
      return true;
    case "stride":
      take.warnings[msg.index] = msg;
      return true;
    case "state":
      take.recording = msg.recording;
      return true;
    default:
      return false;
  }
}

// A change renumbers the take as penwalk.take.events.index_change says: the footprint leaves the
// list at `before` (those after it move down by one) and enters it at its index (those from
// there on move up by one).  The take's stride warnings, kept by index, move with them.
function renumber(take, shift) {
  const warnings = {};
  for (const [i, w] of Object.entries(take.warnings)) {
    const to = shift(Number(i));
    if (to !== null) warnings[to] = { ...w, index: to };
  }
  take.warnings = warnings;
  take.footprints = take.footprints.filter((f) => shift(f.index) !== null)
    .map((f) => (shift(f.index) === f.index ? f : { ...f, index: shift(f.index) }));
}

function takeOut(take, at) { renumber(take, (i) => (i === at ? null : i > at ? i - 1 : i)); }

function makeRoom(take, at) { renumber(take, (i) => (i >= at ? i + 1 : i)); }

// Contacts are numbered from 1, as in the window (penwalk.take.contacts): a slide piece (the slide
// rule's next footprint of a contact) shares its contact's number and is drawn as its path.
// index -> {number, from: the piece before a slide piece, or null}; the page's status line says them too.
function contactNumbers(footprints) {
  const shown = new Map();
  const current = {};        // foot -> {number, fp} of its latest piece
  let count = 0;
  for (const fp of [...footprints].sort((a, b) => a.index - b.index)) {
    const before = current[fp.foot];
    if (fp.slide && before) {
      shown.set(fp.index, { number: before.number, from: before.fp });
      current[fp.foot] = { number: before.number, fp };
    } else {
      count++;
      shown.set(fp.index, { number: count, from: null });
      current[fp.foot] = { number: count, fp };
    }
  }
  return shown;
}

// Where a footprint's number goes: beside its sole, never over a sole or another number, else
// left out (a dense turn in place) -- the window's rule, penwalk.view.labels.LabelPlacer
// (docs/window.md, "Footprint numbers"): a sole is three discs along its axis (radius a fifth of
// its length), a number its text's box; the spots around a sole are tried in order (outer side,
// inner side, past the toes, behind the heel, the diagonals, then farther out) and the first free
// one taken.  Screen px; things are filed in a grid of cells, so each number costs constant time.
function makeLabelPlacer() {
  const CELL = 32, GAP = 2;
  const discs = new Map(), boxes = new Map();
  const cells = (x0, y0, x1, y1, visit) => {
    for (let i = Math.floor(x0 / CELL); i <= Math.floor(x1 / CELL); i++)
      for (let j = Math.floor(y0 / CELL); j <= Math.floor(y1 / CELL); j++) visit(i + "," + j);
  };
  const file = (map, key, item) => { if (!map.has(key)) map.set(key, []); map.get(key).push(item); };
  const discHits = ([cx, cy, r], b) =>
    Math.hypot(cx - Math.min(Math.max(cx, b[0]), b[2]), cy - Math.min(Math.max(cy, b[1]), b[3])) < r + GAP;
  const boxesMeet = (a, b) =>
    a[0] < b[2] + GAP && b[0] < a[2] + GAP && a[1] < b[3] + GAP && b[1] < a[3] + GAP;
  // (fx, fy): the toes' direction on the screen (y down).
  const soleDiscs = (x, y, fx, fy, length) => [-0.3, 0, 0.3].map((t) => [x + fx * t * length, y + fy * t * length, 0.2 * length]);
  return {
    // A sole kept clear of numbers; true if it covers a number placed before (then draw all again).
    addSole(x, y, fx, fy, length) {
      let covers = false;
      for (const d of soleDiscs(x, y, fx, fy, length)) {
        cells(d[0] - d[2], d[1] - d[2], d[0] + d[2], d[1] + d[2], (key) => {
          file(discs, key, d);
          if ((boxes.get(key) || []).some((b) => discHits(d, b))) covers = true;
        });
      }
      return covers;
    },
    free(box) {
      let ok = true;
      cells(box[0] - GAP, box[1] - GAP, box[2] + GAP, box[3] + GAP, (key) => {
        if (ok && ((discs.get(key) || []).some((d) => discHits(d, box))
                   || (boxes.get(key) || []).some((b) => boxesMeet(b, box)))) ok = false;
      });
      return ok;
    },
    // The centre of the first free spot for a number of size (w, h), taken; null: none is free.
    place(x, y, fx, fy, length, foot, w, h) {
      const side = foot === "right" ? 1 : -1;
      const ox = -side * fy, oy = side * fx;               // toward the foot's outer side
      const reach = 0.2 * length + GAP + 0.5 * Math.hypot(w, h) * 0.75;
      const along = 0.5 * length + GAP + 0.5 * h;
      const r2 = Math.SQRT1_2;
      const diag = [[(ox + fx) * r2, (oy + fy) * r2], [(ox - fx) * r2, (oy - fy) * r2]];
      diag.push(...diag.map(([a, b]) => [-a, -b]));
      for (const far of [0, 0.5 * Math.max(w, h) + GAP, 0.35 * length, 0.7 * length, 1.1 * length]) {
        const spots = [[ox * (reach + far), oy * (reach + far)], [-ox * (reach + far), -oy * (reach + far)],
                       [fx * (along + far), fy * (along + far)], [-fx * (along + far), -fy * (along + far)],
                       ...diag.map(([a, b]) => [a * (reach + far), b * (reach + far)])];
        for (const [dx, dy] of spots) {
          const cx = x + dx, cy = y + dy, box = [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2];
          if (this.free(box)) {
            cells(...box, (key) => file(boxes, key, box));
            return [cx, cy];
          }
        }
      }
      return null;
    },
  };
}

// -- the plan on the screen (one rule for the page's input and the link's drawing) ---------
// `plan` is the plan's rectangle on the screen in CSS px ({x, y, w, h}) and whether it is drawn
// turned a quarter turn clockwise (`rotated`: where the screen is taller than wide, the
// tablet-shaped plan fits better so).  Plan fractions (u to the right on the plan, v toward the
// user; what the engine gets) do not depend on how the plan is drawn.  Turned, the plan's top
// edge is the screen's right edge: where a phone held in landscape (turned counterclockwise)
// shows it, so turning the phone upright leaves the plan where it was on the glass.

// The canvas transform from plan px (X to the right on the plan, Y toward the user, the plan's
// long side first when turned) to CSS px, as [a, b, c, d, e, f] for setTransform.
function planMatrix(plan) {
  return plan.rotated ? [0, 1, -1, 0, plan.x + plan.w, plan.y] : [1, 0, 0, 1, plan.x, plan.y];
}

// The plan's own size in plan px: [width, height] (turned, the screen rectangle's sides swap).
function planSize(plan) { return plan.rotated ? [plan.h, plan.w] : [plan.w, plan.h]; }

// Plan fractions -> CSS px on the screen.
function planToScreen(plan, u, v) {
  return plan.rotated ? [plan.x + (1 - v) * plan.w, plan.y + u * plan.h]
                      : [plan.x + u * plan.w, plan.y + v * plan.h];
}

// CSS px on the screen -> plan fractions [u, v] (0..1 on the plan).
function screenToPlan(plan, x, y) {
  return plan.rotated ? [(y - plan.y) / plan.h, 1 - (x - plan.x) / plan.w]
                      : [(x - plan.x) / plan.w, (y - plan.y) / plan.h];
}

// A pen's W3C tilt (degrees; +tiltX toward the screen's +x, +tiltY toward its +y) -> the plan's.
function tiltToPlan(plan, tiltX, tiltY) {
  return plan.rotated ? [tiltY, -tiltX] : [tiltX, tiltY];
}

// The link; `post(message)` tells the page.  Returns the function that takes the page's messages.
function penwalkLink(post) {
  const PROTOCOL_VERSION = 1;
  const LEFT = "rgb(40,110,230)", RIGHT = "rgb(240,140,20)", UNBOUND = "rgb(150,150,150)";
  const WARNING = "rgb(220,20,30)", PAPER = "rgb(250,250,246)", GRID = "rgb(205,208,214)";
  const GRID_MAJOR = "rgb(150,156,168)", BACKGROUND = "rgb(48,50,56)", NUMBER = "rgb(15,15,20)";
  const SELECTED = "rgb(255,170,0)";   // penwalk.view.palette.SELECTED
  const PING_MS = 2000;
  // On connecting, a burst of pings gives the engine's clock estimate (penwalk/web/clock.py:
  // the fastest message's delay) a good minimum before the first touch.
  const WARMUP_PINGS = 10, WARMUP_MS = 30;

  const take = { config: null, footprints: [], warnings: {}, recording: true };
  let canvas = null, ctx = null, view = null, plan = null, image = null, background = null;
  let ws = null, connected = false, pingId = 0, drawnFrames = 0, ua = "";
  let labels = null, numberBoxes = [];  // the numbers' placer of the last whole drawing, and their boxes
  let lastUp = null;   // the latest lift: when its message was sent and the pointerup's own time
  let selected = null; // the index of the footprint Select mode picked, ringed on the plan
  // Page time: performance.timeOrigin is on the clock the page's event times are on (W3C High
  // Resolution Time, https://www.w3.org/TR/hr-time-3/#dom-performance-timeorigin), in a worker too.
  const now = () => performance.timeOrigin + performance.now();

  function makeCanvas(width, height) {
    if (typeof OffscreenCanvas !== "undefined") return new OffscreenCanvas(width, height);
    const c = document.createElement("canvas");
    c.width = width;
    c.height = height;
    return c;
  }

  // -- drawing ---------------------------------------------------------------------------
  function toScreen(xmm, ymm) {
    return planToScreen(plan, xmm / take.config.width_mm, ymm / take.config.height_mm);
  }

  // Draw in plan px (planMatrix) from here on, at the canvas's pixel ratio.
  function inPlanFrame() {
    const [a, b, c, d, e, f] = planMatrix(plan), r = view.dpr;
    ctx.setTransform(a * r, b * r, c * r, d * r, e * r, f * r);
  }

  function line(x0, y0, x1, y1) {
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
  }

  // The paper and the metre grid, in plan px (inPlanFrame).
  function drawGrid() {
    const cfg = take.config, [w, h] = planSize(plan);
    ctx.fillStyle = PAPER;
    ctx.fillRect(0, 0, w, h);
    if (!cfg) return;
    const mmPerMetre = 1000 / cfg.scale;                 // 1 tablet mm = scale world mm
    const px = mmPerMetre / cfg.width_mm * w;            // screen px per world metre
    const step = px >= 24 ? 1 : px >= 6 ? 5 : 10;
    ctx.lineWidth = 1;
    for (let i = 0; ; i++) {                             // world origin at the plan's centre
      const off = i * step * px;
      if (off > w / 2 && off > h / 2) break;
      ctx.strokeStyle = i % 5 === 0 ? GRID_MAJOR : GRID;
      for (const s of i === 0 ? [1] : [1, -1]) {
        const gx = w / 2 + s * off, gy = h / 2 + s * off;
        if (gx >= 0 && gx <= w) line(gx, 0, gx, h);
        if (gy >= 0 && gy <= h) line(0, gy, w, gy);
      }
    }
  }

  function footColor(foot) { return foot === "left" ? LEFT : foot === "right" ? RIGHT : UNBOUND; }

  function contacts() { return contactNumbers(take.footprints); }

  function soleLength() {
    const cfg = take.config;
    // A sole 26 cm long in the world, but never smaller than a fingertip on the screen.
    return Math.max(18, 260 / cfg.scale / cfg.width_mm * planSize(plan)[0]);
  }

  // The sole's centre on the screen, its toes' direction (y down) and its rotation for drawing.
  function soleOnScreen(fp) {
    const [x, y] = toScreen(fp.x_mm, fp.y_mm);
    // Heading 0 = toes toward the plan's top edge, counterclockwise positive (penwalk's
    // convention); on a turned plan that edge is the screen's right one.
    const a = (-fp.heading_deg + (plan.rotated ? 90 : 0)) * Math.PI / 180;
    return { x, y, a, fx: Math.sin(a), fy: -Math.cos(a) };
  }

  const NUMBER_FONT = "bold 12px system-ui, sans-serif", NUMBER_H = 12;

  // Its number, where the placer finds room (none: left out); the box is kept for the tests.
  function drawNumber(fp, contact) {
    if (contact.from) return;                                // a slide's later piece: the contact's number is shown once
    const { x, y, fx, fy } = soleOnScreen(fp);
    ctx.font = NUMBER_FONT;
    const text = String(contact.number), w = ctx.measureText(text).width;
    const spot = labels.place(x, y, fx, fy, soleLength(), fp.foot, w, NUMBER_H);
    if (!spot) return;
    ctx.fillStyle = NUMBER;
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    ctx.fillText(text, spot[0], spot[1]);
    ctx.textBaseline = "alphabetic";
    numberBoxes.push([fp.index, spot[0] - w / 2, spot[1] - NUMBER_H / 2, spot[0] + w / 2, spot[1] + NUMBER_H / 2]);
  }

  function drawFootprint(fp, contact) {
    const [x, y] = toScreen(fp.x_mm, fp.y_mm);
    const length = soleLength();
    if (contact.from) {                                        // the contact slides on: its path
      const [bx, by] = toScreen(contact.from.x_mm, contact.from.y_mm);
      ctx.strokeStyle = footColor(fp.foot);
      ctx.lineWidth = 3;
      ctx.beginPath(); ctx.moveTo(bx, by); ctx.lineTo(x, y); ctx.stroke();
      return;
    }
    const { a } = soleOnScreen(fp);
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(a);
    ctx.fillStyle = take.warnings[fp.index] ? WARNING : footColor(fp.foot);
    ctx.beginPath();
    ctx.ellipse(0, 0, length * 0.2, length * 0.5, 0, 0, 2 * Math.PI);
    ctx.fill();
    ctx.fillStyle = "rgba(255,255,255,0.85)";                 // the toe: which way it points
    ctx.beginPath();
    ctx.moveTo(0, -length * 0.48); ctx.lineTo(length * 0.12, -length * 0.28); ctx.lineTo(-length * 0.12, -length * 0.28);
    ctx.closePath(); ctx.fill();
    ctx.restore();
  }

  // The selection's ring (the window's amber, penwalk.view.palette.SELECTED).
  function drawSelection(fp) {
    const [x, y] = toScreen(fp.x_mm, fp.y_mm);
    ctx.strokeStyle = SELECTED;
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.arc(x, y, soleLength() * 0.62, 0, 2 * Math.PI);
    ctx.stroke();
  }

  // The plan (image or grid) is drawn once per layout into a canvas of its own; each drawing
  // copies it (one blit) and draws the footprints over it.
  function drawBackground() {
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, view.width, view.height);
    inPlanFrame();
    if (image) {
      const [w, h] = planSize(plan);
      ctx.fillStyle = PAPER;
      ctx.fillRect(0, 0, w, h);
      ctx.drawImage(image, 0, 0, w, h);
    } else {
      drawGrid();
    }
    background = makeCanvas(canvas.width, canvas.height);
    background.getContext("2d").drawImage(canvas, 0, 0);
  }

  // Draws at once: the canvas changes only when a footprint or the take's state does.
  function draw() {
    if (!ctx || !plan) return;
    if (!background || background.width !== canvas.width || background.height !== canvas.height) drawBackground();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(background, 0, 0);
    ctx.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    if (take.config) {
      const shown = contacts();
      labels = makeLabelPlacer();
      numberBoxes = [];
      for (const fp of take.footprints) drawFootprint(fp, shown.get(fp.index));
      for (const fp of take.footprints) {                   // every sole first: no number goes under a later one
        const { x, y, fx, fy } = soleOnScreen(fp);
        if (!shown.get(fp.index).from) labels.addSole(x, y, fx, fy, soleLength());
      }
      for (const fp of take.footprints) drawNumber(fp, shown.get(fp.index));
      const picked = take.footprints.find((f) => f.index === selected);
      if (picked) drawSelection(picked);
    }
    if (!take.recording) {
      ctx.fillStyle = "rgba(220,20,30,0.9)";
      ctx.font = "bold 18px system-ui, sans-serif";
      ctx.textAlign = "left";
      ctx.fillText("PAUSED", plan.x + 10, plan.y + 26);
    }
    drawn();
  }

  // A new footprint over what is drawn: the same pixels as drawing them all (it is the last one,
  // drawn on top), without the copy of the whole plan.
  function drawNew(fp) {
    const contact = contacts().get(fp.index), { x, y, fx, fy } = soleOnScreen(fp);
    if (!labels || (!contact.from && labels.addSole(x, y, fx, fy, soleLength()))) {
      draw();                                                // the new sole covers a number: place them all again
      return;
    }
    ctx.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    drawFootprint(fp, contact);
    drawNumber(fp, contact);
    drawn();
  }

  function drawn() {
    drawnFrames++;
    post({ op: "drawn", frames: drawnFrames, numbers: numberBoxes });
  }

  // The --floorplan image, fetched with the page's cookie (same origin).
  function loadFloorplan() {
    fetch("/floorplan", { credentials: "same-origin" })
      .then((r) => (r.ok ? r.blob() : Promise.reject(new Error(r.status))))
      .then((blob) => createImageBitmap(blob))
      .then((bitmap) => { image = bitmap; background = null; draw(); post({ op: "floorplan" }); })
      .catch(() => {});                                   // the grid stays
  }

  // -- the WebSocket -------------------------------------------------------------------
  function send(payload) {
    if (!ws || ws.readyState !== WebSocket.OPEN) return false;
    ws.send(JSON.stringify(payload));
    return true;
  }

  function connect(url) {
    const socket = ws = new WebSocket(url);
    socket.onopen = () => {
      post({ op: "open" });
      send({ type: "hello", v: PROTOCOL_VERSION, t: now(), ua: ua });
    };
    socket.onmessage = (event) => receive(JSON.parse(event.data));
    socket.onclose = (event) => {
      if (socket !== ws) return;                          // an older connection, replaced
      connected = false;
      post({ op: "closed", code: event.code, reason: event.reason });
    };
  }

  function receive(msg) {
    const arrived = now();
    // A footprint of a new index, while recording, goes on top of the others: drawn alone.
    const fresh = msg.type === "footprint" && !msg.change && take.recording && !!background
      && !take.footprints.some((f) => f.index === msg.fp.index);
    const changed = applyTakeMessage(take, msg);
    let timing = null;
    if (msg.type === "welcome") {
      connected = true;
      warmUp(WARMUP_PINGS);
      if (msg.floorplan && !image) loadFloorplan();
      background = null;
    }
    // A footprint appears under the finger as soon as the engine made it.
    if (fresh && ctx && plan) drawNew(msg.fp);
    else if (changed) draw();
    if (msg.type === "footprint" && lastUp !== null) {
      timing = { sent: lastUp.sent, lift: lastUp.lift, arrived: arrived, drawn: now() };
    }
    post({ op: "msg", msg: msg, timing: timing });
  }

  function warmUp(left) {
    if (!connected) return;
    if (left <= 0) { post({ op: "ready" }); return; }
    send({ type: "ping", t: now(), id: ++pingId });
    setTimeout(() => warmUp(left - 1), WARMUP_MS);
  }

  // Keep the clock estimate fresh while nobody walks (penwalk/web/clock.py).
  setInterval(() => send({ type: "ping", t: now(), id: ++pingId }), PING_MS);

  // -- the page's messages ---------------------------------------------------------------
  return function handle(m) {
    switch (m.op) {
      case "start":        // the canvas (an OffscreenCanvas in a worker) and the browser's name
        canvas = m.canvas;
        ctx = canvas.getContext("2d");
        ua = m.ua;
        break;
      case "layout":       // the viewport (CSS px), its pixel ratio, the plan's rectangle on it
        view = { width: m.width, height: m.height, dpr: m.dpr };
        plan = m.plan;
        canvas.width = Math.round(m.width * m.dpr);
        canvas.height = Math.round(m.height * m.dpr);
        background = null;
        draw();
        break;
      case "connect":
        connect(m.url);
        break;
      case "pointers": {   // events to send now; `lift`: the time of a lift among them, or null
        const t = now();
        if (send({ type: "pointers", t: t, ev: m.ev }) && m.lift !== null) lastUp = { sent: t, lift: m.lift };
        break;
      }
      case "control":
        send({ type: "control", t: now(), action: m.action });
        break;
      case "select":       // the footprint Select mode picked (index.js), ringed; null: none
        selected = m.index;
        draw();
        break;
      case "edit":         // a footstep edit of the selected footprint: {op, foot, start}
        send({ type: "edit", t: now(), op: m.edit.op, foot: m.edit.foot, start: m.edit.start });
        break;
      default:
        break;
    }
  };
}

if (typeof WorkerGlobalScope !== "undefined" && self instanceof WorkerGlobalScope) {
  const handle = penwalkLink((message) => self.postMessage(message));
  self.onmessage = (event) => handle(event.data);
}
