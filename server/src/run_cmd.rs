//! `sealdem run`: one seal simulation from a design file or a preset, with a progress bar;
//! writes the job files of spec §3 (design.json, series.csv, summary.json, velocity maps,
//! STL parts on request). Files are written through temporary names and renamed, so a
//! reader never sees half a result; a run the guard stops is marked `failed` and reports
//! no leakage or load figures.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use sealdem_sim::measure::seal::{MapCell, Sample, SealObserver};
use sealdem_sim::scene::seal::build::{SealScene, build};
use sealdem_sim::scene::seal::design::FieldError;
use sealdem_sim::scene::seal::{Design, presets};
use serde_json::json;

use crate::scene_cmd::write_atomic;

/// Loads a design from a file or a preset; field errors become one line naming the field.
pub fn load_design(file: Option<&Path>, preset: Option<&str>) -> anyhow::Result<Design> {
    let d = match (file, preset) {
        (Some(f), None) => {
            let text = std::fs::read_to_string(f)
                .with_context(|| format!("cannot read design file {}", f.display()))?;
            Design::from_json(&text).map_err(|e| anyhow::anyhow!("{e}"))?
        }
        (None, Some(p)) => presets::preset(p).ok_or_else(|| {
            anyhow::anyhow!(
                "--preset: unknown preset '{p}' (known: {})",
                presets::NAMES.join(", ")
            )
        })?,
        (Some(_), Some(_)) => anyhow::bail!("give a design file or --preset, not both"),
        (None, None) => anyhow::bail!("give a design file or --preset NAME"),
    };
    if let Err(errs) = d.validate() {
        anyhow::bail!("{}", errs[0]);
    }
    Ok(d)
}

/// Applies `PATH=VALUE` overrides (dotted JSON paths into the design, e.g.
/// `run.duration_s=0.02` or `sheath.surface.helix_angle_deg=14`) to a design. A value is
/// read as JSON, else taken as a string; a path must name a field the design already has,
/// so that a typo is an error, not a silently ignored setting.
pub fn apply_overrides(d: Design, sets: &[String]) -> anyhow::Result<Design> {
    if sets.is_empty() {
        return Ok(d);
    }
    let mut pairs = Vec::new();
    for s in sets {
        let (path, value) = s
            .split_once('=')
            .ok_or_else(|| anyhow::anyhow!("--set {s}: expected PATH=VALUE"))?;
        let value: serde_json::Value = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        pairs.push((path.to_string(), value));
    }
    override_design(d, &pairs).map_err(|errs| anyhow::anyhow!("--set: {}", errs[0]))
}

