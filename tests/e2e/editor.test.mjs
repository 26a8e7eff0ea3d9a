// End-to-end test of the browser editor: the real `flyknot serve` over a copy of the example
// designs on an ephemeral port, driven in Debian's headless Chromium with playwright-core.
//
// It checks what a person sees and does: the editor loads, the rope and the bars are drawn in
// their colours (screenshot pixels), a link length typed into the inspector reaches the
// server's saved design, a second page sees the new sag, dragging a bar by its end moves that
// end in the server's design, and dragging a knot moves it in the server's design. It also
// measures the figures the issue asks for: wasm size gzipped, time to first frame, the time
// to first frame and CPU per frame (layout alone, and layout and painting) of a generated
// design while orbiting, and the drag-to-frame latency of generated designs (p95, with its
// parts and the frame interval while dragging).
//
// Environment: FLYKNOT_BIN (the flyknot binary), GRID_DESIGN and SMALL_GRID_DESIGN (generated
// design JSON files, to measure; scripts/test makes them of 1 000 and 200 knots), CHROMIUM
// (default /usr/bin/chromium).

import { chromium } from "playwright-core";
import { spawn } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
const target = process.env.CARGO_TARGET_DIR || path.join(os.homedir(), ".cache/flyknot/target");
const bin = process.env.FLYKNOT_BIN || path.join(target, "debug/flyknot");
const DESIGN = "munter-hitch-experiment";
const NEW_LENGTH = 6.2;
const FLAGS = [
  "--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
  "--disable-component-update", "--disable-sync",
];

let failures = 0;
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures += 1;
}

/** The `q` quantile of `xs` (nearest rank), rounded to the millisecond; null when empty. */
function quantile(xs, q) {
  if (xs.length === 0) return null;
  const v = [...xs].sort((a, b) => a - b);
  return Math.round(v[Math.min(v.length - 1, Math.max(0, Math.ceil(q * v.length) - 1))]);
}

/** The figures of a drag's latencies (the editor's samples): p95 of the whole way, medians
 * of its parts. */
function dragSummary({ samples, interval }) {
  return {
    frame_interval_ms: Math.round(interval),
    edits: samples.length,
    p95_ms: quantile(samples.map((s) => s.total_ms), 0.95),
    median_ms: quantile(samples.map((s) => s.total_ms), 0.5),
    median_waited_ms: quantile(samples.map((s) => s.waited_ms), 0.5),
    median_answered_ms: quantile(samples.map((s) => s.answered_ms), 0.5),
  };
}

/**
 * Drags a knot of design `id` open in `page` along its bar and returns the drag-to-frame
 * latencies the editor measured (ms): from each move an edit carries to the frame after the
 * one that drew the server's answer, and the frame interval while dragging. Checks that the drag moved the knot in the server's
 * design.
 */
async function dragFigures(page, id) {
  const before = await (await fetch(`${base}/api/designs/${id}`)).json();
  const p = await probe(page);
  const w = page.viewportSize();
  // A knot well inside the view, dragged towards the end of its bar on the screen (most of
  // the way: egui starts the drag once the button is held or the pointer moved enough).
  const onBar = Object.fromEntries(before.knots.map((k) => [k.id, k.bar]));
  const inView = (q) => q && q[0] > 100 && q[0] < w.width - 100 && q[1] > 100 && q[1] < w.height - 100;
  const pick = Object.entries(p.knot_at).find(([k, at]) => {
    const end = p.bar_end[onBar[k]];
    return inView(at) && inView(end) && Math.hypot(end[0] - at[0], end[1] - at[1]) > 1;
  });
  if (!pick) {
    const n = Object.keys(p.knot_at || {}).length;
    throw new Error(`no knot of ${id} to drag in view (${n} knots drawn, view ${w.width}x${w.height})`);
  }
  const [knot, at] = pick;
  const end = p.bar_end[onBar[knot]];
  const len = Math.hypot(end[0] - at[0], end[1] - at[1]);
  const dir = [(end[0] - at[0]) / len, (end[1] - at[1]) / len];
  await page.mouse.move(at[0], at[1]);
  await page.waitForTimeout(1000);
  await page.mouse.down();
  // Back and forth along the bar for six seconds or more, ending at the far end: a framed
  // thousand-knot design draws its bars a few pixels long, so one pass gives two edits, and
  // a p95 of two is just the larger. Each pass crosses the pixels again.
  const steps = 220;
  const reach = Math.min(40, 0.9 * len);
  for (let i = 1; i <= steps; i += 1) {
    const d = (reach * (1 - Math.cos((Math.PI * i) / 20))) / 2;
    await page.mouse.move(at[0] + dir[0] * d, at[1] + dir[1] * d);
    await page.waitForTimeout(30);
  }
  const interval = (await probe(page)).frame_interval_ms;
  await page.mouse.up();
  // The last place goes once the edit in flight is answered; wait for its frame.
  let last = -1;
  let q = await probe(page);
  for (let i = 0; i < 100 && q.drag_latency.length !== last; i += 1) {
    last = q.drag_latency.length;
    await page.waitForTimeout(1500);
    q = await probe(page);
  }
  const after = await (await fetch(`${base}/api/designs/${id}`)).json();
  const was = before.knots.find((k) => k.id === knot).at_m;
  const now = after.knots.find((k) => k.id === knot).at_m;
  check(now !== was, `dragging knot ${knot} of ${id} moved it on the server: ${was} -> ${now} m`);
  check(q.drag_latency.length > 1, `the drag of ${id} was measured (${q.drag_latency.length} edits)`);
  return { samples: q.drag_latency, interval };
}

