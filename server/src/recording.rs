//! The Rerun recording of a seal job: geometry, particles and the measured series.
//!
//! Every function takes a `&RecordingStream`; the caller picks the sink (a file for
//! `recording.rrd`, a gRPC server for live viewing, memory in tests). What never changes is
//! logged once and static by [`log_setup`]; the per-step functions log only what moves.
//!
//! Layout of the recording (entity paths):
//!
//! | path | what | when |
//! |---|---|---|
//! | `/` | `ViewCoordinates` right-handed, Z up | static |
//! | `geometry/<part>` | `Mesh3D` of the part (metres, flat normals, albedo colour) | static |
//! | `geometry/<part>` | `Transform3D` (rotation about z, then translation) | `sim_time`, moving parts only |
//! | `particles` | `Points3D` positions (m), radii (m), colours (speed) | `sim_time` |
//! | `series/leakage_g`, `series/gap_mass_g` | `Scalars`, styled by `SeriesLines` | `sim_time` |
//! | `series/torque_Nm`, `series/axial_force_N` | `Scalars`, styled by `SeriesLines` | `sim_time` |
//!
//! There is one timeline, `sim_time`, a duration in simulated seconds (stored as integer
//! nanoseconds, so a 100 ns time step is exact). The SDK's automatic `log_time` (wall-clock)
//! timeline is switched off, so a recording holds simulated time only.
//!
//! Plots: Rerun's default layout puts every series below one child of the root into a single
//! plot, which would draw grams, newton-metres and newtons on one axis. [`log_setup`] therefore
//! also sends a blueprint with three plots: mass (leakage and gap mass together — both grams,
//! and the gap filling up before leakage rises is the story the plot tells), drive torque, and
//! axial force, beside the 3D view.
//!
//! Precision: Rerun takes `f32`. Near r = 12 mm an `f32` step is 2⁻³⁰ m ≈ 0.9 nm (and
//! ≈ 30 nm at 0.5 m from the origin), so a 10 µm grain spans more than 10⁴ steps: positions are
//! logged in the engine's own frame, with no local origin. Angles are wrapped to (-π, π] in
//! `f64` before the cast so a bit that has turned for minutes keeps its precision.

use std::path::Path;

use anyhow::{Context as _, bail, ensure};
use glam::DVec3;
use rerun::blueprint::{Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimePanel};
use rerun::blueprint::{TimeSeriesView, Vertical};
use rerun::sink::{IntoMultiSink, MemorySinkStorage};
use rerun::{RecordingStream, RecordingStreamBuilder, TimeCell};
use sealdem_sim::scene::seal::build::SealScene;

/// Application id of every sealdem recording.
pub const APPLICATION_ID: &str = "sealdem";
/// The one timeline: simulated time, a duration.
pub const SIM_TIME: &str = "sim_time";
/// Entity of the particle cloud.
pub const PARTICLES: &str = "particles";
/// Parent entity of the mesh parts; part `bit` is `geometry/bit`.
pub const GEOMETRY: &str = "geometry";
/// Cumulative leaked mass, grams.
pub const SERIES_LEAKAGE: &str = "series/leakage_g";
/// Mass currently inside the gap, grams.
pub const SERIES_GAP_MASS: &str = "series/gap_mass_g";
/// Drive torque on the bit about its axis, newton-metres.
pub const SERIES_TORQUE: &str = "series/torque_Nm";
/// Axial force on the sheath, newtons.
pub const SERIES_AXIAL_FORCE: &str = "series/axial_force_N";

/// Style of one series: entity path, legend name (with unit) and colour.
struct SeriesStyle {
    path: &'static str,
    name: &'static str,
    colour: [u8; 4],
}

const SERIES: [SeriesStyle; 4] = [
    SeriesStyle {
        path: SERIES_LEAKAGE,
        name: "leakage (g)",
        colour: [230, 85, 13, 255],
    },
    SeriesStyle {
        path: SERIES_GAP_MASS,
        name: "mass in gap (g)",
        colour: [49, 130, 189, 255],
    },
    SeriesStyle {
        path: SERIES_TORQUE,
        name: "drive torque (N·m)",
        colour: [117, 107, 177, 255],
    },
    SeriesStyle {
        path: SERIES_AXIAL_FORCE,
        name: "axial force on sheath (N)",
        colour: [49, 163, 84, 255],
    },
];