/// Sets each dotted `path` (relative to the design: `run.duration_s`) to its JSON value and
/// parses and validates the result; errors name the field (`design.run.duration_s`). Used by
/// `sealdem run --set` and by the service's `overrides`.
pub fn override_design(
    d: Design,
    sets: &[(String, serde_json::Value)],
) -> Result<Design, Vec<FieldError>> {
    if sets.is_empty() {
        return Ok(d);
    }
    let mut v = serde_json::to_value(&d).expect("a design serialises");
    let mut errors = Vec::new();
    for (path, value) in sets {
        let mut node = Some(&mut v);
        for key in path.split('.') {
            node = node
                .and_then(|n| n.as_object_mut())
                .and_then(|o| o.get_mut(key));
        }
        match node {
            Some(n) if !path.is_empty() => *n = value.clone(),
            _ => errors.push(FieldError {
                path: format!("design.{path}"),
                message: "is not a field of this design".into(),
            }),
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let d = Design::from_value(v).map_err(|e| vec![e])?;
    d.validate()?;
    Ok(d)
}

/// Callbacks a run reports to (the CLI's progress bar; the service's job record).
pub trait Progress {
    fn sample(&mut self, _s: &Sample, _fraction: f64, _eta_s: f64) {}
    /// The sample at t = 0 (before the first step).
    fn first_sample(&mut self, _s: &Sample) {}
    fn frame(&mut self, _scene: &SealScene) {}
    /// Entries to add to `summary.json` (for example what the recording holds).
    fn summary_entries(&self) -> Vec<(String, serde_json::Value)> {
        Vec::new()
    }
    /// Return true to stop the run (cancelled).
    fn cancelled(&self) -> bool {
        false
    }
}

/// What a finished (or failed) run produced.
pub struct Outcome {
    pub status: &'static str,
    pub summary: serde_json::Value,
}

/// Runs a built scene to its duration, writing the job files into `out`.
pub fn run_scene(
    mut scene: SealScene,
    out: &Path,
    progress: &mut dyn Progress,
) -> anyhow::Result<Outcome> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let design = scene.design.clone();
    write_atomic(
        &out.join("design.json"),
        serde_json::to_string_pretty(&design)?.as_bytes(),
    )?;
    let dt = scene.world.settings.dt;
    let total_steps = (design.run.duration_s / dt).ceil() as u64;
    let sample_every = ((design.run.sample_interval_s / dt).round() as u64).max(1);
    let frame_every = ((1.0 / design.run.frame_rate_hz / dt).round() as u64).max(1);
    let series_part = out.join("series.csv.part");
    let mut series = std::io::BufWriter::new(std::fs::File::create(&series_part)?);
    writeln!(series, "{}", Sample::CSV_HEADER)?;
    let mut obs = SealObserver::new(&scene);
    let mut samples: Vec<Sample> = Vec::new();
    let start = Instant::now();
    let mut result = scene.world.prepare();
    if result.is_ok() {
        let s0 = obs.sample(&scene.world);
        writeln!(series, "{}", s0.csv_row())?;
        progress.first_sample(&s0);
        samples.push(s0);
        progress.frame(&scene);
    }
    let mut cancelled = false;
    // The pool's other threads poll for the steps' parallel loops instead of sleeping
    // between them (par::keep_awake; the results do not change).
    sealdem_sim::par::keep_awake(|| -> anyhow::Result<()> {
        while result.is_ok() && scene.world.steps < total_steps {
            if let Err(e) = scene.world.step() {
                result = Err(e);
                break;
            }
            obs.after_step(&mut scene.world);
            let step = scene.world.steps;
            if step % sample_every == 0 || step == total_steps {
                let s = obs.sample(&scene.world);
                if !s.balance_closes() {
                    anyhow::bail!(
                        "internal error: the particle count does not close at t = {} s: {s:?}",
                        s.t_s
                    );
                }
                writeln!(series, "{}", s.csv_row())?;
                series.flush()?;
                let frac = step as f64 / total_steps as f64;
                let el = start.elapsed().as_secs_f64();
                let eta = if frac > 0.0 {
                    el * (1.0 - frac) / frac
                } else {
                    f64::NAN
                };
                progress.sample(&s, frac, eta);
                samples.push(s);
                if progress.cancelled() {
                    cancelled = true;
                    break;
                }
            }
            if step % frame_every == 0 || step == total_steps {
                progress.frame(&scene);
            }
        }
        Ok(())
    })?;
    series.flush()?;
    drop(series);
    let wall = start.elapsed().as_secs_f64();
    let w = &scene.world;
    let n = w.particles.len();
    let ps = scene.fed_count as f64 * w.steps as f64 / wall.max(1e-12);
    let status: &'static str = if result.is_err() {
        "failed"
    } else if cancelled {
        "cancelled"
    } else {
        "done"
    };
    let trusted = status == "done";
    let stats = SeriesStats::of(&samples);
    let mut summary = json!({
        "status": status,
        "name": design.name,
        "particles": scene.fed_count,
        "particles_at_end": n,
        "steps": w.steps,
        "dt": dt,
        "dt_rayleigh": scene.dt_rayleigh,
        "simulated_time_s": w.time,
        "wall_seconds": wall,
        "particle_steps_per_second": ps,
        "threads": sealdem_sim::par::threads(),
        "sectors": scene.layout.sectors,
        "sector_deg": scene.layout.sector_angle.to_degrees(),
        "approximations": scene.approximations,
        "grain_diameter_range_um": design.grain_range_um(),
        "layout": scene.layout,
        "stage_seconds": w.timers,
        "stability": w.stability_report(),
        "fed_mass_g": scene.fed_mass * 1e3 * scene.layout.sectors as f64,
        "crushed_grains": w.crushed.len(),
        "crushed_mass_g": crushed_mass_g(&scene),
        "crushed_where": crushed_where(&scene),
        "leakage_g": null,
        "leakage_rate_g_per_s": null,
        "mean_torque_Nm": null,
        "peak_torque_Nm": null,
        "mean_axial_force_N": null,
        "peak_axial_force_N": null,
    });
    if trusted {
        let m = summary.as_object_mut().expect("object");
        m.insert("leakage_g".into(), json!(stats.leakage_g));
        m.insert("leakage_rate_g_per_s".into(), json!(stats.leakage_rate));
        m.insert("mean_torque_Nm".into(), json!(stats.mean_torque));
        m.insert("peak_torque_Nm".into(), json!(stats.peak_torque));
        m.insert("mean_axial_force_N".into(), json!(stats.mean_axial));
        m.insert("peak_axial_force_N".into(), json!(stats.peak_axial));
        m.insert("final_gap_mass_g".into(), json!(stats.final_gap_mass));
        m.insert("discharge_g".into(), json!(stats.discharge_g));
        m.insert("gap_mean_vz_m_s".into(), json!(stats.mean_vz));
        m.insert("gap_mean_vtheta_m_s".into(), json!(stats.mean_vtheta));
        m.insert("seal_mean_vz_m_s".into(), json!(stats.seal_mean_vz));
        m.insert("seal_mean_vtheta_m_s".into(), json!(stats.seal_mean_vtheta));
        for (name, (share, vz)) in Sample::SEAL_BANDS.iter().zip(stats.seal_bands) {
            m.insert(format!("seal_{name}_share"), json!(share));
            m.insert(format!("seal_{name}_mean_vz_m_s"), json!(vz));
        }
        std::fs::rename(&series_part, out.join("series.csv"))?;
        write_map(
            &out.join("velocity_theta_z.csv"),
            "theta_deg,z_mm,count,mean_vtheta_m_s,mean_vz_m_s",
            &obs.theta_z_map(),
        )?;
        write_map(
            &out.join("velocity_r_z.csv"),
            "r_mm,z_mm,count,mean_vr_m_s,mean_vz_m_s",
            &obs.r_z_map(),
        )?;
        crate::plot::velocity_map_svg(
            &out.join("velocity_theta_z.svg"),
            &format!(
                "{}: grain velocity in the gap, unrolled (θ, z)",
                design.name
            ),
            "θ (deg)",
            &obs.theta_z_map(),
        )?;
        crate::plot::velocity_map_svg(
            &out.join("velocity_r_z.svg"),
            &format!(
                "{}: grain velocity in the gap, projected (r, z)",
                design.name
            ),
            "r (mm)",
            &obs.r_z_map(),
        )?;
    } else {
        let _ = std::fs::rename(&series_part, out.join("series.failed.csv"));
    }
    for (k, v) in progress.summary_entries() {
        summary.as_object_mut().expect("object").insert(k, v);
    }
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if let Err(f) = result {
        eprintln!("sealdem: {f}");
    }
    Ok(Outcome { status, summary })
}

