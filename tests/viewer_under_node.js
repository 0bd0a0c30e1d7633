// Runs cgaplan's viewer.js under node against a page's own data, with a stand-in for the
// DOM and a canvas that records every call: the script must draw each view once without
// error.  Used by tests/test_report_browser.py where no chromium is installed.
// usage: node viewer_under_node.js VIEWER_JS DATA_JSON VIEW_ID...   prints {"view": calls}
"use strict";
const fs = require("fs");
const [viewerPath, dataPath, ...viewIds] = process.argv.slice(2);
const calls = {};

function context(id) {
  calls[id] = {};
  const count = (name) => () => { calls[id][name] = (calls[id][name] || 0) + 1; };
  return new Proxy({ createRadialGradient: () => ({ addColorStop() {} }) }, {
    get: (target, name) => (name in target ? target[name] : count(name)),
    set: () => true,
  });
}

function view(id) {
  const canvas = { width: 760, height: 540, style: {}, getContext: () => context(id), addEventListener() {},
                   setPointerCapture() {} };
  const input = { value: "0", max: "0", addEventListener() {} };
  const parts = { canvas, "input[type=range]": input, button: { addEventListener() {} }, ".knot": {} };
  return { dataset: { view: id }, querySelector: (sel) => parts[sel] };
}

const roots = viewIds.map(view);
global.window = { devicePixelRatio: 1, requestAnimationFrame() {} };
global.document = {
  getElementById: (id) => (id === "cgaplan-data" ? { textContent: fs.readFileSync(dataPath, "utf8") } : null),
  querySelectorAll: (sel) => (sel === ".view[data-view]" ? roots : []),
};
eval(fs.readFileSync(viewerPath, "utf8"));  // as the page's inline script runs
process.stdout.write(JSON.stringify(Object.fromEntries(roots.map((r) => [r.dataset.view,
  { frames: Number(r.dataset.frames), calls: calls[r.dataset.view] }]))));