/// One rigid part of the seal (bit, sheath, housing…), as triangles in metres in the part's
/// own frame, which coincides with the world frame at rotation 0 and offset 0.
#[derive(Debug, Clone)]
pub struct MeshPart {
    /// Entity name below `geometry/`; any characters are allowed (they are escaped).
    pub name: String,
    /// Triangles, counter-clockwise seen from outside (front faces), in metres.
    pub triangles: Vec<[DVec3; 3]>,
    /// sRGB colour with unmultiplied alpha (alpha < 255 makes the part see-through).
    pub colour: [u8; 4],
}

/// The builder every sealdem recording starts from: application id "sealdem", recording id
/// = job id, recording name = job id. Logging is forced on: the `RERUN` environment variable
/// cannot silently turn a job's `recording.rrd` into nothing.
pub fn recording_builder(job_id: &str) -> RecordingStreamBuilder {
    RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_id(job_id)
        // An explicit recording id turns the properties chunk off (meant for several
        // processes sharing one recording); we are one process, and want name and start time.
        .send_properties(true)
        .recording_name(job_id)
        .enabled(true)
}

/// Applies what every sealdem stream needs after it is built.
fn configure(rec: RecordingStream) -> RecordingStream {
    // Only `sim_time`: no wall-clock `log_time` column (it would be a second timeline, and
    // makes two runs of the same job differ).
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    rec
}

/// Creates a recording stream for a job writing an `.rrd` file at `path` (created or
/// truncated). The file is complete (footer written) once the last clone of the stream is
/// dropped; see [`finish`].
pub fn new_file_recording(job_id: &str, path: &Path) -> anyhow::Result<RecordingStream> {
    let rec = recording_builder(job_id)
        .save(path)
        .with_context(|| format!("creating Rerun recording {}", path.display()))?;
    Ok(configure(rec))
}

/// Creates the recording stream of a job: the `.rrd` file at `path` (as
/// [`new_file_recording`]) and, with `grpc_url` (`rerun+http://HOST:PORT/proxy`), a gRPC
/// client sink to that Rerun proxy as well, so that a connected viewer sees the job live.
/// Nothing is dropped for the gRPC sink: a proxy that falls behind slows the run down.
pub fn new_job_recording(
    job_id: &str,
    path: &Path,
    grpc_url: Option<&str>,
) -> anyhow::Result<RecordingStream> {
    let Some(url) = grpc_url else {
        return new_file_recording(job_id, path);
    };
    let uri: rerun::external::re_uri::ProxyUri = url.parse().with_context(|| {
        format!("{url:?} is not a Rerun gRPC proxy URL (rerun+http://HOST:PORT/proxy)")
    })?;
    let file = rerun::sink::FileSink::new(path)
        .with_context(|| format!("creating Rerun recording {}", path.display()))?;
    new_recording_with_sinks(job_id, (file, rerun::sink::GrpcSink::new(uri)))
}

/// Checks that `url` is a Rerun gRPC proxy URL and that something accepts TCP connections
/// there. The SDK's gRPC client retries a server that is not there for ever, holding what
/// was logged, so a run pointed at a wrong address would not fail by itself.
pub fn check_grpc_url(url: &str) -> anyhow::Result<()> {
    use std::net::ToSocketAddrs as _;
    let uri: rerun::external::re_uri::ProxyUri = url.parse().with_context(|| {
        format!("{url:?} is not a Rerun gRPC proxy URL (rerun+http://HOST:PORT/proxy)")
    })?;
    let o = &uri.origin;
    let addrs: Vec<_> = format!("{}:{}", o.host, o.port)
        .to_socket_addrs()
        .with_context(|| format!("{url}: cannot resolve {}", o.host))?
        .collect();
    let timeout = std::time::Duration::from_secs(3);
    ensure!(
        addrs
            .iter()
            .any(|a| std::net::TcpStream::connect_timeout(a, timeout).is_ok()),
        "nothing accepts connections at {url} (is the Rerun viewer or proxy running?)"
    );
    Ok(())
}

