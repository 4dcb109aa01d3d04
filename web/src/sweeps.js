// Sweeps: the design in the form as the base, one or two varied design paths with their
// values (POST /api/sweeps, errors `vary.PATH[i]` shown next to that path's values), the
// list of sweeps with their status and cancel, and the selected sweep's effect plots — final
// leakage, mean drive torque and mean axial force against one varied parameter, one series
// per value of the other — filled in as its jobs finish (GET /api/sweeps/{id}).

import uPlot from "./uPlot.esm.js";
import { ApiError, getJson, postJson } from "./api.js";

const FINAL = new Set(["done", "failed", "cancelled"]);
const PALETTE = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#666666"];
const HEIGHT = 220;
const X_KEY = "sealdem.sweep-x";

/** The summary entries plotted, as the paper's effect plots show them. */
export const EFFECTS = [
  { key: "leakage_g", title: "Final leakage", unit: "g" },
  { key: "mean_torque_Nm", title: "Mean drive torque", unit: "N·m" },
  { key: "mean_axial_force_N", title: "Mean axial force", unit: "N" },
];

function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  Object.assign(e, props);
  e.append(...children);
  return e;
}

function fmt(v, digits = 3) {
  if (v == null || !Number.isFinite(v)) return "–";
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 1e4 || a < 1e-3 ? v.toExponential(digits - 1) : v.toPrecision(digits);
}

/** "7, 10, 14" → [7, 10, 14]; words stay strings, true/false become booleans. */
export function parseValues(text) {
  return text
    .split(",")
    .map((s) => s.trim())
    .filter((s) => s !== "")
    .map((s) => (s === "true" ? true : s === "false" ? false : Number.isFinite(Number(s)) ? Number(s) : s));
}

const short = (path) => path.slice(path.lastIndexOf(".") + 1);
const show = (v) => (typeof v === "string" ? v : JSON.stringify(v));

/** The dotted paths of a design's numeric fields (what a sweep can vary). */
export function numericPaths(design, prefix = "", out = []) {
  for (const [k, v] of Object.entries(design || {})) {
    const p = prefix ? `${prefix}.${k}` : k;
    if (v !== null && typeof v === "object" && !Array.isArray(v)) numericPaths(v, p, out);
    else if (typeof v === "number" || (v === null && /_(mm|um|s|hz|deg|pa|g)$/.test(k))) out.push(p);
  }
  return out;
}

/** Summary of a sweep report's job counts: its status word and a short line. */
export function sweepStatus(report) {
  const c = report.counts || {};
  const total = (report.jobs || []).length;
  const n = (s) => c[s] || 0;
  const finished = n("done") + n("failed") + n("cancelled");
  let status = "queued";
  if (finished === total && total > 0) status = n("done") === total ? "done" : n("done") > 0 ? "partly done" : n("cancelled") > 0 ? "cancelled" : "failed";
  else if (n("running") > 0 || finished > 0) status = "running";
  const parts = [`${n("done")} of ${total} done`];
  for (const s of ["running", "queued", "failed", "cancelled"]) if (n(s) > 0) parts.push(`${n(s)} ${s}`);
  return { status, line: parts.join(" · "), final: finished === total };
}

export class SweepPanel {
  /**
   * @param {object} dom the panel's elements (see index.html)
   * @param {object} hooks design() → the base design; paths() → numeric paths;
   *   designErrors(fields) → shows `design.*` errors in the design form; say(text, isError);
   *   submitted(report) → the page lists the new jobs
   */
  constructor(dom, hooks) {
    this.dom = dom;
    this.hooks = hooks;
    this.sweeps = [];
    /** sweep id → its last report */
    this.reports = new Map();
    this.selected = null;
    this.plots = [];
    this.shape = "";
    /** sweep id → the path plotted along x (the first one entered, for sweeps made here) */
    this.xPath = this.loadXPaths();
    dom.form.addEventListener("submit", (e) => this.submit(e));
    for (const a of dom.axes) {
      a.path.addEventListener("focus", () => this.refreshPaths());
      a.path.addEventListener("change", () => this.pathChanged(a));
    }
    dom.xSelect.addEventListener("change", () => {
      if (!this.selected) return;
      this.xPath[this.selected] = dom.xSelect.value;
      this.saveXPaths();
      this.shape = "";
      this.draw();
    });
    new ResizeObserver(() => this.resize()).observe(dom.plots);
  }