/** Starts the server over a fresh copy of the designs; resolves with its base URL. */
function serve(dir) {
  const child = spawn(bin, ["serve", dir, "--addr", "127.0.0.1:0"], {
    cwd: root,
    stdio: ["ignore", "pipe", "pipe"],
    env: { ...process.env, RUST_LOG: "warn" },
  });
  child.stderr.on("data", (d) => process.stderr.write(d));
  return new Promise((resolve, reject) => {
    let out = "";
    child.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/listening on (http:\/\/\S+?)\/?\s/);
      if (m) resolve({ child, base: m[1] });
    });
    child.on("exit", (code) => reject(new Error(`flyknot serve exited with ${code}`)));
  });
}

async function probe(page) {
  return page.evaluate(() => (window.flyknotProbe ? window.flyknotProbe() : {}));
}

async function waitFor(page, what, pred, timeout = 20000) {
  const start = Date.now();
  for (;;) {
    const p = await probe(page);
    if (pred(p)) return p;
    if (Date.now() - start > timeout) {
      throw new Error(`timed out waiting for ${what}; last probe: ${JSON.stringify(p).slice(0, 600)}`);
    }
    await page.waitForTimeout(50);
  }
}

/** The RGB pixels of a 5x5 square around (x, y) of a PNG, decoded by the browser itself. */
async function pixels(decoder, png, x, y) {
  return decoder.evaluate(
    async ({ b64, x, y }) => {
      const img = new Image();
      img.src = `data:image/png;base64,${b64}`;
      await img.decode();
      const c = document.createElement("canvas");
      c.width = img.width;
      c.height = img.height;
      const ctx = c.getContext("2d");
      ctx.drawImage(img, 0, 0);
      const d = ctx.getImageData(Math.round(x) - 2, Math.round(y) - 2, 5, 5).data;
      const out = [];
      for (let i = 0; i < d.length; i += 4) out.push([d[i], d[i + 1], d[i + 2]]);
      return out;
    },
    { b64: png.toString("base64"), x, y },
  );
}

/** Whether some pixel is `want` shaded by the renderer's lighting (50-100 %). */
function shaded(px, want) {
  return px.some((p) => {
    for (let s = 0.5; s <= 1.0001; s += 0.01) {
      if ([0, 1, 2].every((k) => Math.abs(p[k] - want[k] * s) <= 16)) return true;
    }
    return false;
  });
}

const dir = fs.mkdtempSync(path.join(os.tmpdir(), "flyknot-e2e-"));
const designs = path.join(dir, "designs");
fs.mkdirSync(designs);
for (const f of fs.readdirSync(path.join(root, "designs"))) {
  if (f.endsWith(".json")) fs.copyFileSync(path.join(root, "designs", f), path.join(designs, f));
}
if (process.env.GRID_DESIGN) fs.copyFileSync(process.env.GRID_DESIGN, path.join(designs, "grid.json"));
if (process.env.SMALL_GRID_DESIGN) {
  fs.copyFileSync(process.env.SMALL_GRID_DESIGN, path.join(designs, "grid-small.json"));
}

