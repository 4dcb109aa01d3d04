// The four series of spec §3 (leakage, gap mass, drive torque, axial force) against
// simulated time, one uPlot chart each, with every ticked job overlaid in its own colour.
// Jobs sample at their own times, so their columns are aligned with uPlot.join and the
// lines span the gaps this leaves. On the leakage chart each job with an Eq. 1–4 estimate
// also gets it as a dashed line in its colour (φ_l t over the job's duration).

import uPlot from "./uPlot.esm.js";

export const METRICS = [
  { key: "leakage_g", title: "Leakage (cumulative)", unit: "g" },
  { key: "gap_mass_g", title: "Mass in the gap", unit: "g" },
  { key: "torque_Nm", title: "Drive torque on the bit", unit: "N·m" },
  { key: "axial_force_N", title: "Axial force on the sheath", unit: "N" },
];

const HEIGHT = 220;
/** The chart the analytic estimate is drawn on, and its legend prefix. */
export const ANALYTIC_METRIC = "leakage_g";
export const ANALYTIC_LABEL = "Eq. 1–4";

function fmt(v, digits = 4) {
  if (v == null || !Number.isFinite(v)) return "–";
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 1e4 || a < 1e-3 ? v.toExponential(digits - 1) : v.toPrecision(digits);
}

/** uPlot's range, except a flat series: around its value (0 to 1 when it is all zero). */
function yRange(u, min, max) {
  if (min == null || max == null) return [0, 1];
  if (min === max) {
    if (min === 0) return [0, 1];
    const d = Math.abs(min) * 0.1;
    return [min - d, max + d];
  }
  return uPlot.rangeNum(min, max, 0.1, true);
}

export class Charts {
  constructor(root, empty) {
    this.root = root;
    this.empty = empty;
    /** [{id, label, color, data: {t_s: [], leakage_g: [], ...}}] in legend order */
    this.jobs = [];
    this.plots = [];
    this.shape = "";
    this.pending = false;
    new ResizeObserver(() => this.resize()).observe(root);
  }

  /** The jobs to overlay; their data arrays are read at each redraw. */
  setJobs(jobs) {
    this.jobs = jobs;
    this.redraw();
  }

  /** Redraws at the next frame (many samples arriving at once cost one draw). */
  redraw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.draw();
    });
  }

  width() {
    const cell = this.root.querySelector(".chart") || this.root;
    return Math.max(240, Math.floor(cell.clientWidth || this.root.clientWidth / 2) - 8);
  }

  resize() {
    const w = this.width();
    for (const p of this.plots) p.plot.setSize({ width: w, height: HEIGHT });
  }

  draw() {
    const shape = this.jobs.map((j) => `${j.id}|${j.label}|${j.color}|${j.analytic ? 1 : 0}`).join(",");
    this.empty.hidden = this.jobs.length > 0;
    if (shape !== this.shape) {
      for (const p of this.plots) p.plot.destroy();
      this.plots = [];
      this.root.replaceChildren();
      this.shape = shape;
      if (this.jobs.length === 0) return;
      for (const m of METRICS) {
        const cell = document.createElement("figure");
        cell.className = "chart";
        cell.dataset.metric = m.key;
        cell.dataset.analytic = String(this.analyticJobs(m).length);
        this.root.append(cell);
        this.plots.push({ metric: m, cell, plot: null });
      }
      const w = this.width();
      for (const p of this.plots) {
        p.plot = new uPlot(this.options(p.metric, w), this.data(p.metric), p.cell);
        // For the browser test: the chart's series and data.
        p.cell.uplot = p.plot;
      }
    } else {
      for (const p of this.plots) p.plot.setData(this.data(p.metric));
    }
    const points = this.jobs.reduce((n, j) => n + j.data.t_s.length, 0);
    for (const p of this.plots) {
      p.cell.dataset.series = String(this.jobs.length);
      p.cell.dataset.points = String(points);
    }
  }

  analyticJobs(metric) {
    return metric.key === ANALYTIC_METRIC ? this.jobs.filter((j) => j.analytic) : [];
  }

  options(metric, width) {
    return {
      title: `${metric.title} [${metric.unit}]`,
      width,
      height: HEIGHT,
      scales: { x: { time: false }, y: { range: yRange } },
      cursor: { drag: { x: true, y: false } },
      axes: [
        { label: "simulated time [ms]", values: (u, ticks) => ticks.map((t) => fmt(t * 1e3, 3)) },
        { label: metric.unit, size: 70, values: (u, ticks) => ticks.map((t) => fmt(t, 3)) },
      ],
      series: [
        { label: "t [ms]", value: (u, v) => (v == null ? "–" : fmt(v * 1e3)) },
        ...this.jobs.map((j) => ({
          label: j.label,
          stroke: j.color,
          width: 2,
          spanGaps: true,
          points: { size: 5 },
          value: (u, v) => fmt(v),
        })),
        ...this.analyticJobs(metric).map((j) => ({
          label: `${ANALYTIC_LABEL} · ${j.label}`,
          stroke: j.color,
          width: 1.5,
          dash: [8, 5],
          spanGaps: true,
          points: { show: false },
          value: (u, v) => fmt(v),
        })),
      ],
    };
  }

  data(metric) {
    const tables = this.jobs.map((j) => [j.data.t_s.slice(), j.data[metric.key].slice()]);
    for (const j of this.analyticJobs(metric)) tables.push([j.analytic.t_s.slice(), j.analytic[metric.key].slice()]);
    return tables.length === 1 ? tables[0] : uPlot.join(tables);
  }
}
