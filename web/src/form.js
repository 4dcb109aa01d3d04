// The design form, generated from a preset's JSON: nested objects become fieldsets, each
// leaf an input labelled with its unit (taken from the field name's suffix). An object with
// a "kind" (a tagged variant such as the sheath surface) gets a picker of the kinds some
// preset uses; picking one puts that preset's fields for it in place. The form keeps the
// design as a plain object, so what is sent is what is shown.

/** Unit suffixes of design field names, longest first, and how they are shown. */
const UNITS = [
  ["_kg_s_per_m3", "kg/(s·m³)"],
  ["_g_per_s", "g/s"],
  ["_kg_m3", "kg/m³"],
  ["_m_s2", "m/s²"],
  ["_nm", "N·m"],
  ["_mm", "mm"],
  ["_um", "µm"],
  ["_deg", "°"],
  ["_rpm", "rpm"],
  ["_hz", "Hz"],
  ["_pa", "Pa"],
  ["_n", "N"],
  ["_s", "s"],
  ["_g", "g"],
  ["_m", "m"],
];

/** Splits a field name into a readable label and its unit ("" when dimensionless). */
export function labelAndUnit(key) {
  const lower = key.toLowerCase();
  for (const [suffix, unit] of UNITS) {
    if (lower.endsWith(suffix) && lower.length > suffix.length) {
      return { label: humanize(key.slice(0, -suffix.length)), unit };
    }
  }
  return { label: humanize(key), unit: "" };
}

function humanize(key) {
  const s = key.replace(/_/g, " ");
  return s.charAt(0).toUpperCase() + s.slice(1);
}

const isObject = (v) => v !== null && typeof v === "object" && !Array.isArray(v);
const clone = (v) => JSON.parse(JSON.stringify(v));

/**
 * What every preset offers, by dotted path: the variants of tagged objects
 * (path → Map(kind → object)) and the values of plain string fields (path → Set).
 */
export function collectChoices(presets) {
  const variants = new Map();
  const strings = new Map();
  const walk = (obj, path) => {
    if (typeof obj.kind === "string") {
      if (!variants.has(path)) variants.set(path, new Map());
      const m = variants.get(path);
      if (!m.has(obj.kind)) m.set(obj.kind, clone(obj));
    }
    for (const [k, v] of Object.entries(obj)) {
      const p = path ? `${path}.${k}` : k;
      if (isObject(v)) walk(v, p);
      else if (typeof v === "string" && k !== "kind" && k !== "name" && k !== "description") {
        if (!strings.has(p)) strings.set(p, new Set());
        strings.get(p).add(v);
      }
    }
  };
  for (const d of Object.values(presets)) walk(d, "");
  return { variants, strings };
}

/** The design's top level in the order a designer works through it; any other key after. */
const TOP = ["name", "description", "run", "gap", "sheath", "bit", "feed", "regolith", "gravity_m_s2"];

/** A level's entries: plain fields before nested groups (the top level in TOP's order). */
function ordered(obj, path) {
  const entries = Object.entries(obj);
  if (path === "") {
    const rank = (k) => (TOP.includes(k) ? TOP.indexOf(k) : TOP.length);
    return entries.sort((a, b) => rank(a[0]) - rank(b[0]));
  }
  return entries.sort((a, b) => Number(isObject(a[1])) - Number(isObject(b[1])));
}

let uid = 0;
const fieldId = (path) => `f-${path.replace(/[^A-Za-z0-9]/g, "-")}-${++uid}`;

export class DesignForm {
  /**
   * @param {HTMLElement} root where the fieldsets go
   * @param {object} choices from collectChoices
   * @param {() => void} onChange called after every edit
   */
  constructor(root, choices, onChange) {
    this.root = root;
    this.choices = choices;
    this.onChange = onChange;
    this.design = null;
    /** dotted path → {input, error} of a leaf, or {box, error} of a fieldset */
    this.index = new Map();
  }

  /** Shows `design` (a preset's document; copied). */
  load(design) {
    this.design = clone(design);
    this.index.clear();
    this.root.replaceChildren(this.group(this.design, "", null));
  }

  value() {
    return clone(this.design);
  }

  // The fieldset of the object at `path` (the whole design when path is "").
  group(obj, path, key) {
    const box = document.createElement(path ? "fieldset" : "div");
    box.className = path ? "group" : "group root";
    box.dataset.path = path;
    if (key !== null) {
      const legend = document.createElement("legend");
      legend.textContent = humanize(key);
      box.append(legend);
    }
    const error = document.createElement("p");
    error.className = "field-error";
    error.hidden = true;
    box.append(error);
    this.index.set(path, { box, error });
    const variants = this.choices.variants.get(path);
    if (typeof obj.kind === "string") box.append(this.kindPicker(obj, path, variants));
    for (const [k, v] of ordered(obj, path)) {
      if (k === "kind") continue;
      const p = path ? `${path}.${k}` : k;
      if (isObject(v)) box.append(this.group(v, p, k));
      else box.append(this.leaf(obj, k, p));
    }
    return box;
  }

  kindPicker(obj, path, variants) {
    const row = document.createElement("div");
    row.className = "field";
    const id = fieldId(`${path}.kind`);
    const label = document.createElement("label");
    label.htmlFor = id;
    label.textContent = "Kind";
    const select = document.createElement("select");
    select.id = id;
    select.dataset.path = path ? `${path}.kind` : "kind";
    const kinds = variants ? [...variants.keys()] : [obj.kind];
    if (!kinds.includes(obj.kind)) kinds.unshift(obj.kind);
    for (const k of kinds) select.append(new Option(k.replace(/_/g, " "), k, false, k === obj.kind));
    select.addEventListener("change", () => {
      const template = variants && variants.get(select.value);
      const replacement = template ? clone(template) : { kind: select.value };
      this.replaceAt(path, replacement);
      this.onChange();
    });
    row.append(label, select, unitSpan(""));
    this.index.set(select.dataset.path, { input: select, error: errorAfter(row) });
    return row;
  }

