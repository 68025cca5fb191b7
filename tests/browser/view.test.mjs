// Real-browser tests of the pages of `cdpr-aan view` and `cdpr-aan clinic` (run by .ci/run
// after the Rust tests):
// Debian's chromium, headless, driven by playwright-core. Screenshots go to
// target/browser/. Needs target/release/cdpr-aan and /usr/bin/chromium.
import { chromium } from "playwright-core";
import { spawn, execFileSync } from "node:child_process";
import { mkdirSync, statSync, rmSync, writeFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import assert from "node:assert/strict";

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
const bin = process.env.CDPR_AAN_BIN || path.join(root, "target/release/cdpr-aan");
const out = path.join(root, "target/browser");
rmSync(out, { recursive: true, force: true });
mkdirSync(out, { recursive: true });

const run = (...args) => execFileSync(bin, args, { stdio: ["ignore", "pipe", "inherit"] }).toString();

// no test may hang CI: every wait is bounded, and so is the whole file
setTimeout(() => { console.log("FAIL the browser tests took more than 4 minutes"); process.exit(1); }, 240000).unref();
const within = (ms, what, promise) => Promise.race([
  promise,
  new Promise((_, reject) => setTimeout(() => reject(new Error(`${what}: nothing after ${ms} ms`)), ms).unref()),
]);

// a process that prints its URL on its first stdout line; `exited` is its exit code (the
// listener is attached at spawn, so a quick exit is not missed)
function start(args) {
  const child = spawn(bin, args, { stdio: ["ignore", "pipe", "inherit"] });
  const exited = new Promise((resolve) => child.on("exit", (code) => resolve(code)));
  const url = new Promise((resolve, reject) => {
    let text = "";
    child.stdout.on("data", (d) => {
      text += d;
      const m = text.match(/http:\/\/127\.0\.0\.1:\d+\/\S*/);
      if (m) resolve(m[0]);
    });
    exited.then((code) => reject(new Error(`${args[0]} exited with ${code} before serving`)));
  });
  return within(30000, `${args[0]} to serve`, url).then((u) => ({ child, url: u, exited }));
}

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"],
});

async function open(url) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  const errors = [];
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  const requests = [];
  page.on("request", (r) => requests.push(r.url()));
  await page.goto(url);
  return { page, errors, requests };
}

const canvasImage = (page) => page.$eval("#robot", (c) => c.toDataURL());
const blank = (page) => page.$eval("#robot", (c) => {
  const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
  let inked = 0;
  for (let k = 3; k < d.length; k += 4) if (d[k] > 0) inked++;
  return inked < 100;
});
let failed = 0;
async function test(name, body) {
  try { await body(); console.log(`ok   ${name}`); }
  catch (e) { failed++; console.log(`FAIL ${name}\n     ${e.stack || e}`); }
}

const sim = path.join(out, "sim1");
run("simulate", "sim1", "--cycles", "2", "--out", sim);

await test("a sim1 folder's page loads, animates to scale and plots", async () => {
  const { child, url } = await start(["view", sim, "--port", "0"]);
  try {
    const { page, errors } = await open(url);
    await page.waitForFunction(() => window.cdprView && window.cdprView.ready);
    assert.equal(await blank(page), false, "the robot canvas is drawn");
    const before = await canvasImage(page);
    await page.$eval("#scrub", (s) => { s.value = String(Math.floor(s.max * 0.6)); s.dispatchEvent(new Event("input")); });
    const after = await canvasImage(page);
    assert.notEqual(after, before, "scrubbing moves the robot");
    const points = await page.evaluate(() => window.cdprView.plots.map((p) => p.data[0].length));
    assert.ok(points.length >= 5 && points.every((n) => n > 1000), `plots have data: ${points}`);
    await page.click("#play");
    await page.waitForTimeout(400);
    const playing = await page.evaluate(() => window.cdprView.i);
    assert.ok(playing > 0, "play advances time");
    await page.screenshot({ path: path.join(out, "view-sim1.png") });
    // the replay puts the plots beside the robot at 1400 px, not below its table
    const boxes = await page.evaluate(() => {
      const r = (id) => document.getElementById(id).getBoundingClientRect();
      return { robot: r("robot"), plots: r("plots") };
    });
    assert.ok(boxes.plots.left >= boxes.robot.right && boxes.plots.top < boxes.robot.bottom,
      `plots beside the robot: ${JSON.stringify(boxes)}`);
    assert.ok(boxes.plots.right > 1300, `the plots use the full width: ${JSON.stringify(boxes.plots)}`);
    // a scale bar of a round length, and cable colours over the run's own tension range
    const bar = await page.evaluate(() => window.cdprView.scaleBar);
    assert.ok([0.1, 0.2, 0.5, 1].includes(bar.metres) && bar.pixels > 40, `scale bar: ${JSON.stringify(bar)}`);
    const range = await page.evaluate(() => window.cdprView.run.tension);
    assert.ok(range.min >= 5 - 1e-9 && range.max < 400 && range.max > range.min, `tension range: ${JSON.stringify(range)}`);
    assert.deepEqual(errors, [], "no console errors");
  } finally { child.kill(); }
});