  loadXPaths() {
    try {
      return JSON.parse(localStorage.getItem(X_KEY) || "{}") || {};
    } catch {
      return {};
    }
  }

  saveXPaths() {
    try {
      localStorage.setItem(X_KEY, JSON.stringify(this.xPath));
    } catch {
      // Not kept across reloads; the plot still works.
    }
  }

  /** Fills the path pickers with the design's numeric fields, keeping what is picked. */
  refreshPaths() {
    const paths = this.hooks.paths();
    this.dom.axes.forEach((a, i) => {
      const keep = a.path.value;
      const opts = paths.map((p) => new Option(p, p));
      opts.unshift(new Option(i === 0 ? "— pick a design field —" : "— none —", ""));
      a.path.replaceChildren(...opts);
      a.path.value = paths.includes(keep) ? keep : "";
    });
  }

  pathChanged(a) {
    const design = this.hooks.design();
    const v = a.path.value.split(".").reduce((o, k) => (o == null ? undefined : o[k]), design);
    a.values.placeholder = a.path.value ? `e.g. ${v ?? ""}${v == null ? "…" : ", …"}` : "values, comma-separated";
    this.clearErrors();
  }

  clearErrors() {
    for (const a of this.dom.axes) {
      a.error.hidden = true;
      a.error.textContent = "";
      a.values.removeAttribute("aria-invalid");
      a.path.removeAttribute("aria-invalid");
    }
    this.dom.errors.hidden = true;
    this.dom.errors.replaceChildren();
  }

  /** Shows the server's errors: `vary.PATH[i]` and `vary.PATH` next to that path's inputs. */
  showErrors(e) {
    this.clearErrors();
    const rest = [];
    const designFields = [];
    let first = null;
    for (const f of e.fields || []) {
      const m = /^vary\.(.+?)(?:\[(\d+)\])?$/.exec(f.path);
      const axis = m && this.dom.axes.find((a) => a.path.value === m[1]);
      if (axis) {
        const values = parseValues(axis.values.value);
        const which = m[2] !== undefined ? `value ${Number(m[2]) + 1} (${show(values[Number(m[2])])}): ` : "";
        const msg = `${which}${f.message}`;
        axis.error.textContent = axis.error.textContent ? `${axis.error.textContent}; ${msg}` : msg;
        axis.error.hidden = false;
        axis.values.setAttribute("aria-invalid", "true");
        first = first || axis.values;
      } else if (f.path.startsWith("design")) {
        designFields.push(f);
      } else {
        rest.push(`${f.path}: ${f.message}`);
      }
    }
    if (designFields.length > 0) {
      this.hooks.designErrors(designFields);
      rest.push("The design has errors: they are shown next to its fields on the left.");
    }
    if (rest.length === 0 && !first) rest.push(e.message);
    this.dom.errors.replaceChildren(...rest.map((t) => el("p", { textContent: t })));
    this.dom.errors.hidden = rest.length === 0;
    return first;
  }

