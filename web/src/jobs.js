// The jobs list: one row per job (status, progress, ETA, particles, wall time, cancel,
// downloads: CSV, recording, the parts as STL; the 3D view, live from the server's Rerun
// gRPC endpoint while the job runs, from its recording after), kept up to date from
// GET /api/jobs and, for ticked jobs, from their live WebSocket, whose samples feed the
// charts. A finished job's series comes from GET /api/jobs/{id}/series instead. Each ticked
// job's Eq. 1–4 estimate (POST /api/analytic with its design) goes on the leakage chart.

import { getJson, postJson, liveUrl } from "./api.js";

const FINAL = new Set(["done", "failed", "cancelled"]);
// Okabe–Ito: told apart with the common colour-vision deficiencies.
const PALETTE = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#666666"];
const COLUMNS = ["t_s", "leakage_g", "gap_mass_g", "torque_Nm", "axial_force_N"];

export function duration(s) {
  if (s == null || !Number.isFinite(s)) return "–";
  if (s < 1) return "< 1 s";
  if (s < 90) return `${Math.round(s)} s`;
  const m = Math.floor(s / 60);
  if (m < 90) return `${m} min ${Math.round(s - 60 * m)} s`;
  return `${Math.floor(m / 60)} h ${m % 60} min`;
}

function emptySeries() {
  const d = { lastIndex: -1 };
  for (const c of COLUMNS) d[c] = [];
  return d;
}

function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  Object.assign(e, props);
  e.append(...children);
  return e;
}

export class JobList {
  constructor(dom, charts, say) {
    this.dom = dom;
    this.charts = charts;
    this.say = say;
    this.jobs = new Map();
    this.order = [];
    this.rows = new Map();
    /** ticked job ids, in the order they were ticked (the legend's order) */
    this.ticked = [];
    this.series = new Map();
    this.sockets = new Map();
    this.colors = new Map();
    this.nextColor = 0;
    /** whether the server has the Rerun web viewer at /viewer/ (see /dashboard.json) */
    this.viewer = false;
    /** finished jobs whose full record (with the summary) was asked for */
    this.details = new Set();
    /** the Rerun gRPC endpoint running jobs stream to (null: none), from /dashboard.json */
    this.grpcUrl = null;
    /** job id → its Eq. 1–4 line {rate_g_per_s, duration_s}, or "pending" */
    this.analytic = new Map();
    /** job id → its STL parts [{name, file, url, bytes}] */
    this.parts = new Map();
  }

  /** Reads the list from the server and updates the rows. */
  async refresh() {
    const { jobs } = await getJson("/api/jobs");
    const seen = new Set();
    for (const j of jobs) {
      seen.add(j.id);
      const prev = this.jobs.get(j.id);
      // The live stream may be ahead of the list: keep the further progress.
      if (prev && !FINAL.has(j.status) && prev.status === j.status && prev.progress > j.progress) {
        j.progress = prev.progress;
        j.sim_time_s = prev.sim_time_s;
        j.eta_s = prev.eta_s;
      }
      this.jobs.set(j.id, { ...prev, ...j });
      // The list leaves out summaries: a finished job's (particles, wall time) is read once.
      if (FINAL.has(j.status) && !(prev && prev.summary) && !this.details.has(j.id)) {
        this.details.add(j.id);
        getJson(`/api/jobs/${j.id}`)
          .then((full) => {
            const cur = this.jobs.get(j.id);
            if (!cur) return;
            cur.summary = full.summary;
            cur.error = full.error;
            this.renderRow(j.id);
          })
          .catch(() => this.details.delete(j.id));
        getJson(`/api/jobs/${j.id}/stl`)
          .then((r) => {
            this.parts.set(j.id, r.parts || []);
            this.renderRow(j.id);
          })
          .catch(() => {});
      }
    }
    for (const id of [...this.jobs.keys()]) {
      if (!seen.has(id)) {
        this.jobs.delete(id);
        this.untick(id);
      }
    }
    this.order = jobs.map((j) => j.id);
    this.render();
    for (const id of this.ticked) this.follow(id);
  }

