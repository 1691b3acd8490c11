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
  '.css': 'text/css', '.svg': 'image/svg+xml', '.woff2': 'font/woff2', '.woff': 'font/woff', '.ttf': 'font/ttf',
};

/** Serves `dist` on 127.0.0.1; resolves to { base, close }. */
export async function serve(dist) {
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, 'http://127.0.0.1');
    let file = path.join(dist, decodeURIComponent(url.pathname));
    // A directory serves its index.html (the page itself, the book at docs/).
    if (file.startsWith(dist) && fs.existsSync(file) && fs.statSync(file).isDirectory()) {
      file = path.join(file, 'index.html');
    }
    if (!file.startsWith(dist) || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
      res.writeHead(404); res.end(); return;
    }
    res.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream' });
    fs.createReadStream(file).pipe(res);
  });
  await new Promise(r => server.listen(0, '127.0.0.1', r));
  return { base: `http://127.0.0.1:${server.address().port}/`, close: () => server.close() };
}

/**
 * Follows the page's link to the book (`#book_link`, dist/docs/ from web/book.sh) and checks
 * that the book is there: its title, its table of contents, and a chapter page it links to.
 * Returns the failures, an empty list when the book is fine.
 */
export async function checkBookLink(browser, page) {
  const failures = [];
  const href = await page.evaluate(() => {
    const a = document.getElementById('book_link');
    return a ? a.href : null;
  });
  if (!href) return ['the page has no book link (#book_link)'];
  const book = await browser.newPage();
  try {
    const res = await book.goto(href);
    if (!res || res.status() !== 200) return [`the book link ${href} answers ${res && res.status()}`];
    const title = await book.title();
    if (!/risc/i.test(title)) failures.push(`the book's title is "${title}", not the risc book (was mdbook on PATH?)`);
    const chapter = await book.evaluate(() => {
      const a = [...document.querySelectorAll('a')].find(x => x.getAttribute('href') === 'concepts.html');
      return a ? a.href : null;
    });
    if (!chapter) failures.push('the book has no link to its Concepts chapter');
    else {
      const res2 = await book.goto(chapter);
      const h1 = await book.evaluate(() => (document.querySelector('main h1') || {}).textContent || '');
      if (!res2 || res2.status() !== 200 || !/Concepts/.test(h1)) failures.push(`the Concepts chapter did not load (${res2 && res2.status()}, h1 "${h1}")`);
      else console.log(`book: ${href} "${title}", chapter "${h1}"`);
    }
  } finally {
    await book.close();
  }
  return failures;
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
