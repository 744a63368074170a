/* sakuga_render review page: player, smooth/sakuga comparison, onion skin, exposure sheet,
   motion graphs with a playhead, plan summary, and (when served) live re-planning.
   No external resources: everything comes from data.js and the img/ (and parts/) folders. */
(function () {
  "use strict";
  const $ = (id) => document.getElementById(id);
  const SVG = "http://www.w3.org/2000/svg";
  let D = window.SAKUGA_REVIEW;
  if (!D) {
    $("status").textContent = "data.js is missing: write the page with sakuga-render review";
    return;
  }
  const S = { frame: 0, playing: false, mode: "side", showing: "sakuga", wipe: 0.5,
              onion: false, onionN: 1, loop: true, version: 0, live: null, lastShownMs: null,
              dir: 1, speed: 1, inPt: null, outPt: null, burnIn: false, sound: true };
  const urlImages = new Map();   // url -> {el, promise}
  let drawables = [];            // per image index: {el, ready, promise}
  let tinted = new Map();        // "idx:colour" -> canvas
  let background = "rgb(200,200,200)";

  // ---------------------------------------------------------------- drawings
  // an image file, decoded off the main thread (createImageBitmap) before it is first drawn:
  // drawing an <img> the first time decodes it on the main thread, in the middle of a re-plan
  function loadUrl(url) {
    let e = urlImages.get(url);
    if (!e) {
      const img = new Image();
      e = { el: img, loaded: false, promise: new Promise((res, rej) => {
        img.onload = () => {
          const done = (el) => { e.el = el; e.loaded = true; res(el); };
          if (window.createImageBitmap) createImageBitmap(img).then(done, () => done(img));
          else done(img);
        };
        img.onerror = () => rej(new Error("cannot load " + url));
      }) };
      img.src = url;
      urlImages.set(url, e);
    }
    return e;
  }

  // a drawing's parts drawn by their matrices into a canvas of the page's size times `scale`
  // (a draft, DRAFT_SCALE: a quarter of the pixels, reusing a draft canvas no drawing shows)
  const DRAFT_SCALE = 0.5, spareDrafts = [];
  function composite(layers, scale) {
    S.composites = (S.composites || 0) + 1;
    const k = scale || 1, w = Math.round(D.size[0] * k), h = Math.round(D.size[1] * k);
    const c = (k < 1 && spareDrafts.pop()) || document.createElement("canvas");
    if (c.width !== w) c.width = w;
    if (c.height !== h) c.height = h;
    const ctx = c.getContext("2d");
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.globalAlpha = 1;
    ctx.globalCompositeOperation = "source-over";
    ctx.fillStyle = background;
    ctx.fillRect(0, 0, w, h);
    for (const [url, m, opacity, blend] of layers) {
      ctx.setTransform(m[0] * k, m[1] * k, m[2] * k, m[3] * k, m[4] * k, m[5] * k);
      ctx.globalAlpha = opacity;
      ctx.globalCompositeOperation = blend;
      ctx.drawImage(urlImages.get(url).el, 0, 0);
    }
    // the canvas records its drawing and rasterises it when first read: read a pixel now, so a
    // drawing composited in the background is not rasterised in the middle of a later re-plan
    if (k === 1) ctx.getImageData(0, 0, 1, 1);
    return c;
  }

  // The drawings composited from their poses, by name (HASH.png), the latest COMPOSITED_KEEP:
  // a timing tried before (koma 2, then 3, then 2 again) shows its drawings without compositing.
  // The names a re-plan request said the page has (`have`) are kept until its answer is in.
  const composited = new Map(), COMPOSITED_KEEP = 160;
  let pinned = new Set();
  function keepComposited(name, canvas) {
    if (!name) return;
    composited.delete(name);
    composited.set(name, canvas);
    for (const old of composited.keys()) {
      if (composited.size <= COMPOSITED_KEEP) break;
      if (!pinned.has(old)) composited.delete(old);
    }
  }
  // A drawing from its pose is composited when it is first drawn (compositeNow: the frame on
  // screen, in the same task as the answer) or, before that, by the queue: a few per task at
  // background priority, so a change typed meanwhile is not kept waiting behind them.
  function partsOf(layers) { return [...new Set(layers.map((l) => l[0]))].map((u) => loadUrl(u)); }
  // draft: the frame a re-plan's answer shows is composited at DRAFT_SCALE first, and at the
  // page's size by the queue right after (then drawn again); the promise is kept until then
  function compositeNow(d, draft) {
    if (d.ready && (!d.draft || draft)) return true;
    if (!d.layers || !partsOf(d.layers).every((e) => e.loaded)) return d.ready;
    if (draft) {
      d.el = composite(d.layers, DRAFT_SCALE); d.ready = true; d.draft = true;
      enqueue(d);
      return true;
    }
    const was = d.draft ? d.el : null;
    d.el = composite(d.layers); d.ready = true; d.draft = false; keepComposited(d.layerName, d.el);
    d.layers = null;
    if (was) { spareDrafts.push(was); tinted = new Map(); redraw(); }
    d.resolve();
    return true;
  }
  // held from a change until its frame is on screen: nothing competes with that frame
  let queue = [], pumping = false, held = false;
  function hold(on) {
    held = on;
    if (!on && queue.length && !pumping) { pumping = true; inBackground(pump); }
  }
  function inBackground(task) {
    if (window.scheduler && scheduler.postTask) scheduler.postTask(task, { priority: "background" });
    else setTimeout(task, 0);
  }
  function pump() {
    if (held) { pumping = false; return; }
    const t0 = performance.now();
    while (queue.length && performance.now() - t0 < 8) {
      const d = queue[0];
      if (d.ready && !d.draft) { queue.shift(); continue; }
      const parts = partsOf(d.layers);
      if (!parts.every((e) => e.loaded)) {  // its part images first, then back in the queue
        queue.shift();
        Promise.all(parts.map((e) => e.promise)).then(() => enqueue(d), d.reject);
        continue;
      }
      queue.shift();
      compositeNow(d);
    }
    pumping = queue.length > 0;
    if (pumping) inBackground(pump);
  }
  function enqueue(d) {
    queue.push(d);
    if (!pumping && !held) { pumping = true; inBackground(pump); }
  }
  function fromLayers(d, layers, name) {
    d.layers = layers; d.layerName = name;
    if (!d.resolve) d.promise = new Promise((res, rej) => { d.resolve = res; d.reject = rej; });
    if (!compositeNow(d)) enqueue(d);
    return d.promise;
  }
  function buildDrawables() {
    tinted = new Map();
    const later = new Map((D.pending || []).map(([i, id]) => [i, id]));
    drawables = D.images.map((url, i) => {
      const name = D.names && D.names[i];
      const d = { el: null, ready: false, name: url || ("pose:" + (name || i)) };
      const kept = name && composited.get(name);
      if (kept) {
        d.el = kept; d.ready = true; d.promise = Promise.resolve();
        keepComposited(name, kept);
      } else if (url) {
        const e = loadUrl(url);
        d.promise = e.promise.then((el) => { d.el = el; d.ready = true; });
      } else if (later.has(i)) {
        // not posed yet: the server poses it when asked (fetchPending), the page composites it
        d.pendingId = later.get(i);
        d.promise = new Promise((res, rej) => { d.resolve = res; d.reject = rej; });
      } else if (D.poses[i]) {
        // its pose: composited when first drawn, or by the queue before that
        d.layers = D.poses[i]; d.layerName = name;
        d.promise = new Promise((res, rej) => { d.resolve = res; d.reject = rej; });
        queue.push(d);
      } else {
        d.promise = Promise.reject(new Error(`drawing ${name}: the server sent neither its image nor its pose`));
      }
      d.promise.catch((err) => showError(err.message));
      return d;
    });
    pinned = new Set();
    if (queue.length && !pumping && !held) { pumping = true; inBackground(pump); }
    return Promise.all(drawables.map((d) => d.promise));
  }
  // ask the server for the drawings it has not posed, those nearest the current frame first
  function fetchPending(seq) {
    const first = new Map();
    for (const which of ["sakuga", "smooth"]) D[which].images.forEach((idx, f) => {
      const dist = Math.abs(f - S.frame);
      if (drawables[idx].pendingId && !(first.get(idx) <= dist)) first.set(idx, dist);
    });
    const order = [...first.keys()].sort((a, b) => first.get(a) - first.get(b));
    const batches = [];
    for (let k = 0; k < order.length; k += 48) batches.push(order.slice(k, k + 48));
    let chain = Promise.resolve();
    for (const batch of batches) chain = chain.then(() => {
      if (seq !== liveSeq) return null;
      return post("/api/poses", { ids: batch.map((i) => drawables[i].pendingId) }).then(([ok, doc]) => {
        if (seq !== liveSeq) return null;
        if (!ok) { for (const i of batch) drawables[i].reject(new Error(doc.error)); return null; }
        return Promise.all(batch.map((i) => {
          const d = drawables[i], got = doc.drawings[d.pendingId];
          if (!got) {  // another page re-planned on this server meanwhile
            d.reject(new Error("the server re-planned for another page; change a value again"));
            return null;
          }
          const kept = composited.get(got.name);
          d.name = got.image || d.name;
          if (got.image) return loadUrl(got.image).promise.then((el) => { d.el = el; d.ready = true; }).then(d.resolve, d.reject);
          if (kept) { d.el = kept; d.ready = true; d.resolve(); return null; }
          fromLayers(d, got.layers, got.name);
          return null;  // composited by the queue (or when drawn)
        }));
      });
    });
    return chain;
  }

  function tint(idx, colour, dr, cache) {
    dr = dr || drawables; cache = cache || tinted;
    const key = idx + ":" + colour;
    let c = cache.get(key);
    if (!c && (dr[idx].ready || compositeNow(dr[idx]))) {
      const [w, h] = D.size;
      c = document.createElement("canvas");
      c.width = w; c.height = h;
      const ctx = c.getContext("2d");
      ctx.drawImage(dr[idx].el, 0, 0);
      // lighten with the tint: the (light) background vanishes, dark lines take the tint
      ctx.globalCompositeOperation = "lighten";
      ctx.fillStyle = colour;
      ctx.fillRect(0, 0, w, h);
      cache.set(key, c);
    }
    return c;
  }

  // ---------------------------------------------------------------- drawing a frame
  function holdStart(v, f) { let a = f; while (a > 0 && !v.starts[a]) a--; return a; }
  function nextStart(v, f) { let b = f + 1; while (b < D.n_frames && !v.starts[b]) b++; return b; }

  // which: "smooth", "sakuga" (the live timing) or "take" (the kept timing B of the A/B)
  function drawVersion(ctx, which, f, clipX) {
    const take = which === "take" && S.take;
    const v = take ? S.take.v : D[which];
    const dr = take ? S.take.drawables : drawables;
    const idx = v.images[f];
    const d = dr[idx];
    if (!d) return false;
    if (!compositeNow(d, S.drafting)) { pending(d); return false; }
    // a panel that shows this drawing already is not drawn again (after a re-plan, the smooth
    // panel and a frame whose drawing stayed): names are of the pixels (HASH.png)
    const key = clipX === undefined && !S.onion && !S.burnIn && d.name.endsWith(".png")
      ? `${which}|${d.name}|${d.draft ? "draft" : ""}` : "";
    if (key && ctx.canvas.dataset.shows === key) return d.name;
    ctx.canvas.dataset.shows = key;
    ctx.save();
    if (clipX !== undefined) { ctx.beginPath(); ctx.rect(clipX, 0, D.size[0] - clipX, D.size[1]); ctx.clip(); }
    ctx.drawImage(d.el, 0, 0, D.size[0], D.size[1]);
    if (S.onion) {
      // darken: a ghost shows only where it is darker than the frame (its lines and fills);
      // N drawings before in red, N after in green, fainter with distance
      ctx.globalCompositeOperation = "darken";
      for (const [k, g] of onionFrames(v, f)) {
        const t = tint(v.images[g], k < 0 ? "#ff8c8c" : "#7ed67e", dr, take ? S.take.tinted : tinted);
        ctx.globalAlpha = 0.6 / Math.abs(k);
        if (t) ctx.drawImage(t, 0, 0);
      }
    }
    ctx.restore();
    if (S.burnIn) burnIn(ctx, which, f);
    return d.name;
  }

  // [k, frame]: the first frame of the k-th drawing before (k < 0) or after (k > 0) frame f's
  function onionFrames(v, f) {
    const out = [];
    let a = holdStart(v, f);
    for (let k = 1; k <= S.onionN && a > 0; k++) { a = holdStart(v, a - 1); out.push([-k, a]); }
    let b = f;
    for (let k = 1; k <= S.onionN; k++) { b = nextStart(v, b); if (b >= D.n_frames) break; out.push([k, b]); }
    return out;
  }
  function timecode(f) {
    const s = Math.floor(f / D.fps), p = (x) => String(x).padStart(2, "0");
    return `${p(Math.floor(s / 3600))}:${p(Math.floor(s / 60) % 60)}:${p(s % 60)}:${p(f % D.fps)}`;
  }
  function burnIn(ctx, which, f) {
    // as the movie's burn-in: frame number and timecode; on sakuga the drawing and its exposure
    const [w, h] = D.size, fs = Math.max(9, Math.round(h / 24)), m = Math.max(3, fs >> 1);
    ctx.save();
    ctx.font = `${fs}px "DejaVu Sans", sans-serif`;
    ctx.textBaseline = "bottom";
    const box = (text, x, y, colour, right) => {
      const tw = ctx.measureText(text).width, x0 = right ? x - tw : x;
      ctx.fillStyle = "rgb(24,24,32)"; ctx.fillRect(x0 - 3, y - fs - 3, tw + 6, fs + 5);
      ctx.fillStyle = colour; ctx.fillText(text, x0, y);
    };
    box(`frame ${f}  ${timecode(f)}`, m, h - m, "#fff", false);
    const v = D[which];
    if (which !== "smooth" && v.exposure) {
      const a = holdStart(v, f), b = nextStart(v, f), ex = v.exposure[f];
      const colour = { key: "rgb(255,120,110)", inbetween: "rgb(140,200,255)", held: "rgb(200,200,200)" }[ex];
      box(`drawing ${v.drawing[f]} (${f - a + 1}/${b - a})  ${ex.toUpperCase()}`, w - m, h - m, colour, true);
    }
    ctx.restore();
  }

  // a frame whose drawing is not ready is drawn again when it is
  let redrawAsked = false;
  function redraw() {
    if (redrawAsked) return;
    redrawAsked = true;
    requestAnimationFrame(() => { redrawAsked = false; draw(); });
  }
  function pending(d) { d.promise.then(redraw, () => {}); }

  function sizeCanvas(c) {
    if (c.width !== D.size[0] || c.height !== D.size[1]) {
      c.width = D.size[0]; c.height = D.size[1]; c.dataset.shows = "";  // cleared
    }
    return c.getContext("2d");
  }

  function draw() {
    const f = S.frame;
    const panels = $("panels");
    panels.className = "mode-" + S.mode;
    let complete = true;  // every panel shows its drawing (none is waiting for its pose)
    const other = S.ab && S.take ? "take" : "smooth";  // what the sakuga is compared with
    $("fig-smooth").querySelector("figcaption").textContent = other === "take" ? "B: " + S.take.label : "smooth";
    $("fig-sakuga").querySelector("figcaption").textContent = other === "take" ? "A: live " + takeLabel(D.settings) : "sakuga";
    if (S.mode === "side") {
      for (const [which, id] of [[other, "smooth"], ["sakuga", "sakuga"]]) {
        const c = $(id);
        const name = drawVersion(sizeCanvas(c), which, f);
        if (name) { c.dataset.image = name; c.dataset.frame = f; } else complete = false;
      }
    } else {
      const c = $("single");
      const ctx = sizeCanvas(c);
      let name;
      if (S.mode === "toggle") {
        const showing = S.showing === "sakuga" ? "sakuga" : other;
        name = drawVersion(ctx, showing, f);
        $("single-caption").textContent = showing === "take" ? "B: " + S.take.label
          : other === "take" ? "A: live " + takeLabel(D.settings) : showing;
      } else {
        const x = Math.round(S.wipe * D.size[0]);
        const left = drawVersion(ctx, other, f);
        const right = left && drawVersion(ctx, "sakuga", f, x);
        if (right) {
          ctx.fillStyle = "#fff"; ctx.fillRect(x - 1, 0, 2, D.size[1]);
          name = left + "|" + right;
        }
        $("single-caption").textContent = other === "take" ? "B | A (wipe)" : "smooth | sakuga (wipe)";
      }
      if (name) { c.dataset.image = name; c.dataset.frame = f; } else complete = false;
    }
    updateInfo();
    updateSheet();
    updateGraphs();
    if (S.afterDraw && complete) { const cb = S.afterDraw; S.afterDraw = null; cb(); }
    else if (!complete) hold(false);  // its drawing waits for part images: let the queue run
  }

  // ---------------------------------------------------------------- transport
  function setFrame(f) {
    const n = D.n_frames;
    f = Math.max(0, Math.min(n - 1, Math.round(f)));
    S.frame = f;
    $("scrub").value = f;
    draw();
  }
  function stepDrawing(dir) {
    const v = D.sakuga;
    if (dir < 0) {
      const a = holdStart(v, S.frame);
      setFrame(a === S.frame ? holdStart(v, Math.max(0, a - 1)) : a);
    } else {
      setFrame(Math.min(nextStart(v, S.frame), D.n_frames - 1));
    }
  }
  // the frames played: the loop in/out points, else the whole shot
  function range() {
    const a = S.inPt === null ? 0 : S.inPt, b = S.outPt === null ? D.n_frames - 1 : S.outPt;
    return a <= b ? [a, b] : [b, a];
  }
  let t0 = 0, f0 = 0;
  // play(true, dir): forwards (1) or backwards (-1) at S.speed; with sound, forwards follows
  // the audio's clock (the sound is the master, as in an editing program)
  function play(on, dir) {
    S.playing = on;
    if (dir !== undefined) S.dir = dir;
    $("play").textContent = on ? "pause" : "play";
    document.body.dataset.playing = on ? (S.dir > 0 ? "forward" : "backward") : "";
    if (on) {
      const [a, b] = range();
      if (S.dir > 0 && (S.frame >= b || S.frame < a)) S.frame = a;
      if (S.dir < 0 && (S.frame <= a || S.frame > b)) S.frame = b;
      f0 = S.frame; t0 = performance.now();
      Sound.start(S.frame);
      requestAnimationFrame(tick);
    } else {
      Sound.stop();
    }
  }
  function tick(now) {
    if (!S.playing) return;
    const [a, b] = range();
    const heard = Sound.time();
    if (heard === null && Sound.starting(now)) {
      f0 = S.frame; t0 = now; S.clock = "waiting for the sound";
      requestAnimationFrame(tick); return;
    }
    let f = heard !== null ? Math.floor(heard * D.fps + 1e-6)
      : f0 + S.dir * Math.floor((now - t0) * D.fps * S.speed / 1000);
    S.clock = heard !== null ? "sound" : "page";  // which clock picked this frame
    S.heard = heard;
    if (f > b || f < a) {
      if (S.loop) {
        f = S.dir > 0 ? a : b; f0 = f; t0 = now; S.clock = "loop";
        Sound.start(f);
      } else { setFrame(S.dir > 0 ? b : a); play(false); return; }
    }
    if (f !== S.frame) setFrame(f);
    requestAnimationFrame(tick);
  }
  function setSpeed(x) { S.speed = x; $("speed").value = String(x); Sound.rate(x); if (S.playing) play(true); }
  function setInOut(which, f) {
    if (which === "in") S.inPt = f; else if (which === "out") S.outPt = f; else { S.inPt = S.outPt = null; }
    const [a, b] = range();
    $("range-info").textContent = S.inPt === null && S.outPt === null ? "" : `loop ${a}-${b} (${D.labels[a]}-${D.labels[b]})`;
    markRange();
  }

  // ---------------------------------------------------------------- sound
  // The shot's dialogue (audio/NAME.wav, the shot's length): an <audio> element, which plays
  // from file:// too. Playing seeks it to the frame's time; scrubbing plays one frame of it.
  const Sound = (() => {
    let el = null, scrubTimer = null, startedAt = 0;
    const ready = () => el && S.sound && S.dir > 0 && el.readyState >= 2;
    return {
      load(audio) {
        if (!audio) return;
        el = new Audio(audio.url);
        el.preload = "auto";
        el.preservesPitch = true;
        el.addEventListener("error", () => showError("cannot play " + audio.url));
        window.sakugaAudio = el;
      },
      has: () => el !== null,
      start(f) {
        if (!el || !S.sound || S.dir < 0) { if (el) el.pause(); return; }
        clearTimeout(scrubTimer);
        el.playbackRate = S.speed;
        el.currentTime = f / D.fps;
        S.soundFrom = f;
        startedAt = performance.now();
        const p = el.play();
        if (p) p.catch((err) => showError("sound: " + err.message));
      },
      // the sound was asked to play and has not started yet (the frame waits for it, 1 s at most)
      starting(now) {
        return el !== null && S.sound && S.dir > 0 && !el.error && now - startedAt < 1000 &&
          (el.paused || el.seeking || el.readyState < 2);
      },
      stop() { if (el) { clearTimeout(scrubTimer); el.pause(); } },
      // the audio's position while it plays forwards, else null (the page's clock then)
      time() { return ready() && !el.paused && !el.seeking ? el.currentTime : null; },
      rate(x) { if (el) el.playbackRate = x; },
      scrub(f) {
        if (!el || !S.sound || S.playing) return;
        el.currentTime = f / D.fps;
        el.playbackRate = 1;
        const p = el.play();
        if (p) p.catch(() => {});
        clearTimeout(scrubTimer);
        scrubTimer = setTimeout(() => el.pause(), 2000 / D.fps);
      },
    };
  })();

  function updateInfo() {
    const f = S.frame, v = D.sakuga;
    const a = holdStart(v, f), b = nextStart(v, f);
    const ex = v.exposure[f];
    let extra = "";
    for (const t of D.xsheet) if (t.name !== "body") extra += `  ${t.name} ${t.ids[f]}`;
    const html = `frame ${f} (${D.labels[f]})  drawing ${v.drawing[f]} ` +
      `(${f - a + 1}/${b - a}) <span class="ex-${ex}">${ex.toUpperCase()}</span>${extra}`;
    if (html !== S.infoShown) { $("frame-info").innerHTML = html; S.infoShown = html; }  // no relayout when the same
  }

  // ---------------------------------------------------------------- exposure sheet
  let sheetRows = [];
  function buildSheet() {
    const table = $("xsheet");
    table.textContent = "";
    const head = table.createTHead().insertRow();
    const th0 = document.createElement("th"); th0.textContent = "sec+fr"; head.appendChild(th0);
    for (const t of D.xsheet) {
      const th = document.createElement("th");
      th.textContent = t.name;
      if (t.legend) th.title = Object.entries(t.legend).map(([k, v]) => `${k} ${v}`).join(", ");
      head.appendChild(th);
    }
    const pan = D.pan, wave = D.waveform;
    const panLabel = (f) => pan.channels.map((c, i) => `${c.replace(/^camera\./, "")} ${+pan.values[i][f].toFixed(1)}`).join(" ");
    const panEnd = new Set(), panStart = new Set();
    if (pan) for (let f = 1; f < D.n_frames; f++) {
      if (pan.moves[f] && !pan.moves[f - 1]) panStart.add(f - 1);
      if (pan.moves[f] && (f + 1 >= D.n_frames || !pan.moves[f + 1])) panEnd.add(f);
    }
    if (pan) {
      const th = document.createElement("th"); th.textContent = "PAN"; th.className = "pan";
      th.title = "the camera: " + pan.channels.join(", ") + " where a move starts and ends"; head.appendChild(th);
    }
    const shake = D.shake;
    if (shake) {
      const th = document.createElement("th"); th.textContent = "shake"; th.className = "shake";
      th.title = `ブレ, the shout's shake: the character moves ${shake.px} px on every frame (on 1s); x, y in canvas px`;
      head.appendChild(th);
    }
    const speechAt = new Set();
    // the line's syllables (mouth.line): each written where it is said, a bracket over its frames
    const sylAt = new Map(), sylIn = new Map();
    for (const y of (D.dialogue && D.dialogue.syllables) || []) {
      sylAt.set(y.frames[0], (sylAt.get(y.frames[0]) || []).concat([y]));
      for (let f = y.frames[0]; f <= y.frames[1]; f++) sylIn.set(f, y);
    }
    const said = sylAt.size > 0;
    // the sound each syllable is said with shows once: in the vowels column when the sheet has
    // one (the mouth's drawings), else beside the syllable
    const vowelColumn = D.xsheet.some((t) => t.name === "vowels");
    if (wave) {
      const th = document.createElement("th"); th.textContent = "sound"; th.className = "snd";
      th.title = `${D.audio.file}: the waveform per frame (peak of 1/${D.fps * wave.bins_per_frame} s); yellow: speech found` +
        (said ? `; the line "${D.dialogue.line}" (${D.dialogue.sounds}): each syllable on the frames it is said (the mouth's frames)` : "");
      head.appendChild(th);
      for (const [a, b] of (D.dialogue && D.dialogue.speech_audio) || []) for (let f = a; f <= b; f++) speechAt.add(f);
    }
    const noteAt = Notes.byFrame();
    { const th = document.createElement("th"); th.textContent = "note"; th.className = "note";
      th.title = "the notes on each frame (the list below the player)"; head.appendChild(th); }
    const body = table.createTBody();
    sheetRows = [];
    for (let f = 0; f < D.n_frames; f++) {
      const tr = body.insertRow();
      if (f > 0 && f % D.fps === 0) tr.className = "sec";
      else if (f > 0 && f % (D.fps / 2) === 0) tr.className = "half";
      else if (f > 0 && f % 6 === 0) tr.className = "six";
      tr.dataset.frame = f;
      const sf = tr.insertCell();
      sf.className = "sf" + (f % D.fps === 0 ? " sec" : "");
      sf.textContent = D.labels[f];
      for (const t of D.xsheet) {
        const td = tr.insertCell();
        const isNew = f === 0 || t.ids[f] !== t.ids[f - 1];
        if (isNew) {
          const span = document.createElement("span");
          span.textContent = t.ids[f];
          td.appendChild(span);
          td.className = t.keys[f] ? "key new" : "new";
          if (t.keys[f]) td.title = "key";
        } else {
          td.className = "hold";
        }
        if (f + 1 < D.n_frames && t.ids[f + 1] !== t.ids[f] && !isNew) td.classList.add("end");
      }
      if (pan) {
        const td = tr.insertCell();
        td.classList.add("pan");
        if (panStart.has(f) || panEnd.has(f) || f === 0) {
          const span = document.createElement("span"); span.textContent = panLabel(f); td.appendChild(span);
          if (panEnd.has(f)) td.classList.add("pan-end");
        } else if (pan.moves[f]) td.classList.add("hold");
      }
      if (shake) {
        const td = tr.insertCell();
        td.className = "shake";
        if (shake.cells[f]) { const span = document.createElement("span"); span.textContent = shake.cells[f]; td.appendChild(span); }
      }
      if (wave) {
        const td = tr.insertCell();
        td.className = "snd" + (speechAt.has(f) ? " speech" : "");
        const k = wave.bins_per_frame;
        for (let j = 0; j < k; j++) {
          const bar = document.createElement("i");
          bar.style.width = (100 * wave.peak[f * k + j]).toFixed(1) + "%";
          td.appendChild(bar);
        }
        const y = sylIn.get(f);
        if (y) {
          td.classList.add("syl");
          if (y.frames[1] === f) td.classList.add("syl-end");
          td.title = `${y.text} (${y.sound}) frames ${y.frames[0]}-${y.frames[1]}`;
        }
        if (sylAt.has(f)) {
          const v = document.createElement("b"); v.className = "syllable";
          const here = sylAt.get(f), text = here.map((x) => x.text).join("");
          v.textContent = vowelColumn ? text : text + " " + here.map((x) => x.sound).join("");
          td.appendChild(v); td.dataset.syllable = text;
        }
      }
      {
        const td = tr.insertCell(), on = noteAt[f];
        td.className = "note" + (on.length ? " on" : "");
        const starting = on.filter((n) => n.frames[0] === f);
        if (starting.length) {
          td.classList.add("first");
          td.textContent = starting.map((n) => n.text).join(" / ");
        }
        if (on.length) td.title = on.map((n) => `${Notes.label(n)}: ${n.text}`).join("\n");
      }
      tr.addEventListener("click", () => { play(false); setFrame(f); });
      sheetRows.push(tr);
    }
    const legend = document.createElement("caption");
    legend.style.captionSide = "bottom";
    legend.textContent = "mouth / eyes: 1 closed, 2 mid, 3 open; keys circled red" +
      (wave ? "; sound: the dialogue's waveform, speech in yellow" + (said ? ", the line's syllables where they are said" : "") : "") + (pan ? "; PAN: the camera's moves" : "") +
      "; note: the notes, blue over their frames";
    table.appendChild(legend);
    markRange();
  }
  function markRange() {
    const [a, b] = range(), on = S.inPt !== null || S.outPt !== null;
    sheetRows.forEach((tr, f) => tr.classList.toggle("in-range", on && f >= a && f <= b));
  }
  let currentRow = null;
  function updateSheet() {
    Notes.update();
    const tr = sheetRows[S.frame];
    if (tr === currentRow) return;
    if (currentRow) currentRow.classList.remove("current");
    currentRow = tr;
    if (!tr) return;
    tr.classList.add("current");
    const wrap = $("xsheet-wrap");
    const top = tr.offsetTop, h = wrap.clientHeight;
    if (top < wrap.scrollTop + 20 || top > wrap.scrollTop + h - 40) wrap.scrollTop = top - h / 3;
  }

  // ---------------------------------------------------------------- graphs
  let playheads = [];
  const GW = 1000, L = 110, R = 6, ROW = 56, TOP = 14, AXIS = 12;
  function el(name, attrs, parent) {
    const e = document.createElementNS(SVG, name);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function buildGraphs() {
    const list = $("graph-list");
    list.textContent = "";
    playheads = [];
    const n = D.n_frames, cw = (GW - L - R) / n;
    const X = (f) => L + f * cw;
    const tm = D.sakuga;
    const keyFrames = [];
    for (let f = 0; f < n; f++) if (tm.key[f] && tm.starts[f]) keyFrames.push(f);
    for (const g of D.graphs) {
      const div = document.createElement("div");
      div.className = "graph";
      div.dataset.group = g.name;
      const h3 = document.createElement("h3");
      h3.textContent = g.name;
      const audioRow = g.rows.find((r) => r.audio);
      if (audioRow) h3.textContent += `: the mouth follows ${audioRow.audio.file} (grey: its loudness); the dashed curve is the motion's own mouth, not used`;
      div.appendChild(h3);
      const H = TOP + g.rows.length * ROW + AXIS;
      const svg = el("svg", { viewBox: `0 0 ${GW} ${H}`, width: GW, height: H });
      const bodyGroup = !["mouth", "eyes"].includes(g.name);
      if (bodyGroup) for (const k of keyFrames) {
        const t = el("text", { x: X(k + 0.5), y: 10, "text-anchor": "middle", class: "keylabel" }, svg);
        t.textContent = k;
      }
      g.rows.forEach((row, r) => {
        const y0 = TOP + r * ROW, y1 = y0 + ROW - 6;
        const all = row.smooth.concat(row.sakuga, row.levels || [], ...(row.smooth_more || []));
        let lo = Math.min(...all), hi = Math.max(...all);
        if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
        const pad = (hi - lo) * 0.08;
        lo -= pad; hi += pad;
        const Y = (v) => y1 - (v - lo) / (hi - lo) * (y1 - y0);
        el("rect", { x: L, y: y0, width: GW - L - R, height: y1 - y0, fill: "#fafafa", stroke: "#ddd" }, svg);
        if (row.role === "mouth") {
          const ranges = (D.summary.speech_ranges || {})[row.label] || [];
          for (const [a, b] of ranges)
            el("rect", { x: X(a), y: y0, width: X(b + 1) - X(a), height: y1 - y0, class: "speech" }, svg);
        }
        if (row.role === "eye") {
          for (const bl of D.summary.blinks || []) {
            const [a, b] = bl.window;
            el("rect", { x: X(a), y: y0, width: X(b + 1) - X(a), height: y1 - y0, class: "blink" }, svg);
            const t = el("text", { x: X((a + b + 1) / 2), y: y0 + 7, "text-anchor": "middle", class: "ticklabel" }, svg);
            t.textContent = `n_eye=${bl.n_eye}`;
          }
        }
        if (row.levels) for (const lv of row.levels)
          el("line", { x1: L, x2: GW - R, y1: Y(lv), y2: Y(lv), class: "level" }, svg);
        for (let f = 0; f < n; f += 6)
          el("line", { x1: X(f), x2: X(f), y1: y0, y2: y1, class: "tick", "stroke-width": f % D.fps ? 0.5 : 1.2 }, svg);
        const lab = el("text", { x: 4, y: (y0 + y1) / 2, class: "label" }, svg);
        lab.textContent = row.label;
        if (row.audio) {
          // the dialogue's loudness (grey area, 0 .. the clip's loud level) under the mouth row
          const top = Math.max(1.0, ...row.audio.loudness);
          const YA = (v) => y1 - v / top * (y1 - y0) * 0.9;
          let dA = `M${X(0).toFixed(2)},${y1}`;
          row.audio.loudness.forEach((v, f) => { dA += `L${X(f).toFixed(2)},${YA(v).toFixed(2)}H${X(f + 1).toFixed(2)}`; });
          dA += `L${X(n).toFixed(2)},${y1}Z`;
          el("path", { d: dA, class: "audio" }, svg);
          // the line's vowels (mouth.line): a letter where each vowel's drawing starts
          (row.audio.vowels || []).forEach((v, f) => {
            if (v && v !== row.audio.vowels[f - 1]) {
              const t = el("text", { x: X(f) + 1, y: y0 + 9, class: "vowel" }, svg);
              t.textContent = v;
            }
          });
        }
        for (const other of row.smooth_more || [])
          el("polyline", { points: other.map((v, f) => `${X(f + 0.5).toFixed(2)},${Y(v).toFixed(2)}`).join(" "), class: "smooth", "stroke-dasharray": "3 2" }, svg);
        el("polyline", { points: row.smooth.map((v, f) => `${X(f + 0.5).toFixed(2)},${Y(v).toFixed(2)}`).join(" "), class: row.audio ? "smooth unused" : "smooth" }, svg);
        let d = "";
        row.sakuga.forEach((v, f) => { d += `${f ? "L" : "M"}${X(f).toFixed(2)},${Y(v).toFixed(2)}H${X(f + 1).toFixed(2)}`; });
        el("path", { d, class: "steps" }, svg);
        const isBody = row.role === "body";
        for (let f = 0; f < n; f++) {
          const isNew = isBody ? tm.starts[f] : (f === 0 || row.sakuga[f] !== row.sakuga[f - 1]);
          if (!isNew) continue;
          const key = isBody && tm.key[f];
          el("circle", { cx: X(f + 0.5), cy: Y(row.sakuga[f]), r: key ? 4 : 2.2, class: key ? "keydot" : "dot" }, svg);
        }
      });
      const ya = TOP + g.rows.length * ROW;
      for (let f = 0; f < n; f += D.fps) {
        const t = el("text", { x: X(f), y: ya + 4, class: "ticklabel", "text-anchor": "middle" }, svg);
        t.textContent = D.labels[f];
      }
      const ph = el("line", { x1: 0, x2: 0, y1: TOP - 4, y2: ya - 6, class: "playhead" }, svg);
      ph.dataset.cw = cw;
      playheads.push(ph);
      svg.addEventListener("click", (ev) => {
        const box = svg.getBoundingClientRect();
        const x = (ev.clientX - box.left) / box.width * GW;
        if (x >= L) { play(false); setFrame(Math.floor((x - L) / cw)); }
      });
      div.appendChild(svg);
      list.appendChild(div);
    }
  }
  function updateGraphs() {
    const cw = (GW - L - R) / D.n_frames;
    const x = (L + (S.frame + 0.5) * cw).toFixed(2);
    for (const ph of playheads) { ph.setAttribute("x1", x); ph.setAttribute("x2", x); }
  }

  // ---------------------------------------------------------------- summary
  function table(head, rows) {
    const t = document.createElement("table");
    const hr = t.createTHead().insertRow();
    for (const h of head) { const th = document.createElement("th"); th.textContent = h; hr.appendChild(th); }
    const b = t.createTBody();
    for (const r of rows) {
      const tr = b.insertRow();
      for (const c of r) { const td = tr.insertCell(); td.textContent = c; }
    }
    return t;
  }
  function buildSummary() {
    const s = D.summary, st = D.settings, box = $("summary-body");
    box.textContent = "";
    const p = document.createElement("p");
    const hist = Object.entries(s.hold_histogram).map(([k, v]) => `${v}\u00d7${k}`).join(", ");
    p.textContent = `${s.frames} frames, ${s.drawings} body drawings (holds: ${hist}); ` +
      `koma ${st.koma}, spacing ${st.spacing}, tame ${st.tame}, tsume ${st.tsume}, seed ${st.seed}`;
    box.appendChild(p);
    if (s.audio) {
      const pa = document.createElement("p");
      pa.textContent = `dialogue: ${s.audio.file} (${s.audio.format}); ${s.audio.offset}; ${s.audio.coverage}`;
      box.appendChild(pa);
    }
    const h = (text) => { const e = document.createElement("h3"); e.textContent = text; box.appendChild(e); };
    h("keys");
    const kt = table(["frame", "sec+fr", "source", "why"],
      s.keys.map((k) => [k.frame, D.labels[k.frame], k.source, k.reason || (k.source === "explicit" ? "listed in the settings" : k.source === "keyframes" ? "a keyframe of the motion" : "")]));
    kt.querySelectorAll("td:nth-child(4)").forEach((td) => td.classList.add("reason"));
    box.appendChild(kt);
    h("blinks");
    box.appendChild(s.blinks.length ? table(["eyes", "window", "C_start", "C_end", "O_semi", "O_term", "n_eye"],
      s.blinks.map((b) => [b.channels.join(", "), `${b.window[0]}-${b.window[1]}`, b.c_start, b.c_end, b.o_semi, b.o_term, b.n_eye]))
      : document.createTextNode("no blinks"));
    h("speech");
    const sp = Object.entries(s.speech_ranges);
    box.appendChild(sp.length ? table(["mouth", "ranges (frames)"],
      sp.map(([k, r]) => [k, r.map(([a, b]) => `${a}-${b} (${D.labels[a]}-${D.labels[b]})`).join(", ") || "none"]))
      : document.createTextNode("no mouth"));
  }

  // ---------------------------------------------------------------- live mode
  function showError(msg) {
    const box = $("errors");
    const line = document.createElement("div");
    line.textContent = msg;
    box.appendChild(line);
    box.hidden = false;
    console.warn(msg);
  }
  window.addEventListener("error", (ev) => showError("page error: " + ev.message));
  window.addEventListener("unhandledrejection", (ev) => showError("page error: " + (ev.reason && ev.reason.message || ev.reason)));
  let liveSeq = 0;
  function liveValues() {
    const out = {};
    for (const k of S.live.fields) {
      // only what the user changed: a value sent replaces the shot's per-segment overrides too
      const v = $("live-" + k).value;
      if (v !== "" && v !== String(S.live.values[k])) out[k] = v;
    }
    return out;
  }
  // One request at a time: a change made while one is on its way is sent when it returns
  // (the latest values only). The time to screen runs from the change (S.changedAt) to the
  // animation frame after the re-timed frame was drawn.
  let inFlight = false, dirty = false;
  function replan() {
    if (inFlight) { dirty = true; return; }
    inFlight = true; dirty = false;
    const seq = ++liveSeq, t = S.changedAt || performance.now();
    $("live-status").textContent = "re-planning...";
    queue = [];  // what the timing shown until now still had to composite: this one first
    hold(true);
    const body = liveValues();
    body.frame = S.frame;
    // the drawings the page has composited come as their names only (kept until the answer)
    body.have = [...composited.keys()];
    pinned = new Set(body.have);
    // when each step was done, in ms after the change (data-timing; bench/bench.py reads it)
    const mark = { change: t, sent: performance.now() - t };
    post("/api/plan", body, mark)
      .then(([ok, doc]) => {
        inFlight = false;
        if (dirty) { replan(); return; }
        if (seq !== liveSeq) return;
        if (!ok) { hold(false); $("live-status").textContent = doc.error; return; }
        const answered = Math.round(performance.now() - t);
        mark.parsed = performance.now() - t; mark.server = doc.live.ms;
        const rest = setData(doc, true);
        mark.set = performance.now() - t;
        S.drafting = true;  // this draw may show the frame's new drawing as a draft
        // on screen: the animation frame after the re-timed frame was drawn into its canvas
        // (its callbacks run just before that frame is painted)
        S.afterDraw = () => { mark.drawn = performance.now() - t; requestAnimationFrame(() => {
          const now = performance.now();
          hold(false);  // the frame is on screen: the rest may run
          mark.shown = now - t;
          document.body.dataset.shownAt = now;
          document.body.dataset.timing = JSON.stringify(mark);
          S.lastShownMs = Math.round(now - t);
          S.version++;
          document.body.dataset.version = S.version;
          document.body.dataset.shownMs = S.lastShownMs;
          document.body.dataset.answeredMs = answered;
          $("live-status").textContent = `re-planned: ${doc.summary.drawings} body drawings, ` +
            `${doc.live.composited} new drawings composited in the browser; plan ${doc.live.ms} ms (server), ` +
            `answer after ${answered} ms, on screen ${S.lastShownMs} ms after the change`;
          // then the drawings not posed yet, and the sheet, graphs and summary, each in a task
          // of its own (a change typed meanwhile comes between them, and stops them)
          const version = S.version;
          setTimeout(() => {
            if (seq !== liveSeq) return;
            fetchPending(seq).then(() => Promise.all(drawables.map((d) => d.promise))).then(() => {
              if (seq === liveSeq) document.body.dataset.complete = version;
            }, () => {});
            let chain = Promise.resolve();
            for (const step of rest) chain = chain.then(() => new Promise((res) => setTimeout(() => {
              if (seq === liveSeq) step();
              res();
            }, 0)));
          }, 0);
        }); };
        draw();
        S.drafting = false;
      })
      .catch((err) => { inFlight = false; hold(false); $("live-status").textContent = "server: " + err.message; });
  }
  function fillControls(c) {
    const sel = $("live-spacing");
    sel.textContent = "";
    for (const s of c.spacings) { const o = document.createElement("option"); o.value = o.textContent = s; sel.appendChild(o); }
    for (const k of c.fields) $("live-" + k).value = c.values[k];
  }
  function startLive(session) {
    S.live = session;
    background = `rgb(${session.background.slice(0, 3).join(",")})`;
    // the proxy part images the new drawings are composited from, loaded before the first change
    // (data-live-ready: all of them are in, decoded)
    Promise.all((session.parts || []).map((url) => loadUrl(url).promise))
      .then(() => { document.body.dataset.liveReady = "1"; }, () => {});
    fillControls(session);
    $("live").hidden = false;
    $("live-status").textContent = "";
    $("live").addEventListener("input", () => { S.changedAt = performance.now(); replan(); });
    $("live").addEventListener("submit", (e) => { e.preventDefault(); replan(); });
    $("save").hidden = !session.save;
    $("ab-controls").hidden = false;
    $("undo").hidden = !session.undo;
    Notes.serve(session);
    updateDecision();
  }

  // ---------------------------------------------------------------- saving the decision
  const DECISION = D.decision || null;
  const shellWord = (w) => (/^[\w@%+=:,./-]+$/.test(w) ? w : "'" + w.replace(/'/g, "'\\''") + "'");
  function chosen() {
    // served: the fields changed from the server's values; static: from the page's own
    if (S.live) return liveValues();
    const out = {};
    for (const k of DECISION.fields) {
      const v = $("live-" + k).value;
      if (v !== "" && v !== String(DECISION.values[k])) out[k] = v;
    }
    return out;
  }
  function updateDecision() {
    if (!DECISION) return;
    $("decision").hidden = false;
    const ch = chosen();
    const flags = Object.entries(ch).map(([k, v]) => `--${k} ${shellWord(String(v))}`);
    const words = ["sakuga-render", "review", ...DECISION.inputs.map(shellWord), ...flags, "--save"];
    $("decision-command").textContent = words.join(" ");
    if (!DECISION.shot_file) {
      $("decision-note").textContent = "the inputs are not a .shot.json: nothing to save into";
      $("decision-command").textContent = "";
      return;
    }
    $("decision-note").textContent = !flags.length ? `${DECISION.shot_file} has these settings`
      : S.live ? `save writes ${Object.keys(ch).join(", ")} into ${DECISION.shot_file}`
      : `not served: paste this to write ${Object.keys(ch).join(", ")} into ${DECISION.shot_file}`;
    $("save").disabled = !flags.length;
  }
  function post(url, body, mark) {
    return fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) })
      .then((r) => { if (mark) mark.headers = performance.now() - mark.change; return r.json().then((doc) => [r.ok, doc]); });
  }
  function afterSave([ok, doc]) {
    if (!ok) { $("save-status").textContent = "not saved: " + doc.error; return; }
    S.live.values = doc.values;
    if (doc.saved) keepTake("saved " + takeLabel(D.settings));
    fillControls(doc);
    $("undo").hidden = !doc.undo;
    $("save-status").textContent = doc.line;
    S.saves = (S.saves || 0) + 1;
    document.body.dataset.saves = S.saves;
    updateDecision();
  }
  $("save").addEventListener("click", () => {
    $("save-status").textContent = "saving...";
    post("/api/save", { shot: S.live.shot, changes: liveValues() }).then(afterSave,
      (err) => { $("save-status").textContent = "server: " + err.message; });
  });
  $("undo").addEventListener("click", () => {
    post("/api/undo", {}).then(afterSave, (err) => { $("save-status").textContent = "server: " + err.message; });
  });
  $("copy-command").addEventListener("click", () => {
    const text = $("decision-command").textContent;
    if (navigator.clipboard) navigator.clipboard.writeText(text).catch(() => {});
    const r = document.createRange(); r.selectNodeContents($("decision-command"));
    const sel = window.getSelection(); sel.removeAllRanges(); sel.addRange(r);
  });
  if (DECISION) {
    // not served (yet): the controls choose the values of the command to paste
    fillControls(DECISION);
    $("live").hidden = false;
    $("live-status").textContent = "not served: choose values for the command below (review --serve re-times live)";
    $("live").addEventListener("input", updateDecision);
    $("live").addEventListener("submit", (e) => e.preventDefault());
    updateDecision();
  }

  // ---------------------------------------------------------------- notes
  // A note on a frame or a range ({frames: [a, b], text}), kept in NAME.notes.json beside the
  // shot: served, every change is written through POST /api/notes; not served, the page
  // offers the file as a download and shows its JSON to paste.
  const Notes = (() => {
    const info = D.notes || { file: null, path: null, notes: [] };
    let list = info.notes.map((n) => ({ frames: [n.frames[0], n.frames[1]], text: n.text }));
    let editing = null, served = false, writes = 0;
    const label = (n) => n.frames[0] === n.frames[1] ? String(n.frames[0]) : `${n.frames[0]}-${n.frames[1]}`;
    const longLabel = (n) => `${label(n)} (${D.labels[n.frames[0]]}${n.frames[0] === n.frames[1] ? "" : "-" + D.labels[n.frames[1]]})`;
    const sort = () => list.sort((x, y) => x.frames[0] - y.frames[0] || x.frames[1] - y.frames[1]);
    const fileName = () => info.file || `${D.shot}.notes.json`;
    // the notes file's text, as sakuga_render.review.notes.notes_text writes it
    function fileText() {
      const body = list.map((n) => `  {"frames": [${n.frames[0]}, ${n.frames[1]}], "text": ${JSON.stringify(n.text)}}`);
      return `{\n "schema": "sakuga_render.notes",\n "version": 1,\n "shot": ${JSON.stringify(D.shot)},\n "notes": [` +
        (body.length ? "\n" + body.join(",\n") + "\n ]" : "]") + "\n}\n";
    }
    function byFrame() {
      const at = Array.from({ length: D.n_frames }, () => []);
      for (const n of list) for (let f = n.frames[0]; f <= Math.min(n.frames[1], D.n_frames - 1); f++) at[f].push(n);
      return at;
    }
    function parseFrames(text) {
      text = text.trim();
      let a, b;
      if (text === "") [a, b] = S.inPt !== null || S.outPt !== null ? range() : [S.frame, S.frame];
      else {
        const m = /^(\d+)(?:\s*-\s*(\d+))?$/.exec(text);
        if (!m) throw new Error(`frames "${text}": give a frame (12) or a range (12-20)`);
        a = +m[1]; b = m[2] === undefined ? a : +m[2];
      }
      if (b < a) throw new Error(`frames ${a}-${b} end before they start`);
      if (b > D.n_frames - 1) throw new Error(`frames ${a}-${b} are outside the shot (frames 0-${D.n_frames - 1})`);
      return [a, b];
    }
    function status(text) { $("notes-status").textContent = text; }
    function seekTo(n) { play(false); setFrame(n.frames[0]); }
    function renderList() {
      const ol = $("note-list");
      ol.textContent = "";
      list.forEach((n, i) => {
        const li = document.createElement("li");
        li.dataset.index = i;
        const fr = document.createElement("span"); fr.className = "frames"; fr.textContent = longLabel(n);
        const tx = document.createElement("span"); tx.className = "text"; tx.textContent = n.text;
        li.append(fr, tx);
        for (const [what, fn] of [["edit", () => edit(i)], ["remove", () => remove(i)]]) {
          const bt = document.createElement("button"); bt.type = "button"; bt.textContent = what;
          bt.className = what;
          bt.addEventListener("click", (ev) => { ev.stopPropagation(); fn(); });
          li.appendChild(bt);
        }
        li.addEventListener("click", () => seekTo(n));
        ol.appendChild(li);
      });
      const strip = $("note-strip");
      strip.textContent = "";
      const w = 100 / D.n_frames;
      list.forEach((n, i) => {
        const m = document.createElement("i");
        m.style.left = (n.frames[0] * w).toFixed(3) + "%";
        m.style.width = ((n.frames[1] - n.frames[0] + 1) * w).toFixed(3) + "%";
        m.title = `${longLabel(n)}: ${n.text}`;
        m.dataset.index = i;
        m.addEventListener("click", () => seekTo(n));
        strip.appendChild(m);
      });
      const head = document.createElement("b"); head.id = "note-playhead"; strip.appendChild(head);
      alignStrip();
      $("notes-file").textContent = info.path ? info.path : "";
      $("notes-json").value = fileText();
      update(true);
    }
    // the strip lies under the scrub bar, frame for frame
    function alignStrip() {
      const strip = $("note-strip"), sc = $("scrub").getBoundingClientRect();
      const box = strip.parentNode.getBoundingClientRect();
      if (!sc.width) return;
      strip.style.marginLeft = (sc.left - box.left).toFixed(1) + "px";
      strip.style.width = sc.width.toFixed(1) + "px";
    }
    window.addEventListener("resize", alignStrip);
    let shownFrame = -1;
    function update(force) {
      if (!force && shownFrame === S.frame) return;
      shownFrame = S.frame;
      const head = $("note-playhead");
      if (head) head.style.left = ((S.frame + 0.5) * 100 / D.n_frames).toFixed(3) + "%";
      const on = (n) => n.frames[0] <= S.frame && S.frame <= n.frames[1];
      $("note-list").querySelectorAll("li").forEach((li) => li.classList.toggle("current", on(list[+li.dataset.index])));
      $("note-strip").querySelectorAll("i").forEach((m) => m.classList.toggle("current", on(list[+m.dataset.index])));
    }
    // after a change: redraw the list, strip and sheet; keep the file (served) or offer it
    function changed(what) {
      sort();
      renderList();
      if (sheetRows.length) { buildSheet(); currentRow = null; updateSheet(); }
      if (served) {
        status("saving the notes...");
        post("/api/notes", { shot: D.shot, notes: list }).then(([ok, doc]) => {
          if (!ok) { status("notes not saved: " + doc.error); showError("notes not saved: " + doc.error); return; }
          writes++;
          document.body.dataset.notesSaved = writes;
          status(`${what}; ${doc.line}`);
        }, (err) => status("server: " + err.message));
      } else {
        offer();
        status(`${what}; not served: download ${fileName()} and put it beside the shot` +
          (info.path ? ` (${info.path})` : "") + ", or paste the JSON below (review --serve writes it)");
      }
    }
    function offer() {
      const link = $("notes-download");
      if (link.href && link.href.startsWith("blob:")) URL.revokeObjectURL(link.href);
      link.href = URL.createObjectURL(new Blob([fileText()], { type: "application/json" }));
      link.download = fileName();
      link.textContent = `download ${fileName()}`;
      $("notes-export").hidden = false;
    }
    function submit() {
      let frames;
      try { frames = parseFrames($("note-frames").value); } catch (err) { status(err.message); return; }
      const text = $("note-text").value.trim();
      if (!text) { status("write the note's text first"); return; }
      let what;
      if (editing !== null) { list[editing] = { frames, text }; what = `note ${label(list[editing])} changed`; }
      else { list.push({ frames, text }); what = `note ${label({ frames })} added`; }
      reset();
      changed(what);
    }
    function edit(i) {
      editing = i;
      $("note-frames").value = label(list[i]);
      $("note-text").value = list[i].text;
      $("note-add").textContent = "update note";
      $("note-cancel").hidden = false;
      $("note-text").focus();
    }
    function reset() {
      editing = null;
      $("note-frames").value = ""; $("note-text").value = "";
      $("note-add").textContent = "add note";
      $("note-cancel").hidden = true;
    }
    function remove(i) {
      const n = list.splice(i, 1)[0];
      if (editing !== null) reset();
      changed(`note ${label(n)} removed`);
    }
    $("note-form").addEventListener("submit", (ev) => { ev.preventDefault(); submit(); });
    $("note-cancel").addEventListener("click", reset);
    return {
      byFrame, label, update, render: renderList, fileText,
      list: () => list.map((n) => ({ frames: n.frames.slice(), text: n.text })),
      serve(session) {
        served = !!session.notes;
        if (served) {
          // the server's notes are the file's now (the page's data.js has those of its start)
          info.path = session.notes;
          list = session.note_list.map((n) => ({ frames: [n.frames[0], n.frames[1]], text: n.text }));
          if (editing !== null) reset();
          renderList();
          if (sheetRows.length) { buildSheet(); currentRow = null; updateSheet(); }
        }
        status(served ? `changes are written into ${info.path}` : "");
      },
      start() {
        renderList();
        if (!list.length) status("no notes yet: type one and add it (on the loop in-out, else this frame)");
        else if (!served) offer();
      },
    };
  })();

  // ---------------------------------------------------------------- setup
  // live: only the drawings; returns the steps that rebuild the sheet, graphs and summary, to
  // run once the frame is on screen
  function setData(doc, live) {
    // a re-plan leaves out what it cannot change: the sound, its waveform, the decision
    for (const k of ["audio", "waveform", "decision", "notes"]) if (doc[k] === undefined && D) doc[k] = D[k];
    D = doc;
    $("title").textContent = `${D.shot}: sakuga review`;
    document.title = `${D.shot} review`;
    $("scrub").max = D.n_frames - 1;
    if (S.frame >= D.n_frames) S.frame = D.n_frames - 1;
    const loaded = buildDrawables();
    const rest = [() => { buildSheet(); currentRow = null; updateSheet(); },
                  () => { buildGraphs(); updateGraphs(); }, buildSummary];
    if (live) { loaded.catch(() => {}); return rest; }
    for (const step of rest) step();
    $("status").textContent = `${D.n_frames} frames at ${D.fps} fps, ${D.images.length} distinct drawings (${D.size[0]}x${D.size[1]})`;
    return loaded;
  }

  function setMode(m) {
    S.mode = m; $("mode").value = m;
    $("wipe-label").style.display = m === "wipe" ? "" : "none";
    $("toggle").style.display = m === "toggle" ? "" : "none";
    draw();
  }
  function toggle() {
    S.showing = S.showing === "sakuga" ? "smooth" : "sakuga";
    $("toggle").textContent = "show " + (S.showing === "sakuga" ? "smooth" : "sakuga");
    if (S.mode !== "toggle") setMode("toggle"); else draw();
  }
  function setOnion(on) { S.onion = on; $("onion").checked = on; draw(); }

  $("play").addEventListener("click", () => play(!S.playing));
  $("prev").addEventListener("click", () => { play(false); setFrame(S.frame - 1); });
  $("next").addEventListener("click", () => { play(false); setFrame(S.frame + 1); });
  $("prev-drawing").addEventListener("click", () => { play(false); stepDrawing(-1); });
  $("next-drawing").addEventListener("click", () => { play(false); stepDrawing(1); });
  $("scrub").addEventListener("input", (e) => { play(false); setFrame(+e.target.value); Sound.scrub(S.frame); });
  $("mode").addEventListener("change", (e) => setMode(e.target.value));
  $("toggle").addEventListener("click", toggle);
  $("onion").addEventListener("change", (e) => setOnion(e.target.checked));
  $("loop").addEventListener("change", (e) => { S.loop = e.target.checked; });
  $("speed").addEventListener("change", (e) => setSpeed(+e.target.value));
  $("burn-in").addEventListener("change", (e) => setBurnIn(e.target.checked));
  $("keep-take").addEventListener("click", () => keepTake());
  $("ab").addEventListener("change", (e) => setAB(e.target.checked));
  $("sound").addEventListener("change", (e) => setSound(e.target.checked));
  $("onion-n").addEventListener("change", (e) => { S.onionN = +e.target.value; draw(); });
  $("set-in").addEventListener("click", () => setInOut("in", S.frame));
  $("set-out").addEventListener("click", () => setInOut("out", S.frame));
  $("clear-range").addEventListener("click", () => setInOut("clear"));
  $("fullscreen").addEventListener("click", fullScreen);
  $("help-button").addEventListener("click", () => { $("help").hidden = !$("help").hidden; });
  $("help-close").addEventListener("click", () => { $("help").hidden = true; });
  $("wipe").addEventListener("input", (e) => { S.wipe = e.target.value / 1000; draw(); });
  let dragging = false;
  const wipeAt = (ev) => {
    const box = $("single").getBoundingClientRect();
    S.wipe = Math.max(0, Math.min(1, (ev.clientX - box.left) / box.width));
    $("wipe").value = Math.round(S.wipe * 1000);
    draw();
  };
  $("single").addEventListener("pointerdown", (ev) => { if (S.mode === "wipe") { dragging = true; wipeAt(ev); } });
  window.addEventListener("pointermove", (ev) => { if (dragging) wipeAt(ev); });
  window.addEventListener("pointerup", () => { dragging = false; });
  // key: [what the help lists, action]
  const KEYS = {
    " ": ["play / pause", () => play(!S.playing, 1)],
    l: ["play forwards (again: 1x / 2x)", () => { if (S.playing && S.dir > 0) setSpeed(S.speed >= 1 ? 2 : 1); play(true, 1); }],
    k: ["stop", () => play(false)],
    j: ["play backwards (no sound)", () => play(true, -1)],
    ArrowLeft: ["previous frame", (step) => step(-1)],
    ArrowRight: ["next frame", (step) => step(1)],
    ",": ["previous frame", (step) => step(-1)],
    ".": ["next frame", (step) => step(1)],
    "[": ["previous drawing", () => { play(false); stepDrawing(-1); }],
    "]": ["next drawing", () => { play(false); stepDrawing(1); }],
    Home: ["first frame (of the loop)", () => { play(false); setFrame(range()[0]); }],
    End: ["last frame (of the loop)", () => { play(false); setFrame(range()[1]); }],
    i: ["loop in: this frame", () => setInOut("in", S.frame)],
    o: ["loop out: this frame", () => setInOut("out", S.frame)],
    x: ["clear loop in / out", () => setInOut("clear")],
    s: ["speed 0.5x / 1x", () => setSpeed(S.speed === 0.5 ? 1 : 0.5)],
    t: ["toggle smooth / sakuga (A / B with A/B on)", () => toggle()],
    a: ["A/B: the live timing against the kept take", () => setAB(!S.ab)],
    n: ["onion skin on / off", () => setOnion(!S.onion)],
    b: ["burn-in on / off", () => setBurnIn(!S.burnIn)],
    m: ["sound on / off", () => setSound(!S.sound)],
    f: ["full screen", () => fullScreen()],
    "?": ["this help", () => { $("help").hidden = !$("help").hidden; }],
    Escape: ["close the help", () => { $("help").hidden = true; }],
  };
  // A/B: the live timing against a kept one (koma 2 against 3, a saved take against the live one),
  // frame for frame, side by side, toggled (t) or wiped
  function takeLabel(st) { return `koma ${st.koma} ${st.spacing} tame ${st.tame} tsume ${st.tsume} seed ${st.seed}`; }
  function keepTake(label) {
    S.take = { label: label || takeLabel(D.settings), v: D.sakuga, drawables, tinted: new Map() };
    $("ab").disabled = false;
    $("ab-label").title = "B: " + S.take.label;
    if (S.ab) draw();
  }
  function setAB(on) {
    S.ab = on && !!S.take; $("ab").checked = S.ab;
    document.body.dataset.ab = S.ab ? "1" : "";
    draw();
  }
  function setBurnIn(on) { S.burnIn = on; $("burn-in").checked = on; draw(); }
  function setSound(on) { S.sound = on; $("sound").checked = on; if (!on) Sound.stop(); else if (S.playing) Sound.start(S.frame); }
  function fullScreen() {
    const v = $("viewer");
    if (document.fullscreenElement) document.exitFullscreen();
    else if (v.requestFullscreen) v.requestFullscreen().catch((err) => showError("full screen: " + err.message));
  }
  function buildHelp() {
    const rows = Object.entries(KEYS).map(([k, [what]]) => [k === " " ? "space" : k, what]);
    const t = table(["key", "does"], rows);
    $("help-body").textContent = "";
    $("help-body").appendChild(t);
  }
  document.addEventListener("keydown", (ev) => {
    const t = ev.target;
    if ((t.tagName === "INPUT" && t.type !== "range" && t.type !== "checkbox") || t.tagName === "SELECT" || t.tagName === "TEXTAREA") return;
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const step = (d) => { play(false); setFrame(S.frame + d); Sound.scrub(S.frame); };
    const fn = KEYS[ev.key];
    if (fn) { ev.preventDefault(); fn[1](step); }
  });

  window.sakugaReview = {
    state: S, seek: setFrame, setMode, toggle, setOnion, play, setSpeed, setInOut, setBurnIn,
    setSound, range, timecode, onionFrames, keepTake, setAB, notes: () => Notes.list(),
    notesText: () => Notes.fileText(),
    data: () => D,
    ready: () => drawables.length > 0 && drawables.every((d) => d.ready),
  };
  Sound.load(D.audio);
  if (!Sound.has()) $("sound-label").hidden = true;
  buildHelp();
  Notes.start();
  setData(D).then(() => { document.body.dataset.ready = "1"; draw(); });
  setMode("side");
  if (location.protocol === "http:" || location.protocol === "https:") {
    fetch("/api/session").then((r) => (r.ok ? r.json() : null)).then((s) => { if (s) startLive(s); }, () => {});
  }
})();