  // Puts `obj` at `path` in the design and rebuilds its fieldset, keeping focus on its picker.
  replaceAt(path, obj) {
    const parts = path.split(".");
    const last = parts.pop();
    let parent = this.design;
    for (const p of parts) parent = parent[p];
    parent[last] = obj;
    for (const k of [...this.index.keys()]) {
      if (k === path || k.startsWith(`${path}.`)) this.index.delete(k);
    }
    const old = this.root.querySelector(`fieldset[data-path="${CSS.escape(path)}"]`);
    const fresh = this.group(obj, path, last);
    old.replaceWith(fresh);
    const picker = fresh.querySelector("select");
    if (picker) picker.focus();
  }

  leaf(obj, key, path) {
    const v = obj[key];
    const row = document.createElement("div");
    row.className = "field";
    const id = fieldId(path);
    const { label: text, unit } = labelAndUnit(key);
    const label = document.createElement("label");
    label.htmlFor = id;
    label.textContent = text;
    let input;
    if (typeof v === "boolean") {
      input = document.createElement("input");
      input.type = "checkbox";
      input.checked = v;
      input.addEventListener("change", () => this.set(obj, key, input.checked));
    } else if (Array.isArray(v)) {
      input = document.createElement("input");
      input.type = "text";
      input.value = v.join(", ");
      input.title = "numbers separated by commas";
      input.addEventListener("input", () => {
        const parts = input.value.split(",").map((s) => s.trim()).filter((s) => s !== "");
        this.set(obj, key, parts.map((s) => (Number.isFinite(Number(s)) ? Number(s) : s)));
      });
    } else if (typeof v === "string") {
      if (key === "description") {
        input = document.createElement("textarea");
        input.rows = 3;
        row.classList.add("wide");
      } else {
        input = document.createElement("input");
        input.type = "text";
        const known = this.choices.strings.get(path);
        if (known && known.size > 0) {
          const list = document.createElement("datalist");
          list.id = `${id}-list`;
          for (const s of known) list.append(new Option(s, s));
          row.append(list);
          input.setAttribute("list", list.id);
        }
      }
      input.value = v;
      input.addEventListener("input", () => this.set(obj, key, input.value));
    } else {
      // Numbers, and optional numbers (null: the engine picks the value).
      input = document.createElement("input");
      input.type = "text";
      input.inputMode = "decimal";
      input.autocomplete = "off";
      input.spellcheck = false;
      input.value = v === null ? "" : String(v);
      if (v === null) {
        input.placeholder = "auto";
        input.title = "leave empty for the default the engine derives";
      }
      input.addEventListener("input", () => {
        const s = input.value.trim();
        // Empty: null (the server says whether the field may be left out). Not a number:
        // sent as typed, so the server's message names the field.
        if (s === "") this.set(obj, key, null);
        else this.set(obj, key, Number.isFinite(Number(s)) ? Number(s) : s);
      });
    }
    input.id = id;
    input.name = path;
    input.dataset.path = path;
    row.append(label, input, unitSpan(unit));
    const error = errorAfter(row);
    input.setAttribute("aria-describedby", error.id);
    this.index.set(path, { input, error });
    return row;
  }

  set(obj, key, value) {
    obj[key] = value;
    this.onChange();
  }

  /** Clears every field's error. */
  clearErrors() {
    for (const { input, box, error } of this.index.values()) {
      error.hidden = true;
      error.textContent = "";
      if (input) input.removeAttribute("aria-invalid");
      if (box) box.classList.remove("invalid");
    }
  }

  /**
   * Shows the server's field errors next to their fields (paths `design.gap.slot_mm`; a
   * path below a leaf or to an unknown field goes to its nearest shown ancestor). Returns
   * the errors no field of the form could show.
   */
  showErrors(fields) {
    const rest = [];
    let first = null;
    for (const f of fields) {
      let path = f.path.startsWith("design.") ? f.path.slice(7) : f.path === "design" ? "" : null;
      if (path === null) {
        rest.push(f);
        continue;
      }
      let hit = this.index.get(path);
      let shownPath = path;
      while (!hit && shownPath.includes(".")) {
        shownPath = shownPath.slice(0, shownPath.lastIndexOf("."));
        hit = this.index.get(shownPath);
      }
      if (!hit || shownPath === "") {
        rest.push(f);
        continue;
      }
      const msg = shownPath === path ? f.message : `${path.slice(shownPath.length + 1)}: ${f.message}`;
      hit.error.textContent = hit.error.textContent ? `${hit.error.textContent}; ${msg}` : msg;
      hit.error.hidden = false;
      if (hit.input) hit.input.setAttribute("aria-invalid", "true");
      if (hit.box) hit.box.classList.add("invalid");
      first = first || hit.input || hit.box;
    }
    return { rest, first };
  }
}

function unitSpan(unit) {
  const s = document.createElement("span");
  s.className = "unit";
  s.textContent = unit || "–";
  if (!unit) s.title = "dimensionless";
  return s;
}

function errorAfter(row) {
  const p = document.createElement("p");
  p.className = "field-error";
  p.id = `${row.querySelector("label")?.htmlFor || fieldId("x")}-error`;
  p.hidden = true;
  row.append(p);
  return p;
}