  async submit(ev) {
    ev.preventDefault();
    const { button, status } = this.dom;
    this.clearErrors();
    status.classList.remove("error");
    const vary = {};
    let order = [];
    for (const a of this.dom.axes) {
      if (!a.path.value) continue;
      vary[a.path.value] = parseValues(a.values.value);
      order.push(a.path.value);
    }
    order = [...new Set(order)];
    if (order.length === 0) {
      status.textContent = "Pick a design field to vary and give its values.";
      status.classList.add("error");
      this.dom.axes[0].path.focus();
      return;
    }
    button.disabled = true;
    status.textContent = "Submitting…";
    try {
      const r = await postJson("/api/sweeps", { design: this.hooks.design(), vary });
      this.xPath[r.id] = order[0];
      this.saveXPaths();
      status.textContent = `Queued sweep ${r.id.slice(0, 8)}: ${r.jobs.length} job${r.jobs.length === 1 ? "" : "s"}.`;
      this.selected = r.id;
      this.hooks.submitted(r);
      await this.refresh();
    } catch (e) {
      status.classList.add("error");
      if (e instanceof ApiError && e.status === 422) {
        const first = this.showErrors(e);
        status.textContent = `Not submitted: ${(e.fields || []).map((f) => `${f.path}: ${f.message}`).join("; ") || e.message}.`;
        if (first) first.focus();
      } else if (e instanceof ApiError && e.status === 401) {
        status.textContent = "Not submitted: this server needs an access token (top right).";
      } else if (e instanceof ApiError && e.status === 429) {
        status.textContent = `Not submitted: ${e.message}. No job of the sweep was queued.`;
      } else {
        status.textContent = `Not submitted: ${e.message}`;
      }
    } finally {
      button.disabled = false;
    }
  }

  /** Reads the list and the reports of the sweeps still running (and of the selected one). */
  async refresh() {
    const { sweeps } = await getJson("/api/sweeps");
    this.sweeps = sweeps;
    if (!this.selected && sweeps.length > 0) this.selected = sweeps[0].id;
    await Promise.all(
      sweeps.map(async (s) => {
        const prev = this.reports.get(s.id);
        if (prev && sweepStatus(prev).final) return;
        try {
          this.reports.set(s.id, await getJson(`/api/sweeps/${s.id}`));
        } catch (e) {
          this.hooks.say(`Sweep ${s.id.slice(0, 8)}: ${e.message}`, true);
        }
      }),
    );
    this.render();
    this.draw();
  }

  async cancel(id) {
    try {
      const r = await postJson(`/api/sweeps/${id}/cancel`);
      this.reports.set(id, r);
      this.hooks.say(`Cancel requested for sweep ${id.slice(0, 8)}.`);
      await this.refresh();
    } catch (e) {
      this.hooks.say(`Cancel sweep ${id.slice(0, 8)}: ${e.message}`, true);
    }
  }

  select(id) {
    this.selected = id;
    this.render();
    this.draw();
  }

  render() {
    const { tbody, table, empty } = this.dom;
    const statusOf = (s) => {
      const rep = this.reports.get(s.id);
      return rep ? sweepStatus(rep) : { status: "…", line: "", final: false };
    };
    // Rebuilt only when something shown changed (a button is never swapped under a click).
    const signature = JSON.stringify([this.selected, this.sweeps.map((s) => [s.id, statusOf(s)])]);
    if (signature === this.signature) return;
    this.signature = signature;
    const rows = this.sweeps.map((s) => {
      const st = statusOf(s);
      const vary = Object.entries(s.vary || {})
        .map(([p, v]) => `${p} = ${v.map(show).join(", ")}`)
        .join("; ");
      const plot = el("button", { type: "button", textContent: "Plot" });
      plot.setAttribute("aria-pressed", String(s.id === this.selected));
      plot.setAttribute("aria-label", `Plot sweep ${s.id.slice(0, 8)}`);
      plot.addEventListener("click", () => this.select(s.id));
      const cancel = el("button", { type: "button", textContent: "Cancel" });
      cancel.setAttribute("aria-label", `Cancel sweep ${s.id.slice(0, 8)}`);
      cancel.hidden = st.final;
      cancel.addEventListener("click", () => this.cancel(s.id));
      const csv = el("a", { href: `/api/sweeps/${s.id}?format=csv`, textContent: "CSV" });
      csv.setAttribute("download", `sweep-${s.id}.csv`);
      const badge = el("span", { className: `badge ${st.status.replace(/\s/g, "-")}`, textContent: st.status });
      const tr = el(
        "tr",
        {},
        el("td", {}, el("span", { className: "job-name", textContent: s.name }), " ", el("code", { className: "job-id", textContent: s.id.slice(0, 8), title: s.id })),
        el("td", { className: "vary", textContent: vary }),
        el("td", {}, badge, el("span", { className: "pct", textContent: ` ${st.line}` })),
        el("td", { className: "actions" }, plot, cancel, csv),
      );
      tr.dataset.id = s.id;
      tr.dataset.status = st.status;
      if (s.id === this.selected) tr.classList.add("selected");
      return tr;
    });
    // Keep the focused button focused across the re-render.
    const focused = document.activeElement && tbody.contains(document.activeElement) ? document.activeElement.getAttribute("aria-label") : null;
    tbody.replaceChildren(...rows);
    if (focused) tbody.querySelector(`[aria-label="${CSS.escape(focused)}"]`)?.focus();
    table.hidden = rows.length === 0;
    empty.hidden = rows.length > 0;
  }

