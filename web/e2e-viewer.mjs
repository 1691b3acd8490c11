// End-to-end test of the playground's viewer ("Watch a run") in headless Chromium:
//
//   node web/e2e-viewer.mjs [--dist target/dist] [--shots DIR]
//
// Opens the committed tabletop RISC seed-0 run from the gallery served beside the page
// (dist/runs/), moves the timeline to 150k and to 50k through the test hook, and asserts
// that the deployed policy of the nearest snapshot succeeds at 150k and fails at 50k, as
// the run's eval.csv says; opens the 4rooms RC and RISC runs side by side on one timeline
// and checks both follow it; deploys the door's 100k snapshot (it succeeds, as its eval.csv
// says); then drops a truncated snapshot on the page
// and checks that the error names the file while the open runs stay. Screenshots of each
// view go to --shots (default target/e2e-viewer).
import fs from 'node:fs';
import path from 'node:path';
import { serve, launch, hook, distinctColours } from './e2e-common.mjs';

const args = process.argv.slice(2);
const opt = (name, def) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : def;
};
const dist = path.resolve(opt('dist', 'target/dist'));
const shots = path.resolve(opt('shots', 'target/e2e-viewer'));
fs.mkdirSync(shots, { recursive: true });
const TABLETOP = 'tabletop/viewer/tabletop-risc-s0';
const RC = 'four-rooms/viewer/four-rooms-rc-s0';
const RISC = 'four-rooms/viewer/four-rooms-risc-s0';
const DOOR = 'door/viewer/door-risc-s0';

// What eval.csv says at the two steps.
const evalAt = (run, step) => {
  const rows = fs.readFileSync(path.join(dist, 'runs', run, 'eval.csv'), 'utf8').trim().split('\n').slice(1);
  const row = rows.map(r => r.split(',')).find(r => Number(r[0]) === step);
  return Number(row[1]);
};

