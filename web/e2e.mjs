// End-to-end test of the built playground (dist/) in headless Chromium, driven by
// playwright-core (npm) with Debian's /usr/bin/chromium; nothing is downloaded.
//
//   node web/e2e.mjs [--dist target/dist] [--seconds 20] [--until-success 0.9 --timeout 300]
//                    [--screenshot e2e.png] [--webgpu] [--train-in worker|page] [--device auto|cpu|gpu]
//                    [--train-on cpu|auto|gpu]
//                    [--env door|peg|minitaur|tabletop|…] [--preset NAME] [--compare] [--profile]
//                    [--shot-at-success] [--alone]
//
// Serves dist/ on 127.0.0.1, opens the page, presses play through the page's test hook
// (risc_test_play), waits, and asserts: the step counter advanced, the forward-Q heatmap
// changed, no console error or page error was logged, and the screenshot is not blank.
// With --until-success it also waits (up to --timeout s) for an eval success >= the value
// and reports the wall time, fps and env steps/s while training. --train-in picks where the
// run trains (through the URL hash; default: the page's default, a web worker) and the test
// asserts that the page reports it. --env opens a continuous task with its paper preset
// (--preset another);
// then the checks are that the scene is drawn and the success-critic slice refreshes.
// Every run also follows the page's link to the book (dist/docs/) and checks it loads,
// checks that the run beside it (the paper's contrast, RC or FBRL; --compare: required)
// trains in its own worker and advances (--alone: one run, nothing beside it), that the
// page reports its fps and the app's own ms per frame (frame_ms), and that the
// page's URL hash opens the same setup in a fresh page.
// --train-on picks where the SAC agents train (the `train_on` control): with `gpu` the test
// asserts that the run (and the run beside it) trains on a GPU adapter and took gradient
// steps there: each step's update read back from WebGPU between turns of the worker's event
// loop before the next step acts (on SwiftShader about one update per 1–3 s, so CI runs the
// point mass, whose learning starts at step 501).
// --profile prints where the training thread spent its time once learning has begun: the
// status's zone totals (the zones of `risc bench train`) differenced between the first poll
// with a critic update and the last, as CPU-ms per env step, beside the wall time per step.
import fs from 'node:fs';
import path from 'node:path';
import { serve, launch, hook, distinctColours, checkBookLink } from './e2e-common.mjs';

const args = process.argv.slice(2);
const opt = (name, def) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : def;
};
const flag = name => args.includes(`--${name}`);
const dist = path.resolve(opt('dist', 'target/dist'));
const seconds = Number(opt('seconds', '20'));
const untilSuccess = opt('until-success', null);
const timeout = Number(opt('timeout', '300'));
const shot = opt('screenshot', 'e2e.png');
const trainIn = opt('train-in', 'worker');
const device = opt('device', null);
const trainOn = opt('train-on', null);
const env = opt('env', null);
const preset = opt('preset', null);