fn write_map(path: &Path, header: &str, cells: &[MapCell]) -> anyhow::Result<()> {
    let mut s = String::from(header);
    s.push('\n');
    for c in cells {
        s.push_str(&format!(
            "{:.4},{:.4},{},{:.6e},{:.6e}\n",
            c.a, c.z_mm, c.count, c.mean_va, c.mean_vz
        ));
    }
    write_atomic(path, s.as_bytes())
}

/// Figures of a series for the summary.
pub struct SeriesStats {
    pub leakage_g: f64,
    pub leakage_rate: f64,
    pub mean_torque: f64,
    pub peak_torque: f64,
    pub mean_axial: f64,
    pub peak_axial: f64,
    pub final_gap_mass: f64,
    pub discharge_g: f64,
    pub mean_vz: f64,
    pub mean_vtheta: f64,
    /// Means over the samples of the sealed section's mean velocities, weighted by the
    /// number of grains there (a sample with no grain in the section counts for nothing).
    pub seal_mean_vz: f64,
    pub seal_mean_vtheta: f64,
    /// The sealed section's radial bands (grooves, clearance, texture): each band's share
    /// of the grain-samples and its grain-weighted mean v_z relative to the sheath.
    pub seal_bands: [(f64, f64); 3],
}

impl SeriesStats {
    pub fn of(s: &[Sample]) -> SeriesStats {
        let last = s.last().copied().unwrap_or_default();
        // Loads and velocities: means over the samples after the first (which has none).
        let body: Vec<&Sample> = s.iter().skip(1).collect();
        let n = body.len().max(1) as f64;
        let mean = |f: &dyn Fn(&Sample) -> f64| body.iter().map(|x| f(x)).sum::<f64>() / n;
        let peak = |f: &dyn Fn(&Sample) -> f64| body.iter().map(|x| f(x).abs()).fold(0.0, f64::max);
        let count: f64 = body.iter().map(|x| x.in_seal as f64).sum();
        let weighted = |f: &dyn Fn(&Sample) -> f64| {
            if count > 0.0 {
                body.iter().map(|x| f(x) * x.in_seal as f64).sum::<f64>() / count
            } else {
                0.0
            }
        };
        // Leakage rate: slope over the second half of the run (least squares).
        let half: Vec<&Sample> = s.iter().filter(|x| x.t_s >= 0.5 * last.t_s).collect();
        let rate = if half.len() >= 2 {
            let m = half.len() as f64;
            let tx = half.iter().map(|x| x.t_s).sum::<f64>() / m;
            let ly = half.iter().map(|x| x.leakage_g).sum::<f64>() / m;
            let num: f64 = half.iter().map(|x| (x.t_s - tx) * (x.leakage_g - ly)).sum();
            let den: f64 = half.iter().map(|x| (x.t_s - tx).powi(2)).sum();
            if den > 0.0 { num / den } else { 0.0 }
        } else {
            0.0
        };
        SeriesStats {
            leakage_g: last.leakage_g,
            leakage_rate: rate,
            mean_torque: mean(&|x| x.torque_nm),
            peak_torque: peak(&|x| x.torque_nm),
            mean_axial: mean(&|x| x.axial_force_n),
            peak_axial: peak(&|x| x.axial_force_n),
            final_gap_mass: last.gap_mass_g,
            discharge_g: last.discharge_g,
            mean_vz: mean(&|x| x.gap_mean_vz),
            mean_vtheta: mean(&|x| x.gap_mean_vtheta),
            seal_mean_vz: weighted(&|x| x.seal_mean_vz),
            seal_mean_vtheta: weighted(&|x| x.seal_mean_vtheta),
            seal_bands: {
                // Per band: Σ grains and Σ grains × mean v_z over the samples.
                let mut sums = [(0.0f64, 0.0f64); 3];
                for x in &body {
                    for (acc, (n, vz)) in sums.iter_mut().zip(x.seal_bands()) {
                        acc.0 += n as f64;
                        acc.1 += n as f64 * vz;
                    }
                }
                sums.map(|(m, svz)| {
                    let share = if count > 0.0 { m / count } else { 0.0 };
                    (share, if m > 0.0 { svz / m } else { 0.0 })
                })
            },
        }
    }
}