await test("the live page receives updates from simulate --view", async () => {
  const { child, url, exited } = await start(["simulate", "sim1", "--cycles", "1", "--view", "0", "--out", path.join(out, "live")]);
  try {
    const { page, errors } = await open(url);
    await page.waitForFunction(() => window.cdprView && window.cdprView.samples > 10, null, { timeout: 10000 });
    const first = await page.evaluate(() => window.cdprView.samples);
    await page.waitForTimeout(500);
    const later = await page.evaluate(() => window.cdprView.samples);
    assert.ok(later > first, `updates keep arriving: ${first} then ${later}`);
    assert.equal(await page.textContent("#status"), "live");
    await page.screenshot({ path: path.join(out, "view-live.png") });
    await page.waitForFunction(() => document.getElementById("status").textContent === "run ended", null, { timeout: 15000 });
    const code = await within(30000, "simulate --view to exit", exited);
    assert.equal(code, 0, "simulate --view completes and publishes its folder");
    statSync(path.join(out, "live", "summary.json"));
    assert.deepEqual(errors, [], "no console errors");
  } finally { child.kill(); }
});

await test("the self-contained HTML renders from file:// with no network request", async () => {
  const html = path.join(out, "sim1.html");
  run("view", sim, "--html", html);
  assert.ok(statSync(html).size < 20e6, "under 20 MB");
  const { page, errors, requests } = await open("file://" + html);
  await page.waitForFunction(() => window.cdprView && window.cdprView.ready);
  assert.equal(await blank(page), false, "drawn offline");
  const foreign = requests.filter((u) => !u.startsWith("file://") && !u.startsWith("data:"));
  assert.deepEqual(foreign, [], "no network requests");
  await page.screenshot({ path: path.join(out, "view-html.png") });
  assert.deepEqual(errors, [], "no console errors");
});

await test("a reproduce folder offers its three runs", async () => {
  const paper = path.join(out, "paper");
  run("reproduce", "--out", paper);
  const { child, url } = await start(["view", paper, "--port", "0"]);
  try {
    const { page, errors } = await open(url);
    await page.waitForFunction(() => window.cdprView && window.cdprView.ready);
    const runs = await page.$$eval("#run option", (os) => os.map((o) => o.textContent));
    assert.deepEqual(runs, ["sim1", "sim2", "sim3"]);
    await page.selectOption("#run", "sim3");
    await page.waitForFunction(() => window.cdprView.run.name === "sim3");
    assert.deepEqual(errors, []);
  } finally { child.kill(); }
});

await test("a benchmark folder's page has its table, rounded, and no robot canvas", async () => {
  const bench = path.join(out, "bench");
  run("benchmark", "--laws", "aan,pd", "--abilities", "0.5:0.5:1", "--subjects", "able", "--cycles", "1", "--out", bench);
  const html = path.join(out, "bench.html");
  run("view", bench, "--html", html);
  const { page, errors } = await open("file://" + html);
  await page.waitForFunction(() => window.cdprView && window.cdprView.ready);
  assert.equal(await page.$("#robot"), null, "no robot canvas without a run");
  assert.equal(await page.$("#play"), null, "no play controls without a run");
  const cells = await page.$$eval("#study td", (tds) => tds.map((t) => t.textContent));
  assert.ok(cells.length > 10, `the table: ${cells.length} cells`);
  const long = cells.filter((t) => /^-?\d*\.\d+(e-?\d+)?$/.test(t) && t.replace(/e.*$/, "").replace(/[-.]/g, "").replace(/^0+/, "").length > 4);
  assert.deepEqual(long, [], "numbers to 4 significant digits");
  await page.screenshot({ path: path.join(out, "view-benchmark.png") });
  assert.deepEqual(errors, [], "no console errors");
});

