// End-to-end test of the dashboard in a real browser: the real `sealdem serve` binary on
// port 0 with a fresh data directory, Debian's headless Chromium driven by playwright-core.
// It loads the page, checks a field error from the server lands next to its field, runs the
// `quick` preset shortened to 4 ms of simulated time, watches the progress advance and the
// charts gain points from the live stream (no reload), waits for the job to finish,
// submits a second one from the keyboard and overlays both, cancels a third, and fails on
// any console error. Screenshots go to the artifacts folder.
//
// Environment: SEALDEM_BIN (the binary; else it is built with cargo), CHROMIUM
// (default /usr/bin/chromium), SEALDEM_BROWSER_ARTIFACTS (default tests/browser/artifacts),
// SEALDEM_BROWSER_WEB_DIR (serve the page from this folder, e.g. web/dist, not the binary's).
// Usage: node tests/browser/dashboard.mjs   (scripts/browser-test installs what it needs)

import { spawn, execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, "../..");
const artifacts = path.resolve(process.env.SEALDEM_BROWSER_ARTIFACTS || path.join(here, "artifacts"));
const CHROMIUM = process.env.CHROMIUM || "/usr/bin/chromium";
const CHROMIUM_FLAGS = [
  "--headless",
  "--no-sandbox",
  "--disable-quic",
  "--no-first-run",
  "--disable-background-networking",
  "--disable-component-update",
  "--disable-sync",
  // WebGL in software, for the Rerun web viewer.
  "--use-angle=swiftshader",
  "--enable-unsafe-swiftshader",
  "--ignore-gpu-blocklist",
];
// Whole run: a quick job at 4 ms takes about 20 s on two cores; three of them and a build.
const WATCHDOG_MS = 8 * 60 * 1000;
const JOB_TIMEOUT_MS = 180 * 1000;

let passed = 0;
let failed = 0;
const cleanups = [];

function ok(name) {
  passed += 1;
  console.log(`ok - ${name}`);
}

class Failure extends Error {}
function check(cond, name, detail = "") {
  if (!cond) throw new Failure(`${name}${detail ? `: ${detail}` : ""}`);
  ok(name);
}

function sealdemBinary() {
  if (process.env.SEALDEM_BIN) return path.resolve(process.env.SEALDEM_BIN);
  const target = process.env.CARGO_TARGET_DIR || path.join(os.homedir(), ".cache/sealdem-target");
  console.log("# building the release binary (set SEALDEM_BIN to skip)");
  execFileSync("cargo", ["build", "--release", "--locked", "-p", "sealdem"], {
    cwd: repo,
    stdio: "inherit",
    env: { ...process.env, CARGO_TARGET_DIR: target },
  });
  return path.join(target, "release/sealdem");
}

/** Starts `sealdem serve` on 127.0.0.1:0; resolves with its base URL from the stdout line. */
function startServer(bin, dataDir, logFile) {
  const log = fs.openSync(logFile, "w");
  // The test checks the files embedded in the binary, unless SEALDEM_BROWSER_WEB_DIR asks
  // for a folder on disk (working on the page without rebuilding the binary).
  const env = { ...process.env };
  delete env.SEALDEM_WEB_DIR;
  if (process.env.SEALDEM_BROWSER_WEB_DIR) env.SEALDEM_WEB_DIR = path.resolve(process.env.SEALDEM_BROWSER_WEB_DIR);
  const child = spawn(bin, ["serve", "--listen", "127.0.0.1:0", "--data", dataDir, "--workers", "1"], {
    stdio: ["ignore", "pipe", log],
    env,
  });
  cleanups.push(() => {
    if (child.exitCode === null) child.kill("SIGTERM");
  });
  return new Promise((resolve, reject) => {
    let out = "";
    const timer = setTimeout(() => reject(new Error(`no 'listening on' line in 30 s; stdout: ${out}`)), 30000);
    child.stdout.on("data", (chunk) => {
      out += chunk;
      const m = out.match(/listening on (http:\/\/[^\s]+)/);
      if (m) {
        clearTimeout(timer);
        resolve({ child, url: m[1] });
      }
    });
    child.on("exit", (code) => {
      clearTimeout(timer);
      reject(new Error(`server exited with ${code} before listening; see ${logFile}`));
    });
  });
}