const server = await serve(dist);
const base = server.base;
const browser = await launch(flag('webgpu'));
const failures = [];
const fail = m => { failures.push(m); console.log('FAIL', m); };
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  page.on('console', m => {
    if (m.type() === 'error') fail(`console error: ${m.text()}`);
    else console.log('[console]', m.text());
  });
  page.on('pageerror', e => fail(`page error: ${e}`));
  // The defaults need no hash; other settings go through the URL-hash controls.
  const controls = {};
  if (trainIn !== 'worker') controls.train_in = trainIn;
  if (device) controls.device = device;
  if (trainOn) controls.train_on = trainOn;
  if (env) { controls.env = env; controls.preset = preset || 'paper'; }
  else if (preset) controls.preset = preset;
  if (flag('alone')) controls.compare = null;
  const hash = Object.keys(controls).length ? '#' + encodeURIComponent(JSON.stringify(controls)) : '';
  await page.goto(base + hash);
  const status = await hook(page);
  const s0 = await status();
  console.log('before play:', JSON.stringify(s0));
  const panel = await page.evaluate(() => getComputedStyle(document.getElementById('error_panel')).display);
  if (panel !== 'none') fail('the error panel is shown');
  if (s0.train_in !== trainIn) fail(`the run trains in ${s0.train_in}, not ${trainIn}`);
  for (const f of await checkBookLink(browser, page)) fail(f);
  if (device) console.log(`maps device asked: ${device}`);
  await page.evaluate(() => (window.risc || window.wasmBindings).risc_test_play());
  const t0 = Date.now();
  let s = s0;
  let reached = null;
  let learning = null;
  const limit = untilSuccess ? timeout : seconds;
  while ((Date.now() - t0) / 1000 < limit) {
    await page.waitForTimeout(5000);
    s = await status();
    s.at = Date.now();
    if (learning === null && s.profile.zones['update: critic'].calls > 0) learning = s;
    const t = ((Date.now() - t0) / 1000).toFixed(0);
    const ret = r => (r === null || r === undefined ? 'null' : r.toFixed(0));
    const beside = s.compare ? ` | ${s.compare.method} step=${s.compare.step} eval=${s.compare.last_eval_success} return=${ret(s.compare.last_eval_return)} ` +
      `best=${s.compare.best_eval_success} env_steps/s=${s.compare.env_steps_per_s.toFixed(0)}` : '';
    console.log(`t=${t}s ${s.method} step=${s.step} eval=${s.last_eval_success} return=${ret(s.last_eval_return)} best=${s.best_eval_success} ` +
      `fps=${s.fps.toFixed(1)} frame_ms=${s.frame_ms.toFixed(1)} env_steps/s=${s.env_steps_per_s.toFixed(0)} updates/s=${s.updates_per_s.toFixed(0)}${beside}`);
    if (untilSuccess && s.best_eval_success >= Number(untilSuccess)) {
      reached = t;
      if (flag('shot-at-success')) await page.screenshot({ path: shot.replace(/\.png$/, '-success.png') });
      break;
    }
  }
  if (!(s.step > 0)) fail(`the step counter did not advance: ${s.step}`);
  // The training thread's zones reach the page: one env-step entry per step trained.
  const envSteps = s.profile.zones['env step'].calls;
  if (envSteps !== s.step) fail(`the status's profile counts ${envSteps} env steps, not ${s.step}`);
  if (env) {
    if (s.task !== env) fail(`the page runs ${s.task}, not ${env}`);
    if (!(s.scene_shapes > 0)) fail(`no scene drawn: ${s.scene_shapes}`);
    if (!(s.scene_trail > 0 && s.scene_trail <= s.step)) fail(`no object trail: ${s.scene_trail} points after ${s.step} steps`);
    if (s.slice_step === null || s.slice_step === s0.slice_step) fail(`the success-critic slice did not refresh: ${s0.slice_step} -> ${s.slice_step}`);
  } else if (s.q_forward_sum === s0.q_forward_sum) fail('the forward-Q heatmap did not change');
  if (s.error) fail(`app error: ${s.error}`);
  // The run beside it (the paper's contrast, on by default) trains in its own worker.
  if (s.compare) {
    const c = s.compare;
    console.log(`beside it: ${c.method} step=${c.step} (from ${s0.compare ? s0.compare.step : 0}) ` +
      `env_steps/s=${c.env_steps_per_s.toFixed(0)} train_in=${c.train_in}; page fps=${s.fps.toFixed(1)}`);
    if (!(c.step > (s0.compare ? s0.compare.step : 0))) fail(`the run beside it did not advance: ${c.step}`);
    if (c.train_in !== s.train_in) fail(`the run beside it trains in ${c.train_in}, the run in ${s.train_in}`);
    if (c.task !== s.task) fail(`the run beside it runs ${c.task}, not ${s.task}`);
    if (c.error) fail(`the run beside it: ${c.error}`);
  } else if (flag('compare')) fail('--compare: no run beside it');
  if (!(s.fps > 0)) fail(`the page reports no frames drawn: fps ${s.fps}`);
  console.log(s.trains_on);
  if (trainOn === 'gpu') {
    for (const r of [s, s.compare].filter(Boolean)) {
      if (!/^trains on: gpu: /.test(r.trains_on)) fail(`${r.method} does not train on a GPU: ${r.trains_on}`);
      if (!(r.updates > 0)) fail(`${r.method} took no gradient step on the GPU: ${r.updates}`);
    }
  }
  if (flag('profile')) printProfile(learning, s);
  console.log(s.maps_source);
  // The page's GPU draws 4rooms' maps; a continuous task's slice is the session's CPU one.
  if (device === 'gpu' && flag('webgpu') && !env && /CPU/.test(s.maps_source)) fail(`maps not on the GPU: ${s.maps_source}`);
  if (untilSuccess) {
    if (reached === null) fail(`eval success ${untilSuccess} not reached within ${timeout} s (best ${s.best_eval_success})`);
    else console.log(`ACCEPTANCE: eval success >= ${untilSuccess} after ${reached} s of wall time, step ${s.step}` +
      (s.compare ? `; beside it ${s.compare.method} at step ${s.compare.step}, best eval success ${s.compare.best_eval_success}` : ''));
  }
  // The URL round-trips: the page's own hash opens the same setup in a fresh page.
  const hashNow = await page.evaluate(() => window.location.hash);
  {
    const again = await browser.newPage({ viewport: { width: 800, height: 600 } });
    await again.goto(base + hashNow);
    const statusAgain = await hook(again);
    const s2 = await statusAgain();
    const pick = x => JSON.stringify([x.task, x.method, x.preset, x.compare && x.compare.method]);
    if (pick(s2) !== pick(s)) fail(`the URL did not round-trip: ${pick(s2)} from ${pick(s)}`);
    else console.log(`URL round-trip: ${pick(s2)}`);
    await again.close();
  }
  await page.screenshot({ path: shot });
  const colours = await distinctColours(browser, shot);
  console.log(`screenshot ${shot}: ${colours} distinct colours (sampled)`);
  if (colours < 20) fail(`the screenshot looks blank (${colours} colours)`);
  console.log('final:', JSON.stringify(s));
} finally {
  await browser.close();
  server.close();
}
if (failures.length) { console.log(`e2e: ${failures.length} failure(s)`); process.exit(1); }
console.log('e2e: ok');

// The zone table between two statuses: CPU-ms per env step and share, largest first.
function printProfile(a, b) {
  if (a === null || b.step <= a.step) { fail('--profile: no learning steps between two polls'); return; }
  const steps = b.step - a.step;
  const rows = Object.keys(b.profile.zones).map(z => [z, b.profile.zones[z].s - a.profile.zones[z].s])
    .filter(([, dt]) => dt > 0).sort((x, y) => y[1] - x[1]);
  const total = rows.reduce((acc, [, dt]) => acc + dt, 0);
  const wall = (b.at - a.at) / 1000;
  console.log(`PROFILE steps ${a.step}..${b.step} (${steps}): wall ${(1000 * wall / steps).toFixed(2)} ms/step ` +
    `(${(steps / wall).toFixed(1)} env steps/s), inside zones ${(1000 * total / steps).toFixed(2)} ms/step, ` +
    `GEMM ${(1000 * (b.profile.gemm_s - a.profile.gemm_s) / steps).toFixed(2)} ms/step`);
  for (const [z, dt] of rows) {
    console.log(`PROFILE | ${z} | ${(1000 * dt / steps).toFixed(3)} | ${(100 * dt / total).toFixed(1)} % |`);
  }
}
