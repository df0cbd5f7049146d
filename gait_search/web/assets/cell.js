/* walker pages, shared: decoding packed runs, the cell in its real layout, its trail, the gait diagram.
 *
 * The viewer (walker view) inlines this file; the playground (walker playground) serves it. Nothing here
 * reaches the network. Coordinates are the layout's; the SVG's y axis points down, so y is drawn as -y.
 */
(function () {
  "use strict";
  const SVGNS = "http://www.w3.org/2000/svg";
  const VIEW_MARGIN = 1.06;       // the cell window is this much larger than the outline (and tethers)
  const TRAIL_POINTS = 4000;      // the drawn trail holds at most about this many points (decimated)

  function el(tag, attrs, parent) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }

  function html(tag, cls, parent, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }

  function b64bytes(s) {
    const bin = atob(s);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  function f64(s) {
    const b = b64bytes(s);
    return new Float64Array(b.buffer, b.byteOffset, b.length / 8);
  }

  /* Bit-packed rows: ceil(n / 8) bytes a row, column 0 the most significant bit of the first byte. */
  class Bits {
    constructor(s, n) {
      this.n = n;
      this.w = (n + 7) >> 3;
      this.bytes = b64bytes(s);
      this.rows = this.bytes.length / this.w;
    }
    get(t, i) { return (this.bytes[t * this.w + (i >> 3)] >> (7 - (i & 7))) & 1; }
    row(t) { const out = new Array(this.n); for (let i = 0; i < this.n; i++) out[i] = this.get(t, i); return out; }
    legs(t) { const out = []; for (let i = 0; i < this.n; i++) if (this.get(t, i)) out.push(i + 1); return out; }
  }

  function niceNumber(v) {
    if (!(v > 0)) return 1;
    const e = Math.floor(Math.log10(v));
    let best = 1, err = Infinity;
    for (const k of [e - 1, e, e + 1]) for (const m of [1, 2, 5]) {
      const c = m * Math.pow(10, k), d = Math.abs(Math.log(c / v));
      if (d < err) { err = d; best = c; }
    }
    return best;
  }

  function esc(s) {
    return String(s).replace(/[&<>"']/g, ch => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[ch]));
  }

  function fmt(v, digits) { return (v >= 0 ? "+" : "") + v.toFixed(digits); }

  /* A decoded result (the payload of gait_search/web/pack.py). */
  class Run {
    constructor(p) {
      this.p = p;
      this.n = p.n;
      this.T = p.steps;
      this.x = f64(p.x); this.y = f64(p.y); this.theta = f64(p.theta);
      this.modes = new Bits(p.modes, p.n);
      this.cmds = new Bits(p.commands, p.n);
      // the steps at which each cirrus changes mode (state t differs from t - 1): tips and hover times
      const n = this.n, T = this.T, changes = [];
      for (let i = 0; i < n; i++) changes.push([]);
      for (let t = 1; t <= T; t++) for (let i = 0; i < n; i++)
        if (this.modes.get(t, i) !== this.modes.get(t - 1, i)) changes[i].push(t);
      this.changes = changes.map(a => Int32Array.from(a));
      const stride = Math.max(1, Math.ceil(T / TRAIL_POINTS));
      this.trailIdx = [];
      for (let t = 0; t <= T; t += stride) this.trailIdx.push(t);
    }
    steps() { return this.T; }
    mode(t, i) { return this.modes.get(t, i); }
    commanded(t, i) { return t > 0 && this.cmds.get(t - 1, i) === 1; }
    failed() { return false; }
    lastChange(i, k) {  // the last step <= k at which cirrus i changed mode, 0 if none
      const a = this.changes[i];
      let lo = 0, hi = a.length - 1, best = 0;
      while (lo <= hi) { const m = (lo + hi) >> 1; if (a[m] <= k) { best = a[m]; lo = m + 1; } else hi = m - 1; }
      return best;
    }
    base(t, i) {  // bases ride rigidly on the body: b_i = c + R(theta) (b0_i - c0)
      const b = this.p.bases0[i], c = Math.cos(this.theta[t]), s = Math.sin(this.theta[t]);
      return [this.x[t] + c * b[0] - s * b[1], this.y[t] + s * b[0] + c * b[1]];
    }
    frame(k) {
      const n = this.n, bases = [], tips = [], modes = [];
      for (let i = 0; i < n; i++) {
        const m = this.modes.get(k, i);
        modes.push(m);
        bases.push(this.base(k, i));
        // an attached tip stays where the base was when it attached; a moving tip is its base
        tips.push(m ? bases[i] : this.base(this.lastChange(i, k), i));
      }
      return {step: k, x: this.x[k], y: this.y[k], theta: this.theta[k], distance: this.x[k] - this.x[0],
              bases: bases, tips: tips, modes: modes, commanded: k > 0 ? this.cmds.legs(k - 1) : [], failed: []};
    }
    state(k) {
      return {step: k, x: this.x[k], y: this.y[k], theta: this.theta[k], modes: this.modes.row(k),
              commanded: k > 0 ? this.cmds.legs(k - 1) : []};
    }
    trail(k) {  // decimated trail up to step k, relative to the start, then step k itself
      const out = [], x0 = this.x[0], y0 = this.y[0];
      for (const t of this.trailIdx) { if (t > k) break; out.push([this.x[t] - x0, this.y[t] - y0]); }
      out.push([this.x[k] - x0, this.y[k] - y0]);
      return out;
    }
    fullTrail() { return this.trail(this.T); }
    /* hover: how long cirrus i has been in its mode at step k, and its steps attached and moving so far */
    cirrusTimes(i, k) {
      const since = this.lastChange(i, k);
      let moving = 0;
      for (let t = 1; t <= k; t++) moving += this.modes.get(t, i);
      return {mode: this.modes.get(k, i), since: since, run: k - since, moving: moving, attached: k - moving};
    }
  }

  /* The cell (real layout, following the cell) and its zoomed trail, drawn in SVG. */
  class CellView {
    constructor(parent, lay, opts) {
      opts = opts || {};
      this.lay = lay;
      this.n = lay.n;
      this.opts = opts;
      this.col = lay.colours;
      this.magnify = opts.magnify || lay.magnify;
      this.halfWindow = opts.halfWindow || lay.radius * VIEW_MARGIN;
      this.root = html("div", "cellview", parent);
      const panels = html("div", "panels", this.root);
      const cellBox = html("div", "cellbox", panels);
      this.svg = el("svg", {class: "cell", viewBox: "-1 -1 2 2", preserveAspectRatio: "xMidYMid meet"}, cellBox);
      const trailBox = html("div", "trailbox", panels);
      html("div", "caption", trailBox, "centre of the cell, zoomed: its trail");
      this.tsvg = el("svg", {class: "trail", viewBox: "0 0 1 1", preserveAspectRatio: "none"}, trailBox);
      this.trailCaption = html("div", "caption small", trailBox, "");
      this.readout = html("div", "readout", this.root);
      this.tooltip = html("div", "tooltip", document.body);
      this.tooltip.style.display = "none";
      this._build();
      this.trailBox = null;
    }
    _build() {
      const svg = this.svg, c = this.col, n = this.n;
      this.body = el("polygon", {fill: c.body_face, stroke: c.body_edge, "stroke-width": 1.2,
                                 "vector-effect": "non-scaling-stroke"}, svg);
      this.centre = el("path", {stroke: c.body_edge, "stroke-width": 1.2, fill: "none",
                                "vector-effect": "non-scaling-stroke"}, svg);
      const gt = el("g", {}, svg), gm = el("g", {}, svg), gl = el("g", {}, svg), gh = el("g", {}, svg);
      this.tethers = []; this.att = []; this.mov = []; this.rings = []; this.fails = []; this.labels = [];
      this.hits = [];
      for (let i = 0; i < n; i++) {
        this.tethers.push(el("line", {stroke: c.tether_color, "stroke-width": 1.6, "stroke-linecap": "round",
                                      "vector-effect": "non-scaling-stroke"}, gt));
        this.att.push(el("circle", {fill: c.attached_color, stroke: "white", "stroke-width": 0.6,
                                    "vector-effect": "non-scaling-stroke"}, gm));
        this.mov.push(el("polygon", {fill: c.moving_color, stroke: "white", "stroke-width": 0.6,
                                     "vector-effect": "non-scaling-stroke"}, gm));
        this.rings.push(el("circle", {fill: "none", stroke: c.command_color, "stroke-width": 1.8,
                                      "vector-effect": "non-scaling-stroke"}, gm));
        this.fails.push(el("path", {fill: "none", stroke: c.command_color, "stroke-width": 2.2,
                                    "vector-effect": "non-scaling-stroke"}, gm));
        const label = el("text", {fill: c.label_color, "text-anchor": "start", class: "label"}, gl);
        label.textContent = this.lay.names[i];
        this.labels.push(label);
        const hit = el("circle", {fill: "transparent", class: "cirrus", "data-leg": String(i + 1),
                                  id: (this.opts.idPrefix || "cirrus-") + (i + 1)}, gh);
        hit.addEventListener("mouseenter", ev => this._hover(i, ev));
        hit.addEventListener("mousemove", ev => this._place(ev));
        hit.addEventListener("mouseleave", () => { this.tooltip.style.display = "none"; });
        if (this.opts.onClick) hit.addEventListener("click", ev => { ev.preventDefault(); this.opts.onClick(i + 1, ev); });
        this.hits.push(hit);
      }
      this.scalebar = el("line", {stroke: c.scale_color, "stroke-width": 2.5, "vector-effect": "non-scaling-stroke"}, svg);
      this.scaletext = el("text", {fill: c.scale_color, class: "scaletext"}, svg);
      // trail panel
      const ts = this.tsvg;
      this.fullTrail = el("polyline", {fill: "none", stroke: c.full_trail_color, "stroke-width": 1,
                                       "vector-effect": "non-scaling-stroke"}, ts);
      this.trailLine = el("polyline", {fill: "none", stroke: c.trail_color, "stroke-width": 2,
                                       "vector-effect": "non-scaling-stroke"}, ts);
      const dot = (colour, w) => el("line", {stroke: colour, "stroke-width": w, "stroke-linecap": "round",
                                            "vector-effect": "non-scaling-stroke"}, ts);
      this.trailStart = dot(c.start_color, 7);
      this.trailNow = dot(c.moving_color, 9);
    }
    _hover(i, ev) {
      if (!this.opts.describe) return;
      this.tooltip.textContent = this.opts.describe(i);
      this.tooltip.style.display = "block";
      this._place(ev);
    }
    _place(ev) {
      this.tooltip.style.left = (ev.pageX + 14) + "px";
      this.tooltip.style.top = (ev.pageY + 10) + "px";
    }
    setDisabled(reasons) {  // playground: grey out the cirri that may not be clicked, the reason on hover
      for (let i = 0; i < this.n; i++) {
        const off = reasons && reasons[i];
        this.hits[i].classList.toggle("disabled", !!off);
        this.att[i].style.opacity = this.mov[i].style.opacity = off ? 0.28 : 1;
      }
    }
    setSelected(legs) {
      const sel = new Set(legs || []);
      for (let i = 0; i < this.n; i++) this.hits[i].classList.toggle("selected", sel.has(i + 1));
    }
    setTrailBox(points) {  // fix the trail panel's view to hold these points
      let x0 = 0, x1 = 0, y0 = 0, y1 = 0;
      for (const p of points) { x0 = Math.min(x0, p[0]); x1 = Math.max(x1, p[0]); y0 = Math.min(y0, p[1]); y1 = Math.max(y1, p[1]); }
      const w = Math.max(x1 - x0, 1e-9), h = Math.max(y1 - y0, 1e-9), pad = 0.06;
      const sx = Math.max(w, 1e-3 * Math.max(w, h)), sy = Math.max(h, 1e-3 * Math.max(w, h));
      this.trailBox = [x0 - pad * sx, y0 - pad * sy, x1 + pad * sx, y1 + pad * sy];
      const b = this.trailBox;
      this.tsvg.setAttribute("viewBox", `${b[0]} ${-b[3]} ${b[2] - b[0]} ${b[3] - b[1]}`);
      this.trailCaption.textContent = `x − x0 ${b[0].toPrecision(3)} … ${b[2].toPrecision(3)}, ` +
        `y − y0 ${b[1].toPrecision(3)} … ${b[3].toPrecision(3)} ${this.lay.unit}`;
    }
    setFullTrail(points) {
      this.fullTrail.setAttribute("points", points.map(p => `${p[0]},${-p[1]}`).join(" "));
    }
    draw(f, trail, extra) {
      const n = this.n, cx = f.x, cy = f.y, m = this.magnify;
      // the window follows the cell; in the playground it grows to hold every tether it has drawn
      let R = this.halfWindow;
      if (this.opts.growWindow) {
        for (let i = 0; i < n; i++) if (!f.modes[i]) {
          const tx = f.bases[i][0] + m * (f.tips[i][0] - f.bases[i][0]) - cx;
          const ty = f.bases[i][1] + m * (f.tips[i][1] - f.bases[i][1]) - cy;
          R = Math.max(R, Math.hypot(tx, ty) * VIEW_MARGIN);
        }
        this.halfWindow = R;
      }
      this.svg.setAttribute("viewBox", `${cx - R} ${-cy - R} ${2 * R} ${2 * R}`);
      const r = R * 0.028;
      const ct = Math.cos(f.theta), st = Math.sin(f.theta);
      this.body.setAttribute("points", this.lay.outline.map(p =>
        `${cx + ct * p[0] - st * p[1]},${-(cy + st * p[0] + ct * p[1])}`).join(" "));
      const cr = r * 0.9;
      this.centre.setAttribute("d", `M${cx - cr},${-cy}H${cx + cr}M${cx},${-cy - cr}V${-cy + cr}`);
      const ringed = new Set(f.commanded), failed = new Set(f.failed || []);
      for (let i = 0; i < n; i++) {
        const b = f.bases[i], p = f.tips[i], moving = !!f.modes[i];
        const bx = b[0], by = -b[1];
        const tl = this.tethers[i];
        if (moving) tl.setAttribute("visibility", "hidden");
        else {
          tl.setAttribute("visibility", "visible");
          tl.setAttribute("x1", bx); tl.setAttribute("y1", by);
          tl.setAttribute("x2", bx + m * (p[0] - b[0])); tl.setAttribute("y2", -(b[1] + m * (p[1] - b[1])));
        }
        const a = this.att[i];
        a.setAttribute("cx", bx); a.setAttribute("cy", by); a.setAttribute("r", r);
        a.setAttribute("visibility", moving ? "hidden" : "visible");
        const d = r * 1.25;
        this.mov[i].setAttribute("points", `${bx},${by - d} ${bx + d},${by} ${bx},${by + d} ${bx - d},${by}`);
        this.mov[i].setAttribute("visibility", moving ? "visible" : "hidden");
        const ring = this.rings[i];
        ring.setAttribute("cx", bx); ring.setAttribute("cy", by); ring.setAttribute("r", r * 2.1);
        ring.setAttribute("visibility", ringed.has(i + 1) ? "visible" : "hidden");
        const x = r * 1.6;
        this.fails[i].setAttribute("d", `M${bx - x},${by - x}L${bx + x},${by + x}M${bx - x},${by + x}L${bx + x},${by - x}`);
        this.fails[i].setAttribute("visibility", failed.has(i + 1) ? "visible" : "hidden");
        const lab = this.labels[i];
        // up and to the right of the base, wholly outside the command ring (radius 2.1 r), so a ring never covers it
        lab.setAttribute("x", bx + r * 1.9); lab.setAttribute("y", by - r * 1.9);
        lab.setAttribute("font-size", r * 2.2);
        const h = this.hits[i];
        h.setAttribute("cx", bx); h.setAttribute("cy", by); h.setAttribute("r", r * 2.4);
      }
      const bar = niceNumber(0.5 * R);
      const sx = cx - R * 0.92, sy = -cy + R * 0.92;
      this.scalebar.setAttribute("x1", sx); this.scalebar.setAttribute("x2", sx + bar);
      this.scalebar.setAttribute("y1", sy); this.scalebar.setAttribute("y2", sy);
      this.scaletext.setAttribute("x", sx); this.scaletext.setAttribute("y", sy - R * 0.03);
      this.scaletext.setAttribute("font-size", R * 0.055);
      this.scaletext.textContent = `${bar} ${this.lay.unit}`;
      // trail
      if (trail) {
        if (!this.trailBox || this.opts.growTrail) this.setTrailBox(trail.concat(this.trailBox ? [[this.trailBox[0], this.trailBox[1]], [this.trailBox[2], this.trailBox[3]]] : []));
        this.trailLine.setAttribute("points", trail.map(p => `${p[0]},${-p[1]}`).join(" "));
        const now = trail[trail.length - 1];
        for (const [e, p] of [[this.trailStart, [0, 0]], [this.trailNow, now]]) {
          e.setAttribute("x1", p[0]); e.setAttribute("x2", p[0]); e.setAttribute("y1", -p[1]); e.setAttribute("y2", -p[1]);
        }
      }
      // read-outs
      const names = this.lay.names.map(esc);
      const moving = f.modes.reduce((s, v) => s + v, 0);
      const cmd = f.commanded.length === 0 ? (f.step > 0 ? "none" : "—") :
        f.commanded.map(l => `${names[l - 1]} (leg ${l})`).join(" + ");
      const rows = [
        ["step", `${f.step}${extra && extra.total !== undefined ? " / " + extra.total : ""}`],
        ["x − x0", `${fmt(f.distance, 6)} ${this.lay.unit}`],
        ["y − y0", `${fmt(f.y - this.lay.centroid[1], 6)}`],
        ["heading θ", `${f.theta.toExponential(2)} rad <span class="arrow">➜</span>`],
        ["moving", `${moving} of ${n} cirri`],
        ["commanded", cmd + (f.failed && f.failed.length ? ` — <b class="fail">failed: ${f.failed.map(l => names[l - 1]).join(", ")}</b>` : "")],
      ];
      this.readout.innerHTML = rows.map(([k, v]) => `<div><span class="k">${k}</span> <span class="v">${v}</span></div>`).join("");
      this.readout.querySelector(".arrow").style.transform = `rotate(${-f.theta}rad)`;
    }
  }

  /* The gait diagram: one row per cirrus (front to back), a bar while it is attached, a red tick where it
   * was commanded; a cursor at the step on screen; a click jumps there. Long runs get an overview of
   * the whole run (each pixel column a blend of the steps it covers) and a detail strip around the cursor. */
  class GaitDiagram {
    constructor(parent, src, lay, onJump) {
      this.src = src; this.lay = lay; this.onJump = onJump; this.n = lay.n;
      this.root = html("div", "gait", parent);
      html("div", "caption", this.root, "gait diagram: a bar while a cirrus is attached, a tick where it was commanded (click to jump)");
      this.rowH = Math.max(3, Math.min(12, Math.floor(300 / this.n)));
      this.gutter = this.rowH >= 8 ? 46 : 8;
      this.canvas = html("canvas", "overview", this.root);
      this.detail = html("canvas", "detail", this.root);
      this.canvas.addEventListener("click", ev => this._click(ev, false));
      this.detail.addEventListener("click", ev => this._click(ev, true));
      this.window = 60;  // detail: this many steps either side of the cursor
      this.cursor = 0;
      this.rebuild();
    }
    _width() { return Math.max(240, Math.floor(this.root.clientWidth || 600)); }
    rebuild() {
      const W = this._width(), H = this.rowH * this.n + 2, T = this.src.steps();
      for (const c of [this.canvas, this.detail]) { c.width = W; c.height = H; c.style.width = W + "px"; c.style.height = H + "px"; }
      this.W = W; this.H = H;
      this.plotW = W - this.gutter - 4;
      this.perStep = this.plotW / (T + 1);
      this.needDetail = this.perStep < 4;
      this.detail.style.display = this.needDetail ? "block" : "none";
      this.off = document.createElement("canvas");
      this.off.width = W; this.off.height = H;
      this._draw(this.off.getContext("2d"), 0, T, true);
      this.setCursor(Math.min(this.cursor, T));
    }
    _rowOf() {
      if (!this._rows) { this._rows = new Array(this.n); this.lay.rows.forEach((leg, r) => { this._rows[leg] = r; }); }
      return this._rows;
    }
    _labels(ctx) {
      if (this.gutter < 20) return;
      const rows = this._rowOf(), h = this.rowH;
      ctx.fillStyle = this.lay.colours.label_color;
      ctx.font = `${Math.min(11, h)}px sans-serif`;
      ctx.textAlign = "right"; ctx.textBaseline = "middle";
      for (let i = 0; i < this.n; i++) ctx.fillText(this.lay.names[i], this.gutter - 4, 1 + rows[i] * h + h / 2);
    }
    _draw(ctx, a, b, overview) {  // steps a..b into the plot area
      const c = this.lay.colours, rows = this._rowOf(), h = this.rowH, n = this.n, src = this.src;
      const W = this.plotW, x0 = this.gutter, cols = b - a + 1;
      ctx.clearRect(0, 0, this.W, this.H);
      ctx.fillStyle = c.swing_color;
      ctx.fillRect(x0, 0, W, this.H);
      this._labels(ctx);
      const step = W / cols;
      if (step >= 1) {
        ctx.fillStyle = c.attached_color;
        for (let t = a; t <= b; t++) {
          const x = x0 + (t - a) * step;
          for (let i = 0; i < n; i++) if (!src.mode(t, i)) ctx.fillRect(x, 1 + rows[i] * h + h * 0.15, Math.ceil(step), h * 0.7);
        }
        if (step >= 3) {
          for (let t = Math.max(a, 1); t <= b; t++) {
            const x = x0 + (t - a) * step;
            for (let i = 0; i < n; i++) if (src.commanded(t, i)) {
              ctx.fillStyle = src.failed(t, i) ? "#000000" : c.command_color;
              ctx.fillRect(x - 1, 1 + rows[i] * h, 2, h);
            }
          }
        }
      } else {  // more steps than pixels: each column blends the fraction of its steps attached
        const img = ctx.getImageData(x0, 0, Math.floor(W), this.H);
        const att = hex(c.attached_color), sw = hex(c.swing_color);
        for (let px = 0; px < img.width; px++) {
          const t0 = a + Math.floor(px * cols / img.width), t1 = Math.max(t0 + 1, a + Math.floor((px + 1) * cols / img.width));
          for (let i = 0; i < n; i++) {
            let k = 0;
            for (let t = t0; t < t1; t++) k += 1 - src.mode(t, i);
            const f = k / (t1 - t0);
            const y0 = 1 + rows[i] * h;
            for (let y = Math.ceil(y0 + h * 0.15); y < y0 + h * 0.85; y++) {
              const o = (y * img.width + px) * 4;
              for (let ch = 0; ch < 3; ch++) img.data[o + ch] = Math.round(f * att[ch] + (1 - f) * sw[ch]);
              img.data[o + 3] = 255;
            }
          }
        }
        ctx.putImageData(img, x0, 0);
      }
    }
    setCursor(k) {
      this.cursor = k;
      const T = this.src.steps(), ctx = this.canvas.getContext("2d");
      ctx.clearRect(0, 0, this.W, this.H);
      ctx.drawImage(this.off, 0, 0);
      const x = this.gutter + (k + 0.5) * this.perStep;
      ctx.fillStyle = "rgba(0,0,0,0.75)";
      ctx.fillRect(Math.round(x) - 1, 0, 2, this.H);
      if (this.needDetail) {
        const a = Math.max(0, Math.min(k - this.window, T - 2 * this.window)), b = Math.min(T, a + 2 * this.window);
        this.detailRange = [a, b];
        const d = this.detail.getContext("2d");
        this._draw(d, a, b, false);
        const step = this.plotW / (b - a + 1);
        d.fillStyle = "rgba(0,0,0,0.75)";
        d.fillRect(Math.round(this.gutter + (k - a + 0.5) * step) - 1, 0, 2, this.H);
      }
    }
    _click(ev, detail) {
      const rect = (detail ? this.detail : this.canvas).getBoundingClientRect();
      const x = ev.clientX - rect.left - this.gutter;
      let k;
      if (detail) { const [a, b] = this.detailRange; k = a + Math.floor(x / (this.plotW / (b - a + 1))); }
      else k = Math.floor(x / this.perStep);
      k = Math.max(0, Math.min(this.src.steps(), k));
      if (this.onJump) this.onJump(k);
    }
  }

  function hex(s) { return [1, 3, 5].map(o => parseInt(s.slice(o, o + 2), 16)); }

  window.WalkerCell = {Run: Run, Bits: Bits, CellView: CellView, GaitDiagram: GaitDiagram, html: html,
                       b64bytes: b64bytes, f64: f64, niceNumber: niceNumber, esc: esc};
})();
