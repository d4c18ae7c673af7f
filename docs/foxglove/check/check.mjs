#!/usr/bin/env node
// Opens a REACH recording (run.mcap) with a Foxglove layout in the real Foxglove Studio 1.48
// (@foxglove/studio-base's web bundle) in headless Chromium, takes screenshots and reports
// what the app says about the data: player problems (the Data source "Problems" tab), the
// topics it loaded, 3D panel settings errors, console errors, and whether each panel drew data.
//
// Usage: node check.mjs [--mcap run/run.mcap] [--layout ../reach-layout.json] [--seek 5]
//                       [--settle 25] [--out shots] [--chromium /usr/bin/chromium]
//                       [--width 1600] [--height 1000]
// Exit status: 0 all checks passed, 1 a check failed, 2 bad usage / could not run.

import { createReadStream, existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, statSync, writeFileSync } from "node:fs";
import { createServer } from "node:http";
import { tmpdir } from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const here = path.dirname(fileURLToPath(import.meta.url));

// ---------------------------------------------------------------- arguments
function parseArgs(argv) {
  const opts = {
    mcap: "run/run.mcap",
    layout: path.resolve(here, "../reach-layout.json"),
    seek: 5,
    settle: 25,
    out: "shots",
    chromium: "/usr/bin/chromium",
    width: 1600,
    height: 1000,
  };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const m = /^--([a-z]+)(?:=(.*))?$/.exec(a);
    if (!m || !(m[1] in opts)) {
      if (a === "--help" || a === "-h") {
        console.log("usage: node check.mjs [--mcap P] [--layout P] [--seek S] [--settle S] [--out DIR] [--chromium P] [--width N] [--height N]");
        process.exit(0);
      }
      console.error(`unknown argument: ${a}`);
      process.exit(2);
    }
    const v = m[2] ?? argv[++i];
    if (v === undefined) {
      console.error(`missing value for --${m[1]}`);
      process.exit(2);
    }
    opts[m[1]] = typeof opts[m[1]] === "number" ? Number(v) : v;
    if (typeof opts[m[1]] === "number" && !Number.isFinite(opts[m[1]])) {
      console.error(`--${m[1]} needs a number, got ${v}`);
      process.exit(2);
    }
  }
  return opts;
}

const opts = parseArgs(process.argv.slice(2));
for (const [k, p] of [["mcap", opts.mcap], ["layout", opts.layout], ["chromium", opts.chromium]]) {
  if (!existsSync(p)) {
    console.error(`--${k}: ${p} does not exist`);
    process.exit(2);
  }
}
const nodeModules = path.join(here, "node_modules");
if (!existsSync(path.join(nodeModules, "@foxglove/studio-base/assets/index.js"))) {
  console.error(`no ${nodeModules}/@foxglove/studio-base: run \`npm ci\` in ${here}`);
  process.exit(2);
}
mkdirSync(opts.out, { recursive: true });

// ---------------------------------------------------------------- MCAP summary
// Minimal reader of the summary section (schemas, channels, statistics) via the footer.
function readMcapSummary(file) {
  const buf = readFileSync(file);
  const magic = Buffer.from([0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a]);
  if (!buf.subarray(0, 8).equals(magic) || !buf.subarray(buf.length - 8).equals(magic)) {
    throw new Error(`${file}: not an MCAP file (bad magic)`);
  }
  const footerPos = buf.length - 8 - 29;
  if (buf[footerPos] !== 0x02) throw new Error(`${file}: no footer record`);
  const summaryStart = Number(buf.readBigUInt64LE(footerPos + 9));
  const summaryOffsetStart = Number(buf.readBigUInt64LE(footerPos + 17));
  if (summaryStart === 0) throw new Error(`${file}: no summary section`);
  const end = summaryOffsetStart || footerPos;
  const schemas = new Map();
  const channels = new Map();
  let stats;
  let pos = summaryStart;
  const str = (p) => {
    const n = buf.readUInt32LE(p);
    return [buf.toString("utf8", p + 4, p + 4 + n), p + 4 + n];
  };
  while (pos < end) {
    const op = buf[pos];
    const len = Number(buf.readBigUInt64LE(pos + 1));
    const c = pos + 9;
    if (op === 0x03) {
      const id = buf.readUInt16LE(c);
      const [name, p1] = str(c + 2);
      const [encoding, p2] = str(p1);
      const dataLen = buf.readUInt32LE(p2);
      schemas.set(id, { id, name, encoding, data: buf.toString("utf8", p2 + 4, p2 + 4 + dataLen) });
    } else if (op === 0x04) {
      const id = buf.readUInt16LE(c);
      const schemaId = buf.readUInt16LE(c + 2);
      const [topic, p1] = str(c + 4);
      const [messageEncoding] = str(p1);
      channels.set(id, { id, schemaId, topic, messageEncoding });
    } else if (op === 0x0b) {
      const counts = new Map();
      const mapLen = buf.readUInt32LE(c + 42);
      for (let p = c + 46; p < c + 46 + mapLen; p += 10) {
        counts.set(buf.readUInt16LE(p), Number(buf.readBigUInt64LE(p + 2)));
      }
      stats = {
        messageCount: Number(buf.readBigUInt64LE(c)),
        messageStartTime: buf.readBigUInt64LE(c + 26),
        messageEndTime: buf.readBigUInt64LE(c + 34),
        counts,
      };
    }
    pos = c + len;
  }
  if (!stats) throw new Error(`${file}: summary has no statistics record`);
  return { schemas, channels, stats };
}