  /** Adds a job the page just submitted (ticked, so it is charted at once). */
  added(job) {
    this.jobs.set(job.id, job);
    if (!this.order.includes(job.id)) this.order.unshift(job.id);
    this.render();
    this.tick(job.id);
  }

  tick(id) {
    if (!this.ticked.includes(id)) this.ticked.push(id);
    if (!this.colors.has(id)) this.colors.set(id, PALETTE[this.nextColor++ % PALETTE.length]);
    const r = this.rows.get(id);
    if (r) {
      r.check.checked = true;
      this.paintSwatch(id);
    }
    this.follow(id);
    this.loadAnalytic(id);
    this.updateCharts();
  }

  /** Reads the job's design and asks for its Eq. 1–4 estimate (once per job). */
  loadAnalytic(id) {
    if (this.analytic.has(id)) return;
    this.analytic.set(id, "pending");
    getJson(`/api/jobs/${id}`)
      .then(async (job) => {
        const r = await postJson("/api/analytic", { design: job.design });
        this.analytic.set(id, {
          rate_g_per_s: r.estimate.leakage_rate_g_per_s,
          duration_s: job.design && job.design.run ? job.design.run.duration_s : job.duration_s,
        });
        this.updateCharts();
      })
      .catch((e) => {
        this.analytic.delete(id);
        this.say(`Eq. 1–4 estimate of ${this.label(id)}: ${e.message}`, true);
      });
  }

  untick(id) {
    this.ticked = this.ticked.filter((t) => t !== id);
    const ws = this.sockets.get(id);
    if (ws) {
      this.sockets.delete(id);
      ws.close(1000, "not charted");
    }
    const r = this.rows.get(id);
    if (r) {
      r.check.checked = false;
      this.paintSwatch(id);
    }
    this.updateCharts();
  }

  label(id) {
    const j = this.jobs.get(id);
    return `${j ? j.name : "job"} · ${id.slice(0, 6)}`;
  }

  updateCharts() {
    this.charts.setJobs(
      this.ticked
        .filter((id) => this.jobs.has(id))
        .map((id) => {
          const a = this.analytic.get(id);
          const j = this.jobs.get(id);
          const duration = (a && a.duration_s) || (j && j.duration_s);
          return {
            id,
            label: this.label(id),
            color: this.colors.get(id),
            data: this.seriesOf(id),
            // φ_l t from 0 to the job's duration: a straight line.
            analytic:
              a && a !== "pending" && Number.isFinite(a.rate_g_per_s) && duration > 0
                ? { t_s: [0, duration], leakage_g: [0, a.rate_g_per_s * duration], rate_g_per_s: a.rate_g_per_s }
                : null,
          };
        }),
    );
  }

  seriesOf(id) {
    if (!this.series.has(id)) this.series.set(id, emptySeries());
    return this.series.get(id);
  }

  /** Makes sure a ticked job's samples are coming: its stream while it runs, else its series. */
  follow(id) {
    const job = this.jobs.get(id);
    if (!job || this.sockets.has(id)) return;
    const s = this.seriesOf(id);
    if (FINAL.has(job.status)) {
      if (s.complete || s.loading) return;
      s.loading = true;
      getJson(`/api/jobs/${id}/series`)
        .then((cols) => {
          const fresh = emptySeries();
          for (const c of COLUMNS) fresh[c] = cols[c] || [];
          fresh.lastIndex = fresh.t_s.length - 1;
          fresh.complete = true;
          this.series.set(id, fresh);
          this.updateCharts();
        })
        .catch((e) => {
          s.loading = false;
          this.say(`Series of ${this.label(id)}: ${e.message}`, true);
        });
      return;
    }
    const ws = new WebSocket(liveUrl(id));
    this.sockets.set(id, ws);
    ws.addEventListener("message", (ev) => this.onMessage(id, ev.data));
    ws.addEventListener("close", () => {
      if (this.sockets.get(id) !== ws) return;
      this.sockets.delete(id);
      const j = this.jobs.get(id);
      // Dropped while the job still runs (a restart, or the client fell behind): rejoin;
      // the stream repeats the samples so far and the indices skip those already here.
      if (j && !FINAL.has(j.status) && this.ticked.includes(id)) {
        setTimeout(() => this.follow(id), 1500);
      }
    });
  }