/// Creates a recording stream for a job that keeps everything in memory (tests, or to hand
/// out bytes); `storage.drain_as_bytes()` gives a complete `.rrd`.
pub fn new_memory_recording(job_id: &str) -> anyhow::Result<(RecordingStream, MemorySinkStorage)> {
    let (rec, storage) = recording_builder(job_id)
        .memory()
        .context("creating in-memory Rerun recording")?;
    Ok((configure(rec), storage))
}

/// Creates a recording stream for a job on several sinks at once, e.g. a `FileSink` and a
/// `GrpcSink` (a `Vec<Box<dyn LogSink>>` or a tuple of sinks).
pub fn new_recording_with_sinks(
    job_id: &str,
    sinks: impl IntoMultiSink,
) -> anyhow::Result<RecordingStream> {
    let rec = recording_builder(job_id)
        .set_sinks(sinks)
        .context("creating Rerun recording")?;
    Ok(configure(rec))
}

/// Flushes the stream and drops this handle. For a file sink the footer is written when the
/// last clone is dropped, so the caller must not keep other clones alive if it wants the file
/// finished on return.
pub fn finish(rec: RecordingStream) -> anyhow::Result<()> {
    rec.flush_blocking().context("flushing Rerun recording")?;
    drop(rec);
    Ok(())
}