  // --- effect plots ---------------------------------------------------------------

  width() {
    const cell = this.dom.plots.querySelector(".chart") || this.dom.plots;
    return Math.max(240, Math.floor(cell.clientWidth || this.dom.plots.clientWidth / 2) - 8);
  }

  resize() {
    const w = this.width();
    for (const p of this.plots) p.plot.setSize({ width: w, height: HEIGHT });
  }

  /** The selected sweep as plot data: x values, series (one per value of the other path). */
  layout(rep) {
    const paths = Object.keys(rep.vary || {});
    let x = this.xPath[rep.id];
    if (!paths.includes(x)) {
      // Made elsewhere: along the path with the most values.
      x = paths.reduce((a, b) => ((rep.vary[b] || []).length > (rep.vary[a] || []).length ? b : a), paths[0]);
    }
    const other = paths.find((p) => p !== x) || null;
    const xs = rep.vary[x] || [];
    const numeric = xs.every((v) => typeof v === "number");
    const xValues = numeric ? [...new Set(xs)].sort((a, b) => a - b) : xs.map((_, i) => i);
    const xOf = (v) => (numeric ? v : xs.findIndex((w) => JSON.stringify(w) === JSON.stringify(v)));
    const groups = other ? rep.vary[other] : [null];
    const series = groups.map((g, i) => ({
      label: other ? `${short(other)} = ${show(g)}` : rep.name,
      color: PALETTE[i % PALETTE.length],
      match: (job) => other === null || JSON.stringify(job.point[other]) === JSON.stringify(g),
    }));
    return { paths, x, other, xs, numeric, xValues, xOf, series };
  }

  draw() {
    const { plots: root, plotEmpty, xRow, xSelect, plotTitle } = this.dom;
    const rep = this.selected && this.reports.get(this.selected);
    if (!rep) {
      this.dom.points.replaceChildren();
      for (const p of this.plots) p.plot.destroy();
      this.plots = [];
      this.shape = "";
      root.replaceChildren();
      plotEmpty.hidden = false;
      xRow.hidden = true;
      plotTitle.textContent = "";
      return;
    }
    const L = this.layout(rep);
    plotEmpty.hidden = true;
    plotTitle.textContent = `Sweep ${rep.name} · ${rep.id.slice(0, 8)}: ${sweepStatus(rep).line}`;
    xRow.hidden = L.paths.length < 2;
    if (xSelect.dataset.for !== rep.id) {
      xSelect.replaceChildren(...L.paths.map((p) => new Option(p, p)));
      xSelect.dataset.for = rep.id;
    }
    xSelect.value = L.x;
    const shape = `${rep.id}|${L.x}`;
    if (shape !== this.shape) {
      for (const p of this.plots) p.plot.destroy();
      this.plots = [];
      root.replaceChildren();
      this.shape = shape;
      const w = this.width();
      for (const m of EFFECTS) {
        const cell = el("figure", { className: "chart" });
        cell.dataset.metric = m.key;
        root.append(cell);
        const plot = new uPlot(this.options(m, L, w), this.data(m, L, rep), cell);
        // For the browser test: the chart's series and data.
        cell.uplot = plot;
        this.plots.push({ metric: m, cell, plot });
      }
    } else {
      for (const p of this.plots) p.plot.setData(this.data(p.metric, L, rep));
    }
    this.drawTable(rep, L);
    const done = rep.jobs.filter((j) => j.status === "done" && j.summary).length;
    for (const p of this.plots) {
      p.cell.dataset.points = String(done);
      p.cell.dataset.series = String(L.series.length);
      p.cell.dataset.sweep = rep.id;
    }
  }