function nsToIso(ns) {
  // RFC 3339 with nanoseconds (Foxglove's fromRFC3339String accepts up to 9 digits).
  const sec = ns / 1_000_000_000n;
  const frac = (ns % 1_000_000_000n).toString().padStart(9, "0");
  const base = new Date(Number(sec) * 1000).toISOString().replace(/\.\d{3}Z$/, "");
  return `${base}.${frac}Z`;
}

// ---------------------------------------------------------------- layout
function layoutTopics(layout) {
  // Topics a panel of the layout reads: per panel id, the set of topics named.
  const perPanel = {};
  for (const [id, cfg] of Object.entries(layout.configById ?? {})) {
    const topics = new Set();
    if (id.startsWith("3D!")) {
      for (const [t, c] of Object.entries(cfg.topics ?? {})) if (c.visible !== false) topics.add(t);
    }
    for (const p of cfg.paths ?? []) {
      if (p.enabled === false) continue;
      const m = /^(\/[^.[{]*)/.exec(p.value);
      if (m) topics.add(m[1]);
    }
    perPanel[id] = [...topics];
  }
  return perPanel;
}

// ---------------------------------------------------------------- HTTP server
const TYPES = {
  ".html": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".mjs": "text/javascript; charset=utf-8",
  ".json": "application/json",
  ".wasm": "application/wasm",
  ".png": "image/png",
  ".ttf": "font/ttf",
  ".woff2": "font/woff2",
  ".css": "text/css",
  ".mcap": "application/octet-stream",
};

const served = { notFound: [], mcapRequests: [] };

function sendFile(req, res, file) {
  let st;
  try {
    st = statSync(file);
    if (!st.isFile()) throw new Error("not a file");
  } catch {
    served.notFound.push(req.url);
    res.writeHead(404, { "content-type": "text/plain" }).end("not found");
    return;
  }
  const headers = {
    "content-type": TYPES[path.extname(file)] ?? "application/octet-stream",
    "accept-ranges": "bytes",
    "cache-control": "no-store",
  };
  const size = st.size;
  const range = req.headers.range;
  let start = 0;
  let end = size - 1;
  let status = 200;
  if (range) {
    const m = /^bytes=(\d*)-(\d*)$/.exec(range.trim());
    if (!m || (m[1] === "" && m[2] === "")) {
      res.writeHead(416, { "content-range": `bytes */${size}` }).end();
      return;
    }
    if (m[1] === "") {
      start = Math.max(0, size - Number(m[2]));
    } else {
      start = Number(m[1]);
      if (m[2] !== "") end = Math.min(Number(m[2]), size - 1);
    }
    if (start > end || start >= size) {
      res.writeHead(416, { "content-range": `bytes */${size}` }).end();
      return;
    }
    status = 206;
    headers["content-range"] = `bytes ${start}-${end}/${size}`;
  }
  headers["content-length"] = String(end - start + 1);
  res.writeHead(status, headers);
  if (req.method === "HEAD") {
    if (file === mcapPath) served.mcapRequests.push({ method: "HEAD", range: range ?? "(none)", status, length: 0, sent: 0 });
    res.end();
    return;
  }
  const stream = createReadStream(file, { start, end });
  if (file === mcapPath) {
    const log = { method: req.method, range: range ?? "(none)", status, length: end - start + 1, sent: 0 };
    served.mcapRequests.push(log);
    stream.on("data", (chunk) => (log.sent += chunk.length));
    res.on("close", () => (log.complete = log.sent === log.length && res.writableFinished));
  }
  stream.pipe(res);
}

const mcapPath = path.resolve(opts.mcap);
const layoutPath = path.resolve(opts.layout);
const mcapName = path.basename(mcapPath).endsWith(".mcap") ? path.basename(mcapPath) : "run.mcap";

const server = createServer((req, res) => {
  const url = new URL(req.url, "http://127.0.0.1");
  const p = decodeURIComponent(url.pathname);
  if (p === "/" || p === "/index.html") return sendFile(req, res, path.join(here, "index.html"));
  if (p === "/page.js") return sendFile(req, res, path.join(here, "page.js"));
  if (p === "/layout.json") return sendFile(req, res, layoutPath);
  if (p === `/data/${mcapName}`) return sendFile(req, res, mcapPath);
  if (p.startsWith("/node_modules/")) {
    const f = path.normalize(path.join(here, p));
    if (f.startsWith(nodeModules + path.sep)) return sendFile(req, res, f);
  }
  served.notFound.push(req.url);
  res.writeHead(404, { "content-type": "text/plain" }).end("not found");
});

// ---------------------------------------------------------------- pixel analysis
// Counts the pixels of a PNG (decoded in the page: no image library needed here) near each
// colour of `palette` (RGB distance <= tol). `centres[k]` is the mean position of colour k's
// pixels as a fraction of the image's width and height (0.5, 0.5 = the middle), when it has any.
async function countColours(page, pngBuffer, palette, tol = 40) {
  return page.evaluate(
    async ({ b64, palette, tol }) => {
      const img = new Image();
      img.src = "data:image/png;base64," + b64;
      await img.decode();
      const c = document.createElement("canvas");
      c.width = img.width;
      c.height = img.height;
      const ctx = c.getContext("2d");
      ctx.drawImage(img, 0, 0);
      const d = ctx.getImageData(0, 0, c.width, c.height).data;
      const out = {};
      const sx = {}, sy = {};
      for (const k of Object.keys(palette)) out[k] = sx[k] = sy[k] = 0;
      const entries = Object.entries(palette);
      for (let i = 0; i < d.length; i += 4) {
        for (const [k, [r, g, b]] of entries) {
          const dr = d[i] - r, dg = d[i + 1] - g, db = d[i + 2] - b;
          if (dr * dr + dg * dg + db * db <= tol * tol) {
            out[k]++;
            const p = i / 4;
            sx[k] += p % c.width;
            sy[k] += Math.floor(p / c.width);
          }
        }
      }
      const centres = {};
      for (const k of Object.keys(palette)) {
        if (out[k]) centres[k] = [sx[k] / out[k] / c.width, sy[k] / out[k] / c.height];
      }
      return { counts: out, centres };
    },
    { b64: pngBuffer.toString("base64"), palette, tol },
  );
}

// The frame of the scene's entities (the recording's root frame), and the schemas Foxglove reads
// as transforms between frames.
const SCENE_FRAME = "world";
const TRANSFORM_SCHEMAS = new Set(["foxglove.FrameTransform", "foxglove.FrameTransforms", "tf2_msgs/msg/TFMessage", "tf2_msgs/TFMessage"]);

const hex = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16));
const rgb01 = (r, g, b) => [r, g, b].map((x) => Math.round(x * 255));