await test("serve --view streams the session live, and its folder replays from session.mcap", async () => {
  const plant = spawn(bin, ["plant", "sim1", "--listen", "127.0.0.1:0", "--wait", "30"], { stdio: ["ignore", "pipe", "ignore"] });
  const addr = await within(30000, "plant to listen", new Promise((resolve) => {
    let text = "";
    plant.stdout.on("data", (d) => { text += d; const m = text.match(/plant listening on (\S+)/); if (m) resolve(m[1]); });
  }));
  const session = path.join(out, "session");
  // sim1 with a 50-period watchdog: without real-time priority, beside chromium on two
  // cores, the plant's datagrams can be late by more than the 5 ms default
  const scenario = path.join(out, "sim1-loopback.toml");
  writeFileSync(scenario, run("scenario", "show", "sim1") + "\n[supervisor]\nwatchdog_periods = 50\n");
  try {
    const { url, exited } = await start(["serve", scenario, "--robot", addr, "--out", session, "--cycles", "1", "--priority", "0", "--view", "0"]);
    const { page, errors } = await open(url);
    await page.waitForFunction(() => window.cdprView && window.cdprView.samples > 10, null, { timeout: 10000 });
    assert.equal(await page.textContent("#status"), "live");
    await page.waitForFunction(() => document.getElementById("status").textContent === "run ended", null, { timeout: 15000 });
    const code = await within(30000, "serve to exit", exited);
    assert.equal(code, 0, "serve completes");
    assert.deepEqual(errors, [], "no console errors live");
  } finally { plant.kill(); }
  const { child, url } = await start(["view", session, "--port", "0"]);
  try {
    const { page, errors } = await open(url);
    await page.waitForFunction(() => window.cdprView && window.cdprView.ready);
    const rows = await page.evaluate(() => window.cdprView.run.cols.t.length);
    assert.ok(rows > 2000, `the session's periods: ${rows}`);
    assert.equal(await blank(page), false);
    await page.screenshot({ path: path.join(out, "view-session.png") });
    assert.deepEqual(errors, [], "no console errors in the replay");
  } finally { child.kill(); }
});

await test("clinic shows a store of 3 patients and 12 sessions, read only", async () => {
  const dir = path.join(out, "clinic");
  mkdirSync(dir, { recursive: true });
  const db = path.join(dir, "sessions.sqlite");
  const scenario = path.join(dir, "short.toml");
  writeFileSync(scenario, 'name = "short"\ncycles = 2\n[trajectory]\nkind = "gait"\nperiod = 3.0\n[controller]\nrho = 0.1\naccel_filter_time = 0.0\n[subject]\nkind = "able"\nability = 0.5\n');
  for (const p of ["P31", "P32", "P33"]) {
    run("patients", "add", p, "--db", db);
    ["2026-01-05", "2026-01-07", "2026-01-09", "2026-01-12"].forEach((d, k) => {
      run("simulate", scenario, "--summary-only", "--patient", p, "--date", d, "--resume", "--db", db, "--out", path.join(dir, `${p}-${k}`));
    });
  }
  const { child, url } = await start(["clinic", "--db", db, "--port", "0"]);
  try {
    const { page, errors } = await open(url);
    await page.waitForFunction(() => document.querySelectorAll("tr.patient").length === 3, null, { timeout: 10000 });
    let sessions = 0;
    for (const id of ["P31", "P32", "P33"]) {
      await page.click(`tr.patient:has-text("${id}")`);
      await page.waitForFunction((id) => {
        const h = document.querySelector("#patient h2");
        return h && h.textContent === `Patient ${id}` && document.querySelectorAll("#sessions tr.session").length > 0;
      }, id, { timeout: 10000 });
      sessions += await page.$$eval("#sessions tr.session", (r) => r.length);
      assert.equal(await page.$$eval("#figures svg", (s) => s.length), 3, "three progress figures");
    }
    assert.equal(sessions, 12, "every session listed");
    await page.screenshot({ path: path.join(out, "clinic.png") });
    assert.deepEqual(errors, [], "no console errors");
  } finally { child.kill(); }
});

await browser.close();
if (failed) { console.log(`${failed} browser test(s) failed`); process.exit(1); }
console.log("browser tests passed; screenshots in target/browser/");
