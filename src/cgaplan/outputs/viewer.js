// The 3D view of cgaplan's HTML reports, inlined into each page by cgaplan.outputs.report
// (the page must work offline).  A small canvas renderer of the JSON in the page's script
// element with id "cgaplan-data": one viewer per element of class "view" whose data-view
// attribute names a view there.  It animates the arm along the motion with the obstacles
// (spheres; other shapes as outlines), the desired path (dashed) and the traced tool path; drag to rotate, wheel to
// zoom, double-click to reset.  Each view counts its drawn frames in data-frames, which
// tests/test_report_browser.py reads.
(function () {
  "use strict";
  var DATA = JSON.parse(document.getElementById("cgaplan-data").textContent);
  var BG = "#fafafa";

  function Viewer(root, v) {
    var canvas = root.querySelector("canvas");
    var ctx = canvas.getContext("2d");
    var slider = root.querySelector("input[type=range]");
    var button = root.querySelector("button");
    var label = root.querySelector(".knot");
    var nK = v.chain.length;
    var dpr = window.devicePixelRatio || 1;
    var W = canvas.width, H = canvas.height;
    canvas.style.width = W + "px"; canvas.style.height = H + "px";
    canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);

    // the scene's bounding box: every chain point, the path and the spheres
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    function grow(p, r) {
      for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k] - r); hi[k] = Math.max(hi[k], p[k] + r); }
    }
    v.chain.forEach(function (pts) { pts.forEach(function (p) { grow(p, 0); }); });
    v.desired.forEach(function (p) { grow(p, 0); });
    v.obstacles.forEach(function (o) { grow(o.c, o.r); });
    var shapes = v.shapes || [];
    // planes are squares sized to the rest of the scene: they do not grow it
    shapes.forEach(function (s) { if (s.kind !== "plane") { s.line.forEach(function (p) { grow(p, 0); }); } });
    var SHAPE_COLOR = { box: "#8c564b", cylinder: "#9467bd", capsule: "#e377c2", plane: "#7f7f7f", mesh: "#bcbd22" };
    var ARM_COLOR = { clear: "#2c5d8f", close: "#ff9f1c", collision: "#d62728" };
    var links = v.links || v.chain[0].slice(1).map(function (_, j) { return [j, j + 1]; });
    var closest = 0;  // the knot of least clearance
    (v.clearance || []).forEach(function (c, k) {
      if (c !== null && (v.clearance[closest] === null || c < v.clearance[closest])) { closest = k; }
    });
    var centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
    var radius = Math.max(1e-3, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
    var floorZ = v.planar ? 0 : lo[2];

    var HOME = v.planar ? { yaw: 0, pitch: Math.PI / 2 - 1e-4 } : { yaw: -0.9, pitch: 0.45 };
    var yaw = HOME.yaw, pitch = HOME.pitch, zoom = 1;
    var knot = 0, playing = true, last = 0, hold = 0, dirty = true;
    root.dataset.frames = "0";

    // world -> screen: yaw about z, then a camera raised by pitch, mild perspective
    function project(p) {
      var x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
      var cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
      var x1 = cy * x - sy * y, y1 = sy * x + cy * y;
      var u = x1, w = y1 * sp + z * cp, depth = y1 * cp - z * sp;
      var dist = 4 * radius, s = dist / (dist + depth);
      var scale = zoom * 0.6 * Math.min(W, H) / radius;
      return { x: W / 2 + u * scale * s, y: H / 2 - w * scale * s, depth: depth, s: scale * s };
    }

    function polyline(points, n, style, width, dash) {
      if (n < 2) { return; }
      ctx.beginPath();
      for (var i = 0; i < n; i++) {
        var q = project(points[i]);
        if (i === 0) { ctx.moveTo(q.x, q.y); } else { ctx.lineTo(q.x, q.y); }
      }
      ctx.strokeStyle = style; ctx.lineWidth = width; ctx.setLineDash(dash || []); ctx.stroke();
      ctx.setLineDash([]);
    }

    function grid() {
      var step = Math.pow(10, Math.floor(Math.log10(radius)));
      if (radius / step < 3) { step /= 2; }
      var n = Math.ceil(1.2 * radius / step);
      var gx = Math.round(centre[0] / step) * step, gy = Math.round(centre[1] / step) * step;
      ctx.lineWidth = 1; ctx.strokeStyle = "#e2e2e2";
      for (var i = -n; i <= n; i++) {
        var a = project([gx + i * step, gy - n * step, floorZ]), b = project([gx + i * step, gy + n * step, floorZ]);
        var c = project([gx - n * step, gy + i * step, floorZ]), d = project([gx + n * step, gy + i * step, floorZ]);
        ctx.beginPath(); ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y); ctx.moveTo(c.x, c.y); ctx.lineTo(d.x, d.y);
        ctx.stroke();
      }
      var o = [0, 0, 0], L = 0.25 * radius;
      [["x", [L, 0, 0], "#d62728"], ["y", [0, L, 0], "#2ca02c"], ["z", [0, 0, L], "#1f77b4"]].forEach(function (t) {
        if (v.planar && t[0] === "z") { return; }
        var p = project(o), q = project(t[1]);
        ctx.beginPath(); ctx.moveTo(p.x, p.y); ctx.lineTo(q.x, q.y);
        ctx.strokeStyle = t[2]; ctx.lineWidth = 2; ctx.stroke();
        ctx.fillStyle = t[2]; ctx.font = "12px sans-serif"; ctx.fillText(t[0], q.x + 3, q.y - 3);
      });
    }

    // the legend: what each colour is
    function legend() {
      var rows = [["arm", ARM_COLOR.clear], ["arm, closer than the safety distance", ARM_COLOR.close],
                  ["arm, colliding", ARM_COLOR.collision], ["desired path (dashed)", "#333"],
                  ["traced tool path", "#ff7f0e"], ["closest pose", "#d62728"]];
      if (v.obstacles.length) { rows.push(["sphere", "#c0392b"]); }
      Object.keys(SHAPE_COLOR).forEach(function (k) {
        if (shapes.some(function (s) { return s.kind === k; })) { rows.push([k, SHAPE_COLOR[k]]); }
      });
      ctx.font = "11px sans-serif";
      rows.forEach(function (r, i) {
        var y = 14 + 14 * i;
        ctx.fillStyle = r[1]; ctx.fillRect(W - 190, y - 8, 10, 10);
        ctx.fillStyle = "#333"; ctx.fillText(r[0], W - 175, y + 1);
      });
    }

    // a scale bar of a round length, at the scene's centre depth
    function scaleBar() {
      var pxPerM = zoom * 0.6 * Math.min(W, H) / radius;
      var len = Math.pow(10, Math.floor(Math.log10(120 / pxPerM)));
      [5, 2, 1].some(function (f) { if (f * len * pxPerM <= 120) { len *= f; return true; } return false; });
      var px = len * pxPerM, x = W - 20 - px, y = H - 16;
      ctx.fillStyle = "#333"; ctx.fillRect(x, y, px, 3);
      ctx.font = "11px sans-serif"; ctx.fillText((len >= 1 ? len.toFixed(0) + " m" : (len * 1000).toFixed(0) + " mm"), x, y - 4);
    }

    function draw() {
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.fillStyle = BG; ctx.fillRect(0, 0, W, H);
      grid();
      shapes.forEach(function (s) { polyline(s.line, s.line.length, SHAPE_COLOR[s.kind] || "#555", 1.5); });
      polyline(v.desired, v.desired.length, "#333", 1.5, [6, 4]);
      var traced = v.chain.map(function (pts) { return pts[pts.length - 1]; });
      polyline(traced, knot + 1, "#ff7f0e", 2.5);
      // painter's algorithm: spheres and links, far to near
      var items = [];
      v.obstacles.forEach(function (o) {
        var q = project(o.c);
        items.push({ depth: q.depth, paint: function () {
          var r = Math.max(1, o.r * q.s);
          var g = ctx.createRadialGradient(q.x - 0.35 * r, q.y - 0.35 * r, 0.1 * r, q.x, q.y, r);
          g.addColorStop(0, "#ffb3b3"); g.addColorStop(1, "#c0392b");
          ctx.beginPath(); ctx.arc(q.x, q.y, r, 0, 2 * Math.PI); ctx.fillStyle = g; ctx.globalAlpha = 0.85;
          ctx.fill(); ctx.globalAlpha = 1;
        } });
      });
      var pts = v.chain[knot];
      var c = v.clearance ? v.clearance[knot] : null;  // null: no obstacle
      var state = c === null ? "clear" : (c <= 0 ? "collision" : (c < v.safety_m ? "close" : "clear"));
      var armColor = ARM_COLOR[state];
      links.forEach(function (ends, j) {
        (function (a, b, rl) {
          var pa = project(a), pb = project(b);
          items.push({ depth: (pa.depth + pb.depth) / 2, paint: function () {
            ctx.beginPath(); ctx.moveTo(pa.x, pa.y); ctx.lineTo(pb.x, pb.y);
            ctx.strokeStyle = armColor; ctx.lineCap = "round";
            ctx.lineWidth = Math.max(5, 2 * rl * (pa.s + pb.s) / 2); ctx.stroke();
            [pa, pb].forEach(function (q) {
              ctx.beginPath(); ctx.arc(q.x, q.y, 4, 0, 2 * Math.PI); ctx.fillStyle = "#17324d"; ctx.fill();
            });
          } });
        })(pts[ends[0]], pts[ends[1]], v.link_radius[Math.min(j, v.link_radius.length - 1)] || 0);
      });
      items.sort(function (a, b) { return b.depth - a.depth; });
      items.forEach(function (it) { it.paint(); });
      var e = project(pts[pts.length - 1]);
      ctx.beginPath(); ctx.arc(e.x, e.y, 5, 0, 2 * Math.PI); ctx.fillStyle = "#ff7f0e"; ctx.fill();
      // the closest pose of the whole motion, marked on the traced path
      var qk = project(traced[closest]);
      ctx.fillStyle = "#d62728"; ctx.fillRect(qk.x - 4, qk.y - 4, 8, 8);
      ctx.fillStyle = "#333"; ctx.font = "13px sans-serif";
      ctx.fillText(v.title, 10, 18);
      if (state !== "clear") {
        ctx.fillStyle = ARM_COLOR[state]; ctx.font = "bold 12px sans-serif";
        ctx.fillText(state === "collision" ? "collision at this pose" : "closer than the safety distance", 10, 36);
      }
      legend();
      scaleBar();
      ctx.fillStyle = "#777"; ctx.font = "11px sans-serif";
      ctx.fillStyle = "#777"; ctx.font = "11px sans-serif";
      ctx.fillText("drag: rotate   wheel: zoom   double-click: reset", 10, H - 10);
      label.textContent = "path point " + (knot + 1) + " / " + nK;
      slider.value = String(knot);
      root.dataset.frames = String(Number(root.dataset.frames) + 1);
    }

    function tick(t) {
      if (playing && t - last > 40) {
        last = t;
        if (knot === nK - 1) {
          if (++hold > 25) { hold = 0; knot = 0; dirty = true; }
        } else { knot += 1; dirty = true; }
      }
      if (dirty) { dirty = false; draw(); }
      window.requestAnimationFrame(tick);
    }

    var drag = null;
    canvas.addEventListener("pointerdown", function (ev) {
      drag = { x: ev.clientX, y: ev.clientY }; canvas.setPointerCapture(ev.pointerId); canvas.style.cursor = "grabbing";
    });
    canvas.addEventListener("pointermove", function (ev) {
      if (!drag) { return; }
      yaw += (ev.clientX - drag.x) * 0.01;
      pitch = Math.max(-Math.PI / 2 + 1e-4, Math.min(Math.PI / 2 - 1e-4, pitch + (ev.clientY - drag.y) * 0.01));
      drag = { x: ev.clientX, y: ev.clientY }; dirty = true;
    });
    function release() { drag = null; canvas.style.cursor = "grab"; }
    canvas.addEventListener("pointerup", release);
    canvas.addEventListener("pointercancel", release);
    canvas.addEventListener("wheel", function (ev) {
      ev.preventDefault(); zoom = Math.max(0.2, Math.min(8, zoom * Math.exp(-ev.deltaY * 0.001))); dirty = true;
    }, { passive: false });
    canvas.addEventListener("dblclick", function () { yaw = HOME.yaw; pitch = HOME.pitch; zoom = 1; dirty = true; });
    slider.max = String(nK - 1);
    slider.addEventListener("input", function () { playing = false; button.textContent = "play"; knot = Number(slider.value); dirty = true; });
    button.addEventListener("click", function () { playing = !playing; button.textContent = playing ? "pause" : "play"; });
    draw();
    window.requestAnimationFrame(tick);
  }

  document.querySelectorAll(".view[data-view]").forEach(function (root) {
    var v = DATA.views[root.dataset.view];
    if (v) { Viewer(root, v); }
  });
})();
