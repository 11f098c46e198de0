// End-to-end test of the Tessera control panel in headless Chromium (Debian's, never a
// downloaded one), driven by crates/tools/tests/panel.rs:
//
//   node panel_e2e.mjs URL OUTDIR
//
// It drags an opacity node, waits for the first full-quality frame that shows the change,
// saves the transfer function (TOML), loads a preset and saves it (ParaView JSON), loads the
// saved TOML back, turns the camera, saves it as a ParaView .pvcc and loads it back after a
// reset, sends an invalid message and expects the error in the page, and saves a
// screenshot of the wall. After each picture-changing step it prints `STEP <name> <file>` and
// waits for a line on stdin (the Rust side compares the window with `tessera render --tf`).
import { chromium } from "playwright-core";
import { createInterface } from "node:readline";
import { join } from "node:path";

const [url, outDir] = process.argv.slice(2);
if (!url || !outDir) {
  console.error("usage: node panel_e2e.mjs URL OUTDIR");
  process.exit(2);
}
const stdin = createInterface({ input: process.stdin });
const lines = stdin[Symbol.asyncIterator]();
async function step(name, file) {
  console.log(`STEP ${name} ${file ?? ""}`);
  const { value, done } = await lines.next();
  if (done || value.trim() !== "next") throw new Error(`after ${name}: the test said ${value}`);
}
const fail = (msg) => { throw new Error(msg); };

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
});
try {
  const page = await browser.newPage({ acceptDownloads: true, viewport: { width: 1300, height: 900 } });
  page.on("pageerror", (e) => console.error(`page error: ${e.message}`));
  await page.goto(url);
  await page.waitForFunction(() => window.tessera && window.tessera.open && window.tessera.tf &&
    window.tessera.hello && window.tessera.status, null, { timeout: 30000 });

  // Waits until message `id` took effect and a full-quality frame after it was presented.
  const settle = async (id, what) => {
    if (id == null) fail(`${what}: no message id`);
    await page.waitForFunction((id) => {
      const t = window.tessera, f = t.appliedFrame(id), s = t.status;
      return f !== undefined && s && s.frame >= f + 1 && s.lod === "full";
    }, id, { timeout: 30000 }).catch(async (e) => {
      const errs = await page.evaluate(() => JSON.stringify(window.tessera.errors));
      fail(`${what}: no full-quality frame after message ${id} (${e.message}); errors ${errs}`);
    });
  };
  const download = async (selector, file) => {
    const [d] = await Promise.all([page.waitForEvent("download"), page.click(selector)]);
    const path = join(outDir, file);
    await d.saveAs(path);
    const failure = await d.failure();
    if (failure) fail(`download ${selector}: ${failure}`);
    return path;
  };

  // 1. Drag the right end node of the opacity ramp from 1 down to about 0.3.
  const n = await page.evaluate(() => window.tessera.tf.opacity.length);
  const from = await page.evaluate((i) => window.tessera.nodeOnPage(i), n - 1);
  const [hi] = await page.evaluate(() => [window.tessera.tf.range[1]]);
  const to = await page.evaluate((x) => window.tessera.pointOnPage(x, 0.3), hi);
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  for (let k = 1; k <= 8; k++) {
    await page.mouse.move(from.x, from.y + ((to.y - from.y) * k) / 8);
  }
  await page.mouse.up();
  await page.waitForFunction(() => window.tessera.lastTfId !== undefined);
  // The last message of the drag (sent on release) is the one to wait for.
  await page.waitForTimeout(100);
  await settle(await page.evaluate(() => window.tessera.lastTfId), "drag");
  const y = await page.evaluate(() => window.tessera.tf.opacity.at(-1).opacity);
  if (!(y > 0.2 && y < 0.4)) fail(`the dragged node is at opacity ${y}, expected about 0.3`);
  const dragged = await download("#save-toml", "dragged.toml");
  await step("drag", dragged);

  // 2. Load a built-in preset; save it as ParaView JSON.
  const preset = "Viridis (matplotlib)";
  await page.selectOption("#preset", preset);
  await page.click("#load-preset");
  await page.waitForFunction(() => window.tessera.lastPresetId !== undefined);
  await settle(await page.evaluate(() => window.tessera.lastPresetId), "preset");
  await page.waitForFunction((p) => window.tessera.tf.name === p, preset, { timeout: 10000 });
  const presetFile = await download("#save-json", "preset.json");
  await step("preset", presetFile);

  // 3. Load the saved TOML back: the picture of step 1 again.
  await page.setInputFiles("#load-tf", dragged);
  await page.waitForFunction(() => window.tessera.lastLoadId !== undefined);
  await settle(await page.evaluate(() => window.tessera.lastLoadId), "load");
  await step("reload", dragged);

  // 3b. Turn the camera, save it for ParaView, reset, load the saved file back: the turned
  // view again (the Rust side renders it with `--camera` the saved .pvcc).
  await page.fill("#azimuth", "40");
  await page.click('[data-move="azimuth"]');
  await settle(await page.evaluate(() => window.tessera.lastCameraId), "azimuth");
  const cam = await download("#save-camera-pvcc", "camera.pvcc");
  const turned = await page.evaluate(() => window.tessera.lastCameraId);
  await page.click('[data-cam="reset"]');
  await page.waitForFunction((id) => window.tessera.lastCameraId !== id, turned);
  await settle(await page.evaluate(() => window.tessera.lastCameraId), "reset");
  const reset = await page.evaluate(() => window.tessera.lastCameraId);
  await page.setInputFiles("#load-camera", cam);
  await page.waitForFunction((id) => window.tessera.lastCameraId !== id, reset);
  await settle(await page.evaluate(() => window.tessera.lastCameraId), "load camera");
  await step("camera", cam);

  // 4. An invalid message is refused with an error in the page; the job keeps running.
  const bad = await page.evaluate(() => window.tessera.send({ type: "range", min: 5, max: 1 }));
  await page.waitForFunction((id) => window.tessera.errors.some((e) => e.id === id), bad, { timeout: 10000 });
  const shown = await page.textContent("#errors");
  if (!shown.includes("min < max")) fail(`the page shows ${shown}`);
  // Requests without the token, and a WebSocket from another origin (with the right token),
  // are refused.
  const noToken = await page.evaluate(async () => (await fetch("/tf.toml?token=wrong")).status);
  if (noToken !== 403) fail(`a request with a wrong token got ${noToken}`);
  const other = await browser.newPage();
  await other.goto("data:text/html,<p>elsewhere</p>");
  const wsUrl = await page.evaluate(() =>
    `ws://${location.hostname}:${window.TESSERA_WS_PORT}/${location.search}`);
  const foreign = await other.evaluate((u) => new Promise((res) => {
    const w = new WebSocket(u);
    w.onopen = () => res("open");
    w.onerror = () => res("refused");
  }), wsUrl);
  if (foreign !== "refused") fail(`a WebSocket from another origin was ${foreign}`);
  await other.close();
  const f0 = await page.evaluate(() => window.tessera.status.frame);
  await page.waitForFunction((f) => window.tessera.status.frame > f + 2, f0, { timeout: 10000 });

  // 5. A screenshot of the whole wall.
  const shot = await download("#screenshot", "wall.png");
  console.log(`SHOT ${shot}`);
  console.log("DONE");
} catch (e) {
  console.log(`FAIL ${e.message}`);
  process.exitCode = 1;
} finally {
  await browser.close();
  stdin.close();
}