struct Bar {
    bar: indicatif::ProgressBar,
    duration: f64,
    total_steps: f64,
    start: Instant,
    /// Not a terminal (a log file, a pipe): one plain line per tenth of the run instead of
    /// the bar, which indicatif does not draw there.
    plain: bool,
    next_line: f64,
}

impl Progress for Bar {
    fn sample(&mut self, s: &Sample, fraction: f64, eta: f64) {
        self.bar.set_position((fraction * 1000.0) as u64);
        let rate = fraction * self.total_steps / self.start.elapsed().as_secs_f64().max(1e-9);
        let eta = if eta.is_finite() {
            format!("{:.0} s", eta)
        } else {
            "?".into()
        };
        let msg = format!(
            "t = {:.4}/{:.4} s  {:.0} steps/s  ETA {eta}  leak {:.3e} g  gap {:.3e} g  torque {:.3e} N m",
            s.t_s, self.duration, rate, s.leakage_g, s.gap_mass_g, s.torque_nm
        );
        if self.plain {
            if fraction >= self.next_line {
                eprintln!("{:3.0} %  {msg}", 100.0 * fraction);
                self.next_line = (fraction * 10.0).floor() / 10.0 + 0.1;
            }
        } else {
            self.bar.set_message(msg);
        }
    }
}