// ---------------------------------------------------------------- main
const failures = [];
const notes = [];
const fail = (msg) => {
  failures.push(msg);
  console.log(`FAIL ${msg}`);
};
const ok = (msg) => console.log(`ok   ${msg}`);

let settledAt;

async function main() {
  const summary = readMcapSummary(mcapPath);
  const layout = JSON.parse(readFileSync(layoutPath, "utf8"));
  const panelTopics = layoutTopics(layout);
  const start = summary.stats.messageStartTime;
  const end = summary.stats.messageEndTime;
  const seekNs = start + BigInt(Math.round(opts.seek * 1e9));
  const seekIso = nsToIso(seekNs > end ? end : seekNs);

  console.log(`mcap   ${mcapPath} (${statSync(mcapPath).size} bytes, ${summary.stats.messageCount} messages, ` +
    `${Number(end - start) / 1e9} s from ${nsToIso(start)})`);
  console.log(`layout ${layoutPath}`);
  const mcapTopics = new Map();
  for (const ch of summary.channels.values()) {
    const s = summary.schemas.get(ch.schemaId);
    const n = summary.stats.counts.get(ch.id) ?? 0;
    mcapTopics.set(ch.topic, { ...ch, schema: s?.name, schemaEncoding: s?.encoding, count: n });
    console.log(`  channel ${ch.topic}  ${ch.messageEncoding} / ${s?.encoding}:${s?.name}  ${n} messages`);
  }
  const transformTopics = [...mcapTopics.values()].filter((c) => TRANSFORM_SCHEMAS.has(c.schema));
  for (const c of transformTopics) console.log(`  transforms on ${c.topic} (${c.schema}, ${c.count} messages)`);
  const followTf = Object.entries(layout.configById ?? {}).find(([id]) => id.startsWith("3D!"))?.[1]?.followTf;
  if (followTf && followTf !== SCENE_FRAME && !transformTopics.some((c) => c.count > 0)) {
    fail(`the layout's 3D panel follows frame "${followTf}", but the recording has no transform messages`);
  }
  for (const [panel, topics] of Object.entries(panelTopics)) {
    for (const t of topics) {
      if (!mcapTopics.has(t)) fail(`layout panel ${panel} reads ${t}, which the recording does not have`);
      else if (mcapTopics.get(t).count === 0) fail(`layout panel ${panel} reads ${t}, which has no messages`);
    }
  }

  await new Promise((r) => server.listen(0, "127.0.0.1", r));
  const origin = `http://127.0.0.1:${server.address().port}`;
  const dataUrl = `${origin}/data/${encodeURIComponent(mcapName)}`;
  const appUrl = `${origin}/?ds=remote-file&ds.url=${encodeURIComponent(dataUrl)}&layoutId=reach&time=${encodeURIComponent(seekIso)}`;
  console.log(`app    ${appUrl}`);

  const userDataDir = mkdtempSync(path.join(tmpdir(), "fgcheck-chromium-"));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: opts.chromium,
    headless: true,
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      // WebGL on the CPU (SwiftShader): headless, no GPU.
      "--enable-unsafe-swiftshader",
      "--use-angle=swiftshader",
    ],
    viewport: { width: opts.width, height: opts.height },
    deviceScaleFactor: 1,
  });
  const consoleLog = [];
  const t0 = Date.now();
  const elapsed = () => Math.round((Date.now() - t0) / 100) / 10;
  const blocked = [];
  try {
    // Nothing leaves this machine: every request to another origin is refused and reported.
    await context.route("**/*", (route) => {
      const u = route.request().url();
      if (u.startsWith(origin) || u.startsWith("data:") || u.startsWith("blob:")) return route.continue();
      blocked.push(u);
      return route.abort();
    });
    const page = context.pages()[0] ?? (await context.newPage());
    const onConsole = (where) => (msg) => {
      const type = msg.type();
      if (type === "error" || type === "warning") consoleLog.push({ t: elapsed(), where, type, text: msg.text() });
    };
    page.on("console", onConsole("page"));
    page.on("pageerror", (err) => consoleLog.push({ t: elapsed(), where: "page", type: "pageerror", text: String(err.stack ?? err) }));
    page.on("worker", (w) => w.on("console", onConsole(`worker ${path.basename(new URL(w.url()).pathname)}`)));
    page.on("requestfailed", (r) => {
      if (blocked.includes(r.url())) return;
      // The remote-file reader cancels its first, whole-file GET once it has the headers.
      const aborted = r.failure()?.errorText === "net::ERR_ABORTED" && r.url() === dataUrl;
      consoleLog.push({ t: elapsed(), where: "net", type: aborted ? "aborted" : "requestfailed", text: `${r.url()} ${r.failure()?.errorText}` });
    });

    await page.goto(appUrl, { waitUntil: "load", timeout: 120_000 });
    await page.waitForFunction(() => window.__reach?.mounted || window.__reach?.errors.length, null, { timeout: 120_000 });
    const pageErrors = await page.evaluate(() => window.__reach.errors);
    if (pageErrors.length) fail(`page.js: ${pageErrors.join("; ")}`);
    await page.waitForSelector(".mosaic-tile > .mosaic-window", { timeout: 60_000 }).catch(() => fail("no panel appeared"));
    await page.waitForTimeout(opts.settle * 1000);
    settledAt = elapsed();

    const webgl = await page.evaluate(() => {
      const gl = document.createElement("canvas").getContext("webgl2");
      if (!gl) return undefined;
      const ext = gl.getExtension("WEBGL_debug_renderer_info");
      return ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
    });
    console.log(`webgl2 ${webgl ?? "NOT AVAILABLE"}`);
    if (!webgl) fail("WebGL2 is not available: the 3D panel cannot render");

    // Playback position shown by the app.
    const shownTime = await page.evaluate(() => {
      const inputs = [...document.querySelectorAll("input")].map((i) => i.value).filter((v) => /\d\d:\d\d|\d+\.\d+/.test(v));
      return inputs;
    });
    console.log(`time   requested ${seekIso}; app's time fields: ${JSON.stringify(shownTime)}`);

    // Dismiss first-run hints (the 3D panel's "Open settings to configure topics and layers.").
    for (const b of await page.$$("[role=tooltip] button[aria-label=Dismiss], [role=tooltip] button")) {
      const tip = await b.evaluate((el) => el.closest("[role=tooltip]")?.innerText ?? "");
      notes.push(`dismissed hint: ${tip.trim()}`);
      await b.click().catch(() => {});
    }
    // Full window.
    await page.mouse.move(1, opts.height - 1);
    await page.waitForTimeout(500);
    await page.screenshot({ path: path.join(opts.out, "full.png"), fullPage: true });
    writeFileSync(path.join(opts.out, "dom.html"), await page.content());
    ok(`screenshot ${path.join(opts.out, "full.png")}`);

    // Per panel (Foxglove tags each panel's root with its layout id): screenshot and text.
    const tiles = await page.$$('[data-testid^="panel-mouseenter-container "]');
    const order = [];
    const panels = [];
    for (const tile of tiles) {
      const id = (await tile.getAttribute("data-testid")).replace(/^panel-mouseenter-container /, "");
      order.push(id);
      panels.push({ tile, text: await tile.evaluate((el) => el.innerText) });
    }
    const layoutIds = [];
    (function walk(n) {
      if (typeof n === "string") layoutIds.push(n);
      else if (n) {
        walk(n.first);
        walk(n.second);
      }
    })(layout.layout);
    for (const id of layoutIds) if (!order.includes(id)) fail(`layout panel ${id} is not shown`);
    for (const id of order) if (!layoutIds.includes(id)) fail(`the app shows panel ${id}, which is not in the layout`);

    const palettes = {
      "3D": {
        trueBody: rgb01(0.95, 0.45, 0.1),
        healthRed: rgb01(1.0, 0.2, 0.2),
        healthGreen: rgb01(0.0, 0.8, 0.2),
        // health_colour's ramp between them (a GPS-only fish ends near 0.75 everywhere).
        healthQuarter: rgb01(0.75, 0.35, 0.2),
        healthHalf: rgb01(0.5, 0.5, 0.2),
        healthThreeQuarters: rgb01(0.25, 0.65, 0.2),
        passiveGrey: rgb01(0.6, 0.6, 0.6),
        imuCyan: rgb01(0.2, 0.8, 1.0),
        gpsYellow: rgb01(1.0, 0.9, 0.2),
      },
    };
    for (let i = 0; i < tiles.length; i++) {
      const id = order[i];
      const file = path.join(opts.out, `panel-${id.replace(/[^A-Za-z0-9_-]+/g, "_")}.png`);
      const png = await tiles[i].screenshot({ path: file });
      const text = panels[i].text.replace(/\s+/g, " ").trim();
      const type = id.split("!")[0];
      const cfg = layout.configById[id] ?? {};
      let palette = palettes[type];
      if (type === "Plot") {
        palette = {};
        for (const p of cfg.paths ?? []) if (p.enabled !== false && p.color) palette[p.label ?? p.value] = hex(p.color);
      } else if (type === "map") {
        palette = {};
        // The panel draws a topic's fixes in `lightColor` of its colour (tinycolor's
        // brighten(15): each channel + 38, clamped), the current one in `darkColor`.
        for (const [t, c] of Object.entries(cfg.topicColors ?? {})) palette[t] = hex(c).map((v) => Math.min(255, v + 38));
      }
      const measured = palette ? await countColours(page, png, palette, type === "3D" ? 30 : 40) : { counts: {}, centres: {} };
      const counts = measured.counts;
      console.log(`panel  ${id}: ${file}`);
      console.log(`         text: ${text.slice(0, 300)}`);
      console.log(`         pixels near colour: ${JSON.stringify(counts)}`);
      // Pixels of the series' own colours, each colour once; greys are left out (the grid and
      // axes are grey too).
      const seen = new Set();
      let drawn = 0;
      for (const [k, c] of Object.entries(palette ?? {})) {
        if (Math.max(...c) - Math.min(...c) < 30 || seen.has(c.join())) continue;
        seen.add(c.join());
        drawn += counts[k];
      }
      const emptyHints = /waiting for|no data|no messages|unknown topic|not available/i.exec(text);
      if (emptyHints) fail(`${id} says "${emptyHints[0]}"`);
      if (type === "3D") {
        const health = counts.healthRed + counts.healthGreen + counts.healthQuarter + counts.healthHalf + counts.healthThreeQuarters;
        const scene = counts.trueBody + health + counts.imuCyan + counts.gpsYellow;
        if (scene < 20) fail(`${id}: nothing of the scene is in view (${scene} px of its colours; does the camera follow the body?)`);
        else if (health < 20) fail(`${id}: the estimated body (health colours) is not in view`);
        if (counts.trueBody < 10) notes.push(`${id}: the true body (orange) is not visible (${counts.trueBody} px): out of view, or hidden under the estimate`);
        // The camera follows a frame of its own (the recording's `fish` frame at the estimated
        // body's centroid): then the estimated body is drawn about the panel's middle.
        const followed = cfg.followTf && cfg.followTf !== SCENE_FRAME && cfg.followMode !== "follow-none";
        const pixels = health;
        if (followed && pixels >= 20) {
          let cx = 0;
          let cy = 0;
          for (const k of ["healthRed", "healthGreen", "healthQuarter", "healthHalf", "healthThreeQuarters"]) {
            const [x, y] = measured.centres[k] ?? [0, 0];
            cx += (x * counts[k]) / pixels;
            cy += (y * counts[k]) / pixels;
          }
          const off = Math.max(Math.abs(cx - 0.5), Math.abs(cy - 0.5));
          const where = `(${cx.toFixed(2)}, ${cy.toFixed(2)}) of the panel`;
          if (off > 0.2) fail(`${id}: the estimated body is drawn at ${where}, not about the middle: the camera does not follow frame "${cfg.followTf}"`);
          else ok(`${id}: the estimated body is drawn about the middle, at ${where} (camera follows "${cfg.followTf}")`);
        }
      } else if (type === "Plot") {
        if (drawn < 200) fail(`${id}: no series drawn (${drawn} px of the series colours)`);
      } else if (type === "map") {
        // Each fix topic draws its points in its own colour (tiles need the internet, and a
        // map without them is still the check: the points are the data).
        for (const t of Object.keys(palette)) {
          if (!mcapTopics.has(t)) fail(`${id} colours ${t}, which the recording does not have`);
          else if (counts[t] < 20) fail(`${id}: the fixes of ${t} are not drawn (${counts[t]} px of its colour)`);
          else ok(`${id}: ${t} drawn (${counts[t]} px of its colour)`);
        }
      }
      panels[i].id = id;
      panels[i].counts = counts;
    }

    // Data source sidebar: topics the app loaded, and its "Problems" tab.
    const sidebar = await inspectDataSource(page);
    writeFileSync(path.join(opts.out, "datasource.json"), JSON.stringify(sidebar, null, 2));
    if (sidebar.problems.length) {
      for (const p of sidebar.problems) fail(`data source problem: ${p}`);
    } else if (!sidebar.problemsTab) fail("could not find the data source's Problems tab");
    else ok(`data source: ${sidebar.problemsTab}: none`);
    const appTopics = new Map(sidebar.topics.map((t) => [t.topic, t]));
    if (!appTopics.size) fail("could not read the app's topic list");
    for (const [t, ch] of mcapTopics) {
      const a = appTopics.get(t);
      if (!a) fail(`recording channel ${t} is missing from the app's topic list (dropped)`);
      else if (a.count !== ch.count) fail(`${t}: the app counted ${a.count} messages, the recording has ${ch.count}`);
      else if (a.schema !== ch.schema) fail(`${t}: the app lists schema ${a.schema}, the recording ${ch.schema}`);
      else ok(`topic ${t} (${a.schema}): ${a.count} messages, ${a.frequency}`);
    }
    for (const t of appTopics.keys()) if (!mcapTopics.has(t)) notes.push(`the app lists topic ${t}, which is not a recording channel`);
    // 3D panel settings: errors the panel reports on its topics / transforms.
    const threeD = order.findIndex((id) => id.startsWith("3D!"));
    if (threeD >= 0) {
      const settings = await inspectPanelSettings(page, page.locator(`[data-testid="panel-mouseenter-container ${order[threeD]}"]`), path.join(opts.out, "settings-3D.png"));
      writeFileSync(path.join(opts.out, "settings-3D.json"), JSON.stringify(settings, null, 2));
      if (settings.errors.length) for (const e of settings.errors) fail(`3D panel settings error: ${e}`);
      else ok(`3D panel settings: no errors (${settings.nodes} settings rows)`);
      // A display frame the app does not know is no settings error in 1.48: the panel falls
      // back to another frame without a word. So the frame must be among its Transforms.
      const want = layout.configById[order[threeD]]?.followTf;
      if (want) {
        if (!settings.frames.length) fail("could not read the 3D panel's frames (settings → Transforms)");
        else if (!settings.frames.includes(want)) fail(`3D panel: the display frame "${want}" is not among the app's frames ${JSON.stringify(settings.frames)}`);
        else ok(`3D panel: display frame "${want}" is one of the app's frames ${JSON.stringify(settings.frames)}`);
      }
    }
    // Without the sidebar: the three panels at full width.
    const selected = page.locator("button[role=tab][data-sidebar-key][aria-selected=true]").first();
    if (await selected.count()) await selected.click();
    await page.mouse.move(1, opts.height - 1);
    await page.waitForTimeout(1500);
    await page.screenshot({ path: path.join(opts.out, "panels.png") });
    ok(`screenshot ${path.join(opts.out, "panels.png")} (sidebar closed)`);
  } finally {
    await context.close();
    server.close();
    rmSync(userDataDir, { recursive: true, force: true });
  }

  writeFileSync(path.join(opts.out, "console.json"), JSON.stringify(consoleLog, null, 2));
  const errors = consoleLog.filter((m) => m.type === "error" || m.type === "pageerror" || m.type === "requestfailed");
  console.log(`console: ${errors.length} errors, ${consoleLog.length - errors.length} warnings / expected aborts (all in ${path.join(opts.out, "console.json")}; t = s after launch, settled at ${settledAt} s)`);
  for (const m of consoleLog) console.log(`  [t=${m.t} ${m.where} ${m.type}] ${m.text.split("\n")[0].slice(0, 400)}`);
  for (const m of errors) if (m.type === "pageerror") fail(`uncaught exception in the page: ${m.text.split("\n")[0]}`);
  if (blocked.length) console.log(`blocked requests to other hosts: ${[...new Set(blocked)].join(", ")}`);
  console.log(`mcap requests (remote-file needs HTTP Range):`);
  for (const r of served.mcapRequests) {
    console.log(`  ${r.method} Range: ${r.range} -> ${r.status}, ${r.sent}/${r.length} bytes${r.complete === false ? " (closed early by the client)" : ""}`);
  }
  if (served.notFound.length) console.log(`404: ${served.notFound.join(", ")}`);
  for (const n of notes) console.log(`note ${n}`);
  console.log(failures.length ? `${failures.length} check(s) failed` : "all checks passed");
  return failures.length ? 1 : 0;
}