  /** The plotted numbers as a table too: exact values, and why a point is missing. */
  drawTable(rep, L) {
    const paths = [L.x, ...(L.other ? [L.other] : [])];
    const head = el(
      "tr",
      {},
      ...paths.map((p) => el("th", { scope: "col", textContent: short(p) })),
      el("th", { scope: "col", textContent: "Status" }),
      ...EFFECTS.map((m) => el("th", { scope: "col", className: "num", textContent: `${m.title} [${m.unit}]` })),
    );
    const group = (j) => (L.other ? rep.vary[L.other].findIndex((v) => JSON.stringify(v) === JSON.stringify(j.point[L.other])) : 0);
    const order = (j) => [L.xOf(j.point[L.x]), group(j)];
    const jobs = [...rep.jobs].sort((a, b) => {
      const [ax, ag] = order(a);
      const [bx, bg] = order(b);
      return ag - bg || ax - bx;
    });
    const rows = jobs.map((j) => {
      const status = el("td", {}, el("span", { className: `badge ${j.status}`, textContent: j.status }));
      if (j.error) status.append(el("span", { className: "job-error", textContent: j.error }));
      const tr = el(
        "tr",
        {},
        ...paths.map((p) => el("td", { className: "num", textContent: show(j.point[p]) })),
        status,
        ...EFFECTS.map((m) => el("td", { className: "num", textContent: j.summary ? fmt(j.summary[m.key], 4) : "–" })),
      );
      tr.dataset.id = j.id;
      return tr;
    });
    const table = el("table", { className: "sweep-points" }, el("thead", {}, head), el("tbody", {}, ...rows));
    table.setAttribute("aria-label", `the jobs of sweep ${rep.id.slice(0, 8)}`);
    this.dom.points.replaceChildren(table);
  }

  options(metric, L, width) {
    const xLabels = L.xs.map(show);
    return {
      title: `${metric.title} [${metric.unit}]`,
      width,
      height: HEIGHT,
      scales: {
        x: {
          time: false,
          range: (u, min, max) => {
            if (min == null) return [0, 1];
            const pad = min === max ? Math.abs(min) * 0.1 || 1 : (max - min) * 0.08;
            return [min - pad, max + pad];
          },
        },
        y: {
          range: (u, min, max) => {
            if (min == null || max == null) return [0, 1];
            if (min === max) return min === 0 ? [0, 1] : [min - Math.abs(min) * 0.1, max + Math.abs(max) * 0.1];
            return uPlot.rangeNum(min, max, 0.1, true);
          },
        },
      },
      axes: [
        L.numeric
          ? { label: L.x, values: (u, ticks) => ticks.map((t) => fmt(t)) }
          : {
              label: L.x,
              splits: () => L.xValues,
              values: (u, ticks) => ticks.map((t) => xLabels[t] ?? ""),
            },
        { label: metric.unit, size: 70, values: (u, ticks) => ticks.map((t) => fmt(t)) },
      ],
      series: [
        { label: short(L.x), value: (u, v) => (v == null ? "–" : L.numeric ? fmt(v) : xLabels[v] ?? "–") },
        ...L.series.map((s) => ({
          label: s.label,
          stroke: s.color,
          fill: undefined,
          width: 2,
          spanGaps: true,
          points: { show: true, size: 8, fill: s.color },
          value: (u, v) => fmt(v),
        })),
      ],
    };
  }

  data(metric, L, rep) {
    const cols = [L.xValues.slice()];
    for (const s of L.series) {
      const ys = L.xValues.map(() => null);
      for (const j of rep.jobs) {
        if (j.status !== "done" || !j.summary || !s.match(j)) continue;
        const i = L.xValues.indexOf(L.xOf(j.point[L.x]));
        const v = j.summary[metric.key];
        if (i >= 0 && typeof v === "number") ys[i] = v;
      }
      cols.push(ys);
    }
    return cols;
  }
}
