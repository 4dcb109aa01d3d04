// End-to-end test of the dashboard in a real browser: the real `sealdem serve` binary on
// port 0 (with its Rerun gRPC endpoint on port 0) and a fresh data directory, Debian's
// headless Chromium driven by playwright-core. It loads the page, checks a field error from
// the server lands next to its field, runs the `quick` preset shortened to 4 ms of simulated
// time, watches the progress advance and the charts gain points from the live stream (no
// reload), checks the dashed Eq. 1–4 line on the leakage chart, downloads the job's STL
// parts, opens its recording in the 3D viewer, submits a second job from the keyboard and
// overlays both, runs a 2 × 2 sweep from the page (a bad value refused next to its input
// first) and watches its effect plots gain points, cancels a second sweep, opens the live 3D
// viewer on the gRPC stream of a running job and cancels that job; then a server with
// --token-file (the page asks for the token, refuses to work without it, works with it) and
// one without the dashboard's files ("dashboard not built"). Fails on any console error.
// Screenshots go to the artifacts folder.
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
// Whole run (about 4.5 minutes on the shared two cores): a quick job at 4 ms takes about
// 20 s, at 1 ms about 10 s; one at 4 ms, one at 2 ms, a sweep of four at 1 ms, the viewer twice.
const WATCHDOG_MS = 10 * 60 * 1000;
const JOB_TIMEOUT_MS = 180 * 1000;