async function until(what, f, timeoutMs = 30000, everyMs = 100) {
  const t0 = Date.now();
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() - t0 > timeoutMs) throw new Failure(`timed out after ${timeoutMs} ms waiting for ${what}`);
    await new Promise((r) => setTimeout(r, everyMs));
  }
}

async function main() {
  fs.mkdirSync(artifacts, { recursive: true });
  for (const f of fs.readdirSync(artifacts)) fs.rmSync(path.join(artifacts, f), { force: true, recursive: true });
  const bin = sealdemBinary();
  const dataDir = fs.mkdtempSync(path.join(os.tmpdir(), "sealdem-browser-"));
  cleanups.push(() => fs.rmSync(dataDir, { recursive: true, force: true }));
  const { url } = await startServer(bin, dataDir, path.join(artifacts, "server.log"));
  console.log(`# server at ${url}, data in ${dataDir}`);

  // The routes around the page, without a browser.
  const root = await fetch(url + "/");
  const rootText = await root.text();
  check(root.status === 200 && rootText.includes('src="app.js"'), "GET / serves the built dashboard", `HTTP ${root.status}`);
  const nope = await fetch(url + "/api/no-such-thing");
  const nopeBody = await nope.json().catch(() => null);
  check(nope.status === 404 && nopeBody?.error?.code === "not_found", "an unknown /api path is still a JSON 404");
  const up = await fetch(url + "/uPlot.esm.js");
  check(up.status === 200 && (up.headers.get("content-type") || "").startsWith("text/javascript"), "uPlot is served as JavaScript");

  const browser = await chromium.launch({ executablePath: CHROMIUM, args: CHROMIUM_FLAGS });
  cleanups.push(() => browser.close());
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  // Every console error fails the test, except the 422 answers the invalid-field step asks
  // for (Chromium logs each failed response as a console error).
  // In the viewer's page (a separate tab) only its requests to other hosts may fail: offline,
  // its web fonts and welcome-screen examples cannot load (deps.md).
  let phase = "load";
  const consoleErrors = [];
  const viewerNoise = [];
  const viewerFetchErrors = [];
  const failedRequests = [];
  context.on("requestfailed", (r) => failedRequests.push(r.url()));
  context.on("console", (m) => {
    if (m.type() !== "error") return;
    const text = m.text();
    const where = m.location().url || "";
    if (m.page() !== page) {
      if (where && !where.startsWith(url)) {
        viewerNoise.push(`${text} (${where})`);
      } else if (/^TypeError: Failed to fetch/.test(text)) {
        // The viewer's own fetch() of an outside URL: counted against the failed requests
        // to other hosts below.
        viewerFetchErrors.push(text.split("\n")[0]);
      } else {
        consoleErrors.push(`[viewer] ${text} (${where})`);
      }
      return;
    }
    if (phase === "invalid-field" && /status of 422/.test(text)) return;
    consoleErrors.push(`[${phase}] ${text}`);
  });
  page.on("pageerror", (e) => consoleErrors.push(`[${phase}] uncaught: ${e.message}`));
  const responses = [];
  context.on("response", (r) => responses.push({ url: r.url(), status: r.status() }));
  const shot = (name, full = true) => page.screenshot({ path: path.join(artifacts, name), fullPage: full });

  await page.goto(url + "/");
  await page.waitForFunction(() => !document.getElementById("preset").disabled);
  check((await page.inputValue("#preset")) === "quick", "the preset picker offers the presets and starts on quick");
  const presetCount = await page.locator("#preset option").count();
  check(presetCount >= 16, "every preset is listed", `${presetCount} options`);
  await page.evaluate(() => (window.__sameDocument = true));

  const slot = page.locator('input[data-path="gap.slot_mm"]');
  const duration = page.locator('input[data-path="run.duration_s"]');
  check((await slot.inputValue()) === "0.05", "the form shows the preset's values (gap.slot_mm)");
  const slotRow = page.locator(".field", { has: slot });
  check((await slotRow.locator(".unit").textContent()) === "mm", "a field shows its unit from its name's suffix");
  const estimate = page.locator('#estimate dd[data-key="leakage_rate_g_per_s"]');
  await estimate.waitFor();
  check(/g\/s$/.test(await estimate.textContent()), "the analytic estimate is shown for the preset");
  await shot("01-form.png");

  // A bad value: the server's error for design.gap.slot_mm appears next to that field.
  phase = "invalid-field";
  await slot.fill("-1");
  const slotError = slotRow.locator(".field-error");
  await slotError.waitFor({ state: "visible", timeout: 10000 });
  check((await slotError.textContent()).length > 0, "the server's field error is shown next to gap.slot_mm");
  check((await slot.getAttribute("aria-invalid")) === "true", "the bad field is marked invalid");
  await page.locator("#estimate .error").waitFor();
  await page.click("#submit");
  await until("the refused submission's message", async () =>
    /^Not submitted: design\.gap\.slot_mm: /.test(await page.textContent("#submit-status")),
  );
  check((await page.locator("#jobs-body tr").count()) === 0, "an invalid design is not queued");
  check(await slot.evaluate((e) => e === document.activeElement), "the refused field gets the focus");
  await shot("02-field-error.png", false);
  await slot.fill("0.05");
  await slotError.waitFor({ state: "hidden", timeout: 10000 });
  await estimate.waitFor();
  ok("fixing the field clears its error and brings the estimate back");
  phase = "first-job";

  // First job: quick, 4 ms of simulated time.
  await duration.fill("0.004");
  await page.click("#submit");
  const rows = page.locator("#jobs-body tr");
  await until("the first job's row", async () => (await rows.count()) === 1);
  const firstId = await rows.first().getAttribute("data-id");
  const firstRow = page.locator(`#jobs-body tr[data-id="${firstId}"]`);
  check(await page.isChecked(`#chart-${firstId}`), "a submitted job is ticked for the charts");
  const chart = page.locator('figure.chart[data-metric="leakage_g"]');
  const progressSeen = new Set();
  const pointsSeen = new Set();
  let shotRunning = false;
  await until(
    "the first job to finish",
    async () => {
      const status = await firstRow.getAttribute("data-status");
      const p = await firstRow.locator("progress").evaluate((b) => b.value);
      const pts = Number((await chart.getAttribute("data-points").catch(() => null)) || 0);
      if (status === "running") {
        progressSeen.add(p);
        pointsSeen.add(pts);
        if (p > 0 && !shotRunning) {
          shotRunning = true;
          await shot("03-running.png");
        }
      }
      if (status === "failed" || status === "cancelled") throw new Failure(`first job ended ${status}`);
      return status === "done";
    },
    JOB_TIMEOUT_MS,
    150,
  );
  const midway = [...progressSeen].filter((p) => p > 0 && p < 1);
  check(midway.length >= 2, "the progress bar advanced while the job ran", `values seen: ${[...progressSeen].join(", ")}`);
  const growing = [...pointsSeen].filter((n) => n > 0);
  check(growing.length >= 2, "the charts gained points while the job ran", `point counts seen: ${[...pointsSeen].join(", ")}`);
  check(await page.evaluate(() => window.__sameDocument === true), "the page was never reloaded");
  const series = await (await fetch(`${url}/api/jobs/${firstId}/series`)).json();
  await until("the chart to hold every sample", async () => Number(await chart.getAttribute("data-points")) === series.t_s.length);
  check(series.t_s.length >= 4, "the chart holds every sample of the finished job", `${series.t_s.length} samples`);
  check((await page.locator("figure.chart canvas").count()) === 4, "four uPlot charts are drawn");
  await until("the summary in the row", async () => (await firstRow.locator("td").nth(5).textContent()) !== "–");
  const particles = Number((await firstRow.locator("td").nth(5).textContent()).replace(/,/g, ""));
  check(particles > 0, "the row shows the particle count", `${particles}`);
  check((await firstRow.locator("td").nth(6).textContent()) !== "–", "the row shows the wall time");
  const csvHref = await firstRow.locator("a", { hasText: "CSV" }).getAttribute("href");
  const csv = await (await fetch(url + csvHref)).text();
  check(csv.startsWith("t_s,leakage_g,gap_mass_g,torque_Nm,axial_force_N"), "the CSV download link gives series.csv");
  const rrdHref = await firstRow.locator("a", { hasText: "Recording" }).getAttribute("href");
  const rrd = await fetch(url + rrdHref);
  check(rrd.status === 200 && (await rrd.arrayBuffer()).byteLength > 0, "the recording download link gives the .rrd");
  check(!(await firstRow.locator("button", { hasText: "Cancel" }).isVisible()), "a finished job offers no cancel");
  await shot("04-first-done.png");

  // The 3D view: the row's link opens the job's recording in Rerun's web viewer, in a new tab
  // (a binary built without the `viewer` feature must not offer it).
  phase = "viewer";
  const view = firstRow.locator("a", { hasText: "3D" });
  const hasViewer = (await (await fetch(url + "/dashboard.json")).json()).viewer === true;
  if (!hasViewer) {
    check(!(await view.isVisible()), "without the viewer feature no 3D link is offered");
    console.log("# this binary has no web viewer (feature `viewer` off): the 3D view is not tested");
  } else {
    check(await view.isVisible(), "a finished job offers the 3D view");
    const recordingUrl = `${url}/api/jobs/${firstId}/recording.rrd`;
    check(
      (await view.getAttribute("href")) === `/viewer/?url=${encodeURIComponent(recordingUrl)}`,
      "the 3D link opens the job's recording in the viewer",
    );
    const [viewer] = await Promise.all([context.waitForEvent("page"), view.click()]);
    viewer.on("pageerror", (e) => consoleErrors.push(`[viewer] uncaught: ${e.message}`));
    const served = (suffix) => responses.some((r) => r.url.endsWith(suffix) && r.status === 200);
    await until("the viewer's wasm", async () => served("/viewer/re_viewer_bg.wasm"), 120000, 250);
    await until("the viewer to fetch the recording", async () => served(`/api/jobs/${firstId}/recording.rrd`), 120000, 250);
    await viewer.locator("canvas").first().waitFor({ timeout: 120000 });
    ok("the viewer loaded its wasm and fetched the recording");
    await viewer.waitForTimeout(8000);
    await viewer.screenshot({ path: path.join(artifacts, "07-viewer.png") });
    await viewer.close();
    await page.bringToFront();
  }

  // Second job, submitted from the keyboard, overlaid on the first.
  phase = "second-job";
  await page.locator('input[data-path="run.seed"]').fill("2");
  await page.focus("#submit");
  await page.keyboard.press("Enter");
  await until("the second job's row", async () => (await rows.count()) === 2);
  const secondId = await rows.first().getAttribute("data-id");
  check(secondId !== firstId, "the new job is listed first");
  check(
    (await page.isChecked(`#chart-${firstId}`)) && (await page.isChecked(`#chart-${secondId}`)),
    "both jobs are ticked",
  );
  await until("two series in the charts", async () => (await chart.getAttribute("data-series")) === "2");
  const legendEntries = await chart.locator(".u-legend .u-series").count();
  check(legendEntries === 3, "the legend names both jobs (and the time axis)", `${legendEntries} entries`);
  const secondRow = page.locator(`#jobs-body tr[data-id="${secondId}"]`);
  await until(
    "the second job to finish",
    async () => {
      const s = await secondRow.getAttribute("data-status");
      if (s === "failed" || s === "cancelled") throw new Failure(`second job ended ${s}`);
      return s === "done";
    },
    JOB_TIMEOUT_MS,
    200,
  );
  // Unticking and ticking again reads a finished job's series from the API.
  await page.uncheck(`#chart-${firstId}`);
  await until("one series", async () => (await chart.getAttribute("data-series")) === "1");
  await page.check(`#chart-${firstId}`);
  await until("two series again", async () => (await chart.getAttribute("data-series")) === "2");
  const series2 = await (await fetch(`${url}/api/jobs/${secondId}/series`)).json();
  const want = series.t_s.length + series2.t_s.length;
  await until("both jobs' samples", async () => Number(await chart.getAttribute("data-points")) === want);
  ok("an unticked finished job comes back with all its samples");
  await shot("05-overlay.png");

  // Third job: cancelled while queued or running.
  phase = "cancel";
  await duration.fill("0.05");
  await page.click("#submit");
  await until("the third job's row", async () => (await rows.count()) === 3);
  const thirdId = await rows.first().getAttribute("data-id");
  const thirdRow = page.locator(`#jobs-body tr[data-id="${thirdId}"]`);
  await thirdRow.locator("button", { hasText: "Cancel" }).click();
  await until(
    "the third job to be cancelled",
    async () => (await thirdRow.getAttribute("data-status")) === "cancelled",
    60000,
    200,
  );
  ok("the cancel button cancels the job");

  // Narrow screen: one column, nothing wider than the viewport.
  phase = "narrow";
  await page.setViewportSize({ width: 420, height: 900 });
  await page.waitForTimeout(300);
  await shot("06-narrow.png");
  const overflow = await page.evaluate(() => {
    const w = window.innerWidth;
    const wide = [...document.querySelectorAll("body *")]
      .filter((e) => e.getBoundingClientRect().right > w + 1 && !e.closest(".table-wrap"))
      .slice(0, 5)
      .map((e) => `${e.tagName.toLowerCase()}.${e.className}`);
    return { by: document.documentElement.scrollWidth - w, wide };
  });
  check(overflow.by <= 1, "at 420 px the page is no wider than the screen", `${overflow.by} px too wide: ${overflow.wide.join(", ")}`);

  const failedHere = failedRequests.filter((u) => u.startsWith(url));
  check(failedHere.length === 0, "no request to this server failed", failedHere.join(" | "));
  const failedElsewhere = failedRequests.filter((u) => !u.startsWith(url));
  check(
    viewerFetchErrors.length <= failedElsewhere.length,
    "the viewer's fetch errors are all requests to other hosts (offline)",
    `${viewerFetchErrors.length} fetch errors, failed elsewhere: ${failedElsewhere.join(" | ")}`,
  );
  check(consoleErrors.length === 0, "no console errors", consoleErrors.join(" | "));
  const noise = [...viewerNoise, ...viewerFetchErrors, ...failedElsewhere];
  if (noise.length > 0) console.log(`# the viewer's offline noise, allowed: ${noise.join(" | ")}`);
}

const watchdog = setTimeout(() => {
  console.log("not ok - the whole test timed out");
  finish(1);
}, WATCHDOG_MS);

async function finish(code) {
  clearTimeout(watchdog);
  for (const c of cleanups.reverse()) {
    try {
      await c();
    } catch {
      // Cleaning up after a failure must not hide it.
    }
  }
  console.log(`browser: ${passed} passed, ${failed} failed`);
  console.log(`# screenshots and server log in ${artifacts}`);
  process.exit(code);
}

main().then(
  () => finish(0),
  (e) => {
    failed += 1;
    console.log(`not ok - ${e instanceof Failure ? e.message : e.stack || e}`);
    finish(1);
  },
);