/// Where a run's Rerun recording goes.
#[derive(Clone, Debug, Default)]
pub struct RecordingOptions {
    /// Recording id: the job id in the service, the design name for `sealdem run`.
    pub recording_id: String,
    /// Also stream the recording to this Rerun gRPC proxy (`rerun+http://HOST:PORT/proxy`).
    pub grpc_url: Option<String>,
    /// No recording at all: neither `recording.rrd` nor a stream (`sealdem run --no-recording`).
    pub off: bool,
}

/// Runs the scene as [`run_scene`] does and writes `recording.rrd` beside the job files
/// (through a temporary name, renamed once the recording is complete), and streams the same
/// recording to `opts.grpc_url` if given.
#[cfg(feature = "recording")]
pub fn run_recorded(
    scene: SealScene,
    out: &Path,
    progress: &mut dyn Progress,
    opts: &RecordingOptions,
) -> anyhow::Result<Outcome> {
    use crate::recording::{SealRecorder, new_job_recording};
    if opts.off {
        return run_scene(scene, out, progress);
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let part = out.join("recording.rrd.part");
    let rec = new_job_recording(&opts.recording_id, &part, opts.grpc_url.as_deref())?;
    let recorder = SealRecorder::start(rec, &scene)?;
    let mut r = Recorded {
        inner: progress,
        recorder: Some(recorder),
        error: None,
        grpc_url: opts.grpc_url.clone(),
    };
    let outcome = run_scene(scene, out, &mut r)?;
    if let Some(e) = r.error {
        anyhow::bail!("writing the recording: {e:#}");
    }
    if let Some(rec) = r.recorder.take() {
        rec.finish()?;
    }
    std::fs::rename(&part, out.join("recording.rrd"))
        .with_context(|| format!("cannot rename {}", part.display()))?;
    Ok(outcome)
}

/// Without the `recording` feature: the run without `recording.rrd`.
#[cfg(not(feature = "recording"))]
pub fn run_recorded(
    scene: SealScene,
    out: &Path,
    progress: &mut dyn Progress,
    opts: &RecordingOptions,
) -> anyhow::Result<Outcome> {
    if opts.grpc_url.is_some() {
        anyhow::bail!("built without the `recording` feature: cannot stream to Rerun");
    }
    if !opts.off {
        eprintln!("sealdem: built without the `recording` feature: no recording.rrd");
    }
    run_scene(scene, out, progress)
}

/// A progress observer that also writes every frame and sample into the recording.
#[cfg(feature = "recording")]
struct Recorded<'a> {
    inner: &'a mut dyn Progress,
    recorder: Option<crate::recording::SealRecorder>,
    error: Option<anyhow::Error>,
    grpc_url: Option<String>,
}