/// Logs what never changes, once, static: view coordinates (right-handed, Z up), each mesh
/// part, the series styling, and the viewer layout (blueprint: 3D view, mass plot, torque
/// plot, axial force plot; timeline `sim_time`).
pub fn log_setup(rec: &RecordingStream, parts: &[MeshPart]) -> anyhow::Result<()> {
    rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;

    for part in parts {
        ensure!(!part.name.is_empty(), "mesh part with an empty name");
        let mesh = part_mesh(part).with_context(|| format!("mesh part {:?}", part.name))?;
        rec.log_static(part_path(&part.name), &mesh)?;
    }

    for s in &SERIES {
        rec.log_static(
            s.path,
            &rerun::SeriesLines::new()
                .with_names([s.name])
                .with_colors([s.colour])
                .with_widths([2.0_f32]),
        )?;
    }

    layout()
        .send(
            rec,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .context("sending the Rerun blueprint")?;
    Ok(())
}

/// The viewer layout: the seal in 3D on the left, the three plots stacked on the right.
fn layout() -> Blueprint {
    let plot = |title: &str, paths: &[&str]| {
        TimeSeriesView::new(title)
            .with_origin("/series")
            .with_contents(paths.iter().map(|p| format!("+ /{p}")))
    };
    let seal = Spatial3DView::new("Seal")
        .with_origin("/")
        .with_contents(["+ /**", "- /series/**"]);
    let plots = Vertical::new([
        plot("Mass (g)", &[SERIES_LEAKAGE, SERIES_GAP_MASS]).into(),
        plot("Drive torque (N·m)", &[SERIES_TORQUE]).into(),
        plot("Axial force on sheath (N)", &[SERIES_AXIAL_FORCE]).into(),
    ]);
    Blueprint::new(Horizontal::new([seal.into(), plots.into()]).with_column_shares([3.0, 2.0]))
        .with_auto_views(false)
        .with_auto_layout(false)
        .with_time_panel(TimePanel::new().with_timeline(SIM_TIME))
}

/// Entity path of a mesh part, with the name escaped as one path part.
fn part_path(name: &str) -> rerun::EntityPath {
    rerun::EntityPath::new(vec![GEOMETRY.into(), rerun::EntityPathPart::new(name)])
}

/// Non-indexed mesh (three vertices per triangle) with flat per-face normals.
fn part_mesh(part: &MeshPart) -> anyhow::Result<rerun::Mesh3D> {
    let mut positions = Vec::with_capacity(part.triangles.len() * 3);
    let mut normals = Vec::with_capacity(part.triangles.len() * 3);
    for (i, tri) in part.triangles.iter().enumerate() {
        ensure!(
            tri.iter().all(|v| v.is_finite()),
            "triangle {i} has a non-finite vertex"
        );
        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
        for v in tri {
            positions.push(to_f32(*v));
            normals.push(to_f32(n));
        }
    }
    Ok(rerun::Mesh3D::new(positions)
        .with_vertex_normals(normals)
        .with_albedo_factor(part.colour))
}

/// Logs the pose of a moving part at simulated time `t_s`: a rotation by `rotation_z_rad`
/// about the part frame's z axis, then a translation by `offset` (m). Only the transform is
/// logged; the mesh stays the static one from [`log_setup`].
pub fn log_part_pose(
    rec: &RecordingStream,
    t_s: f64,
    name: &str,
    rotation_z_rad: f64,
    offset: DVec3,
) -> anyhow::Result<()> {
    ensure!(
        rotation_z_rad.is_finite(),
        "part {name:?}: non-finite rotation {rotation_z_rad}"
    );
    ensure!(
        offset.is_finite(),
        "part {name:?}: non-finite offset {offset}"
    );
    set_sim_time(rec, t_s)?;
    let angle = wrap_angle(rotation_z_rad) as f32;
    rec.log(
        part_path(name),
        &rerun::Transform3D::from_translation_rotation(
            to_f32(offset),
            rerun::RotationAxisAngle::new([0.0_f32, 0.0, 1.0], rerun::Angle::from_radians(angle)),
        ),
    )?;
    Ok(())
}

/// Logs the particles at simulated time `t_s`: positions (m), radii (m), and a colour from
/// the speed (m/s) through a fixed colour map over `[0, speed_max]`. Logs all three
/// components every call; a caller that logs many frames should hold a [`ParticleLog`],
/// which leaves out radii and colours that did not change.
pub fn log_particles(
    rec: &RecordingStream,
    t_s: f64,
    positions: &[DVec3],
    radii: &[f64],
    speeds: &[f64],
    speed_max: f64,
) -> anyhow::Result<()> {
    ParticleLog::new().log(rec, t_s, positions, radii, speeds, speed_max)
}

/// Logs particle frames, re-sending radii and colours only when they differ from the last
/// frame this logger sent (the viewer carries the latest value forward).
#[derive(Debug, Default)]
pub struct ParticleLog {
    last_radii: Option<Vec<f32>>,
    last_colours: Option<Vec<u32>>,
}

impl ParticleLog {
    /// A logger that has sent nothing yet: its first frame carries every component.
    pub fn new() -> Self {
        Self::default()
    }

    /// Logs one frame; see [`log_particles`] for the arguments.
    pub fn log(
        &mut self,
        rec: &RecordingStream,
        t_s: f64,
        positions: &[DVec3],
        radii: &[f64],
        speeds: &[f64],
        speed_max: f64,
    ) -> anyhow::Result<()> {
        let n = positions.len();
        ensure!(
            radii.len() == n && speeds.len() == n,
            "particles: {n} positions but {} radii and {} speeds",
            radii.len(),
            speeds.len()
        );
        ensure!(
            speed_max.is_finite() && speed_max > 0.0,
            "particles: speed_max must be finite and positive, got {speed_max}"
        );
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            bail!("particles: position {i} is not finite ({})", positions[i]);
        }
        if let Some(i) = radii.iter().position(|r| !(r.is_finite() && *r > 0.0)) {
            bail!(
                "particles: radius {i} must be finite and positive, got {}",
                radii[i]
            );
        }

        let radii: Vec<f32> = radii.iter().map(|&r| r as f32).collect();
        let colours: Vec<u32> = speeds.iter().map(|&v| speed_colour(v, speed_max)).collect();

        let mut points =
            rerun::Points3D::update_fields().with_positions(positions.iter().map(|&p| to_f32(p)));
        if self.last_radii.as_ref() != Some(&radii) {
            points = points.with_radii(radii.iter().map(|&r| rerun::Radius::new_scene_units(r)));
        }
        if self.last_colours.as_ref() != Some(&colours) {
            points = points.with_colors(colours.iter().map(|&c| rerun::Color::from_u32(c)));
        }

        set_sim_time(rec, t_s)?;
        rec.log(PARTICLES, &points)?;
        self.last_radii = Some(radii);
        self.last_colours = Some(colours);
        Ok(())
    }
}

