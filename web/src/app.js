// The dashboard page: the design form (from the presets), the instant analytic estimate,
// job submission, the jobs list and the live charts, sweeps with their effect plots, the
// live 3D view's endpoint, the access token.

import { ApiError, getJson, onUnauthorized, postJson, setToken, token } from "./api.js";
import { Charts } from "./charts.js";
import { DesignForm, collectChoices } from "./form.js";
import { JobList } from "./jobs.js";
import { SweepPanel, numericPaths } from "./sweeps.js";

const $ = (id) => document.getElementById(id);
const ESTIMATE_DELAY_MS = 350;
const POLL_MS = 2000;

let presets = {};
let form = null;
let estimateTimer = null;
let estimateSeq = 0;

function banner(text) {
  const b = $("banner");
  b.textContent = text || "";
  b.hidden = !text;
}

function say(text, isError = false) {
  const s = $("jobs-status");
  s.textContent = text;
  s.classList.toggle("error", isError);
}

const charts = new Charts($("charts"), $("charts-empty"));
const jobs = new JobList(
  { tbody: $("jobs-body"), table: $("jobs-table"), empty: $("jobs-empty") },
  charts,
  say,
);

const sweeps = new SweepPanel(
  {
    form: $("sweep-form"),
    axes: [0, 1].map((i) => ({ path: $(`sweep-path-${i}`), values: $(`sweep-values-${i}`), error: $(`sweep-error-${i}`) })),
    errors: $("sweep-errors"),
    button: $("sweep-submit"),
    status: $("sweep-status"),
    tbody: $("sweeps-body"),
    table: $("sweeps-table"),
    empty: $("sweeps-empty"),
    plots: $("effect-plots"),
    points: $("effect-points"),
    plotEmpty: $("effect-empty"),
    plotTitle: $("effect-title"),
    xRow: $("effect-x-row"),
    xSelect: $("effect-x"),
  },
  {
    design: () => (form ? form.value() : {}),
    paths: () => (form ? numericPaths(form.value()) : []),
    designErrors: (fields) => showFormErrors(fields),
    say,
    submitted: () => jobs.refresh().catch(() => {}),
  },
);

// --- access token -----------------------------------------------------------------

function askForToken(text) {
  $("token-panel").open = true;
  $("token-note").textContent = text;
  $("token-note").classList.add("error");
  $("token-panel").classList.add("needed");
}

onUnauthorized(() => {
  askForToken(
    token()
      ? "The server refused this token: enter the right one."
      : "This server needs an access token for submitting, cancelling and the live view: enter it here.",
  );
});

$("token-input").value = token();
$("token-form").addEventListener("submit", (e) => {
  e.preventDefault();
  const t = $("token-input").value.trim();
  setToken(t);
  $("token-note").textContent = t ? "Saved in this browser." : "No token saved.";
  $("token-note").classList.remove("error");
  $("token-panel").classList.remove("needed");
});
$("token-clear").addEventListener("click", () => {
  setToken("");
  $("token-input").value = "";
  $("token-note").textContent = "Forgotten.";
});

// --- design form and estimate -----------------------------------------------------

function showFormErrors(fields, message) {
  form.clearErrors();
  const box = $("form-errors");
  const { rest, first } = form.showErrors(fields || []);
  const lines = rest.map((f) => `${f.path}: ${f.message}`);
  if (message && (!fields || fields.length === 0)) lines.unshift(message);
  box.replaceChildren(...lines.map((l) => Object.assign(document.createElement("p"), { textContent: l })));
  box.hidden = lines.length === 0;
  if (first) {
    for (let d = first.closest("details"); d; d = d.parentElement.closest("details")) d.open = true;
  }
  return first;
}

function clearFormErrors() {
  form.clearErrors();
  $("form-errors").hidden = true;
}

function loadPreset(name) {
  form.load(presets[name]);
  $("preset-note").textContent = `Preset ${name}: every field below is sent as the job's design.`;
  clearFormErrors();
  $("submit-status").textContent = "";
  scheduleEstimate(0);
}

function scheduleEstimate(delay = ESTIMATE_DELAY_MS) {
  clearTimeout(estimateTimer);
  estimateTimer = setTimeout(runEstimate, delay);
}