#[cfg(feature = "recording")]
impl Recorded<'_> {
    fn record(
        &mut self,
        f: impl FnOnce(&mut crate::recording::SealRecorder) -> anyhow::Result<()>,
    ) {
        if self.error.is_some() {
            return;
        }
        if let Some(r) = self.recorder.as_mut() {
            if let Err(e) = f(r) {
                self.error = Some(e);
            }
        }
    }
}

#[cfg(feature = "recording")]
impl Progress for Recorded<'_> {
    fn sample(&mut self, s: &Sample, fraction: f64, eta_s: f64) {
        self.record(|r| r.sample(s));
        self.inner.sample(s, fraction, eta_s);
    }
    fn first_sample(&mut self, s: &Sample) {
        self.record(|r| r.sample(s));
        self.inner.first_sample(s);
    }
    fn frame(&mut self, scene: &SealScene) {
        self.record(|r| r.frame(scene));
        self.inner.frame(scene);
    }
    fn cancelled(&self) -> bool {
        self.inner.cancelled() || self.error.is_some()
    }
    fn summary_entries(&self) -> Vec<(String, serde_json::Value)> {
        let mut v = self.inner.summary_entries();
        if let Some(r) = &self.recorder {
            v.push((
                "recording".into(),
                json!({"file": "recording.rrd", "particle_frames": r.frames, "samples": r.samples,
                       "parts": r.part_names(), "moving_parts": r.part_names(),
                       "grpc_url": self.grpc_url}),
            ));
        }
        v
    }
}

/// Writes each part of the scene as a binary STL file into `dir`.
pub fn export_stl(scene: &SealScene, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut out = Vec::new();
    for p in &scene.parts {
        let path = dir.join(format!("{}.stl", p.name));
        write_atomic(
            &path,
            &sealdem_sim::geometry::stl::write_stl_binary(&p.triangles, &p.name),
        )?;
        out.push(path);
    }
    Ok(out)
}

/// What `sealdem run` does besides running (its flags other than the design's).
#[derive(Debug, Default)]
pub struct RunFlags<'a> {
    pub out: Option<&'a Path>,
    pub threads: Option<usize>,
    pub export: Option<&'a Path>,
    pub sets: &'a [String],
    pub quiet: bool,
    /// `--no-recording`: no `recording.rrd`.
    pub no_recording: bool,
    /// `--rerun-connect URL`: also stream the recording to a Rerun gRPC proxy.
    pub rerun_connect: Option<String>,
}

/// The `sealdem run` command.
pub fn run(file: Option<&Path>, preset: Option<&str>, flags: RunFlags) -> anyhow::Result<i32> {
    let RunFlags {
        out,
        threads,
        export,
        sets,
        quiet,
        no_recording,
        rerun_connect,
    } = flags;
    if no_recording && rerun_connect.is_some() {
        anyhow::bail!("--rerun-connect: not with --no-recording");
    }
    #[cfg(feature = "recording")]
    if let Some(url) = &rerun_connect {
        crate::recording::check_grpc_url(url).context("--rerun-connect")?;
    }
    let design = apply_overrides(load_design(file, preset)?, sets)?;
    let recording = RecordingOptions {
        recording_id: design.name.clone(),
        grpc_url: rerun_connect,
        off: no_recording,
    };
    let out = out
        .map(|p| p.to_path_buf())
        .unwrap_or_else(|| PathBuf::from("out").join(&design.name));
    let export = export.map(|p| p.to_path_buf());
    crate::cli::with_threads(threads, move || -> anyhow::Result<i32> {
        let scene = build(&design).map_err(|e| anyhow::anyhow!("{}", e[0]))?;
        if let Some(dir) = &export {
            let files = export_stl(&scene, dir)?;
            if !quiet {
                eprintln!("wrote {} STL parts to {}", files.len(), dir.display());
            }
        }
        if !quiet {
            eprintln!(
                "{}: {} grains ({:.1}–{:.1} µm) in a {:.1}° sector, dt {:.3e} s, {} steps",
                design.name,
                scene.fed_count,
                design.grain_range_um().0,
                design.grain_range_um().1,
                scene.layout.sector_angle.to_degrees(),
                scene.world.settings.dt,
                (design.run.duration_s / scene.world.settings.dt).ceil()
            );
            for a in &scene.approximations {
                eprintln!("approximated: {a}");
            }
        }
        let bar = if quiet {
            indicatif::ProgressBar::hidden()
        } else {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {percent:>3}%  {msg}")
                    .expect("valid template"),
            );
            b
        };
        let mut p = Bar {
            bar,
            duration: design.run.duration_s,
            total_steps: (design.run.duration_s / scene.world.settings.dt).ceil(),
            start: Instant::now(),
            plain: !quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr()),
            next_line: 0.1,
        };
        let o = run_recorded(scene, &out, &mut p, &recording)?;
        p.bar.finish_and_clear();
        if !quiet {
            eprintln!("{}: {} ({})", design.name, o.status, out.display());
        }
        Ok(if o.status == "done" { 0 } else { 1 })
    })?
}