/// Logs one sample of the four series at simulated time `t_s`.
pub fn log_sample(
    rec: &RecordingStream,
    t_s: f64,
    leakage_g: f64,
    gap_mass_g: f64,
    torque_nm: f64,
    axial_force_n: f64,
) -> anyhow::Result<()> {
    set_sim_time(rec, t_s)?;
    for (path, value) in [
        (SERIES_LEAKAGE, leakage_g),
        (SERIES_GAP_MASS, gap_mass_g),
        (SERIES_TORQUE, torque_nm),
        (SERIES_AXIAL_FORCE, axial_force_n),
    ] {
        // A non-finite sample is logged as it is: the plot shows a gap, which is honest.
        rec.log(path, &rerun::Scalars::single(value))?;
    }
    Ok(())
}

/// Sets `sim_time` for the calling thread (Rerun's time is per thread and per recording).
fn set_sim_time(rec: &RecordingStream, t_s: f64) -> anyhow::Result<()> {
    ensure!(
        t_s.is_finite() && t_s >= 0.0,
        "sim_time must be finite and non-negative, got {t_s}"
    );
    let nanos = (t_s * 1e9).round();
    ensure!(nanos < i64::MAX as f64, "sim_time {t_s} s is out of range");
    rec.set_time(SIM_TIME, TimeCell::from_duration_nanos(nanos as i64));
    Ok(())
}

fn to_f32(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Wraps an angle to (-π, π].
fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Writes a seal run into a Rerun stream: the parts once, then particle frames with the
/// moving parts' poses, and every sample of the series, all on `sim_time`.
pub struct SealRecorder {
    rec: RecordingStream,
    particles: ParticleLog,
    /// (part name, wall index) of the parts that move.
    moving: Vec<(String, usize)>,
    /// Colour scale of the particles: the bit's surface speed, m/s.
    speed_max: f64,
    pub frames: usize,
    pub samples: usize,
}

/// Colour of a part in the recording (bit grey, sheath bronze and see-through, piston dark).
fn part_colour(moves_with: &str) -> [u8; 4] {
    match moves_with {
        "bit" => [170, 174, 186, 110],
        "sheath" => [196, 132, 72, 150],
        _ => [90, 90, 100, 200],
    }
}

/// Rotation about z and translation of a wall pose, as the recording's part transform
/// (x ↦ R x + t with t = origin − R·origin + offset).
fn part_transform(p: &sealdem_sim::geometry::Pose) -> (f64, DVec3) {
    let angle = p.rot.x_axis.y.atan2(p.rot.x_axis.x);
    (angle, p.origin - p.rot * p.origin + p.offset)
}

impl SealRecorder {
    /// Starts the recording of `scene` on `rec`: logs the setup (view, parts, series styles,
    /// layout) and nothing else.
    pub fn start(rec: RecordingStream, scene: &SealScene) -> anyhow::Result<SealRecorder> {
        let parts: Vec<MeshPart> = scene
            .parts
            .iter()
            .map(|p| MeshPart {
                name: p.name.clone(),
                triangles: p.triangles.clone(),
                colour: part_colour(p.moves_with),
            })
            .collect();
        log_setup(&rec, &parts)?;
        let moving = scene
            .parts
            .iter()
            .map(|p| {
                let wall = match p.moves_with {
                    "bit" => scene.bit_walls[0],
                    "sheath" => scene.frame_wall,
                    _ => scene.piston_wall,
                };
                (p.name.clone(), wall)
            })
            .collect();
        let d = &scene.design;
        let speed_max =
            (d.bit.speed_rpm * std::f64::consts::TAU / 60.0 * d.bit.inner_radius_mm * 1e-3)
                .abs()
                .max(1e-3);
        Ok(SealRecorder {
            rec,
            particles: ParticleLog::new(),
            moving,
            speed_max,
            frames: 0,
            samples: 0,
        })
    }

    /// Names of the parts (every part of a seal scene moves: bit, sheath, piston).
    pub fn part_names(&self) -> Vec<String> {
        self.moving.iter().map(|(n, _)| n.clone()).collect()
    }

    /// Logs the particles and the parts' poses at the world's current time.
    pub fn frame(&mut self, scene: &SealScene) -> anyhow::Result<()> {
        let w = &scene.world;
        let t = w.time;
        for (name, wall) in &self.moving {
            let (angle, offset) = part_transform(&w.poses[*wall]);
            log_part_pose(&self.rec, t, name, angle, offset)?;
        }
        let p = &w.particles;
        let speeds: Vec<f64> = p.vel.iter().map(|v| v.length()).collect();
        self.particles
            .log(&self.rec, t, &p.pos, &p.radius, &speeds, self.speed_max)?;
        self.frames += 1;
        Ok(())
    }

    /// Logs one sample of the series.
    pub fn sample(&mut self, s: &sealdem_sim::measure::seal::Sample) -> anyhow::Result<()> {
        log_sample(
            &self.rec,
            s.t_s,
            s.leakage_g,
            s.gap_mass_g,
            s.torque_nm,
            s.axial_force_n,
        )?;
        self.samples += 1;
        Ok(())
    }

    /// Flushes and closes the stream (for a file sink: writes the footer).
    pub fn finish(self) -> anyhow::Result<()> {
        finish(self.rec)
    }
}

/// Viridis, sampled at nine evenly spaced points (sRGB).
const VIRIDIS: [[u8; 3]; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2d, 0x7b],
    [0x3b, 0x52, 0x8b],
    [0x2c, 0x72, 0x8e],
    [0x21, 0x90, 0x8c],
    [0x27, 0xad, 0x81],
    [0x5d, 0xc8, 0x63],
    [0xaa, 0xdc, 0x32],
    [0xfd, 0xe7, 0x25],
];