  onMessage(id, text) {
    let m;
    try {
      m = JSON.parse(text);
    } catch {
      return;
    }
    const job = this.jobs.get(id);
    if (!job) return;
    if (m.type === "sample") {
      const s = this.seriesOf(id);
      if (typeof m.index === "number" && m.index <= s.lastIndex) return;
      s.lastIndex = typeof m.index === "number" ? m.index : s.lastIndex + 1;
      for (const c of COLUMNS) s[c].push(typeof m[c] === "number" ? m[c] : null);
      this.charts.redraw();
    } else if (m.type === "progress") {
      job.progress = m.progress;
      job.sim_time_s = m.sim_time_s;
      job.eta_s = m.eta_s;
      if (job.status === "queued") job.status = "running";
      this.renderRow(id);
    } else if (m.type === "status") {
      const was = job.status;
      job.status = m.status;
      if (m.error !== undefined) job.error = m.error;
      if (FINAL.has(m.status)) {
        this.seriesOf(id).complete = true;
        if (was !== m.status) this.refresh().catch(() => {});
      }
      this.renderRow(id);
    }
  }

  async cancel(id) {
    try {
      await postJson(`/api/jobs/${id}/cancel`);
      this.say(`Cancel requested for ${this.label(id)}.`);
      await this.refresh();
    } catch (e) {
      this.say(`Cancel ${this.label(id)}: ${e.message}`, true);
    }
  }

  render() {
    const { tbody, table, empty } = this.dom;
    for (const id of [...this.rows.keys()]) {
      if (!this.jobs.has(id)) {
        this.rows.get(id).tr.remove();
        this.rows.delete(id);
      }
    }
    let before = tbody.firstChild;
    for (const id of this.order) {
      if (!this.rows.has(id)) this.rows.set(id, this.makeRow(id));
      const r = this.rows.get(id);
      if (r.tr !== before) tbody.insertBefore(r.tr, before);
      else before = before.nextSibling;
      this.renderRow(id);
    }
    table.hidden = this.order.length === 0;
    empty.hidden = this.order.length > 0;
  }

  makeRow(id) {
    const check = el("input", { type: "checkbox", id: `chart-${id}` });
    check.addEventListener("change", () => (check.checked ? this.tick(id) : this.untick(id)));
    const swatch = el("span", { className: "swatch" });
    swatch.setAttribute("aria-hidden", "true");
    const checkLabel = el("label", { htmlFor: check.id, className: "visually-hidden" });
    const name = el("span", { className: "job-name" });
    const idText = el("code", { className: "job-id", textContent: id.slice(0, 8), title: id });
    const error = el("span", { className: "job-error" });
    const status = el("span", { className: "badge" });
    const bar = el("progress", { max: 1, value: 0 });
    const pct = el("span", { className: "pct" });
    const eta = el("td");
    const particles = el("td", { className: "num" });
    const wall = el("td", { className: "num" });
    const cancel = el("button", { type: "button", textContent: "Cancel" });
    cancel.addEventListener("click", () => this.cancel(id));
    const csv = el("a", { href: `/api/jobs/${id}/series?format=csv`, textContent: "CSV" });
    csv.setAttribute("download", `${id}-series.csv`);
    const rrd = el("a", { href: `/api/jobs/${id}/recording.rrd`, textContent: "Recording" });
    rrd.setAttribute("download", `${id}.rrd`);
    // The 3D view: Rerun's web viewer (served by this server) opening the job's recording.
    const recordingUrl = new URL(`/api/jobs/${id}/recording.rrd`, location.href).href;
    const view = el("a", {
      href: `/viewer/?url=${encodeURIComponent(recordingUrl)}`,
      textContent: "3D",
      target: "_blank",
      rel: "noopener",
      className: "viewer-link",
      title: "open the recording in the Rerun web viewer (new tab)",
    });
    // While it runs: the viewer connected to the server's Rerun gRPC endpoint (set in renderRow).
    const liveView = el("a", {
      textContent: "3D live",
      target: "_blank",
      rel: "noopener",
      className: "viewer-link live",
      title: "watch the run in the Rerun web viewer, streamed as it is computed (new tab)",
    });
    const stlList = el("ul");
    const stl = el("details", { className: "stl" }, el("summary", { textContent: "STL" }), stlList);
    stl.hidden = true;
    const tr = el(
      "tr",
      {},
      el("td", { className: "tick" }, check, swatch, checkLabel),
      el("td", {}, name, " ", idText, error),
      el("td", {}, status),
      el("td", { className: "progress" }, bar, pct),
      eta,
      particles,
      wall,
      el("td", { className: "actions" }, cancel, csv, rrd, view, liveView, stl),
    );
    tr.dataset.id = id;
    const r = { tr, check, swatch, checkLabel, name, error, status, bar, pct, eta, particles, wall, cancel, csv, rrd, view, liveView, stl, stlList, stlShown: "" };
    this.rows.set(id, r);
    return r;
  }