async function openSidebar(page, key) {
  // Left sidebar tabs carry data-sidebar-key; clicking the selected one would close it.
  const tab = page.locator(`button[role=tab][data-sidebar-key="${key}"]`).first();
  if (!(await tab.count())) return false;
  if ((await tab.getAttribute("aria-selected")) !== "true") await tab.click();
  await page.waitForTimeout(1000);
  return true;
}

async function inspectDataSource(page) {
  const out = { opened: false, problemsTab: undefined, problems: [], details: [], topics: [] };
  out.opened = await openSidebar(page, "connection");
  const topicTab = page.getByRole("tab", { name: "Topics", exact: true }).first();
  if (await topicTab.count()) await topicTab.click();
  await page.waitForTimeout(500);
  // Topics tab: per topic its schema, the message count and frequency the app counted.
  out.topics = await page.evaluate(() =>
    [...document.querySelectorAll("[data-topic-stat=count]")].map((el) => {
      const li = el.closest("li");
      const freq = li?.querySelector("[data-topic-stat=frequency]")?.innerText ?? "";
      return {
        topic: el.getAttribute("data-topic"),
        schema: li?.querySelector(".MuiListItemText-secondary")?.innerText ?? "",
        count: Number(el.innerText.replace(/[^0-9]/g, "")),
        frequency: freq,
      };
    }),
  );
  await page.screenshot({ path: path.join(opts.out, "datasource-topics.png") });
  const tab = page.getByRole("tab", { name: /^Problems/ }).first();
  if (await tab.count()) {
    out.problemsTab = (await tab.innerText()).replace(/\s+/g, " ").trim();
    await tab.click();
    await page.waitForTimeout(500);
    const listed = await page.evaluate(() => {
      const none = /No problems found/.test(document.body.innerText);
      const items = [...document.querySelectorAll(".MuiListItemButton-root .MuiListItemText-primary")].map((e) => e.innerText.trim());
      return { none, items };
    });
    out.problems = listed.none ? [] : listed.items;
    await page.screenshot({ path: path.join(opts.out, "datasource-problems.png") });
    // Each problem's details (a click opens a modal with its error text).
    const buttons = page.locator(".MuiListItemButton-root:has(.MuiListItemText-primary)");
    const n = listed.none ? 0 : await buttons.count();
    for (let i = 0; i < n; i++) {
      await buttons.nth(i).click();
      await page.waitForTimeout(300);
      const dlg = page.getByRole("dialog").first();
      if (await dlg.count()) {
        out.details.push((await dlg.innerText()).slice(0, 4000));
        await page.keyboard.press("Escape");
        await page.waitForTimeout(300);
      }
    }
    await topicTab.click().catch(() => {});
  }
  return out;
}

