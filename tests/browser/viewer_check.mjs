// Opens the soffit viewer page straight from disk (file://) in headless Chromium, zooms to the
// deepest level and back, toggles every layer and overlay, and fails on any failed request,
// failed tile, console error, or a blank centre in the final screenshot.
//
//   node tests/browser/viewer_check.mjs VIEWER/index.html [SCREENSHOT.png [SPARSE_LAYER ...]]
//
// Each SPARSE_LAYER (a layer id, e.g. `cracks`) is an overlay that covers little of the view:
// switching it off must change under a quarter of the screenshot's pixels. That catches an
// overlay whose transparent pixels are drawn (straight alpha blended as premultiplied).
//
// Chromium is Debian's /usr/bin/chromium (override with SOFFIT_CHROMIUM). Exit code 0 on
// success, 1 on failure, 2 on bad usage.
import fs from 'node:fs';
import path from 'node:path';
import zlib from 'node:zlib';
import { pathToFileURL } from 'node:url';
import { chromium } from 'playwright-core';

const page_file = path.resolve(process.argv[2] ?? '');
if (!process.argv[2] || !fs.existsSync(page_file)) {
  console.error(`viewer_check: no such page: ${process.argv[2] ?? '(none given)'}`);
  process.exit(2);
}
const screenshot = process.argv[3];
const sparse = process.argv.slice(4);

// Playwright's screenshots are 8-bit, non-interlaced PNG (RGB or RGBA): enough to decode here.
function decodePng(buf) {
  let pos = 8, width = 0, height = 0, channels = 0;
  const idat = [];
  while (pos < buf.length) {
    const len = buf.readUInt32BE(pos), type = buf.toString('ascii', pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === 'IHDR') {
      width = data.readUInt32BE(0); height = data.readUInt32BE(4);
      channels = {2: 3, 6: 4}[data[9]];
      if (data[8] !== 8 || !channels || data[12] !== 0) throw new Error('unsupported PNG');
    } else if (type === 'IDAT') idat.push(data);
    pos += 12 + len;
  }
  const raw = zlib.inflateSync(Buffer.concat(idat)), stride = width * channels;
  const out = Buffer.alloc(height * stride);
  for (let y = 0; y < height; ++y) {
    const filter = raw[y * (stride + 1)], row = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    for (let x = 0; x < stride; ++x) {
      const a = x >= channels ? out[y * stride + x - channels] : 0;
      const b = y > 0 ? out[(y - 1) * stride + x] : 0;
      const c = x >= channels && y > 0 ? out[(y - 1) * stride + x - channels] : 0;
      let v = row[x];
      if (filter === 1) v += a; else if (filter === 2) v += b; else if (filter === 3) v += (a + b) >> 1;
      else if (filter === 4) { const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
                               v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c; }
      out[y * stride + x] = v & 255;
    }
  }
  return {width, height, channels, pixels: out};
}