  paintSwatch(id) {
    const r = this.rows.get(id);
    const on = this.ticked.includes(id);
    r.swatch.style.background = on ? this.colors.get(id) : "transparent";
    r.swatch.style.borderColor = on ? this.colors.get(id) : "";
  }

  renderRow(id) {
    const r = this.rows.get(id);
    const j = this.jobs.get(id);
    if (!r || !j) return;
    r.tr.dataset.status = j.status;
    r.name.textContent = j.name;
    r.checkLabel.textContent = `Chart ${j.name} ${id.slice(0, 8)}`;
    r.error.textContent = j.error ? j.error : "";
    r.error.hidden = !j.error;
    r.status.textContent = j.status;
    r.status.className = `badge ${j.status}`;
    const p = Math.max(0, Math.min(1, j.progress || 0));
    r.bar.value = p;
    r.bar.setAttribute("aria-label", `progress of ${j.name} ${id.slice(0, 8)}`);
    const t = Number.isFinite(j.sim_time_s) ? ` · ${j.sim_time_s.toFixed(4)} of ${j.duration_s} s` : "";
    r.pct.textContent = `${Math.round(p * 100)} %${j.status === "running" ? t : ""}`;
    r.eta.textContent =
      j.status === "running" ? (j.eta_s == null ? "estimating…" : duration(j.eta_s)) : j.status === "queued" ? "waiting" : "–";
    const sum = j.summary || {};
    r.particles.textContent = Number.isFinite(sum.particles) ? sum.particles.toLocaleString("en") : "–";
    let wall = "–";
    if (Number.isFinite(sum.wall_seconds)) wall = duration(sum.wall_seconds);
    else if (j.status === "running" && j.started_at) wall = `${duration((Date.now() - Date.parse(j.started_at)) / 1000)} so far`;
    r.wall.textContent = wall;
    r.cancel.hidden = FINAL.has(j.status);
    r.csv.hidden = j.status === "queued";
    r.rrd.hidden = j.status !== "done";
    r.view.hidden = j.status !== "done" || !this.viewer;
    const live = this.viewer && this.grpcUrl && j.status === "running";
    r.liveView.hidden = !live;
    if (live) r.liveView.href = `/viewer/?url=${encodeURIComponent(this.grpcUrl)}`;
    else r.liveView.removeAttribute("href");
    const parts = this.parts.get(id) || [];
    const shown = parts.map((p) => p.url).join(" ");
    if (shown !== r.stlShown) {
      r.stlShown = shown;
      r.stlList.replaceChildren(
        ...parts.map((p) => {
          const a = el("a", { href: p.url, textContent: p.file, title: `binary STL, ${Math.max(1, Math.round(p.bytes / 1024))} kB` });
          a.setAttribute("download", `${id.slice(0, 8)}-${p.file}`);
          return el("li", {}, a);
        }),
      );
    }
    r.stl.hidden = parts.length === 0;
    r.check.checked = this.ticked.includes(id);
    this.paintSwatch(id);
  }
}
