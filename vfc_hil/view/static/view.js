// The page of `vfc-hil view`: /api/info once, then /api/stream (Server-Sent Events), drawn
// with uPlot (time series) and a canvas (the x-y plane). Memory is bounded whatever the run's
// length: every series is a fixed-size ring, the event list keeps MAX_EVENTS items, and a
// redraw happens at most once an animation frame, only when new data came.
"use strict";

(() => {
  // Points a series keeps when /api/info does not say (max_points): 30 s at 400 Hz, undecimated.
  const DEFAULT_CAPACITY = 12000;
  // Events listed and marked on the plots; the oldest go first (a run in trouble can say a lot).
  const MAX_EVENTS = 200;
  const STOP_REASON = "stop button of vfc-hil view";
  const ZOOM_HINT = "time plots: drag across one to zoom all of them in time; double-click to "
    + "follow the data again";
  const UNZOOM_HINT = "double-click a plot to follow the data again";
  // The telemetry counts of a replay, named for what they are there (index.html has the live
  // view's names).
  const REPLAY_LABELS = {
    received: "read from samples.csv",
    published: "published during the run",
    missing: "cycles not in samples.csv",
  };
  const TERMINAL_STATES = new Set(["completed", "stopped", "interrupted", "error"]);
  // A drive's state in the last status when it did not answer the stop (`answered_stop` false).
  const NO_ANSWER = "unknown (no answer to the stop)";
  // Said after a value of a service that went without a final status: nothing newer came.
  const LAST_KNOWN = " (last known)";
  const NO_VALUE = "–";
  const KIND_COLOURS = { state: "#2563eb", fault: "#dc2626", stop: "#d97706" };
  const OTHER_KIND_COLOUR = "#6b7280";
  const MARKER_ALPHA = 0.35;
  const MARKER_TICK_PX = 8;
  const PLOT_HEIGHT_PX = 190;
  // The x-y plot has one scale for both axes (a circle looks round), and at most this height.
  const XY_MAX_HEIGHT_PX = 420;
  // Narrower than this a plot's axis labels collide; the page scrolls instead.
  const MIN_PLOT_WIDTH_PX = 200;
  // Margins around data, as fractions of its span: a y range (the lines at its edges stay
  // visible), the x-y plane's box (the path does not touch the frame).
  const Y_RANGE_PAD = 0.05;
  const XY_BOX_PAD = 0.1;
  // An arrow at the field's fastest point is this fraction of the arrows' spacing: no overlap.
  const ARROW_FILL = 0.8;
  // Arrow heads: at most this long, and this wide an angle either side (a slow arrow is short).
  const ARROW_HEAD_PX = 5;
  const ARROW_HEAD_RAD = 0.4;
  // The arm: its links this wide, its base a square and its elbow a ring of these sizes (px).
  const LINK_WIDTH_PX = 3;
  const BASE_HALF_PX = 5;
  const ELBOW_RADIUS_PX = 4;
  const TIP_RADIUS_PX = 4;
  const M_TO_MM = 1e3;
  const S_TO_US = 1e6;
  const COLOURS = {
    a: "#1d4ed8", // first series of a plot
    b: "#c2410c", // second
    ref: "#15803d", // references: the field's speed, the settling band
    contour: "#15803d",
    arrow: "#94a3b8",
    path: "#1d4ed8",
    tip: "#dc2626",
    link: "#334155",
    background: "#ffffff",
    workspace: "#9ca3af",
    grid: "#e5e7eb",
    axis: "#374151",
  };

  // ---- fixed-size ring of doubles, readable as one contiguous view without copying --------
  // Each value is written twice (at i and i + cap), so the last n values are always the
  // subarray [start, start + n) of a buffer of 2 cap.
  class Ring {
    constructor(capacity) {
      this.cap = capacity;
      this.buf = new Float64Array(2 * capacity);
      this.head = 0;
      this.n = 0;
    }
    push(v) {
      this.buf[this.head] = v;
      this.buf[this.head + this.cap] = v;
      this.head = (this.head + 1) % this.cap;
      if (this.n < this.cap) this.n += 1;
    }
    // The values from the from-th oldest one on, oldest first.
    view(from) {
      const start = (this.head - this.n + this.cap) % this.cap;
      return this.buf.subarray(start + from, start + this.n);
    }
    last() {
      return this.n ? this.buf[(this.head - 1 + this.cap) % this.cap] : NaN;
    }
    clear() {
      this.head = 0;
      this.n = 0;
    }
  }

  // What a samples message carries, with the factor to the unit the page shows it in.
  const SERIES = {
    t: 1, q1: 1, q2: 1, x1: 1, x2: 1, e_c: M_TO_MM, speed: 1, v_speed: 1, tau1: 1, tau2: 1,
    lateness: S_TO_US,
  };

  const $ = (id) => document.getElementById(id);
  const state = {
    info: null,
    rings: {},
    events: [], // {t, kind} for the plots' markers, at most MAX_EVENTS
    clientDropped: 0,
    zoomed: false, // the time plots hold a range the user dragged out
    // When the tip first came within the settling band since the run began (its approach is
    // over): the e_C plot's y range follows the samples from then on. null: not yet.
    approachEnd: null,
    counts: null, // the last samples message's counts, for the sentence that says them
    dirty: false,
    frameRequested: false,
    ended: false,
    opened: false,
    // The service, as far as the page knows: its token (null: not heard of), whether it is
    // gone (its token went, or its last status said the run's outcome), its last status, and
    // the newest drives any status gave (a final status of an older service may have none).
    alive: null,
    gone: false,
    status: null,
    drives: null,
    drivesFinal: false, // those drives are from a status that said the outcome
    stopping: false, // a stop request is under way
    plots: {},
    xy: null,
  };

  function fmt(v, digits) {
    return v === null || v === undefined || !Number.isFinite(v) ? "–" : v.toFixed(digits);
  }

  function count(v) {
    return Number.isInteger(v) ? String(v) : "–";
  }

  function hex(word) {
    return Number.isInteger(word) ? "0x" + word.toString(16).padStart(4, "0") : "–";
  }

  function showError(text) {
    const el = $("error");
    el.textContent = text;
    el.hidden = false;
  }

  // ---- time plots (uPlot) -------------------------------------------------------------------

  // Event markers under the series (a run that tolerates many faults must not hide its data):
  // a faint line across the plot and a solid tick on its top edge, in the kind's colour.
  function drawMarkers(u) {
    const ctx = u.ctx;
    const dpr = devicePixelRatio;
    const { left, top, width, height } = u.bbox;
    const [x0, x1] = [u.scales.x.min, u.scales.x.max];
    let markers = 0;
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.lineWidth = dpr;
    for (const ev of state.events) {
      if (ev.t === null || ev.t < x0 || ev.t > x1) continue;
      markers += 1;
      const x = u.valToPos(ev.t, "x", true);
      const colour = KIND_COLOURS[ev.kind] || OTHER_KIND_COLOUR;
      ctx.globalAlpha = MARKER_ALPHA;
      ctx.strokeStyle = colour;
      ctx.beginPath();
      ctx.moveTo(x, top);
      ctx.lineTo(x, top + height);
      ctx.stroke();
      ctx.globalAlpha = 1;
      ctx.fillStyle = colour;
      ctx.fillRect(x - dpr, top, 2 * dpr, MARKER_TICK_PX * dpr);
    }
    ctx.restore();
    // For a reader of the DOM (the tests): the events marked on this plot.
    u.root.parentElement.dataset.markers = String(markers);
  }

  // Horizontal reference lines (the settling band, torque limits), dashed, over the series;
  // `lines` is [{value, colour}], values in the plot's y unit.
  function drawLines(u, lines) {
    const ctx = u.ctx;
    const dpr = devicePixelRatio;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.lineWidth = dpr;
    ctx.setLineDash([6 * dpr, 4 * dpr]);
    for (const line of lines) {
      const y = u.valToPos(line.value, line.scale || "y", true);
      ctx.strokeStyle = line.colour;
      ctx.beginPath();
      ctx.moveTo(left, y);
      ctx.lineTo(left + width, y);
      ctx.stroke();
    }
    ctx.restore();
  }

  // For a reader of the DOM (the tests): the y range drawn, in the plot's unit.
  function tellRange(u) {
    const el = u.root.parentElement;
    el.dataset.yMin = String(u.scales.y.min);
    el.dataset.yMax = String(u.scales.y.max);
  }

  function overlayPlugin(lines) {
    // drawClear runs before uPlot draws the grid and series, draw after them.
    return { hooks: { drawClear: [drawMarkers], draw: [(u) => drawLines(u, lines), tellRange] } };
  }

  // A y range that always holds the reference lines, so the band or limits stay in view.
  function rangeWith(refs) {
    return (u, min, max) => {
      let lo = Math.min(min, ...refs);
      let hi = Math.max(max, ...refs);
      if (!Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
      if (lo === hi) {
        lo -= 1;
        hi += 1;
      }
      const pad = Y_RANGE_PAD * (hi - lo);
      return [lo - pad, hi + pad];
    };
  }

  // The e_C plot's y range once the approach is over (the tip has come within the band): that
  // of the samples since, and the band's, so that the steady state's millimetres show rather
  // than a flat line under the approach's hundreds. Zoomed in time, or before the tip first came
  // within the band, that of everything in view.
  function ecRange(band) {
    const fit = rangeWith([band, -band]);
    return (u, min, max) => {
      const from = state.approachEnd;
      const idxs = u.series[1].idxs;
      if (state.zoomed || from === null || !idxs) return fit(u, min, max);
      const [t, e] = u.data;
      let lo = Infinity;
      let hi = -Infinity;
      for (let i = idxs[0]; i <= idxs[1]; i += 1) {
        if (t[i] < from || !Number.isFinite(e[i])) continue;
        lo = Math.min(lo, e[i]);
        hi = Math.max(hi, e[i]);
      }
      return lo <= hi ? fit(u, lo, hi) : fit(u, min, max);
    };
  }

  // What the e_C plot's y range holds (ecRange), said over it.
  function showEcRange() {
    const el = $("ec-range");
    const follows = !state.zoomed && state.approachEnd !== null
      && Number.isFinite(state.info.settle_band_m);
    el.dataset.follows = String(follows);
    el.textContent = follows
      ? `y: after the approach (t ≥ ${fmt(state.approachEnd, 2)} s)`
      : "y: all in view";
  }

  // The first sample within the band of these (t in s, e_C in m): where the approach ended.
  function noteApproachEnd(t, ec) {
    const band = state.info.settle_band_m;
    if (state.approachEnd !== null || !Number.isFinite(band)) return;
    for (let i = 0; i < t.length; i += 1) {
      if (ec[i] !== null && Math.abs(ec[i]) <= band) {
        state.approachEnd = t[i];
        return;
      }
    }
  }

  // The data's time span, stretched to the events after its last sample: a stop is decided at
  // a cycle the plot may not have (the last one, or one the display decimated away).
  function timeRange(u, min, max) {
    if (!Number.isFinite(min) || !Number.isFinite(max)) return [0, 1];
    let hi = max;
    for (const ev of state.events) if (ev.t !== null && ev.t > hi) hi = ev.t;
    return min === hi ? [min - 1, hi + 1] : [min, hi];
  }

  // A y scale that holds its reference lines; `lines` of another scale name it (`scale`).
  function yScale(lines, name) {
    const refs = lines.filter((l) => (l.scale || "y") === name).map((l) => l.value);
    return refs.length ? { range: rangeWith(refs) } : {};
  }

  // `right`: a second y axis on the right, {label, colour}, for the series of scale "y2" (a
  // quantity of another size: joint 2's torque limit is a tenth of joint 1's).
  // `yRange`: the y scale's range function, when not that of its data and lines.
  function makeTimePlot(id, yLabel, series, lines, right = null, yRange = null) {
    const el = $(id);
    const y = yRange ? { range: yRange } : yScale(lines, "y");
    const scales = { x: { time: false, range: timeRange }, y };
    const axes = [
      { label: "t (s)", stroke: COLOURS.axis, grid: { stroke: COLOURS.grid }, size: 36 },
      { label: yLabel, stroke: right ? series[0].colour : COLOURS.axis,
        grid: { stroke: COLOURS.grid }, size: 56 },
    ];
    if (right) {
      scales.y2 = yScale(lines, "y2");
      axes.push({ scale: "y2", side: 1, label: right.label, stroke: right.colour,
        grid: { show: false }, size: 56 });
    }
    const opts = {
      width: Math.max(el.clientWidth, MIN_PLOT_WIDTH_PX),
      height: PLOT_HEIGHT_PX,
      cursor: { sync: { key: "vfc-hil-t" }, drag: { x: true, y: false } },
      legend: { live: true },
      scales,
      axes,
      series: [
        { label: "t (s)", value: (u, v) => fmt(v, 3) },
        ...series.map((s) => ({
          label: s.label, stroke: s.colour, width: 1.25, points: { show: false },
          scale: s.scale || "y", value: (u, v) => fmt(v, s.digits),
        })),
      ],
      plugins: [overlayPlugin(lines)],
    };
    const empty = [[], ...series.map(() => [])];
    // A range dragged out stays while new data comes (to look at a moment of a live run); a
    // double click, which uPlot answers by fitting the data again, follows the data again.
    // uPlot zooms every plot of the sync key together, so the state is the page's.
    opts.hooks = { setSelect: [(u) => { if (u.select.width > 0) setZoomed(true, u); }] };
    const plot = new uPlot(opts, empty, el);
    plot.over.addEventListener("dblclick", () => {
      setZoomed(false, plot);
      requestDraw(true);
    });
    return { el, plot, keys: series.map((s) => s.key) };
  }

  // The page says how to zoom, and once zoomed, the range held and how to let it go.
  function setZoomed(zoomed, u) {
    state.zoomed = zoomed;
    showEcRange();
    const el = $("zoom");
    el.dataset.zoomed = String(zoomed);
    if (!zoomed) {
      el.textContent = ZOOM_HINT;
      return;
    }
    const { left, width } = u.select;
    const [t0, t1] = [u.posToVal(left, "x"), u.posToVal(left + width, "x")];
    el.textContent = `time plots zoomed to ${fmt(t0, 2)}–${fmt(t1, 2)} s: ${UNZOOM_HINT}`;
  }

  function makeTimePlots(info) {
    // A recording without its config.yaml knows neither: no lines then, and the header says so.
    const band = Number.isFinite(info.settle_band_m) ? info.settle_band_m * M_TO_MM : null;
    const limits = Array.isArray(info.torque_limits_nm) ? info.torque_limits_nm : null;
    $("band").textContent = band === null ? "not known" : `±${fmt(band, 1)} mm`;
    $("tau-limits").textContent = limits
      ? `±${fmt(limits[0], 2)}, ±${fmt(limits[1], 2)} N·m` : "not known";
    // The field's speed on the contour: where |ẋ| and |v(x)| should settle.
    const speedLines = Number.isFinite(info.field_speed_mps)
      ? [{ value: info.field_speed_mps, colour: COLOURS.ref }] : [];
    const bandLines = band === null ? []
      : [{ value: band, colour: COLOURS.ref }, { value: -band, colour: COLOURS.ref }];
    const limitLines = limits === null ? [] : [
      { value: limits[0], colour: COLOURS.a }, { value: -limits[0], colour: COLOURS.a },
      { value: limits[1], colour: COLOURS.b, scale: "y2" },
      { value: -limits[1], colour: COLOURS.b, scale: "y2" },
    ];
    state.plots = {
      ec: makeTimePlot("plot-ec", "e_C (mm)",
        [{ key: "e_c", label: "e_C (mm)", colour: COLOURS.a, digits: 3 }], bandLines, null,
        band === null ? null : ecRange(band)),
      speed: makeTimePlot("plot-speed", "speed (m/s)", [
        { key: "speed", label: "|ẋ| (m/s)", colour: COLOURS.a, digits: 4 },
        { key: "v_speed", label: "|v(x)| (m/s)", colour: COLOURS.ref, digits: 4 },
      ], speedLines),
      tau: makeTimePlot("plot-tau", "τ1 (N·m)", [
        { key: "tau1", label: "τ1 (N·m)", colour: COLOURS.a, digits: 3 },
        { key: "tau2", label: "τ2 (N·m)", colour: COLOURS.b, digits: 3, scale: "y2" },
      ], limitLines, { label: "τ2 (N·m)", colour: COLOURS.b }),
      lateness: makeTimePlot("plot-lateness", "lateness (µs)",
        [{ key: "lateness", label: "lateness (µs)", colour: COLOURS.a, digits: 1 }], []),
    };
    const resize = new ResizeObserver(() => {
      for (const p of Object.values(state.plots)) {
        p.plot.setSize({ width: Math.max(p.el.clientWidth, MIN_PLOT_WIDTH_PX), height: PLOT_HEIGHT_PX });
      }
      if (state.xy) state.xy.resize();
      requestDraw(true);
    });
    for (const p of Object.values(state.plots)) resize.observe(p.el);
    resize.observe($("plot-xy"));
  }

  // ---- the x-y plane (canvas) ---------------------------------------------------------------

  function niceStep(span, count) {
    const raw = span / Math.max(count, 1);
    const mag = 10 ** Math.floor(Math.log10(raw));
    for (const m of [1, 2, 5, 10]) if (raw <= m * mag) return m * mag;
    return 10 * mag;
  }

  // Points' bounding box with a margin; null for no finite point.
  function boxOf(xs, ys) {
    let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
    for (let i = 0; i < xs.length; i += 1) {
      if (!Number.isFinite(xs[i]) || !Number.isFinite(ys[i])) continue;
      x0 = Math.min(x0, xs[i]);
      x1 = Math.max(x1, xs[i]);
      y0 = Math.min(y0, ys[i]);
      y1 = Math.max(y1, ys[i]);
    }
    if (x0 > x1) return null;
    const pad = XY_BOX_PAD * Math.max(x1 - x0, y1 - y0, 1e-3);
    return { x: [x0 - pad, x1 + pad], y: [y0 - pad, y1 + pad] };
  }

  function within(inner, outer) {
    return inner.x[0] >= outer.x[0] && inner.x[1] <= outer.x[1]
      && inner.y[0] >= outer.y[0] && inner.y[1] <= outer.y[1];
  }

  function union(a, b) {
    return {
      x: [Math.min(a.x[0], b.x[0]), Math.max(a.x[1], b.x[1])],
      y: [Math.min(a.y[0], b.y[0]), Math.max(a.y[1], b.y[1])],
    };
  }

  class XYPlot {
    constructor(el, info) {
      this.el = el;
      this.canvas = el.querySelector("canvas");
      this.info = info;
      this.arrows = info.arrows || [];
      this.contour = info.contour || [];
      const links = info.link_lengths_m;
      this.links = Array.isArray(links) && links.length === 2 && links.every(Number.isFinite)
        ? links : null;
      this.workspace = info.workspace_m
        ? { x: info.workspace_m.x1.slice(), y: info.workspace_m.x2.slice() } : null;
      // The workspace when the configuration gives one, else what the contour and arrows cover.
      const geometry = [...this.contour, ...this.arrows];
      const drawn = this.workspace
        || boxOf(geometry.map((p) => p[0]), geometry.map((p) => p[1]));
      // Without the arm's links: the workspace, fixed (a path outside it is clipped), or the
      // geometry grown to hold the path. With them: that and the arm's base, grown to hold the
      // arm and the path. Never shrunk: no jitter.
      this.fixed = this.links ? null : this.workspace;
      this.initial = this.links && drawn
        ? boxOf([drawn.x[0], drawn.x[1], 0], [drawn.y[0], drawn.y[1], 0]) : drawn;
      this.placeholder = !this.initial; // nothing to go by until the path comes
      this.bounds = this.initial || { x: [0, 1], y: [0, 1] };
      this.background = document.createElement("canvas");
      this.margin = { left: 56, right: 12, top: 10, bottom: 40 };
      // Arrows as long as a fraction of the grid's spacing at the fastest point of the field.
      const n = Math.max(Math.sqrt(this.arrows.length), 1);
      const grid = drawn || this.bounds;
      const spacing = Math.max(grid.x[1] - grid.x[0], grid.y[1] - grid.y[0]) / n;
      const vmax = Math.max(...this.arrows.map((a) => Math.hypot(a[2], a[3])), 1e-12);
      this.arrowScale = (ARROW_FILL * spacing) / vmax; // s: m/s -> m
      this.resize();
    }

    resize() {
      const dpr = devicePixelRatio;
      const width = Math.max(this.el.clientWidth, MIN_PLOT_WIDTH_PX);
      const bx = this.bounds.x[1] - this.bounds.x[0];
      const by = this.bounds.y[1] - this.bounds.y[0];
      const m = this.margin;
      const inner = width - m.left - m.right;
      const height = Math.min(XY_MAX_HEIGHT_PX, inner * (by / bx) + m.top + m.bottom);
      // One scale for both axes: metres look the same along x1 and x2.
      this.scale = Math.min(inner / bx, (height - m.top - m.bottom) / by);
      this.cssW = width;
      this.cssH = height;
      for (const c of [this.canvas, this.background]) {
        c.width = Math.round(width * dpr);
        c.height = Math.round(height * dpr);
      }
      this.canvas.style.width = `${width}px`;
      this.canvas.style.height = `${height}px`;
      this.drawBackground();
    }

    px(x) {
      return this.margin.left + (x - this.bounds.x[0]) * this.scale;
    }

    py(y) {
      return this.margin.top + (this.bounds.y[1] - y) * this.scale;
    }

    drawBackground() {
      const ctx = this.background.getContext("2d");
      const dpr = devicePixelRatio;
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.clearRect(0, 0, this.cssW, this.cssH);
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillStyle = COLOURS.axis;
      ctx.strokeStyle = COLOURS.grid;
      ctx.lineWidth = 1;
      const [x0, x1] = this.bounds.x;
      const [y0, y1] = this.bounds.y;
      const step = niceStep(Math.max(x1 - x0, y1 - y0), 6);
      const digits = Math.max(0, -Math.floor(Math.log10(step)));
      ctx.textAlign = "center";
      ctx.textBaseline = "top";
      for (let v = Math.ceil(x0 / step) * step; v <= x1 + 1e-12; v += step) {
        const x = this.px(v);
        ctx.beginPath();
        ctx.moveTo(x, this.py(y0));
        ctx.lineTo(x, this.py(y1));
        ctx.stroke();
        ctx.fillText(v.toFixed(digits), x, this.py(y0) + 4);
      }
      ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      for (let v = Math.ceil(y0 / step) * step; v <= y1 + 1e-12; v += step) {
        const y = this.py(v);
        ctx.beginPath();
        ctx.moveTo(this.px(x0), y);
        ctx.lineTo(this.px(x1), y);
        ctx.stroke();
        ctx.fillText(v.toFixed(digits), this.px(x0) - 4, y);
      }
      ctx.textAlign = "center";
      ctx.textBaseline = "bottom";
      ctx.fillText("x1 (m)", (this.px(x0) + this.px(x1)) / 2, this.cssH - 2);
      ctx.save();
      ctx.translate(12, (this.py(y0) + this.py(y1)) / 2);
      ctx.rotate(-Math.PI / 2);
      ctx.textBaseline = "middle";
      ctx.fillText("x2 (m)", 0, 0);
      ctx.restore();

      if (this.workspace && !this.fixed) { // the frame is not the workspace: it is drawn
        const [[wx0, wx1], [wy0, wy1]] = [this.workspace.x, this.workspace.y];
        ctx.save();
        ctx.strokeStyle = COLOURS.workspace;
        ctx.setLineDash([6, 4]);
        const s = this.scale;
        ctx.strokeRect(this.px(wx0), this.py(wy1), (wx1 - wx0) * s, (wy1 - wy0) * s);
        ctx.restore();
      }
      ctx.strokeStyle = COLOURS.arrow;
      ctx.fillStyle = COLOURS.arrow;
      for (const [ax, ay, vx, vy] of this.arrows) {
        this.arrow(ctx, this.px(ax), this.py(ay),
          this.px(ax + vx * this.arrowScale), this.py(ay + vy * this.arrowScale));
      }
      ctx.strokeStyle = COLOURS.contour;
      ctx.lineWidth = 2;
      ctx.beginPath();
      this.contour.forEach(([x, y], i) => {
        if (i === 0) ctx.moveTo(this.px(x), this.py(y));
        else ctx.lineTo(this.px(x), this.py(y));
      });
      ctx.stroke();
    }

    arrow(ctx, xa, ya, xb, yb) {
      const len = Math.hypot(xb - xa, yb - ya);
      if (len < 1) return;
      const head = Math.min(ARROW_HEAD_PX, 0.4 * len);
      const ang = Math.atan2(yb - ya, xb - xa);
      ctx.beginPath();
      ctx.moveTo(xa, ya);
      ctx.lineTo(xb, yb);
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(xb, yb);
      for (const side of [-ARROW_HEAD_RAD, ARROW_HEAD_RAD]) {
        ctx.lineTo(xb - head * Math.cos(ang + side), yb - head * Math.sin(ang + side));
      }
      ctx.closePath();
      ctx.fill();
    }

    // A new run: the bounds it started with.
    reset() {
      if (this.fixed) return;
      this.placeholder = !this.initial;
      this.bounds = this.initial || { x: [0, 1], y: [0, 1] };
      this.resize();
    }

    // The arm at the newest sample: base, elbow and tip (m), from its joint angles and the link
    // lengths (q1 from the downward vertical, q2 relative to link 1: vfc_hil.control.model).
    armAt(q1s, q2s) {
      const n = q1s.length;
      if (!this.links || !n) return null;
      const [q1, q2] = [q1s[n - 1], q2s[n - 1]];
      if (!Number.isFinite(q1) || !Number.isFinite(q2)) return null;
      const [l1, l2] = this.links;
      const elbow = [l1 * Math.sin(q1), -l1 * Math.cos(q1)];
      const tip = [elbow[0] + l2 * Math.sin(q1 + q2), elbow[1] - l2 * Math.cos(q1 + q2)];
      return [[0, 0], elbow, tip];
    }

    drawArm(ctx, at) {
      ctx.strokeStyle = COLOURS.link;
      ctx.fillStyle = COLOURS.link;
      ctx.lineWidth = LINK_WIDTH_PX;
      ctx.lineCap = "round";
      ctx.lineJoin = "round";
      ctx.beginPath();
      at.forEach(([x, y], i) => (i === 0 ? ctx.moveTo(x, y) : ctx.lineTo(x, y)));
      ctx.stroke();
      const [base, elbow] = at;
      const side = 2 * BASE_HALF_PX;
      ctx.fillRect(base[0] - BASE_HALF_PX, base[1] - BASE_HALF_PX, side, side);
      ctx.fillStyle = COLOURS.background;
      ctx.lineWidth = LINK_WIDTH_PX / 2;
      ctx.beginPath();
      ctx.arc(elbow[0], elbow[1], ELBOW_RADIUS_PX, 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    }

    draw(xs, ys, q1s, q2s) {
      const arm = this.armAt(q1s, q2s);
      if (!this.fixed) {
        let box = boxOf(xs, ys);
        if (arm) {
          const held = boxOf(arm.map((p) => p[0]), arm.map((p) => p[1]));
          box = box ? union(box, held) : held;
        }
        if (box && (this.placeholder || !within(box, this.bounds))) {
          this.bounds = this.placeholder ? box : union(this.bounds, box);
          this.placeholder = false;
          this.resize();
        }
      }
      const ctx = this.canvas.getContext("2d");
      const dpr = devicePixelRatio;
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
      ctx.drawImage(this.background, 0, 0);
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      const n = xs.length;
      const armPx = n && arm ? arm.map(([x, y]) => [this.px(x), this.py(y)]) : null;
      if (n) {
        ctx.save();
        ctx.beginPath();
        ctx.rect(this.px(this.bounds.x[0]), this.py(this.bounds.y[1]),
          (this.bounds.x[1] - this.bounds.x[0]) * this.scale,
          (this.bounds.y[1] - this.bounds.y[0]) * this.scale);
        ctx.clip();
        ctx.strokeStyle = COLOURS.path;
        ctx.lineWidth = 1.25;
        ctx.beginPath();
        ctx.moveTo(this.px(xs[0]), this.py(ys[0]));
        for (let i = 1; i < n; i += 1) ctx.lineTo(this.px(xs[i]), this.py(ys[i]));
        ctx.stroke();
        if (armPx) this.drawArm(ctx, armPx);
        ctx.fillStyle = COLOURS.tip;
        ctx.beginPath();
        ctx.arc(this.px(xs[n - 1]), this.py(ys[n - 1]), TIP_RADIUS_PX, 0, 2 * Math.PI);
        ctx.fill();
        ctx.restore();
      }
      this.el.dataset.points = String(n);
      // For a reader of the DOM (the tests): the arm drawn, in m and in CSS pixels of the canvas.
      this.el.dataset.arm = arm ? JSON.stringify(arm) : "";
      this.el.dataset.armPx = armPx ? JSON.stringify(armPx) : "";
    }
  }

  // ---- drawing ------------------------------------------------------------------------------

  // Index of the first sample within the last history_s seconds (live; a replay shows it all).
  function firstShown(t) {
    if (state.info.mode === "replay" || !t.length) return 0;
    const from = t[t.length - 1] - state.info.history_s;
    let lo = 0;
    let hi = t.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (t[mid] < from) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }

  function draw() {
    state.frameRequested = false;
    if (!state.dirty || !state.info) return;
    state.dirty = false;
    const r = state.rings;
    const from = firstShown(r.t.view(0));
    const t = r.t.view(from);
    for (const p of Object.values(state.plots)) {
      p.plot.setData([t, ...p.keys.map((k) => r[k].view(from))], !state.zoomed);
      p.el.dataset.points = String(t.length);
    }
    state.xy.draw(r.x1.view(from), r.x2.view(from), r.q1.view(from), r.q2.view(from));
    showEcRange();
    // samples.csv has no lateness: a replay of a run directory without telemetry.csv.
    $("lateness-note").hidden = !t.length || r.lateness.view(from).some(Number.isFinite);
  }

  // Live: at the next animation frame. A replay draws once, when it has everything (`end`);
  // `force` redraws what is there (a resize).
  function requestDraw(force) {
    if (state.info && state.info.mode === "replay" && !state.ended && !force) return;
    state.dirty = true;
    if (!state.frameRequested) {
      state.frameRequested = true;
      requestAnimationFrame(draw);
    }
  }

  // ---- the stream ---------------------------------------------------------------------------

  function onSamples(m) {
    const r = state.rings;
    const n = m.t.length;
    for (const [key, factor] of Object.entries(SERIES)) {
      const src = m[key] || []; // null per point (or no column): not known, a gap
      const ring = r[key];
      for (let i = 0; i < n; i += 1) ring.push(src[i] == null ? NaN : src[i] * factor);
    }
    noteApproachEnd(m.t, m.e_c || []);
    state.counts = { received: m.received, shown: m.shown };
    showCounts();
    $("received").textContent = count(m.received);
    $("shown").textContent = count(m.shown);
    $("dropped-before").textContent = count(m.dropped_before);
    $("dropped-before").dataset.warn = String(m.dropped_before > 0);
    $("missing").textContent = count(m.missing);
    $("missing").dataset.warn = String(m.missing > 0);
    // Points dropped for this page since its previous samples message: summed here.
    if (m.client_dropped > 0) {
      state.clientDropped += m.client_dropped;
      $("client-dropped").textContent = String(state.clientDropped);
      $("client-dropped").dataset.warn = "true";
    }
    if (n) requestDraw(false);
  }

  function onStatus(s) {
    state.status = s;
    if (TERMINAL_STATES.has(s.state)) state.gone = true;
    // A service that is there says so; a replay's is never there (a recording may end on a
    // status of a run still going).
    else if (state.alive !== false && state.info.mode !== "replay") state.gone = false;
    if (Array.isArray(s.drives)) state.drives = s.drives;
    // Final: the drives after the stop. A service's earlier ones, or those a final status
    // without drives (an older service) leaves shown, are from before it.
    state.drivesFinal = TERMINAL_STATES.has(s.state) && Array.isArray(s.drives);
    showService();
    if (s.controller) $("controller").textContent = s.controller;
    $("outcome").textContent = TERMINAL_STATES.has(s.state) ? s.state : "–";
    $("cycle").textContent = count(s.cycle);
    $("t").textContent = fmt(s.t, 3);
    $("e-c").textContent = fmt(s.e_c === null ? null : s.e_c * M_TO_MM, 3);
    $("speed").textContent = fmt(s.speed, 4);
    $("tau").textContent = s.tau ? `${fmt(s.tau[0], 3)}, ${fmt(s.tau[1], 3)}` : "–";
    const l = s.lateness_us;
    $("lateness").textContent = l ? `${fmt(l.p50, 1)} / ${fmt(l.p99, 1)} / ${fmt(l.max, 1)}` : "–";
    const misses = $("deadline-misses");
    misses.textContent = count(s.deadline_misses);
    misses.dataset.warn = String(Boolean(s.deadline_misses));
    $("published").textContent = count(s.published);
    showCounts();
    $("status-dropped").textContent = count(s.dropped);
    $("status-dropped").dataset.warn = String(s.dropped > 0);
    $("events-dropped").textContent = count(s.events_dropped);
  }

  // The counts in a sentence that says what they count: a replay's samples were read from the
  // run's samples.csv, a live view's received over Zenoh; this page is shown 1 in `stride`.
  function showCounts() {
    const c = state.counts;
    const info = state.info;
    if (!c) return;
    const k = info.stride;
    const replay = info.mode === "replay";
    let rate = "";
    if (k === 1) rate = " (every one)";
    else if (Number.isInteger(k) && replay) {
      rate = ` (1 in ${k} cycles: at most view.replay_max_points ${info.max_points})`;
    } else if (Number.isInteger(k)) {
      rate = ` (1 in ${k} cycles: view.display_rate_hz ${info.display_rate_hz})`;
    }
    const where = replay ? "read from the run's samples.csv" : "received by the view";
    let text = `${count(c.received)} samples ${where}, ${count(c.shown)} shown here${rate}.`;
    const published = state.status ? state.status.published : null;
    if (replay && Number.isInteger(published)) {
      text += ` The service published ${published} over Zenoh during the run.`;
    }
    $("counts").textContent = text;
  }

  // What depends on whether the service is still there: the state, the drives, the stop.
  // A service that went without saying its outcome (killed, its last status lost) leaves its
  // last figures greyed as "last known": never a live "running" or "operation enabled".
  function showService() {
    const s = state.status;
    const st = $("state");
    const stale = state.gone && s !== null && !TERMINAL_STATES.has(s.state);
    st.textContent = s === null ? NO_VALUE : s.state + (stale ? LAST_KNOWN : "");
    st.dataset.state = s === null ? "" : s.state;
    st.dataset.stale = String(stale);
    const drivesStale = state.gone && !state.drivesFinal;
    for (const d of state.drives || []) driveRow(d.node).update(d, drivesStale);
    showControls();
  }

  // The stop button: for a live service only (a replay has none; info.can_stop says).
  function showControls() {
    const button = $("stop");
    const canStop = Boolean(state.info && state.info.can_stop);
    button.disabled = !canStop || state.gone || state.stopping;
    button.title = state.gone
      ? "the service is gone: there is no run to stop"
      : "the same remote stop as vfc-hil stop: quick stop, then disable";
  }

  function driveRow(node) {
    let row = document.getElementById(`drive-${node}`);
    if (!row) {
      row = document.createElement("tr");
      row.id = `drive-${node}`;
      for (const [cls, text] of [["node", String(node)], ["state", "–"], ["word", "–"]]) {
        const td = document.createElement("td");
        td.className = cls;
        td.textContent = text;
        if (cls !== "node") td.id = `drive-${node}-${cls}`;
        row.append(td);
      }
      $("drives").append(row);
    }
    return {
      // `stale`: the service went without a final status; these are its last known states.
      update(d, stale) {
        let name = d.state === null || d.state === undefined ? "(no state)" : d.state;
        if (d.answered_stop === false) name = NO_ANSWER;
        row.dataset.state = name;
        row.dataset.stale = String(Boolean(stale));
        row.querySelector(".state").textContent = stale ? name + LAST_KNOWN : name;
        row.querySelector(".word").textContent = hex(d.word);
      },
    };
  }

  // When an event happened: its t, else its cycle's nominal time, else (live) the newest sample.
  function eventTime(e) {
    if (Number.isFinite(e.t)) return { t: e.t, exact: true };
    if (Number.isInteger(e.cycle) && state.info) {
      return { t: e.cycle * state.info.period_s, exact: false };
    }
    const last = state.rings.t ? state.rings.t.last() : NaN;
    return Number.isFinite(last) && state.info.mode === "live"
      ? { t: last, exact: false } : { t: null, exact: false };
  }

  function onEvent(e) {
    const when = eventTime(e);
    const list = $("events");
    const li = document.createElement("li");
    li.dataset.kind = e.kind;
    const t = document.createElement("span");
    t.className = "t";
    t.textContent = when.t === null ? "t –" : `t ${when.exact ? "" : "≈"}${when.t.toFixed(3)} s`;
    const kind = document.createElement("span");
    kind.className = "kind";
    kind.textContent = e.kind;
    const msg = document.createElement("span");
    msg.className = "message";
    msg.textContent = e.message;
    li.append(t, kind, msg);
    list.append(li);
    while (list.children.length > MAX_EVENTS) list.firstElementChild.remove();
    state.events.push({ t: when.t, kind: e.kind });
    if (state.events.length > MAX_EVENTS) state.events.shift();
    list.scrollTop = list.scrollHeight;
    requestDraw(false);
  }

  function onAlive(m) {
    const el = $("alive");
    el.dataset.alive = String(m.alive);
    el.textContent = m.alive ? "service: alive" : "service: gone";
    state.alive = m.alive;
    state.gone = !m.alive; // a token that comes is a service (again): its status says more
    showService();
  }

  function clearAll() {
    for (const ring of Object.values(state.rings)) ring.clear();
    state.approachEnd = null;
    state.counts = null;
    $("counts").textContent = NO_VALUE;
    state.events.length = 0;
    $("events").replaceChildren();
    state.clientDropped = 0;
    $("client-dropped").textContent = "0";
    $("client-dropped").dataset.warn = "false";
    $("outcome").textContent = "–";
    if (state.xy) state.xy.reset();
    requestDraw(true);
  }

  function setConn(s, text) {
    const el = $("conn");
    el.dataset.state = s;
    el.textContent = `stream: ${text}`;
  }

  function openStream() {
    const es = new EventSource("/api/stream");
    const on = (name, fn) => es.addEventListener(name, (m) => fn(JSON.parse(m.data)));
    es.onopen = () => {
      // A reconnect gets the server's history again: start from nothing, not twice.
      if (state.opened) clearAll();
      state.opened = true;
      setConn("open", "connected");
    };
    es.onerror = () => {
      if (state.ended) return;
      if (es.readyState === EventSource.CLOSED) setConn("closed", "closed");
      else setConn("reconnecting", "reconnecting");
    };
    on("samples", onSamples);
    on("status", onStatus);
    on("event", onEvent);
    on("alive", onAlive);
    on("reset", clearAll);
    on("end", () => {
      // Everything was sent: closed, so that EventSource does not reconnect and replay again.
      state.ended = true;
      es.close();
      setConn("ended", "replay loaded");
      requestDraw(true);
    });
  }

  // ---- stop ---------------------------------------------------------------------------------

  async function stop() {
    const out = $("stop-result");
    state.stopping = true;
    showControls();
    out.dataset.ok = "";
    out.textContent = "sending the stop…";
    try {
      const answer = await fetch("/api/stop", {
        method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ reason: STOP_REASON }),
      });
      const body = await answer.json();
      out.dataset.ok = String(body.ok === true);
      out.textContent = body.message;
    } catch (err) {
      out.dataset.ok = "false";
      out.textContent = `the stop was not sent: ${err}`;
    } finally {
      state.stopping = false;
      showControls();
    }
  }

  // ---- start --------------------------------------------------------------------------------

  async function start() {
    let info;
    try {
      const answer = await fetch("/api/info");
      if (!answer.ok) throw new Error(`/api/info answered ${answer.status}`);
      info = await answer.json();
    } catch (err) {
      showError(`cannot read the view's info: ${err}`);
      setConn("closed", "no info");
      return;
    }
    state.info = info;
    document.body.dataset.mode = info.mode;
    $("mode").textContent = info.mode;
    $("key").textContent = info.key || "–";
    $("source").textContent = info.source || "–";
    $("controller").textContent = info.controller || "–";
    const capacity = Number.isInteger(info.max_points) && info.max_points > 0
      ? info.max_points : DEFAULT_CAPACITY;
    for (const key of Object.keys(SERIES)) state.rings[key] = new Ring(capacity);
    for (const node of info.nodes || []) driveRow(node);
    const button = $("stop");
    button.hidden = !info.can_stop;
    showControls();
    button.addEventListener("click", stop);
    if (info.mode === "replay") {
      for (const [id, text] of Object.entries(REPLAY_LABELS)) $(`${id}-label`).textContent = text;
      state.gone = true;
      $("alive").dataset.alive = "replay";
      $("alive").textContent = "service: (replay)";
    }
    state.xy = new XYPlot($("plot-xy"), info);
    makeTimePlots(info);
    setZoomed(false);
    requestDraw(true);
    openStream();
  }

  start();
})();
