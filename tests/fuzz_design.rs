//! Fuzzing the parser of job submissions (`sealdem::serve::api::parse_job_request`, the
//! body of `POST /api/jobs` and `POST /api/analytic`) with proptest: arbitrary bytes,
//! byte-level damage to real preset JSON, arbitrary JSON values, and mutations of the
//! presets (a leaf replaced by 0, a negative, a huge or tiny number, a NaN-ish string, a
//! wrong type; a key deleted; an extra key; a number scaled), sent both as a whole design
//! and as preset overrides.
//!
//! Properties: the parser never panics; a rejection is a 400 (not JSON, not an object) or a
//! 422 whose every field path is `design`, `design.…`, `preset`, `overrides` or a top-level
//! key of the body, and its HTTP response has that status and the one error shape; an
//! accepted design validates, survives the round trip through JSON that the worker makes
//! (the store keeps the design as JSON), and `build::build` returns Ok or field errors
//! without panicking.
//!
//! Building packs the feed (a DEM run of up to 20 ms; a preset takes 1-20 s here), so the
//! build property mutates presets whose reservoir is cut to 0.2 x 0.2 mm, builds only
//! designs within an estimated cost, and stops building after a time budget (once a few
//! have been built); what it did not build is counted and printed. Environment:
//! `PROPTEST_CASES` (every property's case count), `FUZZ_BUILD_SECONDS` (the build budget,
//! 40 s), `FUZZ_TIMING=1` (print each build: time, outcome, design).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use axum::response::IntoResponse;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use sealdem::serve::api::parse_job_request;
use sealdem::serve::error::ApiError;
use sealdem_sim::material::Material;
use sealdem_sim::scene::seal::design::Interface;
use sealdem_sim::scene::seal::{Design, build, presets};
use serde_json::{Value, json};

/// Cases per property unless `PROPTEST_CASES` says otherwise.
fn config(default_cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(default_cases);
    Config {
        cases,
        // Regressions are kept as named tests below, not as files next to the source.
        failure_persistence: None,
        ..Config::default()
    }
}

