// The interactive charts of hac's report.html (issue 21). Each scenario's section holds its
// figure data, as src/chart.rs encodes it (per curve: 500 buckets of min/max in time order,
// 16-bit codes per segment of 50 buckets, base64); this decodes it and draws every panel with
// uPlot (vendored: assets/uplot, uPlot 1.6.32, MIT licence, from the npm registry).
//
// Per panel: drag to zoom a time range, the wheel to zoom about the cursor, shift+drag to pan,
// double-click for the whole run; the panels of a scenario share the time range and the cursor.
// The legend reads the values under the cursor; a click on a legend entry hides the signal.
// Compared scenarios (`compare = [...]` in the spec, or an adaptive run's baseline twin) are
// drawn on the same axes.
//
// `window.hac` is the report's API for tests and users: `charts` (every drawn uPlot, with its
// scenario and panel), `figs()` (the figure data by scenario), `decode` (a curve's values),
// `ready` (once all are drawn), `ms` (how long drawing took) and `loaded` (the time from
// navigation start to the last chart drawn), both in ms.
"use strict";
var hac = (function () {
  var TOP = 65534, GAP = 65535;
  var MAIN = "#1f5fd6", OVER = "#d62728";
  var OTHERS = ["#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
  var figs = {};
  var order = [];
  var api = {
    charts: [], ready: false, ms: null, add: add, draw: draw, decode: decode,
    figs: function () { return figs; }
  };

  function add(d) {
    figs[d.name] = d;
    order.push(d.name);
  }

  // The inverse of chart::quantise, in the same arithmetic.
  function decode(c, seg) {
    var bin = atob(c.q), n = bin.length >> 1, out = new Array(n);
    for (var i = 0; i < n; i++) {
      var code = bin.charCodeAt(2 * i) | (bin.charCodeAt(2 * i + 1) << 8);
      if (code === GAP) {
        out[i] = null;
      } else {
        var s = c.seg[Math.floor(i / (2 * seg))];
        out[i] = s[0] + (s[1] - s[0]) * (code / TOP);
      }
    }
    return out;
  }

  // The bucket grid: a bucket's two values at its first and third quarter.
  function grid(d) {
    if (d.x) return d.x;
    var w = (d.t1 - d.t0) / d.n, x = new Array(2 * d.n);
    for (var i = 0; i < d.n; i++) {
      x[2 * i] = d.t0 + (i + 0.25) * w;
      x[2 * i + 1] = d.t0 + (i + 0.75) * w;
    }
    d.x = x;
    return x;
  }

  function curve(d, name) {
    d.ys = d.ys || {};
    if (!(name in d.ys)) d.ys[name] = d.curves[name] ? decode(d.curves[name], d.seg) : null;
    return d.ys[name];
  }

  // Series of several grids on one x: the union of the grids, null where a series has no point.
  function align(sets) {
    if (sets.length === 1) return [sets[0].x].concat(sets[0].ys);
    var all = [];
    sets.forEach(function (s) { all = all.concat(s.x); });
    all.sort(function (a, b) { return a - b; });
    var x = [], at = new Map();
    all.forEach(function (v) {
      if (!at.has(v)) { at.set(v, x.length); x.push(v); }
    });
    var out = [x];
    sets.forEach(function (s) {
      s.ys.forEach(function (y) {
        var col = new Array(x.length).fill(null);
        for (var i = 0; i < y.length; i++) col[at.get(s.x[i])] = y[i];
        out.push(col);
      });
    });
    return out;
  }

  // A legend value: 5 significant digits, a dash for no point.
  function value(u, v) {
    if (v == null) return "\u2014";
    var a = Math.abs(v);
    return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(3) : v.toPrecision(5);
  }

  // The limiter's set shaded and the events as dashed lines, under the curves.
  function underlay(band, events) {
    return function (u) {
      var ctx = u.ctx, b = u.bbox;
      ctx.save();
      ctx.beginPath();
      ctx.rect(b.left, b.top, b.width, b.height);
      ctx.clip();
      if (band) {
        ctx.fillStyle = "rgba(255,200,120,0.35)";
        [1, -1].forEach(function (s) {
          var y1 = u.valToPos(band[0] + s * band[1], "y", true);
          var y2 = u.valToPos(band[0] + s * band[2], "y", true);
          ctx.fillRect(b.left, Math.min(y1, y2), b.width, Math.abs(y2 - y1));
        });
      }
      ctx.strokeStyle = "#888";
      ctx.lineWidth = 1;
      ctx.setLineDash([4, 4]);
      events.forEach(function (e) {
        var x = u.valToPos(e[0], "x", true);
        ctx.beginPath();
        ctx.moveTo(x, b.top);
        ctx.lineTo(x, b.top + b.height);
        ctx.stroke();
      });
      ctx.restore();
    };
  }

  // Wheel zoom about the cursor and shift+drag pan, within the run's span.
  function interaction(group) {
    function clampTo(lo, hi) {
      var f = group.full;
      if (hi - lo >= f[1] - f[0]) return [f[0], f[1]];
      if (lo < f[0]) { hi += f[0] - lo; lo = f[0]; }
      if (hi > f[1]) { lo -= hi - f[1]; hi = f[1]; }
      return [lo, hi];
    }
    return function (u) {
      var over = u.over;
      over.addEventListener("wheel", function (e) {
        e.preventDefault();
        var r = over.getBoundingClientRect();
        var t = u.posToVal(e.clientX - r.left, "x");
        var lo = u.scales.x.min, hi = u.scales.x.max, k = e.deltaY < 0 ? 0.8 : 1.25;
        var s = clampTo(t - (t - lo) * k, t + (hi - t) * k);
        u.setScale("x", { min: s[0], max: s[1] });
      }, { passive: false });
      u.root.addEventListener("mousedown", function (e) {
        if (!e.shiftKey || !over.contains(e.target)) return;
        e.stopPropagation();
        e.preventDefault();
        var x0 = e.clientX, lo = u.scales.x.min, hi = u.scales.x.max;
        var per = (hi - lo) / Math.max(over.clientWidth, 1);
        function move(m) {
          var d = (x0 - m.clientX) * per, s = clampTo(lo + d, hi + d);
          u.setScale("x", { min: s[0], max: s[1] });
        }
        function up() {
          document.removeEventListener("mousemove", move);
          document.removeEventListener("mouseup", up);
        }
        document.addEventListener("mousemove", move);
        document.addEventListener("mouseup", up);
      }, true);
    };
  }

  // One panel's uPlot options and data: the signal, its overlays, the compared scenarios'.
  function panel(d, p, group, width) {
    var sets = [{ x: grid(d), ys: [curve(d, p.main)].concat(p.over.map(function (o) { return curve(d, o); })) }];
    var series = [
      { label: "t [s]", value: function (u, v) { return v == null ? "\u2014" : v.toFixed(3); } },
      { label: p.label, stroke: MAIN, width: 1.5, spanGaps: true, value: value }
    ];
    p.over.forEach(function (o) {
      series.push({ label: o, stroke: OVER, width: 1.5, dash: [8, 5], spanGaps: true, value: value });
    });
    d.compare.forEach(function (other, i) {
      var od = figs[other], y = od && curve(od, p.main);
      if (!y) return;
      sets.push({ x: grid(od), ys: [y] });
      series.push({ label: p.main + " (" + other + ")", stroke: OTHERS[i % OTHERS.length], width: 1.2, spanGaps: true, value: value });
    });
    var band = p.band;
    var opts = {
      width: width,
      height: 190,
      title: p.label,
      series: series,
      cursor: { sync: { key: group.key }, drag: { x: true, y: false } },
      scales: {
        x: { time: false },
        y: {
          range: function (u, lo, hi) {
            if (band) {
              lo = lo == null ? band[0] - band[2] : Math.min(lo, band[0] - band[2]);
              hi = hi == null ? band[0] + band[2] : Math.max(hi, band[0] + band[2]);
            }
            if (lo == null || hi == null || !isFinite(lo) || !isFinite(hi)) { lo = -1; hi = 1; }
            var pad = Math.max((hi - lo) * 0.08, 1e-9 * Math.max(Math.abs(hi), 1), 1e-12);
            return [lo - pad, hi + pad];
          }
        }
      },
      axes: [{ label: "t [s]" }, { size: 70 }],
      hooks: {
        drawAxes: [underlay(band, d.events)],
        ready: [interaction(group)],
        setScale: [function (u, key) {
          if (key !== "x" || group.busy) return;
          group.busy = true;
          group.charts.forEach(function (o) {
            if (o !== u) o.setScale("x", { min: u.scales.x.min, max: u.scales.x.max });
          });
          group.busy = false;
        }]
      }
    };
    return { opts: opts, data: align(sets) };
  }

  // Every scenario's panels, into its `fig-NAME` box.
  function draw() {
    var start = performance.now();
    order.forEach(function (name) {
      var d = figs[name], box = document.getElementById("fig-" + name);
      if (!box) return;
      var t1 = d.t1 > d.t0 ? d.t1 : d.t0 + 1;
      var group = { key: "sc-" + name, charts: [], busy: false, full: [d.t0, t1] };
      d.compare.forEach(function (o) {
        if (figs[o]) group.full[1] = Math.max(group.full[1], figs[o].t1);
      });
      var cols = d.panels.length > 4 ? 2 : 1;
      var width = Math.floor(Math.max(box.clientWidth, 600) / cols) - 10;
      d.panels.forEach(function (p, i) {
        var cell = document.createElement("div");
        cell.className = "panel";
        box.appendChild(cell);
        var made = panel(d, p, group, width);
        var u = new uPlot(made.opts, made.data, cell);
        group.charts.push(u);
        api.charts.push({ scenario: name, panel: i, label: p.label, u: u });
      });
    });
    api.ms = performance.now() - start;
    // From the start of navigation (performance's time origin) to every chart drawn.
    api.loaded = performance.now();
    api.ready = true;
  }

  document.addEventListener("DOMContentLoaded", draw);
  return api;
})();