const num = (v, unit) => {
  if (v == null || !Number.isFinite(v)) return "–";
  const a = Math.abs(v);
  const s = v === 0 ? "0" : a >= 1e4 || a < 1e-3 ? v.toExponential(2) : v.toPrecision(3);
  return unit ? `${s} ${unit}` : s;
};

async function runEstimate() {
  const seq = ++estimateSeq;
  const out = $("estimate");
  out.setAttribute("aria-busy", "true");
  try {
    const r = await postJson("/api/analytic", { design: form.value() });
    if (seq !== estimateSeq) return;
    clearFormErrors();
    const e = r.estimate;
    const rows = [
      ["Leakage rate φ_l", num(e.leakage_rate_g_per_s, "g/s"), "leakage_rate_g_per_s"],
      ["Leakage over the run", num(e.leakage_over_duration_g, "g"), "leakage_over_duration_g"],
      ["Inflow φ_a", num(e.inflow_g_per_s, "g/s"), "inflow_g_per_s"],
      ["Discharge capacity φ_e", num(e.discharge_capacity_g_per_s, "g/s"), "discharge_capacity_g_per_s"],
      ["Spiral reserve", num(e.reserve_g_per_s, "g/s"), "reserve_g_per_s"],
      ["Helix angle β", num(e.helix_angle_deg, "°"), "helix_angle_deg"],
      ["η", num(e.eta_kg_s_per_m3, "kg/(s·m³)"), "eta_kg_s_per_m3"],
    ];
    const dl = document.createElement("dl");
    dl.className = "estimate-grid";
    for (const [k, v, key] of rows) {
      const dt = Object.assign(document.createElement("dt"), { textContent: k });
      const dd = Object.assign(document.createElement("dd"), { textContent: v });
      dd.dataset.key = key;
      const pair = document.createElement("div");
      pair.append(dt, dd);
      dl.append(pair);
    }
    const cal = r.calibration || {};
    const err = cal.held_out_discharge_relative_error;
    const note = Object.assign(document.createElement("p"), {
      className: "note",
      textContent:
        `η from ${r.eta_source}` +
        (cal.held_out ? `, fitted on ${cal.fitted_on.join(" + ")}; held-out ${cal.held_out}` : "") +
        (Number.isFinite(err) ? ` discharge error ${(100 * err).toFixed(0)} %` : "") +
        ". A first-order model: the simulation is the measurement.",
    });
    out.replaceChildren(dl, note);
  } catch (e) {
    if (seq !== estimateSeq) return;
    const msg = Object.assign(document.createElement("p"), { className: "error" });
    if (e instanceof ApiError && e.status === 422) {
      showFormErrors(e.fields, e.message);
      msg.textContent = "No estimate: the design has errors (shown next to the fields).";
    } else {
      msg.textContent = `No estimate: ${e.message}`;
    }
    out.replaceChildren(msg);
  } finally {
    if (seq === estimateSeq) out.removeAttribute("aria-busy");
  }
}

async function submit(ev) {
  ev.preventDefault();
  const button = $("submit");
  const status = $("submit-status");
  button.disabled = true;
  status.textContent = "Submitting…";
  status.classList.remove("error");
  try {
    const job = await postJson("/api/jobs", { design: form.value() });
    clearFormErrors();
    status.textContent = `Queued ${job.name} (${job.id.slice(0, 8)}).`;
    jobs.added(job);
  } catch (e) {
    status.classList.add("error");
    if (e instanceof ApiError && e.status === 422) {
      const first = showFormErrors(e.fields, e.message);
      const list = (e.fields || []).map((f) => `${f.path}: ${f.message}`).join("; ");
      status.textContent = `Not submitted: ${list || e.message}.`;
      if (first) first.focus();
    } else if (e instanceof ApiError && e.status === 401) {
      status.textContent = "Not submitted: this server needs an access token (top right).";
      $("token-input").focus();
    } else if (e instanceof ApiError && (e.status === 429 || e.status === 503)) {
      status.textContent = `Not submitted: ${e.message}. Try again when jobs have finished.`;
    } else {
      status.textContent = `Not submitted: ${e.message}`;
    }
  } finally {
    button.disabled = false;
  }
}

// --- start ------------------------------------------------------------------------

