// Opens a Deep Zoom pyramid in OpenSeadragon inside headless Chromium and walks every zoom
// level, failing on any failed request, any HTTP error and any console error.
//
//   node tests/browser/dzi_viewer_check.mjs DZI_FILE [SCREENSHOT.png]
//
// The pyramid is served from a throwaway HTTP server on 127.0.0.1 (an ephemeral port), with
// OpenSeadragon from node_modules (installed by tools/quickstart.sh). Chromium is Debian's
// /usr/bin/chromium (override with SOFFIT_CHROMIUM). Exit code 0 on success, 1 on failure;
// the last line is "N passed, M failed" over the levels checked.
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '..', '..');
const dziFile = path.resolve(process.argv[2] ?? '');
const screenshot = process.argv[3];
if (!process.argv[2] || !fs.existsSync(dziFile)) {
  console.error(`dzi_viewer_check: no such DZI file: ${process.argv[2] ?? '(none given)'}`);
  process.exit(2);
}
const osdDir = path.join(root, 'node_modules', 'openseadragon', 'build', 'openseadragon');
if (!fs.existsSync(path.join(osdDir, 'openseadragon.min.js'))) {
  console.error('dzi_viewer_check: OpenSeadragon is not installed (run npm ci in the repository root)');
  process.exit(2);
}

const page_html = `<!doctype html><html><head><meta charset="utf-8">
<style>html,body,#v{margin:0;width:100%;height:100%;background:#222}</style>
<script src="/osd/openseadragon.min.js"></script></head>
<body><div id="v"></div><script>
  window.viewer = OpenSeadragon({id: 'v', prefixUrl: '/osd/images/', tileSources: '/dzi/${path.basename(dziFile)}',
    animationTime: 0, immediateRender: true, showNavigationControl: false, crossOriginPolicy: false});
  window.failedTiles = [];
  viewer.addHandler('tile-load-failed', e => window.failedTiles.push(e.tile.getUrl() || String(e.message)));
  viewer.addHandler('open-failed', e => window.failedTiles.push('open-failed: ' + e.message));
</script></body></html>`;

const types = {'.js': 'text/javascript', '.png': 'image/png', '.jpeg': 'image/jpeg', '.jpg': 'image/jpeg',
               '.dzi': 'application/xml', '.xml': 'application/xml', '.html': 'text/html', '.map': 'application/json'};
function serveFile(res, file) {
  fs.readFile(file, (err, data) => {
    if (err) { res.writeHead(404); res.end(); return; }
    res.writeHead(200, {'Content-Type': types[path.extname(file)] ?? 'application/octet-stream'});
    res.end(data);
  });
}
const server = http.createServer((req, res) => {
  const url = decodeURIComponent(new URL(req.url, 'http://x').pathname);
  if (url === '/favicon.ico') { res.writeHead(204); res.end(); return; }
  if (url === '/' || url === '/index.html') { res.writeHead(200, {'Content-Type': 'text/html'}); res.end(page_html); return; }
  const inside = (base, rel) => { const f = path.resolve(base, '.' + rel); return f.startsWith(base) ? f : null; };
  let file = null;
  if (url.startsWith('/osd/')) file = inside(osdDir, url.slice(4));
  else if (url.startsWith('/dzi/')) file = inside(path.dirname(dziFile), url.slice(4));
  if (!file) { res.writeHead(404); res.end(); return; }
  serveFile(res, file);
});
await new Promise(r => server.listen(0, '127.0.0.1', r));
const port = server.address().port;

const browser = await chromium.launch({
  executablePath: process.env.SOFFIT_CHROMIUM ?? '/usr/bin/chromium',
  // Playwright makes a fresh, empty profile itself. Without the background-networking flags
  // Chromium keeps dialling out, and this project's machines have no network.
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
const problems = [];
let passed = 0, failed = 0;
try {
  const page = await browser.newPage({viewport: {width: 1024, height: 768}});
  page.on('requestfailed', r => problems.push(`request failed: ${r.url()} (${r.failure()?.errorText})`));
  page.on('response', r => { if (r.status() >= 400) problems.push(`HTTP ${r.status()}: ${r.url()}`); });
  page.on('console', m => { if (m.type() === 'error') problems.push(`console error: ${m.text()}`); });
  page.on('pageerror', e => problems.push(`page error: ${e.message}`));
  await page.goto(`http://127.0.0.1:${port}/`);
  await page.waitForFunction(() => window.viewer && window.viewer.world.getItemCount() === 1 &&
                                   window.viewer.world.getItemAt(0).getFullyLoaded(),
                             null, {timeout: 30000});
  const levels = await page.evaluate(() => {
    const s = window.viewer.world.getItemAt(0).source;
    return {min: s.minLevel, max: s.maxLevel};
  });
  // Zoom in one level at a time down to the deepest level, at the centre and at a corner, then
  // all the way out again; every level's tiles in view must load.
  const zooms = [];
  for (let level = 0; level <= levels.max; ++level) zooms.push(level);
  for (let level = levels.max - 1; level >= 0; --level) zooms.push(level);
  for (const level of zooms) {
    const before = problems.length;
    const ok = await page.evaluate(async (level) => {
      const v = window.viewer, item = v.world.getItemAt(0), s = item.source;
      const failuresBefore = window.failedTiles.length;
      // Image zoom where one image pixel spans one screen pixel at `level`.
      const scale = Math.pow(2, level - s.maxLevel);
      const containerW = v.viewport.getContainerSize().x;
      v.viewport.zoomTo(v.viewport.imageToViewportZoom(scale), null, true);
      const h = 1 / s.aspectRatio;
      const settle = () => new Promise(r => {
        const t = setInterval(() => { if (item.getFullyLoaded()) { clearInterval(t); r(); } }, 20);
        setTimeout(() => { clearInterval(t); r(); }, 15000);
      });
      // The centre and the four corners, so edge tiles (the odd sizes) are requested too.
      let loaded = true;
      for (const [x, y] of [[0.5, 0.5], [0, 0], [1, 0], [0, 1], [1, 1]]) {
        v.viewport.panTo(new OpenSeadragon.Point(x, y * h), true);
        await settle();
        loaded = loaded && item.getFullyLoaded();
      }
      return loaded && window.failedTiles.length === failuresBefore && containerW > 0;
    }, level);
    if (ok && problems.length === before) ++passed; else { ++failed; problems.push(`level ${level}: tiles did not all load`); }
  }
  const failedTiles = await page.evaluate(() => window.failedTiles);
  for (const t of failedTiles) problems.push(`tile load failed: ${t}`);
  if (screenshot) {
    await page.evaluate(async () => {
      window.viewer.viewport.goHome(true);
      const item = window.viewer.world.getItemAt(0);
      await new Promise(r => { const t = setInterval(() => { if (item.getFullyLoaded()) { clearInterval(t); r(); } }, 20); setTimeout(r, 15000); });
    });
    await page.screenshot({path: screenshot});
  }
  console.log(`levels ${levels.min}..${levels.max} checked`);
} catch (e) {
  problems.push(`error: ${e.message}`);
  ++failed;
} finally {
  await browser.close();
  server.close();
}
for (const p of [...new Set(problems)]) console.log(p);
console.log(`${passed} passed, ${failed + (problems.length && !failed ? 1 : 0)} failed`);
process.exit(problems.length || failed ? 1 : 0);