let passed = 0;
const t0 = Date.now();
/** Prints how long the run has taken so far (the whole test should stay under ~5 minutes). */
const mark = (what) => console.log(`# ${what} at ${((Date.now() - t0) / 1000).toFixed(0)} s`);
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
function startServer(bin, dataDir, logFile, { args = [], webDir = null } = {}) {
  const log = fs.openSync(logFile, "w");
  // The test checks the files embedded in the binary, unless SEALDEM_BROWSER_WEB_DIR asks
  // for a folder on disk (working on the page without rebuilding the binary).
  const env = { ...process.env };
  delete env.SEALDEM_WEB_DIR;
  if (process.env.SEALDEM_BROWSER_WEB_DIR) env.SEALDEM_WEB_DIR = path.resolve(process.env.SEALDEM_BROWSER_WEB_DIR);
  if (webDir) env.SEALDEM_WEB_DIR = webDir;
  const child = spawn(bin, ["serve", "--listen", "127.0.0.1:0", "--data", dataDir, "--workers", "1", ...args], {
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
  const { url } = await startServer(bin, dataDir, path.join(artifacts, "server.log"), {
    args: ["--rerun-grpc-port", "0"],
  });
  console.log(`# server at ${url}, data in ${dataDir}`);
  const config = await (await fetch(url + "/dashboard.json")).json();
  const health0 = await (await fetch(url + "/api/health")).json();
  const grpcUrl = config.rerun_grpc_url;
  check(
    /^rerun\+http:\/\/127\.0\.0\.1:\d+\/proxy$/.test(grpcUrl || "") && grpcUrl === health0.rerun_grpc_url,
    "/dashboard.json tells the page the Rerun gRPC endpoint (as /api/health does)",
    `${grpcUrl} / ${health0.rerun_grpc_url}`,
  );
  check(config.token_required === false, "/dashboard.json says no token is needed on a server without --token-file");
  const grpcOrigin = grpcUrl.replace(/^rerun\+/, "").replace(/\/proxy$/, "");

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
  // Every console error fails the test, except the 422 answers the two invalid-input steps ask
  // for (Chromium logs each failed response as a console error).
  // In the viewer's page (a separate tab) only its requests to other hosts may fail: its web
  // fonts, analytics and welcome-screen examples, which its page's CSP refuses (deps.md: and
  // offline they could not load anyway).
  let phase = "load";
  const consoleErrors = [];
  const viewerNoise = [];
  const viewerFetchErrors = [];
  const cspRefused = [];
  const cspRefusedFetches = [];
  const failedRequests = [];
  const onFailed = (r) => failedRequests.push({ url: r.url(), error: (r.failure() && r.failure().errorText) || "" });
  context.on("requestfailed", onFailed);
  context.on("console", (m) => {
    if (m.type() !== "error") return;
    const text = m.text();
    const where = m.location().url || "";
    if (m.page() !== page) {
      // Chromium's words for what a CSP stopped: "Connecting to 'URL' violates …", "Loading
      // the stylesheet 'URL' violates …", and for fetch() also "Fetch API cannot load URL.
      // Refused to connect because it violates the document's Content Security Policy."
      const refused = /^(?:Connecting to|Loading the [a-z ]+) '([^']+)' violates the following Content Security Policy/.exec(text);
      const fetchRefused = /^Fetch API cannot load (\S+)\. Refused to connect because it violates the document's Content Security Policy/.exec(text);
      if (refused && !refused[1].startsWith(url + "/")) {
        cspRefused.push(refused[1]);
      } else if (fetchRefused && !fetchRefused[1].startsWith(url + "/")) {
        cspRefusedFetches.push(fetchRefused[1]);
      } else if (where && !where.startsWith(url + "/")) {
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
    if ((phase === "invalid-field" || phase === "sweep-invalid") && /status of 422/.test(text)) return;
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
  await page.locator("#sweeps-empty").waitFor({ state: "visible" });
  check(
    (await page.isVisible("#jobs-empty")) &&
      (await page.isVisible("#charts-empty")) &&
      (await page.isVisible("#effect-empty")) &&
      (await page.isHidden("#sweeps-table")) &&
      (await page.isHidden("#jobs-table")),
    "a fresh server's page says there are no jobs, charts or sweeps yet (no empty tables)",
  );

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
  let liveHref = null;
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
        const live = firstRow.locator("a.live");
        if (liveHref === null && (await live.isVisible())) liveHref = await live.getAttribute("href");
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
  if (config.viewer) {
    check(
      liveHref === `/viewer/?url=${encodeURIComponent(grpcUrl)}`,
      "while the job ran its row offered the live 3D view on the gRPC stream",
      `${liveHref}`,
    );
    check(!(await firstRow.locator("a.live").isVisible()), "a finished job no longer offers the live view");
  }
  check(
    (await page.textContent("#live3d-command")) === `rerun --connect ${grpcUrl}`,
    "the page shows the command that opens the live stream in the native viewer",
  );

  // The Eq. 1–4 estimate of the job's design, dashed on the leakage chart.
  const jobDesign = (await (await fetch(`${url}/api/jobs/${firstId}`)).json()).design;
  const est = (
    await (
      await fetch(url + "/api/analytic", {
        method: "POST",
        headers: { "content-type": "application/json" },
        body: JSON.stringify({ design: jobDesign }),
      })
    ).json()
  ).estimate;
  await until("the analytic line", async () => (await chart.getAttribute("data-analytic")) === "1");
  const dashed = await chart.evaluate((fig) => {
    const u = fig.uplot;
    const i = u.series.findIndex((s) => String(s.label).startsWith("Eq. 1–4"));
    if (i < 0) return null;
    const ys = u.data[i].map((v, k) => [u.data[0][k], v]).filter(([, v]) => v != null);
    return { label: u.series[i].label, dash: u.series[i].dash, first: ys[0], last: ys[ys.length - 1] };
  });
  check(dashed && Array.isArray(dashed.dash) && dashed.dash.length > 0, "the leakage chart has a dashed Eq. 1–4 series", JSON.stringify(dashed));
  const wantEnd = est.leakage_rate_g_per_s * jobDesign.run.duration_s;
  check(
    dashed.first[0] === 0 &&
      dashed.first[1] === 0 &&
      Math.abs(dashed.last[0] - jobDesign.run.duration_s) < 1e-12 &&
      Math.abs(dashed.last[1] - wantEnd) <= 1e-9 * Math.max(1, Math.abs(wantEnd)),
    "the dashed line is φ_l·t of the job's own design (from /api/analytic)",
    `${JSON.stringify(dashed)} vs rate ${est.leakage_rate_g_per_s} g/s`,
  );
  const legendText = await chart.locator(".u-legend").textContent();
  check(legendText.includes(`Eq. 1–4 · ${dashed.label.split(" · ").slice(1).join(" · ")}`), "the legend names the analytic line");

  // The parts as STL: listed in the row, downloaded by the browser, binary STL.
  const stl = firstRow.locator("details.stl");
  await stl.waitFor({ state: "visible", timeout: 10000 });
  await stl.locator("summary").focus();
  await page.keyboard.press("Enter");
  const stlLinks = stl.locator("a");
  await stlLinks.first().waitFor({ state: "visible" });
  const stlNames = await stlLinks.allTextContents();
  check(
    ["bit.stl", "sheath.stl"].every((n) => stlNames.includes(n)),
    "the row lists the job's parts as STL (opened from the keyboard)",
    stlNames.join(", "),
  );
  const isBinaryStl = (b) => b.length >= 84 && b.length === 84 + 50 * b.readUInt32LE(80) && b.readUInt32LE(80) > 0;
  const [download] = await Promise.all([
    page.waitForEvent("download"),
    stlLinks.filter({ hasText: "sheath.stl" }).click(),
  ]);
  const downloaded = fs.readFileSync(await download.path());
  check(isBinaryStl(downloaded), "the sheath.stl link downloads a binary STL", `${downloaded.length} bytes`);
  check(download.suggestedFilename().endsWith("sheath.stl"), "the download is named after the part", download.suggestedFilename());
  for (const a of await stlLinks.all()) {
    const href = await a.getAttribute("href");
    const r = await fetch(url + href);
    const b = Buffer.from(await r.arrayBuffer());
    if (!(r.status === 200 && isBinaryStl(b))) throw new Failure(`${href}: HTTP ${r.status}, ${b.length} bytes, not a binary STL`);
  }
  ok("every STL link gives a binary STL (84 + 50 n bytes)");
  const noPart = await fetch(`${url}/api/jobs/${firstId}/stl/..%2Fdesign.json`);
  check(noPart.status === 404, "a file that is not one of the parts is not served", `HTTP ${noPart.status}`);
  await shot("04-first-done.png");

  // The 3D view: the row's link opens the job's recording in Rerun's web viewer, in a new tab
  // (a binary built without the `viewer` feature must not offer it).
  phase = "viewer";
  mark("recording viewer");
  const view = firstRow.locator("a.viewer-link:not(.live)");
  const hasViewer = (await (await fetch(url + "/dashboard.json")).json()).viewer === true;
  if (!hasViewer) {
    check(!(await view.isVisible()), "without the viewer feature no 3D link is offered");
    console.log("# this binary has no web viewer (feature `viewer` off): the 3D view is not tested");
  } else {
    check(await view.isVisible(), "a finished job offers the 3D view");
    const viewerCsp = (await fetch(url + "/viewer/")).headers.get("content-security-policy") || "";
    check(
      viewerCsp.includes(`connect-src 'self' ${grpcOrigin};`),
      "the viewer's page may connect only to this server and its Rerun endpoint (CSP)",
      viewerCsp,
    );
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
    await viewer.waitForTimeout(4000);
    await viewer.screenshot({ path: path.join(artifacts, "07-viewer.png") });
    await viewer.close();
    await page.bringToFront();
  }

  // Second job, submitted from the keyboard, overlaid on the first.
  phase = "second-job";
  mark("second job");
  await duration.fill("0.002");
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
  const gapChart = page.locator('figure.chart[data-metric="gap_mass_g"]');
  const legendEntries = await gapChart.locator(".u-legend .u-series").count();
  check(legendEntries === 3, "the legend names both jobs (and the time axis)", `${legendEntries} entries`);
  await until("both analytic lines", async () => (await chart.getAttribute("data-analytic")) === "2");
  ok("each charted job has its own dashed Eq. 1–4 line");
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

  // A sweep from the page: the design in the form (1 ms), helix angle × keyways.
  phase = "sweep-invalid";
  mark("sweep");
  await duration.fill("0.001");
  await page.locator("#sweep-path-0").focus();
  await page.selectOption("#sweep-path-0", "sheath.surface.helix_angle_deg");
  await page.fill("#sweep-values-0", "7, 50");
  await page.click("#sweep-submit");
  const sweepError = page.locator("#sweep-error-0");
  await sweepError.waitFor({ state: "visible", timeout: 10000 });
  check(
    /^value 2 \(50\): /.test(await sweepError.textContent()),
    "a refused sweep value is named next to its input (vary.PATH[1])",
    await sweepError.textContent(),
  );
  check((await page.getAttribute("#sweep-values-0", "aria-invalid")) === "true", "the refused values input is marked invalid");
  check(await page.evaluate(() => document.activeElement.id === "sweep-values-0"), "the refused values input gets the focus");
  check((await page.locator("#sweeps-body tr").count()) === 0, "a refused sweep queues nothing");
  await shot("08-sweep-error.png", false);
  phase = "sweep";
  await page.fill("#sweep-values-0", "7, 14");
  await page.locator("#sweep-path-1").focus();
  await page.selectOption("#sweep-path-1", "bit.interface.keyways");
  await page.fill("#sweep-values-1", "12, 18");
  await page.focus("#sweep-values-1");
  await page.keyboard.press("Tab");
  check(await page.evaluate(() => document.activeElement.id === "sweep-submit"), "the sweep's button follows its inputs in the tab order");
  await page.keyboard.press("Enter");
  const sweepRows = page.locator("#sweeps-body tr");
  await until("the sweep's row", async () => (await sweepRows.count()) === 1);
  check(await sweepError.isHidden(), "the accepted sweep clears the error");
  const sweepId = await sweepRows.first().getAttribute("data-id");
  const sweepRow = page.locator(`#sweeps-body tr[data-id="${sweepId}"]`);
  const effect = page.locator('#effect-plots figure.chart[data-metric="leakage_g"]');
  await effect.waitFor();
  check((await page.locator("#effect-plots figure.chart canvas").count()) === 3, "three effect plots: leakage, torque, axial force");
  check((await effect.getAttribute("data-series")) === "2", "one series per value of the second varied parameter");
  const effectLegend = await effect.locator(".u-legend").textContent();
  check(effectLegend.includes("keyways = 12") && effectLegend.includes("keyways = 18"), "the legend names the keyway counts", effectLegend);
  const sweepPoints = new Set();
  let shotSweep = false;
  await until(
    "the sweep's four jobs",
    async () => {
      const n = Number((await effect.getAttribute("data-points")) || 0);
      sweepPoints.add(n);
      if (n > 0 && n < 4 && !shotSweep) {
        shotSweep = true;
        await shot("09-sweep-running.png");
      }
      const st = await sweepRow.getAttribute("data-status");
      if (st !== "running" && st !== "queued" && st !== "done") throw new Failure(`the sweep ended ${st}`);
      return st === "done" && n === 4;
    },
    4 * JOB_TIMEOUT_MS,
    300,
  );
  const partial = [...sweepPoints].filter((n) => n > 0 && n < 4);
  check(partial.length >= 1, "the effect plots gained points as the sweep's jobs finished", `point counts seen: ${[...sweepPoints].join(", ")}`);
  const report = await (await fetch(`${url}/api/sweeps/${sweepId}`)).json();
  const effectData = await page.evaluate(() =>
    [...document.querySelectorAll("#effect-plots figure.chart")].map((f) => ({ metric: f.dataset.metric, data: f.uplot.data })),
  );
  const byMetric = Object.fromEntries(effectData.map((e) => [e.metric, e.data]));
  const agree = ["leakage_g", "mean_torque_Nm", "mean_axial_force_N"].every((m) => {
    const d = byMetric[m];
    if (!d || JSON.stringify(d[0]) !== "[7,14]") return false;
    return report.jobs.every((j) => {
      const xi = d[0].indexOf(j.point["sheath.surface.helix_angle_deg"]);
      const si = 1 + [12, 18].indexOf(j.point["bit.interface.keyways"]);
      return j.summary && d[si][xi] === j.summary[m];
    });
  });
  check(agree, "the effect plots show each job's summary against the helix angle", JSON.stringify(byMetric));
  const pointRows = page.locator("#effect-points tbody tr");
  const firstPoint = report.jobs.find((j) => j.point["sheath.surface.helix_angle_deg"] === 7 && j.point["bit.interface.keyways"] === 12);
  check(
    (await pointRows.count()) === 4 &&
      (await pointRows.first().getAttribute("data-id")) === firstPoint.id &&
      (await pointRows.first().locator("td").first().textContent()) === "7",
    "under the plots, a table of the sweep's jobs in plot order",
  );
  const sweepCsv = await (await fetch(url + (await sweepRow.locator("a", { hasText: "CSV" }).getAttribute("href")))).text();
  check(sweepCsv.split("\n").filter(Boolean).length === 5, "the sweep's CSV link gives its table (a header and four rows)");
  await shot("10-sweep-done.png");

  // A second sweep, cancelled from its row.
  phase = "sweep-cancel";
  await duration.fill("0.05");
  await page.selectOption("#sweep-path-1", "");
  await page.selectOption("#sweep-path-0", "run.seed");
  await page.fill("#sweep-values-0", "1, 2");
  await page.click("#sweep-submit");
  await until("the second sweep's row", async () => (await sweepRows.count()) === 2);
  const sweep2 = await sweepRows.first().getAttribute("data-id");
  check(sweep2 !== sweepId, "the new sweep is listed first and plotted");
  const sweep2Row = page.locator(`#sweeps-body tr[data-id="${sweep2}"]`);
  await sweep2Row.locator("button", { hasText: "Cancel" }).click();
  await until("the second sweep to be cancelled", async () => (await sweep2Row.getAttribute("data-status")) === "cancelled", 60000, 200);
  ok("the sweep's cancel button cancels its jobs");
  await sweepRow.locator("button", { hasText: "Plot" }).click();
  await until("the first sweep plotted again", async () => (await effect.getAttribute("data-sweep")) === sweepId);
  ok("a sweep's Plot button brings back its effect plots");

  // Third job: the live 3D view while it runs, then cancelled.
  phase = "live-viewer";
  mark("live viewer");
  await page.click("#submit");
  await until("the third job's row", async () => (await rows.count()) === 2 + 4 + 2 + 1);
  const thirdId = await rows.first().getAttribute("data-id");
  const thirdRow = page.locator(`#jobs-body tr[data-id="${thirdId}"]`);
  if (config.viewer) {
    const live = thirdRow.locator("a.live");
    await live.waitFor({ state: "visible", timeout: 60000 });
    const [viewer] = await Promise.all([context.waitForEvent("page"), live.click()]);
    viewer.on("pageerror", (e) => consoleErrors.push(`[viewer] uncaught: ${e.message}`));
    await viewer.waitForLoadState("domcontentloaded");
    check(
      new URL(viewer.url()).searchParams.get("url") === grpcUrl,
      "the live link opens the viewer with the gRPC url",
      viewer.url(),
    );
    await until(
      "the viewer to connect to the gRPC endpoint",
      async () => responses.some((r) => r.url.startsWith(grpcOrigin + "/") && r.status === 200),
      120000,
      250,
    );
    ok("the viewer's gRPC-web call to the server's Rerun endpoint was answered (200) while the job ran");
    check((await thirdRow.getAttribute("data-status")) === "running", "the job was still running");
    await viewer.waitForTimeout(3000);
    await viewer.screenshot({ path: path.join(artifacts, "11-live-viewer.png") });
    await viewer.close();
    await page.bringToFront();
  }
  phase = "cancel";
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
  await page.locator("section.sweeps").screenshot({ path: path.join(artifacts, "06b-narrow-sweeps.png") });
  const overflow = await page.evaluate(() => {
    const w = window.innerWidth;
    const wide = [...document.querySelectorAll("body *")]
      .filter((e) => e.getBoundingClientRect().right > w + 1 && !e.closest(".table-wrap"))
      .slice(0, 5)
      .map((e) => `${e.tagName.toLowerCase()}.${e.className}`);
    return { by: document.documentElement.scrollWidth - w, wide };
  });
  check(overflow.by <= 1, "at 420 px the page is no wider than the screen", `${overflow.by} px too wide: ${overflow.wide.join(", ")}`);

  // A server with --token-file: the page says a token is needed, refuses to submit without
  // the right one, and works (submit, live stream, cancel) once it is entered.
  phase = "token";
  mark("token server");
  const tokenData = fs.mkdtempSync(path.join(os.tmpdir(), "sealdem-browser-token-"));
  cleanups.push(() => fs.rmSync(tokenData, { recursive: true, force: true }));
  const secret = "browser-test-token-5d1e";
  fs.writeFileSync(path.join(tokenData, "token"), `${secret}\n`);
  const tokenServer = await startServer(bin, path.join(tokenData, "data"), path.join(artifacts, "server-token.log"), {
    args: ["--token-file", path.join(tokenData, "token")],
  });
  const tconfig = await (await fetch(tokenServer.url + "/dashboard.json")).json();
  check(tconfig.token_required === true, "/dashboard.json says the token server needs a token");
  const tcontext = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  cleanups.push(() => tcontext.close());
  tcontext.on("console", (m) => {
    if (m.type() !== "error") return;
    // Chromium logs each refused request; those are the point of this step.
    if (/status of 401/.test(m.text())) return;
    consoleErrors.push(`[token] ${m.text()}`);
  });
  tcontext.on("requestfailed", onFailed);
  const tpage = await tcontext.newPage();
  tpage.on("pageerror", (e) => consoleErrors.push(`[token] uncaught: ${e.message}`));
  await tpage.goto(tokenServer.url + "/");
  await tpage.waitForFunction(() => !document.getElementById("submit").disabled);
  const tokenNote = tpage.locator("#token-note");
  check(
    (await tpage.locator("#token-panel").evaluate((d) => d.open)) &&
      /needs an access token/.test(await tokenNote.textContent()) &&
      (await tokenNote.evaluate((e) => e.classList.contains("error"))),
    "without a token the page says at once that this server needs one",
    await tokenNote.textContent(),
  );
  await tpage.fill('input[data-path="run.duration_s"]', "0.05");
  await tpage.click("#submit");
  await until("the refusal", async () => /needs an access token/.test(await tpage.textContent("#submit-status")));
  check((await tpage.locator("#jobs-body tr").count()) === 0, "without the token nothing is queued, and the page says why");
  await tpage.fill("#token-input", "not-the-token");
  await tpage.click("#token-form button[type=submit]");
  await tpage.click("#submit");
  await until("the wrong token refused", async () => /refused this token/.test(await tokenNote.textContent()));
  check((await tpage.locator("#jobs-body tr").count()) === 0, "a wrong token is refused with a clear message");
  await tpage.screenshot({ path: path.join(artifacts, "12-token-needed.png") });
  await tpage.fill("#token-input", secret);
  await tpage.focus("#token-input");
  await tpage.keyboard.press("Enter");
  await until("the token saved", async () => /Saved/.test(await tokenNote.textContent()));
  await tpage.click("#submit");
  const trows = tpage.locator("#jobs-body tr");
  await until("the job queued with the token", async () => (await trows.count()) === 1, 10000);
  ok("with the token entered the job is queued");
  const tchart = tpage.locator('figure.chart[data-metric="leakage_g"]');
  await until(
    "live samples over the WebSocket with ?access_token",
    async () => Number((await tchart.getAttribute("data-points").catch(() => null)) || 0) > 0,
    JOB_TIMEOUT_MS,
    250,
  );
  ok("the live stream works with the token");
  const trow = trows.first();
  await trow.locator("button", { hasText: "Cancel" }).click();
  await until("the token job cancelled", async () => (await trow.getAttribute("data-status")) === "cancelled", 60000, 200);
  ok("cancelling works with the token");
  await tpage.screenshot({ path: path.join(artifacts, "13-token-works.png") });
  await tcontext.close();

  // A binary without the dashboard's files (here: SEALDEM_WEB_DIR naming an empty folder,
  // which takes the same path as a build whose web/dist was missing).
  phase = "not-built";
  const emptyWeb = fs.mkdtempSync(path.join(os.tmpdir(), "sealdem-browser-noweb-"));
  cleanups.push(() => fs.rmSync(emptyWeb, { recursive: true, force: true }));
  const bare = await startServer(bin, path.join(emptyWeb, "data"), path.join(artifacts, "server-not-built.log"), {
    webDir: path.join(emptyWeb, "web"),
  });
  const bareRoot = await fetch(bare.url + "/");
  const bareText = await bareRoot.text();
  check(
    bareRoot.status === 503 && bareText.includes("Dashboard not built") && bareText.includes("scripts/web-build"),
    "without the built files / says 'Dashboard not built' and how to build it",
    `HTTP ${bareRoot.status}`,
  );
  check((await fetch(bare.url + "/api/health")).status === 200, "without the built files the API still answers");
  bare.child.kill("SIGTERM");
  tokenServer.child.kill("SIGTERM");

  const ours = (u) => u.startsWith(url + "/") || u.startsWith(tokenServer.url + "/");
  const failedHere = failedRequests.filter((f) => ours(f.url));
  check(failedHere.length === 0, "no request to this server failed", failedHere.map((f) => `${f.url} ${f.error}`).join(" | "));
  const failedElsewhere = failedRequests.filter((f) => !ours(f.url));
  check(
    viewerFetchErrors.length <= failedElsewhere.length + cspRefusedFetches.length,
    "the viewer's fetch errors are all requests to other hosts",
    `${viewerFetchErrors.length} fetch errors, failed elsewhere: ${failedElsewhere.map((f) => f.url).join(" | ")}`,
  );
  if (config.viewer) {
    // The live stream's request ends aborted when its tab closes; everything else the viewer
    // wanted from another host must have been stopped by its page's CSP, never sent.
    const sent = failedElsewhere.filter((f) => !f.url.startsWith(grpcOrigin + "/") && !/^csp$|BLOCKED_BY_CSP/i.test(f.error));
    check(
      sent.length === 0 && cspRefused.length + cspRefusedFetches.length > 0,
      "the viewer's page sends nothing to other hosts (its analytics and fonts are refused by its CSP)",
      `${sent.map((f) => `${f.url} ${f.error}`).join(" | ")}; refused: ${cspRefused.length}`,
    );
  }
  check(consoleErrors.length === 0, "no console errors", consoleErrors.join(" | "));
  mark("done");
  const noise = [...viewerNoise, ...viewerFetchErrors, ...[...cspRefused, ...cspRefusedFetches].map((u) => `refused by CSP: ${u}`), ...failedElsewhere.map((f) => `${f.url} ${f.error}`)];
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