async function health() {
  try {
    const h = await getJson("/api/health");
    const running = (h.jobs && h.jobs.running) || 0;
    const queued = (h.jobs && h.jobs.queued) || 0;
    $("health").textContent =
      `server ${h.status} · v${h.version} · ${h.workers} worker${h.workers === 1 ? "" : "s"} × ` +
      `${h.threads_per_job} thread${h.threads_per_job === 1 ? "" : "s"} · ${running} running, ${queued} queued`;
    $("health").classList.remove("error");
    return true;
  } catch (e) {
    $("health").textContent = `server unreachable: ${e.message}`;
    $("health").classList.add("error");
    return false;
  }
}

/** Reads the jobs and the sweeps; the banner names whichever could not be read. */
async function refreshLists() {
  const problems = [];
  try {
    await jobs.refresh();
  } catch (e) {
    problems.push(`the jobs list: ${e.message}`);
  }
  try {
    await sweeps.refresh();
  } catch (e) {
    problems.push(`the sweeps: ${e.message}`);
  }
  banner(problems.length ? `Cannot read ${problems.join("; ")}. Retrying…` : "");
}

async function poll() {
  await refreshLists();
  health();
  setTimeout(poll, POLL_MS);
}

async function start() {
  $("design-form").addEventListener("submit", submit);
  try {
    presets = await getJson("/api/presets");
  } catch (e) {
    banner(`Cannot load the presets: ${e.message}. Reload the page to try again.`);
    $("fields").replaceChildren(
      Object.assign(document.createElement("p"), { className: "error", textContent: "No presets, no form." }),
    );
    return;
  }
  const names = Object.keys(presets);
  const select = $("preset");
  select.replaceChildren(...names.map((n) => new Option(n, n)));
  select.value = names.includes("quick") ? "quick" : names[0];
  select.disabled = false;
  select.addEventListener("change", () => loadPreset(select.value));
  let config = {};
  try {
    config = await getJson("/dashboard.json");
  } catch {
    config = {};
  }
  jobs.viewer = Boolean(config.viewer);
  jobs.grpcUrl = reachableGrpcUrl(config.rerun_grpc_url);
  showLive3d({ ...config, rerun_grpc_url: jobs.grpcUrl });
  if (config.token_required && !token()) {
    askForToken("This server needs an access token for submitting, cancelling and the live view: enter it here.");
  }
  form = new DesignForm($("fields"), collectChoices(presets), () => scheduleEstimate());
  loadPreset(select.value);
  sweeps.refreshPaths();
  $("submit").disabled = false;
  await refreshLists();
  // Chart the newest job on arrival, so a reload shows where things were.
  if (jobs.order.length > 0) jobs.tick(jobs.order[0]);
  setTimeout(poll, POLL_MS);
}

/**
 * The server's Rerun gRPC URL as this browser reaches it: an endpoint on every interface
 * (0.0.0.0, ::) is at the host the page came from (e.g. through an SSH tunnel).
 */
function reachableGrpcUrl(url) {
  if (!url) return null;
  try {
    const u = new URL(url.replace(/^rerun\+/, ""));
    if (u.hostname !== "0.0.0.0" && u.hostname !== "[::]") return url;
    u.hostname = location.hostname;
    return `rerun+${u.origin}${u.pathname}`;
  } catch {
    return url;
  }
}

/** Where live 3D comes from: the server's Rerun gRPC endpoint, in the page or a native viewer. */
function showLive3d(config) {
  const p = $("live3d");
  const url = config.rerun_grpc_url;
  if (!url) {
    p.textContent = config.viewer
      ? "Live 3D: start the server with --rerun-grpc-port to watch jobs while they run; a finished job's 3D link opens its recording."
      : "3D: this binary has no web viewer (feature viewer); download a recording and open it with rerun.";
    return;
  }
  const cmd = `rerun --connect ${url}`;
  const code = Object.assign(document.createElement("code"), { id: "live3d-command", textContent: cmd });
  p.replaceChildren(
    `Live 3D: running jobs stream to ${url}${config.viewer ? " (their 3D live link opens it in the page)" : ""}. ` +
      "In the native viewer (rerun-sdk 0.36.3): ",
    code,
  );
}

health();
start();
