// The cdpr-aan browser view: a run animated to scale, with synchronised time series.
// Data: window.CDPR_DATA (a self-contained file) or /runs.json and /run/NAME.json (served);
// live: server-sent events on /events.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const view = { run: null, i: 0, playing: false, speed: 1, plots: [], samples: 0, live: false };
  window.cdprView = view;

  // a self-contained file embeds its data gzip-compressed, as base64; the browser inflates it
  const inflate = (b64) => {
    const bytes = Uint8Array.from(atob(b64), (ch) => ch.charCodeAt(0));
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).json();
  };
  const embedded = window.CDPR_DATA_GZ ? inflate(window.CDPR_DATA_GZ) : Promise.resolve(window.CDPR_DATA || null);
  const getIndex = () => embedded.then((e) => e ? e.index : fetch("runs.json").then((r) => r.json()));
  const getRun = (name) => embedded.then((e) => e ? e.runs[name] : fetch("run/" + encodeURIComponent(name) + ".json").then((r) => r.json()));

  function status(text, kind) {
    const s = $("status");
    s.textContent = text;
    s.className = "badge" + (kind ? " " + kind : "");
  }

  // ---- data -------------------------------------------------------------------------------
  function emptyColumns(names) {
    const c = {};
    for (const n of names) c[n] = [];
    return c;
  }

  function tensionNames(cols) {
    return Object.keys(cols).filter((k) => k.startsWith("tension_cmd_")).sort((a, b) => +a.slice(12) - +b.slice(12));
  }

  function length() {
    const c = view.run && view.run.cols;
    return c && c.t ? c.t.length : 0;
  }

  // ---- the robot ----------------------------------------------------------------------------
  function frame(robot) {
    const xs = robot.anchors.map((a) => a[0]), ys = robot.anchors.map((a) => a[1]);
    const pad = 0.1 * Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys));
    return { x0: Math.min(...xs) - pad, x1: Math.max(...xs) + pad, y0: Math.min(...ys) - pad, y1: Math.max(...ys) + pad };
  }

  function draw() {
    const run = view.run, cv = $("robot"), g = cv.getContext("2d");
    g.clearRect(0, 0, cv.width, cv.height);
    if (!run) return;
    const r = run.robot, f = run.frame, c = run.cols, n = length();
    const s = Math.min(cv.width / (f.x1 - f.x0), cv.height / (f.y1 - f.y0));
    const X = (x) => (x - f.x0) * s, Y = (y) => cv.height - (y - f.y0) * s;
    // frame and anchors
    g.strokeStyle = "#999"; g.lineWidth = 1;
    g.strokeRect(X(f.x0 + (f.x1 - f.x0) * 0.05), Y(f.y1 - (f.y1 - f.y0) * 0.05), (f.x1 - f.x0) * 0.9 * s, (f.y1 - f.y0) * 0.9 * s);
    g.fillStyle = "#333";
    for (const a of r.anchors) g.fillRect(X(a[0]) - 4, Y(a[1]) - 4, 8, 8);
    scaleBar(g, s, cv);
    tensionBar(g, cv);
    if (!n) return;
    const i = Math.min(view.i, n - 1), cyc = c.cycle[i];
    // the desired path of this cycle with its dead-zone tunnel, and the path so far
    let a = i, b = i;
    while (a > 0 && c.cycle[a - 1] === cyc) a--;
    while (b < n - 1 && c.cycle[b + 1] === cyc) b++;
    const line = (xs, ys, from, to) => {
      g.beginPath();
      for (let k = from; k <= to; k++) if (xs[k] !== null) (k === from ? g.moveTo : g.lineTo).call(g, X(xs[k]), Y(ys[k]));
      g.stroke();
    };
    g.lineCap = "round"; g.lineJoin = "round";
    g.strokeStyle = "rgba(120,120,120,0.25)"; g.lineWidth = Math.max(2, 2 * run.dead_zone_m * s);
    line(c.x_d, c.y_d, a, b);
    g.strokeStyle = "#888"; g.lineWidth = 1; g.setLineDash([4, 3]);
    line(c.x_d, c.y_d, a, b);
    g.setLineDash([]);
    g.strokeStyle = "#000"; g.lineWidth = 1.5;
    line(c.x, c.y, a, i);
    // the body and its cables
    const x = c.x[i], y = c.y[i], phi = c.phi[i];
    if (x === null || y === null || phi === null) return;
    const cs = Math.cos(phi), sn = Math.sin(phi);
    const pts = r.attachments.map((p) => [x + cs * p[0] - sn * p[1], y + sn * p[0] + cs * p[1]]);
    const names = tensionNames(c);
    const range = tensionRange();
    r.anchors.forEach((an, k) => {
      const tau = names[k] ? c[names[k]][i] : null;
      const u = tau === null ? 0 : Math.max(0, Math.min(1, (tau - range.lo) / (range.hi - range.lo)));
      g.strokeStyle = tensionColour(u);
      g.lineWidth = 1.5 + 5.5 * u;
      g.beginPath(); g.moveTo(X(an[0]), Y(an[1])); g.lineTo(X(pts[k][0]), Y(pts[k][1])); g.stroke();
    });
    const order = pts.map((p, k) => [Math.atan2(p[1] - y, p[0] - x), k]).sort((p, q) => p[0] - q[0]);
    g.fillStyle = "rgba(255,160,0,0.6)"; g.strokeStyle = "#a60"; g.lineWidth = 1.5;
    g.beginPath();
    order.forEach(([, k], j) => (j ? g.lineTo : g.moveTo).call(g, X(pts[k][0]), Y(pts[k][1])));
    g.closePath(); g.fill(); g.stroke();
    // the shank's axis through the body
    g.strokeStyle = "#a60"; g.beginPath();
    g.moveTo(X(x - 0.15 * sn), Y(y + 0.15 * cs)); g.lineTo(X(x + 0.15 * sn), Y(y - 0.15 * cs)); g.stroke();
    g.fillStyle = "#222"; g.font = "12px sans-serif";
    g.fillText(`t = ${c.t[i].toFixed(3)} s  cycle ${cyc}  supervisor: ${c.supervisor[i] || ""}`, 8, 16);
  }

  // the colours of the cables span the tensions of this run (not tau_min to tau_max, which
  // left every cable thin and blue far below tau_max); tau_max is marked on the bar
  const tensionColour = (u) => `rgb(${Math.round(40 + 215 * u)},${Math.round(90 - 60 * u)},${Math.round(230 - 200 * u)})`;
  function tensionRange() {
    // extended over the samples that arrived since the last call (a live run grows)
    const run = view.run, c = run.cols, names = tensionNames(c), n = length();
    if (!run.tension || run.tension.n > n) run.tension = { min: Infinity, max: -Infinity, n: 0 };
    const t = run.tension;
    for (const name of names) for (let k = t.n; k < n; k++) {
      const v = c[name][k];
      if (v !== null) { if (v < t.min) t.min = v; if (v > t.max) t.max = v; }
    }
    t.n = n;
    return t.max > t.min ? { lo: t.min, hi: t.max } : { lo: run.robot.tension_min, hi: run.robot.tension_max };
  }

  function tensionBar(g, cv) {
    if (!length()) return;
    const { lo, hi } = tensionRange(), tmax = view.run.robot.tension_max;
    const x = cv.width - 28, y0 = 40, h = 160;
    for (let k = 0; k < h; k++) { g.fillStyle = tensionColour(1 - k / h); g.fillRect(x, y0 + k, 12, 1); }
    g.strokeStyle = "#666"; g.lineWidth = 1; g.strokeRect(x, y0, 12, h);
    g.fillStyle = "#222"; g.font = "11px sans-serif"; g.textAlign = "right";
    g.fillText(`${hi.toFixed(0)} N`, x - 3, y0 + 8);
    g.fillText(`${lo.toFixed(0)} N`, x - 3, y0 + h);
    g.fillText("tension", x + 12, y0 - 6);
    if (tmax <= hi) {
      const ym = y0 + h * (1 - (tmax - lo) / (hi - lo));
      g.strokeStyle = "#000"; g.lineWidth = 2; g.beginPath(); g.moveTo(x - 4, ym); g.lineTo(x + 16, ym); g.stroke();
      g.fillText(`tau_max ${tmax} N`, x - 3, ym - 3);
    } else {
      g.fillText(`tau_max = ${tmax} N is above`, x + 12, y0 + h + 14);
    }
    g.textAlign = "left";
  }

  // a bar of a round length (0.1, 0.2 or 0.5 m and their multiples of ten) about 100 px long
  function scaleBar(g, s, cv) {
    const target = 100 / s, p = Math.pow(10, Math.floor(Math.log10(target)));
    const len = [1, 2, 5, 10].map((m) => m * p).reduce((a, b) => Math.abs(b - target) < Math.abs(a - target) ? b : a);
    const x = 12, y = cv.height - 14, w = len * s;
    g.strokeStyle = "#222"; g.lineWidth = 2;
    g.beginPath(); g.moveTo(x, y - 5); g.lineTo(x, y); g.lineTo(x + w, y); g.lineTo(x + w, y - 5); g.stroke();
    g.fillStyle = "#222"; g.font = "11px sans-serif";
    g.fillText(`${+len.toPrecision(3)} m`, x + w + 6, y);
    view.scaleBar = { metres: len, pixels: w };
  }

  // ---- plots --------------------------------------------------------------------------------
  const cursor = { hooks: { draw: [(u) => {
    const c = view.run && view.run.cols;
    if (!c || !c.t.length) return;
    const t = c.t[Math.min(view.i, c.t.length - 1)];
    const px = u.valToPos(t, "x", true), g = u.ctx;
    g.save(); g.strokeStyle = "#c00"; g.lineWidth = 1;
    g.beginPath(); g.moveTo(px, u.bbox.top); g.lineTo(px, u.bbox.top + u.bbox.height); g.stroke(); g.restore();
  }] } };

  const STATES = { ready: 0, running: 1, degraded: 2, holding: 3 };
  function plotSpecs(c) {
    const norm3 = (a, b, d) => a.map((v, k) => v === null ? null : Math.hypot(v, b[k], d[k]));
    const tn = tensionNames(c);
    return [
      { title: "tracking error e (m, m, rad)", series: [["e_x", c.e_x], ["e_y", c.e_y], ["e_phi", c.e_phi]] },
      { title: "cable tensions commanded (N)", series: tn.map((n) => ["cable " + n.slice(12), c[n]]) },
      { title: "|tau0| (N, N m mixed)", series: [["|tau0|", norm3(c.tau0_x, c.tau0_y, c.tau0_phi)]] },
      { title: "network output f_hat (N, N, N m)", series: [["x", c.fhat_x], ["y", c.fhat_y], ["phi", c.fhat_phi]] },
      { title: "|W|_F", series: [["|W|", c.w_hat_norm]] },
      { title: "supervisor state (0 ready, 1 running, 2 degraded, 3 holding)", series: [["state", c.supervisor.map((s) => STATES[s] ?? null)]] },
    ];
  }

  const COLOURS = ["#1565c0", "#c62828", "#2e7d32", "#6a1b9a", "#ef6c00", "#00838f", "#5d4037", "#9e9d24"];
  function buildPlots() {
    const host = $("plots");
    for (const p of view.plots) p.destroy();
    view.plots = [];
    host.innerHTML = "";
    const c = view.run.cols;
    const width = Math.max(480, host.clientWidth - 10);
    for (const spec of plotSpecs(c)) {
      const el = document.createElement("div");
      host.appendChild(el);
      const opts = {
        title: spec.title, width, height: 170, plugins: [cursor],
        scales: { x: { time: false } }, legend: { live: false },
        // denser ticks than uPlot's default (2-3 per axis at this height)
        axes: [{ space: 45 }, { space: 22, size: 56 }],
        series: [{ label: "t (s)" }, ...spec.series.map(([label], k) => ({ label, stroke: COLOURS[k % COLOURS.length], width: 1 }))],
        cursor: { drag: { x: true, y: false } },
      };
      const plot = new uPlot(opts, [c.t, ...spec.series.map(([, v]) => v)], el);
      plot.over.addEventListener("click", (ev) => seekTime(plot.posToVal(ev.offsetX, "x")));
      view.plots.push(plot);
    }
  }

  function refreshPlots(dataChanged) {
    if (!view.plots.length) return;
    if (dataChanged) {
      const specs = plotSpecs(view.run.cols);
      view.plots.forEach((p, k) => p.setData([view.run.cols.t, ...specs[k].series.map(([, v]) => v)]));
    } else {
      for (const p of view.plots) p.redraw(false);
    }
  }

  // ---- controls -----------------------------------------------------------------------------
  function setIndex(i) {
    const n = length();
    view.i = Math.max(0, Math.min(n - 1, i | 0));
    $("scrub").value = view.i;
    const c = view.run.cols;
    $("time").textContent = n ? `t = ${c.t[view.i].toFixed(3)} s` : "";
    if (n && $("cycle").value !== String(c.cycle[view.i])) $("cycle").value = String(c.cycle[view.i]);
    draw();
  }

  function seekTime(t) {
    const c = view.run.cols;
    let lo = 0, hi = c.t.length - 1;
    while (lo < hi) { const m = (lo + hi) >> 1; if (c.t[m] < t) lo = m + 1; else hi = m; }
    setIndex(lo);
    refreshPlots(false);
  }

  function cycles() {
    const c = view.run.cols, sel = $("cycle"), seen = new Set(c.cycle);
    sel.innerHTML = "";
    for (const k of seen) { const o = document.createElement("option"); o.textContent = String(k); sel.appendChild(o); }
  }

  function summaryTable(summary) {
    const t = $("summary");
    t.innerHTML = "";
    if (!summary || !summary.cycles) return;
    const keys = ["cycle", "rms_position_error_m", "max_position_error_m", "effort_integral", "nn_effort_integral", "min_tension_n", "max_tension_n", "final_w_hat_norm"];
    const head = t.insertRow();
    for (const k of keys) { const th = document.createElement("th"); th.textContent = k; head.appendChild(th); }
    for (const row of summary.cycles) {
      const tr = t.insertRow();
      for (const k of keys) tr.insertCell().textContent = typeof row[k] === "number" ? (Number.isInteger(row[k]) ? row[k] : row[k].toPrecision(4)) : "";
    }
    const cap = t.createCaption();
    const sup = summary.supervisor || {};
    cap.textContent = `${summary.scenario}: ${summary.complete ? "complete" : "incomplete"}, supervisor ${sup.final_state || ""}${sup.reason ? " (" + sup.reason + ")" : ""}`;
  }

  function studyTable(table) {
    const host = $("study");
    host.innerHTML = "";
    if (!table) return;
    const h = document.createElement("h3");
    h.textContent = table.file;
    host.appendChild(h);
    const t = document.createElement("table");
    const head = t.insertRow();
    for (const k of table.header) { const th = document.createElement("th"); th.textContent = k; head.appendChild(th); }
    for (const row of table.rows) { const tr = t.insertRow(); for (const v of row) tr.insertCell().textContent = v; }
    host.appendChild(t);
    for (const f of table.figures || []) {
      const fig = document.createElement("figure");
      const img = document.createElement("img");
      img.src = "data:image/png;base64," + f.png;
      img.alt = f.name;
      const cap = document.createElement("figcaption");
      cap.textContent = f.name;
      fig.append(img, cap);
      host.appendChild(fig);
    }
  }

  let last = null;
  function tick(now) {
    if (view.playing && view.run && length() && last !== null) {
      const c = view.run.cols, dt = (now - last) / 1000 * view.speed;
      const t = c.t[view.i] + dt;
      let i = view.i;
      while (i < c.t.length - 1 && c.t[i + 1] <= t) i++;
      if (i >= c.t.length - 1) { view.playing = false; $("play").textContent = "play"; }
      if (i !== view.i) { setIndex(i); refreshPlots(false); }
    }
    last = now;
    requestAnimationFrame(tick);
  }

  // ---- loading and live ---------------------------------------------------------------------
  function load(run) {
    const series = run.series;
    view.run = {
      name: run.name, robot: run.robot, dead_zone_m: run.dead_zone_m || 0.05,
      frame: frame(run.robot), summary: run.summary,
      cols: series ? series.columns : emptyColumns(["cycle", "t", "x", "y", "phi", "x_d", "y_d", "phi_d", "e_x", "e_y", "e_phi", "tau0_x", "tau0_y", "tau0_phi", "fhat_x", "fhat_y", "fhat_phi", "w_hat_norm", "supervisor",
        ...run.robot.anchors.map((_, k) => "tension_cmd_" + (k + 1))]),
    };
    $("scrub").max = Math.max(0, length() - 1);
    $("legend").textContent = `cables coloured and thickened by tension, from the lowest (blue) to the highest (red) of this run, on the bar at the right (tau_min = ${run.robot.tension_min} N, tau_max = ${run.robot.tension_max} N); grey band: the dead zone (${view.run.dead_zone_m} m) around the desired path; black: the path so far in this cycle; bottom left: a scale bar`;
    cycles();
    summaryTable(run.summary);
    buildPlots();
    setIndex(0);
  }

  function goLive() {
    view.live = true;
    status("live", "live");
    const source = new EventSource("events");
    let pendingPlot = false, lastCycle = null;
    // each (re)connection starts with the history so far: what the page had goes
    source.addEventListener("start", () => {
      const c = view.run.cols;
      for (const k of Object.keys(c)) c[k] = [];
      view.samples = 0;
      lastCycle = null;
      view.i = 0;
    });
    source.addEventListener("sample", (ev) => {
      const row = JSON.parse(ev.data), c = view.run.cols;
      for (const k of Object.keys(c)) c[k].push(k in row ? row[k] : null);
      view.samples++;
      const follow = view.i >= length() - 2;
      $("scrub").max = Math.max(0, length() - 1);
      if (row.cycle !== lastCycle) { lastCycle = row.cycle; cycles(); }
      if (follow) setIndex(length() - 1);
      let text = `${view.samples} updates, t = ${row.t.toFixed(2)} s`;
      if (row.sequence !== undefined && row.sequence !== null) text += `, robot packet ${row.sequence}`;
      if (typeof row.compute_us === "number") text += `, compute ${row.compute_us.toFixed(1)} us`;
      if (typeof row.round_trip_us === "number") text += `, round trip ${row.round_trip_us.toFixed(0)} us`;
      $("counters").textContent = text;
      if (!pendingPlot) { pendingPlot = true; setTimeout(() => { pendingPlot = false; refreshPlots(true); }, 200); }
    });
    source.addEventListener("end", (ev) => {
      view.run.summary = JSON.parse(ev.data);
      summaryTable(view.run.summary);
      status("run ended", "ended");
      source.close();
      refreshPlots(true);
    });
  }

  $("play").addEventListener("click", () => {
    view.playing = !view.playing;
    if (view.playing && view.i >= length() - 1) setIndex(0);
    $("play").textContent = view.playing ? "pause" : "play";
  });
  $("speed").addEventListener("change", (e) => { view.speed = +e.target.value; });
  $("scrub").addEventListener("input", (e) => { setIndex(+e.target.value); refreshPlots(false); });
  $("cycle").addEventListener("change", (e) => {
    const k = view.run.cols.cycle.indexOf(+e.target.value);
    if (k >= 0) { setIndex(k); refreshPlots(false); }
  });
  $("run").addEventListener("change", (e) => getRun(e.target.value).then(load));

  getIndex().then((index) => {
    studyTable(index.table);
    const sel = $("run");
    for (const name of index.runs) { const o = document.createElement("option"); o.textContent = name; sel.appendChild(o); }
    if (!index.runs.length) {
      // a study (benchmark, sweep, robustness): its table and figures, no robot to animate
      document.querySelector("main").remove();
      $("run").parentElement.remove();
      status("study table");
      view.ready = true;
      return;
    }
    return getRun(index.runs[0]).then((run) => {
      load(run);
      if (index.live || run.live) goLive();
      else status(run.partial ? "replay of a partial session (its writer died)" : "replay", run.partial ? "ended" : "");
      view.ready = true;
    });
  }).catch((e) => { status("error: " + e, ""); console.error(e); });
  requestAnimationFrame(tick);
})();
