// Shared by the browser end-to-end tests (web/e2e.mjs, web/e2e-viewer.mjs): a static
// server for dist/, headless Debian Chromium through playwright-core, the page's test
// hook, and a not-blank check of a screenshot. Nothing is downloaded.
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const { chromium } = require('playwright-core');

const types = {
  '.html': 'text/html', '.js': 'text/javascript', '.wasm': 'application/wasm', '.png': 'image/png',
  '.json': 'application/json', '.csv': 'text/csv', '.toml': 'text/plain', '.jsonl': 'text/plain',
};

/** Serves `dist` on 127.0.0.1; resolves to { base, close }. */
export async function serve(dist) {
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, 'http://127.0.0.1');
    const file = path.join(dist, url.pathname === '/' ? 'index.html' : decodeURIComponent(url.pathname));
    if (!file.startsWith(dist) || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
      res.writeHead(404); res.end(); return;
    }
    res.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream' });
    fs.createReadStream(file).pipe(res);
  });
  await new Promise(r => server.listen(0, '127.0.0.1', r));
  return { base: `http://127.0.0.1:${server.address().port}/`, close: () => server.close() };
}

/** Headless Chromium with a fresh profile; `webgpu` adds SwiftShader WebGPU flags. */
export async function launch(webgpu = false) {
  const flags = ['--no-sandbox', '--disable-background-networking', '--disable-component-update',
    '--disable-sync', '--no-first-run'];
  if (webgpu) {
    flags.push('--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-vulkan=swiftshader', '--use-angle=swiftshader');
  }
  return chromium.launch({ executablePath: '/usr/bin/chromium', headless: true, args: flags });
}

/** Waits for the page's wasm module and returns a function reading its status (JSON). */
export async function hook(page) {
  await page.waitForFunction(() => {
    const h = window.risc || window.wasmBindings;
    return h && h.risc_test_status && h.risc_test_status() !== '';
  }, null, { timeout: 120000 });
  return () => page.evaluate(() => JSON.parse((window.risc || window.wasmBindings).risc_test_status()));
}

/** Distinct colours of a PNG screenshot, sampled (a blank page has a handful). */
export async function distinctColours(browser, file) {
  const b64 = fs.readFileSync(file).toString('base64');
  const check = await browser.newPage();
  const n = await check.evaluate(async src => {
    const img = new Image();
    img.src = src;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width; c.height = img.height;
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    const seen = new Set();
    for (let i = 0; i < d.length; i += 4 * 97) seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
    return seen.size;
  }, `data:image/png;base64,${b64}`);
  await check.close();
  return n;
}
