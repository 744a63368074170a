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
              onion: false, loop: true, version: 0, live: null, lastShownMs: null };
  const urlImages = new Map();   // url -> {el, promise}
  let drawables = [];            // per image index: {el, ready, promise}
  let tinted = new Map();        // "idx:colour" -> canvas
  let background = "rgb(200,200,200)";

  // ---------------------------------------------------------------- drawings
  function loadUrl(url) {
    let e = urlImages.get(url);
    if (!e) {
      const el = new Image();
      e = { el, promise: new Promise((res, rej) => {
        el.onload = () => res(el);
        el.onerror = () => rej(new Error("cannot load " + url));
      }) };
      el.src = url;
      urlImages.set(url, e);
    }
    return e;
  }

  function composite(layers) {
    const [w, h] = D.size;
    const c = document.createElement("canvas");
    c.width = w; c.height = h;
    const ctx = c.getContext("2d");
    ctx.fillStyle = background;
    ctx.fillRect(0, 0, w, h);
    for (const [url, m, opacity, blend] of layers) {
      ctx.setTransform(m[0], m[1], m[2], m[3], m[4], m[5]);
      ctx.globalAlpha = opacity;
      ctx.globalCompositeOperation = blend;
      ctx.drawImage(urlImages.get(url).el, 0, 0);
    }
    return c;
  }

  function buildDrawables() {
    tinted = new Map();
    drawables = D.images.map((url, i) => {
      const d = { el: null, ready: false, name: url || ("pose:" + i) };
      if (url) {
        const e = loadUrl(url);
        d.promise = e.promise.then((el) => { d.el = el; d.ready = true; });
      } else {
        const layers = D.poses[i];
        const parts = [...new Set(layers.map((l) => l[0]))].map((u) => loadUrl(u).promise);
        d.promise = Promise.all(parts).then(() => { d.el = composite(layers); d.ready = true; });
      }
      d.promise.catch((err) => showError(err.message));
      return d;
    });
    return Promise.all(drawables.map((d) => d.promise));
  }

  function tint(idx, colour) {
    const key = idx + ":" + colour;
    let c = tinted.get(key);
    if (!c && drawables[idx].ready) {
      const [w, h] = D.size;
      c = document.createElement("canvas");
      c.width = w; c.height = h;
      const ctx = c.getContext("2d");
      ctx.drawImage(drawables[idx].el, 0, 0);
      // lighten with the tint: the (light) background vanishes, dark lines take the tint
      ctx.globalCompositeOperation = "lighten";
      ctx.fillStyle = colour;
      ctx.fillRect(0, 0, w, h);
      tinted.set(key, c);
    }
    return c;
  }

  // ---------------------------------------------------------------- drawing a frame
  function holdStart(v, f) { let a = f; while (a > 0 && !v.starts[a]) a--; return a; }
  function nextStart(v, f) { let b = f + 1; while (b < D.n_frames && !v.starts[b]) b++; return b; }

  function drawVersion(ctx, which, f, clipX) {
    const v = D[which];
    const idx = v.images[f];
    const d = drawables[idx];
    if (!d || !d.ready) { pending(); return false; }
    ctx.save();
    if (clipX !== undefined) { ctx.beginPath(); ctx.rect(clipX, 0, D.size[0] - clipX, D.size[1]); ctx.clip(); }
    ctx.drawImage(d.el, 0, 0);
    if (S.onion) {
      const a = holdStart(v, f), b = nextStart(v, f);
      // darken: a ghost shows only where it is darker than the frame (its lines and fills)
      ctx.globalCompositeOperation = "darken";
      ctx.globalAlpha = 0.6;
      if (a > 0) { const t = tint(v.images[a - 1], "#ff8c8c"); if (t) ctx.drawImage(t, 0, 0); }
      if (b < D.n_frames) { const t = tint(v.images[b], "#7ed67e"); if (t) ctx.drawImage(t, 0, 0); }
    }
    ctx.restore();
    return d.name;
  }

  let pendingRedraw = false;
  function pending() {
    if (pendingRedraw) return;
    pendingRedraw = true;
    Promise.all(drawables.map((d) => d.promise)).then(() => { pendingRedraw = false; draw(); }, () => {});
  }

  function sizeCanvas(c) {
    if (c.width !== D.size[0] || c.height !== D.size[1]) { c.width = D.size[0]; c.height = D.size[1]; }
    return c.getContext("2d");
  }

  function draw() {
    const f = S.frame;
    const panels = $("panels");
    panels.className = "mode-" + S.mode;
    if (S.mode === "side") {
      for (const which of ["smooth", "sakuga"]) {
        const c = $(which);
        const name = drawVersion(sizeCanvas(c), which, f);
        if (name) { c.dataset.image = name; c.dataset.frame = f; }
      }
    } else {
      const c = $("single");
      const ctx = sizeCanvas(c);
      let name;
      if (S.mode === "toggle") {
        name = drawVersion(ctx, S.showing, f);
        $("single-caption").textContent = S.showing;
      } else {
        const x = Math.round(S.wipe * D.size[0]);
        const left = drawVersion(ctx, "smooth", f);
        const right = left && drawVersion(ctx, "sakuga", f, x);
        if (right) {
          ctx.fillStyle = "#fff"; ctx.fillRect(x - 1, 0, 2, D.size[1]);
          name = left + "|" + right;
        }
        $("single-caption").textContent = "smooth | sakuga (wipe)";
      }
      if (name) { c.dataset.image = name; c.dataset.frame = f; }
    }
    updateInfo();
    updateSheet();
    updateGraphs();
    if (S.afterDraw) { const cb = S.afterDraw; S.afterDraw = null; cb(); }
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
  let t0 = 0, f0 = 0;
  function play(on) {
    S.playing = on;
    $("play").textContent = on ? "pause" : "play";
    if (on) {
      if (S.frame >= D.n_frames - 1) S.frame = 0;
      f0 = S.frame; t0 = performance.now();
      requestAnimationFrame(tick);
    }
  }
  function tick(now) {
    if (!S.playing) return;
    let f = f0 + Math.floor((now - t0) * D.fps / 1000);
    if (f >= D.n_frames) {
      if (S.loop) { f0 = 0; t0 = now; f = 0; } else { setFrame(D.n_frames - 1); play(false); return; }
    }
    if (f !== S.frame) setFrame(f);
    requestAnimationFrame(tick);
  }

  function updateInfo() {
    const f = S.frame, v = D.sakuga;
    const a = holdStart(v, f), b = nextStart(v, f);
    const ex = v.exposure[f];
    let extra = "";
    for (const t of D.xsheet) if (t.name !== "body") extra += `  ${t.name} ${t.ids[f]}`;
    $("frame-info").innerHTML = `frame ${f} (${D.labels[f]})  drawing ${v.drawing[f]} ` +
      `(${f - a + 1}/${b - a}) <span class="ex-${ex}">${ex.toUpperCase()}</span>${extra}`;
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
      tr.addEventListener("click", () => { play(false); setFrame(f); });
      sheetRows.push(tr);
    }
    const legend = document.createElement("caption");
    legend.style.captionSide = "bottom";
    legend.textContent = "mouth / eyes: 1 closed, 2 mid, 3 open; keys circled red";
    table.appendChild(legend);
  }
  let currentRow = null;
  function updateSheet() {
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
  function showError(msg) { $("status").textContent = msg; console.warn(msg); }
  let liveTimer = null, liveSeq = 0;
  function liveValues() {
    const out = {};
    for (const k of S.live.fields) {
      // only what the user changed: a value sent replaces the shot's per-segment overrides too
      const v = $("live-" + k).value;
      if (v !== "" && v !== String(S.live.values[k])) out[k] = v;
    }
    return out;
  }
  function replan() {
    const seq = ++liveSeq, t = performance.now();
    $("live-status").textContent = "re-planning...";
    fetch("/api/plan", { method: "POST", headers: { "Content-Type": "application/json" },
                         body: JSON.stringify(liveValues()) })
      .then((r) => r.json().then((doc) => [r.ok, doc]))
      .then(([ok, doc]) => {
        if (seq !== liveSeq) return;
        if (!ok) { $("live-status").textContent = doc.error; return; }
        setData(doc).then(() => {
          if (seq !== liveSeq) return;
          S.afterDraw = () => {
            S.lastShownMs = Math.round(performance.now() - t);
            S.version++;
            document.body.dataset.version = S.version;
            $("live-status").textContent = `re-planned: ${doc.summary.drawings} body drawings, ` +
              `${doc.live.composited} new drawings composited in the browser; plan ${doc.live.ms} ms, shown after ${S.lastShownMs} ms`;
          };
          draw();
        });
      })
      .catch((err) => { $("live-status").textContent = "server: " + err.message; });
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
    fillControls(session);
    $("live").hidden = false;
    $("live-status").textContent = "";
    $("live").addEventListener("input", () => { clearTimeout(liveTimer); liveTimer = setTimeout(replan, 150); });
    $("live").addEventListener("submit", (e) => { e.preventDefault(); replan(); });
    $("save").hidden = !session.save;
    $("undo").hidden = !session.undo;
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
  function post(url, body) {
    return fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) })
      .then((r) => r.json().then((doc) => [r.ok, doc]));
  }
  function afterSave([ok, doc]) {
    if (!ok) { $("save-status").textContent = "not saved: " + doc.error; return; }
    S.live.values = doc.values;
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

  // ---------------------------------------------------------------- setup
  function setData(doc) {
    D = doc;
    $("title").textContent = `${D.shot}: sakuga review`;
    document.title = `${D.shot} review`;
    $("scrub").max = D.n_frames - 1;
    if (S.frame >= D.n_frames) S.frame = D.n_frames - 1;
    const loaded = buildDrawables();
    buildSheet(); currentRow = null;
    buildGraphs();
    buildSummary();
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
  $("scrub").addEventListener("input", (e) => { play(false); setFrame(+e.target.value); });
  $("mode").addEventListener("change", (e) => setMode(e.target.value));
  $("toggle").addEventListener("click", toggle);
  $("onion").addEventListener("change", (e) => setOnion(e.target.checked));
  $("loop").addEventListener("change", (e) => { S.loop = e.target.checked; });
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
  document.addEventListener("keydown", (ev) => {
    const t = ev.target;
    if ((t.tagName === "INPUT" && t.type !== "range" && t.type !== "checkbox") || t.tagName === "SELECT" || t.tagName === "TEXTAREA") return;
    const keys = {
      " ": () => play(!S.playing),
      ArrowLeft: () => { play(false); setFrame(S.frame - 1); },
      ArrowRight: () => { play(false); setFrame(S.frame + 1); },
      "[": () => { play(false); stepDrawing(-1); },
      "]": () => { play(false); stepDrawing(1); },
      Home: () => { play(false); setFrame(0); },
      End: () => { play(false); setFrame(D.n_frames - 1); },
      t: toggle, o: () => setOnion(!S.onion),
    };
    const fn = keys[ev.key];
    if (fn) { ev.preventDefault(); fn(); }
  });

  window.sakugaReview = {
    state: S, seek: setFrame, setMode, toggle, setOnion, play,
    data: () => D,
    ready: () => drawables.length > 0 && drawables.every((d) => d.ready),
  };
  setData(D).then(() => { document.body.dataset.ready = "1"; draw(); });
  setMode("side");
  if (location.protocol === "http:" || location.protocol === "https:") {
    fetch("/api/session").then((r) => (r.ok ? r.json() : null)).then((s) => { if (s) startLive(s); }, () => {});
  }
})();