const server = await serve(dist);
const browser = await launch();
const failures = [];
const fail = m => { failures.push(m); console.log('FAIL', m); };
const t0 = Date.now();
const since = () => `${((Date.now() - t0) / 1000).toFixed(1)}s`;
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  page.on('console', m => {
    if (m.type() === 'error') fail(`console error: ${m.text()}`);
  });
  page.on('pageerror', e => fail(`page error: ${e}`));
  await page.goto(server.base);
  const status = await hook(page);
  const call = (f, ...a) => page.evaluate(([f, a]) => (window.risc || window.wasmBindings)[f](...a), [f, a]);
  // Polls the status until `pred` holds (or fails after `seconds`).
  const until = async (what, pred, seconds = 90) => {
    const end = Date.now() + seconds * 1000;
    for (;;) {
      const s = await status();
      if (pred(s.viewer)) return s.viewer;
      if (Date.now() > end) { fail(`${what}: not within ${seconds} s: ${JSON.stringify(s.viewer)}`); return s.viewer; }
      await page.waitForTimeout(250);
    }
  };
  const shot = async name => {
    await page.waitForTimeout(600);
    const file = path.join(shots, `${name}.png`);
    await page.screenshot({ path: file });
    const n = await distinctColours(browser, file);
    console.log(`screenshot ${file}: ${n} colours (sampled)`);
    if (n < 20) fail(`${name}: the screenshot looks blank (${n} colours)`);
  };

  await call('risc_test_open', TABLETOP, false);
  const loadStart = Date.now();
  let v = await until('the tabletop run opens', v => v.runs.length === 1 && v.runs[0].snapshots.length > 0);
  const ms = v.runs[0].load_ms;
  console.log(`opened ${TABLETOP} in ${((Date.now() - loadStart) / 1000).toFixed(2)} s as the test polls ` +
    `(fetch ${ms.read.toFixed(0)} ms, parse ${ms.parse.toFixed(0)} ms, first deployed episode ${ms.deploy.toFixed(0)} ms; ` +
    `${v.runs[0].snapshots.length} snapshots)`);
  v = await until("the paper's curve", v => v.runs[0].paper_points > 0);
  console.log(`the paper's RISC tabletop curve: ${v.runs[0].paper_points} points (${v.paper})`);
  for (const [step, expect] of [[150000, true], [50000, false]]) {
    const said = evalAt(TABLETOP, step);
    if ((said === 1) !== expect && (said === 0) === expect) fail(`eval.csv at ${step} says ${said}`);
    await call('risc_test_seek', step);
    v = await until(`the deployed episode at ${step}`, v => v.runs[0].results.some(r => r.snapshot_step === step));
    const r = v.runs[0].results.find(r => r.snapshot_step === step);
    console.log(`step ${step}: eval.csv success ${said}; the page's deployed policy ${r.success ? 'succeeded' : 'failed'} at ${since()}`);
    if (r.success !== expect) fail(`at ${step} the deployed policy ${r.success ? 'succeeded' : 'failed'}; eval.csv says ${said}`);
    if (v.runs[0].snapshot_step !== step) fail(`at ${step} the snapshot of ${v.runs[0].snapshot_step} runs`);
    await call('risc_test_seek', step);
    await shot(`viewer-tabletop-${step / 1000}k`);
  }

  await call('risc_test_open', RC, false);
  await call('risc_test_open', RISC, true);
  v = await until('two 4rooms runs side by side', v => v.runs.length === 2 && v.runs.every(r => r.fig3 > 0));
  await call('risc_test_seek', 30000);
  v = await until('both follow the timeline', v => v.runs.every(r => r.maps_step === 30000 && r.snapshot_step === 30000));
  console.log(`side by side: ${v.runs.map(r => `${r.method} maps ${r.maps_step} snapshot ${r.snapshot_step}`).join(', ')}`);
  await shot('viewer-four-rooms-rc-vs-risc-30k');

  await call('risc_test_open', DOOR, false);
  v = await until('the door run opens', v => v.runs.length === 1 && v.runs[0].env === 'door');
  await call('risc_test_seek', 100000);
  v = await until('the door episode at 100k', v => v.runs[0].results.some(r => r.snapshot_step === 100000));
  const door = v.runs[0].results.find(r => r.snapshot_step === 100000);
  console.log(`door at 100k: eval.csv success ${evalAt(DOOR, 100000)}; the deployed policy ${door.success ? 'succeeded' : 'failed'}`);
  if (door.success !== (evalAt(DOOR, 100000) === 1)) fail('the door policy at 100k disagrees with eval.csv');
  await call('risc_test_seek', 100000);
  await shot('viewer-door-100k');

  // Drop a run's files with a truncated snapshot: the error names it, the door stays open.
  const before = (await status()).viewer;
  await page.evaluate(async base => {
    const dt = new DataTransfer();
    for (const f of ['config.toml', 'eval.csv', 'snapshots/index.csv', 'snapshots/step-000050000.bin']) {
      let bytes = new Uint8Array(await (await fetch(`${base}/${f}`)).arrayBuffer());
      if (f.endsWith('.bin')) bytes = bytes.slice(0, 1000);
      dt.items.add(new File([bytes], f.split('/').pop()));
    }
    const canvas = document.getElementById('the_canvas_id');
    canvas.dispatchEvent(new DragEvent('dragover', { dataTransfer: dt, bubbles: true, cancelable: true }));
    canvas.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, bubbles: true, cancelable: true }));
  }, `runs/${TABLETOP}`);
  v = await until('the dropped file is refused', v => v.error !== null && !v.loading);
  console.log(`dropped a truncated snapshot: ${v.error}`);
  if (!/step-000050000\.bin/.test(v.error) || !/truncated/.test(v.error)) fail(`the error does not name the truncated file: ${v.error}`);
  if (v.runs.length !== before.runs.length || v.runs[0].source !== before.runs[0].source) fail('the open run was lost');
  await shot('viewer-dropped-truncated');
  const panel = await page.evaluate(() => getComputedStyle(document.getElementById('error_panel')).display);
  if (panel !== 'none') fail('the page error panel is shown');
} finally {
  await browser.close();
  server.close();
}
if (failures.length) { console.log(`e2e-viewer: ${failures.length} failure(s)`); process.exit(1); }
console.log(`e2e-viewer: ok (${since()})`);