const { child, base } = await serve(designs);
const context = await chromium.launchPersistentContext(path.join(dir, "profile"), {
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: FLAGS,
  viewport: { width: 1280, height: 800 },
});
const figures = {};
try {
  const page = context.pages()[0] || (await context.newPage());
  page.on("pageerror", (e) => console.error("page error:", e.message));
  await page.goto(`${base}/?design=${DESIGN}`);
  let p = await waitFor(page, "the scene drawn", (p) => p.scenes > 0 && Object.keys(p.rope_mid || {}).length > 0);
  figures.adapter = p.adapter;
  figures.first_frame_ms = Math.round(p.first_scene_frame_ms);
  figures.mesh_detail = p.mesh_detail;
  figures.wasm_ready_ms = Math.round(p.wasm_ready_ms);
  figures.app_created_ms = Math.round(p.app_created_ms);
  figures.first_scene_ms = Math.round(p.first_scene_ms);
  figures.first_frames_ms = p.first_frames_ms.map(Math.round);
  check(p.connection === "Open", `connected (${p.connection})`);
  // Let the layout settle (panels take their sizes in the first frames), then read where
  // things are drawn.
  let settled = JSON.stringify(p.rope_mid);
  for (let i = 0; i < 40; i += 1) {
    await page.waitForTimeout(100);
    p = await probe(page);
    if (JSON.stringify(p.rope_mid) === settled) break;
    settled = JSON.stringify(p.rope_mid);
  }

  // Pixels: the rope in its tension colour (as the legend maps it), bars grey.
  const decoder = await context.newPage();
  const shot = await page.screenshot();
  if (process.env.E2E_SCREENSHOT) fs.writeFileSync(process.env.E2E_SCREENSHOT, shot);
  const [linkId, rope] = Object.entries(p.rope_mid)[0];
  const want = p.links.find((l) => l.id === linkId).mid_color;
  check(shaded(await pixels(decoder, shot, rope[0], rope[1]), want), `rope ${linkId} drawn in its tension colour ${want} at ${rope}`);
  for (const [id, at] of Object.entries(p.bar_mid)) {
    check(shaded(await pixels(decoder, shot, at[0], at[1]), p.bar_color), `bar ${id} drawn grey at ${at}`);
  }
  const oldSag = p.links[0].sag_m;

  // Select the rope by clicking it, type a new length into the inspector, press Enter.
  await page.mouse.click(rope[0], rope[1]);
  p = await waitFor(page, "the link selected", (p) => p.length_field);
  const [x0, y0, x1, y1] = p.length_field;
  await page.mouse.click((x0 + x1) / 2, (y0 + y1) / 2);
  await page.keyboard.press("Control+A");
  await page.keyboard.type(String(NEW_LENGTH));
  await page.keyboard.press("Enter");
  const before = p.revision;
  p = await waitFor(page, "the new revision", (p) => p.revision !== before && Math.abs(p.links[0].length_m - NEW_LENGTH) < 1e-4);
  const newSag = p.links[0].sag_m;
  check(newSag > oldSag, `the longer rope sags more, as the server says: ${oldSag.toFixed(4)} m -> ${newSag.toFixed(4)} m`);

  const saved = await (await fetch(`${base}/api/designs/${DESIGN}`)).json();
  check(saved.ropes[0].links[0].length_m === NEW_LENGTH, `the server's design has length ${saved.ropes[0].links[0].length_m}`);
  const onDisk = JSON.parse(fs.readFileSync(path.join(designs, `${DESIGN}.json`), "utf8"));
  check(onDisk.ropes[0].links[0].length_m === NEW_LENGTH, "the design file on disk changed");

  // A second page sees the new sag, and both see each other.
  const second = await context.newPage();
  await second.goto(`${base}/?design=${DESIGN}`);
  const q = await waitFor(second, "the second page's scene", (q) => q.scenes > 0 && q.viewers >= 2);
  check(Math.abs(q.links[0].sag_m - newSag) < 1e-6, `the second page shows sag ${q.links[0].sag_m.toFixed(4)} m`);
  p = await waitFor(page, "presence of the second page", (p) => p.viewers >= 2);
  check(p.viewers === 2, "presence shows two viewers");
  await second.close();

  // Drag a bar by its `to` end, outwards along the bar on the screen: the end goes to the
  // server as it moves (MoveBar, a live preview), the server's design ends with that end
  // moved, and the other end exactly as it was (sent back as the design's own decimals).
  {
    p = await probe(page);
    const was = await (await fetch(`${base}/api/designs/${DESIGN}`)).json();
    const w = page.viewportSize();
    const inView = (q) => q && q[0] > 60 && q[0] < w.width - 320 && q[1] > 60 && q[1] < w.height - 60;
    const bar = was.bars.find((b) => inView(p.bar_end[b.id]) && inView(p.bar_mid[b.id]));
    check(bar !== undefined, `a bar's end to drag in view (${JSON.stringify(p.bar_end)})`);
    if (bar) {
      const [end, mid] = [p.bar_end[bar.id], p.bar_mid[bar.id]];
      const len = Math.hypot(end[0] - mid[0], end[1] - mid[1]);
      const dir = [(end[0] - mid[0]) / len, (end[1] - mid[1]) / len];
      // The end is grabbed where the button goes down; the first moves are eased, as a hand
      // starts a drag, then it runs 40 px outwards.
      await page.mouse.move(end[0], end[1]);
      await page.waitForTimeout(500);
      await page.mouse.down();
      await page.waitForTimeout(300);
      for (let i = 1; i <= 20; i += 1) {
        const d = (40 * (1 - Math.cos((Math.PI * i) / 20))) / 2;
        await page.mouse.move(end[0] + dir[0] * d, end[1] + dir[1] * d);
        await page.waitForTimeout(30);
      }
      await page.mouse.up();
      const same = (a, b) => a.every((x, k) => x === b[k]);
      let now = was.bars.find((b) => b.id === bar.id);
      for (let i = 0; i < 100 && same(now.to, bar.to); i += 1) {
        await page.waitForTimeout(200);
        now = (await (await fetch(`${base}/api/designs/${DESIGN}`)).json()).bars.find((b) => b.id === bar.id);
      }
      check(!same(now.to, bar.to), `dragging bar ${bar.id} by its end moved it: ${bar.to} -> ${now.to}`);
      check(same(now.from, bar.from), `its other end stayed at ${bar.from} (${now.from})`);
      const grow = Math.hypot(...now.to.map((x, k) => x - now.from[k])) - Math.hypot(...bar.to.map((x, k) => x - bar.from[k]));
      check(grow > 0, `dragged outwards, the bar got longer by ${grow.toFixed(3)} m`);
    }
  }

  // Figures: wasm size, and the frame time of the generated design while orbiting the camera.
  const gz = path.join(root, "web/dist/flyknot_web_bg.wasm.gz");
  figures.wasm_gzip_bytes = fs.statSync(gz).size;
  figures.wasm_bytes = fs.statSync(path.join(root, "web/dist/flyknot_web_bg.wasm")).size;
  if (process.env.GRID_DESIGN) {
    const big = await context.newPage();
    await big.goto(`${base}/?design=grid`);
    const g = await waitFor(big, "the generated design's scene", (g) => g.scenes > 0 && g.knots > 0, 60000);
    figures.grid_knots = g.knots;
    figures.grid_first_frame_ms = Math.round(g.first_scene_frame_ms);
    figures.grid_wasm_ready_ms = Math.round(g.wasm_ready_ms);
    figures.grid_app_created_ms = Math.round(g.app_created_ms);
    figures.grid_first_scene_ms = Math.round(g.first_scene_ms);
    // The frames that reached the page before the editor started ([ms, bytes]): the scene
    // among them arrived before the wasm did.
    figures.grid_early_frames = g.early_frames;
    // The largest frame's decoding in the editor: [bytes, began_ms, took_ms].
    figures.grid_largest_decode = g.largest_decode;
    // Orbit the camera with the mouse, from the empty sky above the structure, until the
    // probe's figures (medians of the last 30 frames) are all of orbiting frames: every frame
    // redraws the whole view.
    await big.waitForTimeout(500);
    await big.mouse.move(700, 120);
    await big.mouse.down();
    const t0 = Date.now();
    const f0 = (await probe(big)).frames;
    for (let i = 0; Date.now() - t0 < 60000; i += 1) {
      await big.mouse.move(700 + (i % 60), 120);
      await big.waitForTimeout(16);
      if (i % 10 === 0 && (await probe(big)).frames - f0 > 35) break;
    }
    const m = await probe(big);
    await big.mouse.up();
    check(m.selection === null, `orbiting selects nothing (${m.selection})`);
    const fixed = (x) => (x === null || x === undefined ? null : Number(x.toFixed(1)));
    figures.grid_frame_interval_ms = fixed(m.frame_interval_ms);
    figures.grid_frame_cpu_ms = fixed(m.frame_cpu_ms);
    figures.grid_frame_ui_ms = fixed(m.frame_ui_ms);
    figures.grid_mesh_vertices = m.mesh_vertices;
    figures.grid_mesh_detail = m.mesh_detail;
    figures.grid_drag = dragSummary(await dragFigures(big, "grid"));
    await big.close();
  }
  if (process.env.SMALL_GRID_DESIGN) {
    const small = await context.newPage();
    await small.goto(`${base}/?design=grid-small`);
    const g = await waitFor(small, "the small generated design's scene", (g) => g.scenes > 0 && g.knots > 0, 60000);
    figures.small_grid_knots = g.knots;
    await small.waitForTimeout(500);
    figures.small_grid_drag = dragSummary(await dragFigures(small, "grid-small"));
    await small.close();
  }
} catch (e) {
  console.error(e);
  failures += 1;
} finally {
  await context.close();
  child.kill("SIGINT");
  fs.rmSync(dir, { recursive: true, force: true });
}
console.log("figures:", JSON.stringify(figures));
if (failures > 0) {
  console.error(`${failures} check(s) failed`);
  process.exit(1);
}
console.log("the browser test passed");