/// Grey for a speed that is not a number.
const NO_SPEED: u32 = 0x808080ff;

/// Colour (RGBA as `0xRRGGBBAA`) of a speed: viridis over `[0, speed_max]`, clamped at both
/// ends (the map is fixed so colours mean the same speed in every frame).
pub fn speed_colour(speed: f64, speed_max: f64) -> u32 {
    if !speed.is_finite() {
        return if speed == f64::INFINITY {
            rgba(VIRIDIS[8])
        } else {
            NO_SPEED
        };
    }
    let x = (speed / speed_max).clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |k: usize| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * f).round() as u8;
    rgba([mix(0), mix(1), mix(2)])
}

fn rgba([r, g, b]: [u8; 3]) -> u32 {
    u32::from_be_bytes([r, g, b, 255])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_colour_spans_viridis_and_clamps() {
        assert_eq!(speed_colour(0.0, 2.0), 0x440154ff);
        assert_eq!(speed_colour(2.0, 2.0), 0xfde725ff);
        assert_eq!(speed_colour(-1.0, 2.0), 0x440154ff);
        assert_eq!(speed_colour(5.0, 2.0), 0xfde725ff);
        assert_eq!(speed_colour(1.0, 2.0), 0x21908cff); // midpoint is a sample point
        assert_eq!(speed_colour(f64::NAN, 2.0), NO_SPEED);
        // Halfway between the first two samples.
        assert_eq!(speed_colour(0.125, 2.0), rgba([0x46, 0x17, 0x68]));
    }

    #[test]
    fn wrap_angle_keeps_the_angle_and_lands_in_range() {
        use std::f64::consts::{PI, TAU};
        for a in [0.0, 1.0, -1.0, PI, -PI, 3.0 * PI, 1000.0, -1000.0, 1.0e6] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} -> {w}");
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(0.5), 0.5);
    }

    #[test]
    fn f32_resolves_grains_at_the_seal_radius() {
        // The claim in the module doc: at r = 12 mm one f32 step is below 1 nm.
        let r = 0.012_f32;
        let ulp = f32::from_bits(r.to_bits() + 1) - r;
        assert!(ulp < 1.0e-9, "ulp {ulp}");
        assert!(10.0e-6 / ulp > 1.0e4);
    }

    #[test]
    fn part_names_are_escaped_into_one_path_part() {
        let p = part_path("drill bit/v2");
        assert_eq!(p.len(), 2);
        assert_eq!(p.iter().nth(1).unwrap().unescaped_str(), "drill bit/v2");
    }
}
