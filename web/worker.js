// The playground's training worker. It loads the same wasm module as the page and runs
// the page's run in a `TrainWorker` (src/bin/playground.rs): commands arrive as bytes,
// updates (bytes) go back at most every 50 ms. Training owns this thread, so the page
// only draws. Started by `platform::TrainingWorker::spawn("./worker.js")`.
import init, { TrainWorker } from './playground.js';

const early = [];
self.onmessage = e => early.push(e.data);
await init();
const worker = new TrainWorker();
const command = data => {
  const err = worker.command(new Uint8Array(data));
  if (err) throw new Error(err);
};
self.onmessage = e => command(e.data);
for (const data of early) command(data);

// A zero-delay yield that, unlike setTimeout(0), is not clamped to 4 ms.
const channel = new MessageChannel();
const BUDGET_MS = 30;
function tick() {
  const update = worker.tick(BUDGET_MS);
  if (update) self.postMessage(update, [update.buffer]);
  const wait = worker.wait_ms();
  if (wait > 0) setTimeout(tick, wait);
  else channel.port2.postMessage(null);
}
channel.port1.onmessage = tick;
tick();