/// Mass of the grains removed as crushed (`run.crush_grains`), full ring, g.
fn crushed_mass_g(scene: &SealScene) -> f64 {
    let m = scene.world.crushed.iter().fold(0.0, |m, c| m + c.mass);
    m * 1e3 * scene.layout.sectors as f64
}

/// Where the crushed grains were, in the sheath's frame at the instant: in the feed
/// (below the entrance), the entrance slot, the sealed section — grains in the sector.
fn crushed_where(scene: &SealScene) -> serde_json::Value {
    let l = &scene.layout;
    let frame = &scene.world.walls[scene.frame_wall];
    let (mut feed, mut entrance, mut seal) = (0u64, 0u64, 0u64);
    for c in &scene.world.crushed {
        let z = c.pos.z - frame.motion.pose(c.time).offset.z;
        if z <= 0.0 {
            feed += 1;
        } else if z <= l.z_spiral {
            entrance += 1;
        } else {
            seal += 1;
        }
    }
    json!({"feed": feed, "entrance": entrance, "seal": seal})
}

#[cfg(test)]
mod tests {
    use super::*;
    use sealdem_sim::Vec3;
    use sealdem_sim::world::CrushedGrain;

    /// Crushed grains are placed by their height in the sheath's frame at the instant they
    /// were crushed (the sheath vibrates: at t = 50 ms it is 1.8 mm up in `quick`'s 5 Hz
    /// cycle, at 0 it is at rest), and their mass is scaled to the full ring.
    #[test]
    fn crushed_grains_are_placed_in_the_sheath_frame() {
        let d = presets::preset("quick").expect("quick exists");
        let mut scene = build(&d).expect("quick builds");
        let l = scene.layout;
        let up = scene.world.walls[scene.frame_wall]
            .motion
            .pose(0.05)
            .offset
            .z;
        assert!(up > 1e-3, "the sheath is up at 50 ms: {up}");
        let grain = |z: f64, time: f64| CrushedGrain {
            id: 0,
            mass: 1e-9,
            pos: Vec3::new(0.0, l.bit_radius - 1e-5, z),
            time,
            overlap_fraction: 0.11,
        };
        scene.world.crushed = vec![
            grain(-1e-4, 0.0),                   // in the reservoir
            grain(0.5 * l.z_spiral, 0.0),        // in the entrance slot
            grain(l.z_spiral + 1e-4, 0.0),       // in the sealed section
            grain(up + l.z_spiral + 1e-4, 0.05), // the same height relative to the sheath
            grain(l.z_spiral + 1e-4, 0.05),      // below the raised entrance: in the feed
        ];
        assert_eq!(
            crushed_where(&scene),
            json!({"feed": 2, "entrance": 1, "seal": 2})
        );
        let ring = 5e-9 * 1e3 * l.sectors as f64;
        assert!((crushed_mass_g(&scene) - ring).abs() < 1e-12 * ring);
    }
}