const browser = await chromium.launch({
  executablePath: process.env.SOFFIT_CHROMIUM ?? '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--allow-file-access-from-files'],
});
const problems = [];
try {
  const page = await browser.newPage({viewport: {width: 1024, height: 768}});
  page.on('requestfailed', r => problems.push(`request failed: ${r.url()} (${r.failure()?.errorText})`));
  page.on('console', m => { if (m.type() === 'error') problems.push(`console error: ${m.text()}`); });
  page.on('pageerror', e => problems.push(`page error: ${e.message}`));
  await page.goto(pathToFileURL(page_file).href);
  const allLoaded = () => {
    const v = window.viewer;
    if (!v || v.world.getItemCount() !== window.soffit.layers.length) return false;
    for (let i = 0; i < v.world.getItemCount(); ++i) {
      const item = v.world.getItemAt(i);
      if (item.getOpacity() > 0 && !item.getFullyLoaded()) return false;
    }
    return true;
  };
  await page.waitForFunction(allLoaded, null, {timeout: 30000});
  const deepest = await page.evaluate(() => window.viewer.world.getItemAt(0).source.maxLevel);
  // Deepest level (one image pixel per screen pixel) and back out, waiting for tiles each time.
  for (const zoom of ['deep', 'home']) {
    await page.evaluate(z => {
      const v = window.viewer, item = v.world.getItemAt(0);
      if (z === 'deep') v.viewport.zoomTo(item.imageToViewportZoom(1), null, true);
      else v.viewport.goHome(true);
    }, zoom);
    await page.waitForTimeout(200);
    await page.waitForFunction(allLoaded, null, {timeout: 30000});
  }
  // Every toggle on and off again; sparse overlays compared on and off.
  const toggles = await page.evaluate(() => [...document.querySelectorAll('#toggles input')].map(e => e.id));
  const settle = async () => {
    await page.waitForTimeout(300);
    await page.waitForFunction(allLoaded, null, {timeout: 30000});
    await page.waitForTimeout(300);
  };
  for (const id of sparse) {
    if (!toggles.includes('toggle-' + id)) { problems.push(`no layer toggle ${id}`); continue; }
    const on = await page.evaluate(i => document.getElementById(i).checked, 'toggle-' + id);
    if (!on) await page.click('#toggle-' + id);
    await settle();
    const a = decodePng(await page.screenshot());
    await page.click('#toggle-' + id);
    await settle();
    const b = decodePng(await page.screenshot());
    let changed = 0;
    for (let i = 0; i < a.width * a.height; ++i) {
      const oa = i * a.channels, ob = i * b.channels;
      if (Math.abs(a.pixels[oa] - b.pixels[ob]) + Math.abs(a.pixels[oa + 1] - b.pixels[ob + 1]) +
          Math.abs(a.pixels[oa + 2] - b.pixels[ob + 2]) > 12) ++changed;
    }
    const share = changed / (a.width * a.height);
    console.log(`layer ${id}: ${(100 * share).toFixed(2)}% of the view changes with it`);
    if (share > 0.25) problems.push(`layer ${id} covers ${(100 * share).toFixed(1)}% of the view; expected a sparse overlay`);
    if (on) await page.click('#toggle-' + id);
  }
  for (const id of toggles) {
    await page.click('#' + id);
    await page.waitForTimeout(100);
    await page.waitForFunction(allLoaded, null, {timeout: 30000});
    await page.click('#' + id);
  }
  const errors = await page.evaluate(() => window.soffitErrors);
  for (const e of errors) problems.push(e);
  const shot = await page.screenshot({path: screenshot});
  const png = decodePng(shot);
  // The centre 64 x 64 must show the mosaic: not the page background, not one flat colour.
  let sum = 0, sum2 = 0, n = 0, background = 0;
  for (let y = png.height / 2 - 32; y < png.height / 2 + 32; ++y) {
    for (let x = png.width / 2 - 32; x < png.width / 2 + 32; ++x) {
      const o = (y * png.width + x) * png.channels;
      const g = (png.pixels[o] + png.pixels[o + 1] + png.pixels[o + 2]) / 3;
      sum += g; sum2 += g * g; ++n;
      if (png.pixels[o] === 0x1d && png.pixels[o + 1] === 0x1f && png.pixels[o + 2] === 0x21) ++background;
    }
  }
  const sd = Math.sqrt(Math.max(0, sum2 / n - (sum / n) ** 2));
  if (background > n / 2 || sd < 2) problems.push(`blank centre: sd ${sd.toFixed(2)}, ${background} background pixels`);
  console.log(`levels 0..${deepest}, ${toggles.length} toggles, centre sd ${sd.toFixed(1)}`);
} finally {
  await browser.close();
}
for (const p of problems) console.error(p);
console.log(problems.length ? `FAILED: ${problems.length} problem(s)` : 'viewer ok');
process.exit(problems.length ? 1 : 0);