/// Keys of `v` if it is an object.
fn top_keys(body: &[u8]) -> Vec<String> {
    match serde_json::from_slice::<Value>(body) {
        Ok(Value::Object(m)) => m.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// Whether a rejected field's path names something the client sent or must send.
fn path_ok(path: &str, keys: &[String]) -> bool {
    path == "design"
        || path.starts_with("design.")
        || path == "preset"
        || path == "overrides"
        || keys.iter().any(|k| k == path)
}

/// Checks one body against every property; returns the accepted design, if any.
fn check_body(body: &[u8]) -> Result<Option<Design>, TestCaseError> {
    match parse_job_request(body) {
        Ok(req) => {
            let d = req.design;
            prop_assert!(
                d.validate().is_ok(),
                "accepted but invalid: {:?}",
                d.validate()
            );
            // What the worker does with the stored job.
            let stored = serde_json::to_value(&d).expect("a design serialises");
            let again = Design::from_value(stored.clone());
            prop_assert!(
                again.as_ref() == Ok(&d),
                "the stored design does not parse back to itself: {again:?}\n{stored}"
            );
            Ok(Some(d))
        }
        Err(e) => {
            let status = e.status().as_u16();
            match &e {
                ApiError::BadRequest(m) => prop_assert!(!m.is_empty()),
                ApiError::Invalid(fields) => {
                    prop_assert!(!fields.is_empty(), "a 422 without fields");
                    let keys = top_keys(body);
                    for f in fields {
                        prop_assert!(
                            path_ok(&f.path, &keys),
                            "field path {:?} ({}) names nothing in the request",
                            f.path,
                            f.message
                        );
                        prop_assert!(!f.message.is_empty(), "{:?} without a message", f.path);
                    }
                }
                other => prop_assert!(false, "neither 400 nor 422: {other:?}"),
            }
            prop_assert!(status == 400 || status == 422, "status {status}");
            prop_assert_eq!(e.into_response().status().as_u16(), status);
            Ok(None)
        }
    }
}

/// Rough work of building `d`: grains inserted into the reservoir (the builder fills the
/// full ring) times the packing's steps (at most 20 ms of simulated time), in
/// grain-steps, times the growth of the geometry over the presets' (the walls and the
/// domain span the vibration's travel and the gap's length; a knurl's facets grow as
/// 1/pitch²). Only a guard on the test's time, not a prediction: a 10 m vibration
/// amplitude built in 49 s here.
fn build_cost(d: &Design) -> f64 {
    let extent_mm = d.feed.reservoir_height_mm
        + 2.0 * d.sheath.vibration_amplitude_mm
        + d.gap.entrance_length_mm
        + d.gap.seal_length_mm;
    let mut geometry = (extent_mm / 20.0).max(1.0);
    if let Interface::Knurl { pitch_mm, .. } = d.bit.interface {
        geometry *= (0.8 / pitch_mm).powi(2).max(1.0);
    }
    geometry * feed_cost(d)
}

fn feed_cost(d: &Design) -> f64 {
    let (lo, hi) = d.grain_range_um();
    let dist = d.size_distribution_um().truncated(0.5 * lo, 0.5 * hi);
    let rb = d.bit.inner_radius_mm * 1e3;
    let ri = (rb - d.feed.reservoir_width_mm * 1e3).max(0.0);
    let ring_um3 = std::f64::consts::PI * (rb * rb - ri * ri) * d.feed.reservoir_height_mm * 1e3;
    let grains = d.feed.fill_fraction * ring_um3 / dist.mean_volume();
    let g = Material::from_shear(
        "grain",
        d.regolith.shear_modulus_pa * d.run.stiffness_scale,
        d.regolith.poisson,
        d.regolith.density_kg_m3,
    );
    let dt = d.run.dt_fraction * g.rayleigh_dt(0.5e-6 * lo);
    grains * (0.02 / dt)
}

struct BuildStats {
    ok: AtomicUsize,
    err: AtomicUsize,
    skipped: AtomicUsize,
    slow: AtomicUsize,
}

/// Builds an accepted design (if it is within the budget): Ok, or errors naming fields.
fn check_build(d: &Design, budget: f64, stats: &BuildStats) -> Result<(), TestCaseError> {
    let cost = build_cost(d);
    if !(cost <= budget) {
        stats.skipped.fetch_add(1, Ordering::Relaxed);
        return Ok(());
    }
    let timing = std::env::var_os("FUZZ_TIMING").is_some();
    if timing {
        eprintln!("building: {}", serde_json::to_string(d).unwrap());
    }
    let t = Instant::now();
    // On a thread of its own, so that a build that takes minutes is reported, not waited
    // for (the thread is left to finish; the test binary's exit ends it).
    let (tx, rx) = std::sync::mpsc::channel();
    let design = d.clone();
    std::thread::spawn(move || {
        let _ = tx.send(build::build(&design).map(|scene| scene.fed_count));
    });
    let built = match rx.recv_timeout(Duration::from_secs(BUILD_TIMEOUT_S)) {
        Ok(b) => b,
        Err(RecvTimeoutError::Timeout) => {
            eprintln!(
                "SLOW BUILD (over {BUILD_TIMEOUT_S} s, left running): {}",
                serde_json::to_string(d).unwrap()
            );
            stats.slow.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        }
        Err(RecvTimeoutError::Disconnected) => {
            return Err(TestCaseError::fail(format!(
                "build::build panicked on an accepted design: {}",
                serde_json::to_string(d).unwrap()
            )));
        }
    };
    if timing {
        eprintln!(
            "build {}: cost {cost:.3e}, {:.2} s, {}: {}",
            d.name,
            t.elapsed().as_secs_f64(),
            match &built {
                Ok(n) => format!("ok, {n} grains"),
                Err(e) => format!("{e:?}"),
            },
            serde_json::to_string(d).unwrap()
        );
    }
    match built {
        Ok(fed) => {
            prop_assert!(fed > 0);
            stats.ok.fetch_add(1, Ordering::Relaxed);
        }
        Err(errs) => {
            prop_assert!(!errs.is_empty(), "build failed without saying why");
            for e in &errs {
                prop_assert!(
                    e.path.starts_with("design"),
                    "build error {e} names no field"
                );
            }
            stats.err.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(())
}

/// A build that takes longer is reported and left running.
const BUILD_TIMEOUT_S: u64 = 20;

// ---------------------------------------------------------------------------------------
// Strategies.

/// Keys and strings the parser gives meaning to: every key of every preset, the variant
/// tags, the preset names.
fn vocabulary() -> Vec<String> {
    fn keys(v: &Value, out: &mut Vec<String>) {
        if let Value::Object(m) = v {
            for (k, x) in m {
                out.push(k.clone());
                keys(x, out);
            }
        }
    }
    let mut out: Vec<String> = ["design", "preset", "overrides"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for n in presets::NAMES {
        keys(
            &serde_json::to_value(presets::preset(n).unwrap()).unwrap(),
            &mut out,
        );
        out.push(n.to_string());
    }
    for tag in [
        "smooth",
        "grid",
        "knurl",
        "contact_ring",
        "spiral",
        "constant",
        "uniform",
        "log_normal",
        "table",
        "felt",
        "ptfe",
        "none",
        "constant_torque",
        "epsd",
    ] {
        out.push(tag.into());
    }
    out.sort();
    out.dedup();
    out
}

/// Numbers and values that break careless validation.
fn nasty_value() -> impl Strategy<Value = Value> {
    let floats = vec![
        0.0,
        -0.0,
        -1.0,
        1.0,
        0.5,
        -1e-9,
        1e-300,
        5e-324,
        1e-9,
        1e9,
        1e300,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        f64::EPSILON,
    ];
    let ints = vec![
        json!(0),
        json!(-1),
        json!(1),
        json!(2),
        json!(7),
        json!(64),
        json!(65),
        json!(360),
        json!(720),
        json!(721),
        json!(u32::MAX),
        json!(u32::MAX as u64 + 1),
        json!(u64::MAX),
        json!(i64::MIN),
        json!((1u64 << 53) + 1),
    ];
    let strings: Vec<Value> = [
        "NaN", "nan", "inf", "-inf", "Infinity", "1e999", "", "0", "-1", "quick", "G13",
    ]
    .iter()
    .map(|s| json!(s))
    .chain(vocabulary().into_iter().map(Value::String))
    .collect();
    let shapes = vec![
        json!(true),
        json!(null),
        json!([]),
        json!({}),
        json!([1, 2]),
        json!([0.01, 0.02]),
        json!({"kind": "smooth"}),
        json!({"kind": "grid", "keyways": 0}),
        json!({"kind": "constant", "diameter_um": 0}),
    ];
    prop_oneof![
        4 => prop::sample::select(floats).prop_map(|f| json!(f)),
        2 => any::<f64>().prop_map(|f| json!(f)),
        2 => (-1.0e4..1.0e4f64).prop_map(|f| json!(f)),
        3 => prop::sample::select(ints),
        2 => prop::sample::select(strings),
        1 => "\\PC{0,8}".prop_map(Value::String),
        2 => prop::sample::select(shapes),
    ]
}

/// Arbitrary JSON, with object keys mostly from the vocabulary.
fn json_value() -> impl Strategy<Value = Value> {
    let key = prop_oneof![
        3 => prop::sample::select(vocabulary()),
        1 => "[a-z_.]{0,10}",
    ];
    nasty_value().prop_recursive(4, 48, 6, move |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(Value::Array),
            prop::collection::btree_map(key.clone(), inner, 0..6)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// One edit of a preset's JSON.
#[derive(Clone, Debug)]
enum Edit {
    Set(Value),
    Scale(f64),
    Delete,
    Extra(String, Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    let factors = vec![0.0, -1.0, 0.5, 2.0, 10.0, 1e3, 1e6, 1e-3, 1e-6, 1e300];
    prop_oneof![
        5 => nasty_value().prop_map(Edit::Set),
        3 => prop::sample::select(factors).prop_map(Edit::Scale),
        1 => Just(Edit::Delete),
        1 => ("[a-z_]{1,10}", nasty_value()).prop_map(|(k, v)| Edit::Extra(k, v)),
    ]
}

/// Every object member of `v`, as paths of keys (depth first).
fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    if let Value::Object(m) = v {
        for (k, x) in m {
            prefix.push(k.clone());
            out.push(prefix.clone());
            paths(x, prefix, out);
            prefix.pop();
        }
    }
}

fn scaled(v: &Value, f: f64) -> Value {
    match v {
        Value::Number(n) if n.is_u64() || n.is_i64() => {
            let x = n.as_f64().unwrap() * f;
            if x.fract() == 0.0 && x.abs() < 9.0e18 {
                json!(x as i64)
            } else {
                json!(x)
            }
        }
        Value::Number(n) => json!(n.as_f64().unwrap() * f),
        other => other.clone(),
    }
}

fn node<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    path.iter()
        .try_fold(v, |n, k| n.as_object_mut().and_then(|o| o.get_mut(k)))
}

/// A preset's JSON with `edits` applied at the indexed paths: the body as a whole design,
/// or as the preset's name with the edits as overrides (a deletion overrides with null).
fn mutated_body(base: &Design, edits: &[(Index, Edit)], as_overrides: bool) -> Value {
    let name = base.name.as_str();
    let base = serde_json::to_value(base).unwrap();
    let mut all = Vec::new();
    paths(&base, &mut Vec::new(), &mut all);
    if as_overrides {
        let mut sets = serde_json::Map::new();
        for (i, e) in edits {
            let p = i.get(&all);
            let mut b = base.clone();
            let old = node(&mut b, p).cloned().unwrap_or(Value::Null);
            let (path, value) = match e {
                Edit::Set(v) => (p.join("."), v.clone()),
                Edit::Scale(f) => (p.join("."), scaled(&old, *f)),
                Edit::Delete => (p.join("."), Value::Null),
                Edit::Extra(k, v) => (format!("{}.{k}", p.join(".")), v.clone()),
            };
            sets.insert(path, value);
        }
        if base == serde_json::to_value(presets::preset(name).unwrap()).unwrap() {
            return json!({"preset": name, "overrides": sets});
        }
        // A base that is not the preset itself: its own edits go first.
        let mut all_sets = serde_json::Map::new();
        let preset = serde_json::to_value(presets::preset(name).unwrap()).unwrap();
        let mut leaves = Vec::new();
        paths(&base, &mut Vec::new(), &mut leaves);
        for p in leaves {
            let mut a = base.clone();
            let mut b = preset.clone();
            let (x, y) = (node(&mut a, &p).cloned(), node(&mut b, &p).cloned());
            if x != y && !x.as_ref().is_some_and(Value::is_object) {
                all_sets.insert(p.join("."), x.unwrap_or(Value::Null));
            }
        }
        all_sets.extend(sets);
        return json!({"preset": name, "overrides": all_sets});
    }
    let mut d = base;
    for (i, e) in edits {
        let p = i.get(&all);
        match e {
            Edit::Set(v) => {
                if let Some(n) = node(&mut d, p) {
                    *n = v.clone();
                }
            }
            Edit::Scale(f) => {
                if let Some(n) = node(&mut d, p) {
                    *n = scaled(n, *f);
                }
            }
            Edit::Delete => {
                let (last, parent) = p.split_last().unwrap();
                if let Some(Value::Object(o)) = node(&mut d, parent) {
                    o.remove(last);
                }
            }
            Edit::Extra(k, v) => {
                if let Some(Value::Object(o)) = node(&mut d, p) {
                    o.insert(k.clone(), v.clone());
                } else if let Value::Object(o) = &mut d {
                    o.insert(k.clone(), v.clone());
                }
            }
        }
    }
    json!({"design": d})
}

/// A preset, or (with `small`) the preset with its reservoir cut to at most 0.2 × 0.2 mm
/// so that building it takes about a second.
fn base_design(name: &str, small: bool) -> Design {
    let mut d = presets::preset(name).unwrap();
    if small {
        d.feed.reservoir_width_mm = d.feed.reservoir_width_mm.min(SMALL_RESERVOIR_MM);
        d.feed.reservoir_height_mm = d.feed.reservoir_height_mm.min(SMALL_RESERVOIR_MM);
    }
    d
}

const SMALL_RESERVOIR_MM: f64 = 0.2;

fn preset_mutation(small: bool) -> impl Strategy<Value = Value> {
    (
        prop::sample::select(presets::NAMES.to_vec()),
        prop::collection::vec((any::<Index>(), edit()), 1..4),
        any::<bool>(),
    )
        .prop_map(move |(name, edits, as_overrides)| {
            mutated_body(&base_design(name, small), &edits, as_overrides)
        })
}

// ---------------------------------------------------------------------------------------
// Properties.

#[test]
fn arbitrary_bytes_are_refused_without_a_panic() {
    let presets_text: Vec<Vec<u8>> = presets::NAMES
        .iter()
        .map(|n| serde_json::to_vec(&json!({"design": presets::preset(n).unwrap()})).unwrap())
        .collect();
    let damaged = (
        prop::sample::select(presets_text),
        prop::collection::vec((any::<Index>(), any::<u8>(), 0..4u8), 1..6),
    )
        .prop_map(|(mut text, edits)| {
            for (i, b, op) in edits {
                if text.is_empty() {
                    break;
                }
                let at = i.index(text.len());
                match op {
                    0 => text[at] = b,
                    1 => text.insert(at, b),
                    2 => {
                        text.remove(at);
                    }
                    _ => text.truncate(at),
                }
            }
            text
        });
    let bodies = prop_oneof![
        prop::collection::vec(any::<u8>(), 0..300),
        "\\PC{0,200}".prop_map(String::into_bytes),
        damaged,
    ];
    let mut runner = TestRunner::new(config(3000));
    runner
        .run(&bodies, |body| check_body(&body).map(|_| ()))
        .unwrap();
}

#[test]
fn arbitrary_json_is_refused_or_accepted_without_a_panic() {
    let bodies = prop_oneof![
        json_value(),
        json_value().prop_map(|d| json!({"design": d})),
        (json_value(), json_value()).prop_map(|(p, o)| json!({"preset": p, "overrides": o})),
        (prop::sample::select(presets::NAMES.to_vec()), json_value())
            .prop_map(|(p, o)| json!({"preset": p, "overrides": o})),
    ];
    let mut runner = TestRunner::new(config(3000));
    runner
        .run(&bodies, |body| {
            check_body(&serde_json::to_vec(&body).unwrap()).map(|_| ())
        })
        .unwrap();
}

#[test]
fn mutated_presets_are_refused_with_field_paths_or_accepted_whole() {
    let mut runner = TestRunner::new(config(2000));
    runner
        .run(&preset_mutation(false), |body| {
            check_body(&serde_json::to_vec(&body).unwrap()).map(|_| ())
        })
        .unwrap();
}

/// Accepted mutations are built, within a time budget: mutations of presets with a small
/// reservoir (about a second each on this machine), those whose estimated cost is within
/// `BUILD_BUDGET`, until `build_seconds()` have been spent and at least `MIN_BUILDS` built.
#[test]
fn accepted_mutations_build_or_fail_with_field_errors() {
    for n in presets::NAMES {
        let (full, small) = (
            build_cost(&base_design(n, false)),
            build_cost(&base_design(n, true)),
        );
        eprintln!(
            "{n}: estimated build cost {full:.2e} grain-steps, {small:.2e} with the small reservoir"
        );
    }
    let stats = BuildStats {
        ok: AtomicUsize::new(0),
        err: AtomicUsize::new(0),
        skipped: AtomicUsize::new(0),
        slow: AtomicUsize::new(0),
    };
    let rejected = AtomicUsize::new(0);
    let start = Instant::now();
    let mut runner = TestRunner::new(config(300));
    runner
        .run(&preset_mutation(true), |body| {
            match check_body(&serde_json::to_vec(&body).unwrap())? {
                Some(d)
                    if start.elapsed().as_secs_f64() < build_seconds()
                        || stats.ok.load(Ordering::Relaxed) + stats.err.load(Ordering::Relaxed)
                            < MIN_BUILDS =>
                {
                    check_build(&d, BUILD_BUDGET, &stats)?
                }
                Some(_) => {
                    stats.skipped.fetch_add(1, Ordering::Relaxed);
                }
                None => {
                    rejected.fetch_add(1, Ordering::Relaxed);
                }
            }
            Ok(())
        })
        .unwrap();
    let (ok, err, skipped) = (
        stats.ok.load(Ordering::Relaxed),
        stats.err.load(Ordering::Relaxed),
        stats.skipped.load(Ordering::Relaxed),
    );
    eprintln!(
        "mutated presets: {} rejected; accepted: {ok} built, {err} refused by the builder, \
         {skipped} not built (over {BUILD_BUDGET:.1e} grain-steps or {} s spent), {} still \
         building after {BUILD_TIMEOUT_S} s; {:.1} s",
        rejected.load(Ordering::Relaxed),
        build_seconds(),
        stats.slow.load(Ordering::Relaxed),
        start.elapsed().as_secs_f64()
    );
    // The mutations must reach the builder, or the property says nothing about it.
    assert!(
        ok + err >= MIN_BUILDS,
        "only {} mutated designs were built",
        ok + err
    );
}

/// Mutated designs built at least, whatever the time spent.
const MIN_BUILDS: usize = 5;
/// Largest estimated build cost the fuzz builds (the small `quick` is about a tenth).
const BUILD_BUDGET: f64 = 1.0e9;
/// Time spent building mutated designs, at most (a build started before it ends runs on);
/// `FUZZ_BUILD_SECONDS` changes it.
fn build_seconds() -> f64 {
    std::env::var("FUZZ_BUILD_SECONDS")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(40.0)
}

/// The HTTP side of a rejection: the status and the one JSON error shape with field paths.
#[test]
fn a_rejected_design_answers_422_with_its_field_and_bad_json_400() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .build()
        .unwrap();
    let respond = |body: &[u8]| {
        let e = parse_job_request(body).err().expect("refused");
        let r = e.into_response();
        let status = r.status().as_u16();
        let bytes = rt
            .block_on(axum::body::to_bytes(r.into_body(), 1 << 20))
            .unwrap();
        (status, serde_json::from_slice::<Value>(&bytes).unwrap())
    };
    let (st, v) = respond(br#"{"preset":"quick","overrides":{"feed.fill_fraction":0.5}}"#);
    assert_eq!(st, 422, "{v}");
    assert_eq!(v["error"]["code"], "invalid_design", "{v}");
    assert_eq!(
        v["error"]["fields"][0]["path"], "design.feed.fill_fraction",
        "{v}"
    );
    let (st, v) = respond(br#"{"design":{"run":{"seed":-1}}}"#);
    assert_eq!(st, 422, "{v}");
    assert_eq!(v["error"]["fields"][0]["path"], "design.run.seed", "{v}");
    let (st, v) = respond(b"{\"design\":");
    assert_eq!(st, 400, "{v}");
    assert_eq!(v["error"]["code"], "bad_request", "{v}");
    assert_eq!(v["error"]["fields"], json!([]), "{v}");
}