async function inspectPanelSettings(page, tile, shotFile) {
  // The panel toolbar's gear (the first toolbar button) selects the panel and opens its settings.
  const gear = tile.locator("[data-testid=mosaic-drag-handle] button:has([data-testid=SettingsIcon])").first();
  const out = { errors: [], nodes: 0, opened: false, frames: [] };
  if (await gear.count()) {
    await gear.click();
    out.opened = true;
  }
  await openSidebar(page, "panel-settings");
  await page.waitForTimeout(1500);
  // An erroring settings node shows an error icon whose tooltip holds the message.
  const icons = page.locator("button.MuiIconButton-colorError:has([data-testid=ErrorIcon])");
  const n = await icons.count();
  for (let i = 0; i < n; i++) {
    const icon = icons.nth(i);
    const label = await icon.evaluate((el) => {
      let row = el.parentElement;
      while (row && !row.innerText.trim()) row = row.parentElement;
      return row?.parentElement?.innerText.split("\n")[0] ?? "";
    });
    await icon.hover();
    await page.waitForTimeout(400);
    const tip = await page.locator("[role=tooltip]").last().innerText().catch(() => "");
    out.errors.push(`${label}: ${tip}`.trim());
  }
  out.nodes = await page.locator("[class*=nodeHeader]").count();
  // The frames the panel knows: the last n rows under "Transforms (n)" (opened by a click on
  // it), after its own "Settings" row.
  const transforms = page.locator("[class*=nodeHeaderToggle]", { hasText: /^Transforms \(\d+\)$/ }).first();
  if (await transforms.count()) {
    await transforms.click();
    await page.waitForTimeout(800);
    out.frames = await page.evaluate(() => {
      const rows = [...document.querySelectorAll("[class*=nodeHeaderToggle]")];
      const i = rows.findIndex((r) => /^Transforms \(\d+\)$/.test(r.innerText.trim()));
      if (i < 0) return [];
      const indent = (r) => parseFloat(r.style.marginLeft) || 0;
      const n = Number(/\((\d+)\)/.exec(rows[i].innerText)[1]);
      const children = [];
      for (const r of rows.slice(i + 1)) {
        if (indent(r) <= indent(rows[i])) break;
        children.push(r.innerText.trim());
      }
      return n ? children.slice(-n) : [];
    });
  }
  out.text = await page.evaluate(() => {
    const h = [...document.querySelectorAll("h2, h4")].find((e) => /settings/i.test(e.innerText));
    return h?.closest(".mosaic-tile")?.innerText.slice(0, 3000) ?? "";
  });
  await page.screenshot({ path: shotFile });
  return out;
}

main()
  .then((code) => process.exit(code))
  .catch((err) => {
    console.error(err);
    server.close();
    process.exit(2);
  });
