//! Generic scenes (spec §2): the JSON document, its validation (every error names the
//! field's path), and the [`World`] built from it. File access (STL meshes) goes through a
//! loader the caller supplies, so this module does no I/O itself.

pub mod bench;
pub mod seal;

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::boundary::{Periodicity, Sector};
use crate::contact::NormalClip;
use crate::geometry::{
    Cylinder, Motion, Oscillation, Plane, Rotation, Shape, SolidSide, TriMesh, Wall,
};
use crate::integrate::GuardSettings;
use crate::material::{Interaction, Material, RollingModel};
use crate::math::{Vec3, v3};
use crate::particles::fill::{FillSpec, fill};
use crate::particles::{Particle, ParticleSet};
use crate::world::{MaterialSet, Settings, World};

/// A scene file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Simulated time, s.
    pub duration: f64,
    /// Time step, s; when absent, 20 % of the Rayleigh step of the smallest particle.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Allow a `dt` above the Rayleigh step (refused otherwise).
    #[serde(default)]
    pub dt_override: bool,
    #[serde(default)]
    pub gravity: [f64; 3],
    pub materials: BTreeMap<String, MaterialSpec>,
    #[serde(default)]
    pub interactions: Vec<InteractionSpec>,
    #[serde(default)]
    pub particles: Vec<ParticleSpec>,
    #[serde(default)]
    pub fill: Vec<FillSpec>,
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    #[serde(default)]
    pub periodic: PeriodicSpec,
    #[serde(default)]
    pub sector: Option<SectorSpec>,
    /// Particles leaving this box are removed and counted as outflow.
    #[serde(default)]
    pub domain: Option<BoxSpec>,
    #[serde(default)]
    pub record: RecordSpec,
    /// Verlet skin, m (default 0.2 × the largest radius).
    #[serde(default)]
    pub skin: Option<f64>,
    /// Reorder the particles along the cell grid at every this-many-th neighbour rebuild
    /// (default 1: every rebuild). Larger values pay in a dilute, fast-rebuilding scene.
    #[serde(default)]
    pub reorder_every: Option<u32>,
    #[serde(default)]
    pub normal_clip: NormalClip,
    #[serde(default)]
    pub guard: GuardSettings,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub density: f64,
    pub poisson: f64,
    #[serde(default)]
    pub youngs_modulus: Option<f64>,
    #[serde(default)]
    pub shear_modulus: Option<f64>,
    #[serde(default)]
    pub rigid: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InteractionSpec {
    pub between: [String; 2],
    pub restitution: f64,
    pub friction: f64,
    #[serde(default)]
    pub rolling_friction: f64,
    #[serde(default)]
    pub rolling_model: RollingModel,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    pub material: String,
    pub radius: f64,
    pub position: [f64; 3],
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub angular_velocity: [f64; 3],
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub material: String,
    #[serde(default)]
    pub plane: Option<PlaneSpec>,
    #[serde(default)]
    pub cylinder: Option<CylinderSpec>,
    #[serde(default)]
    pub mesh: Option<MeshSpec>,
    #[serde(default)]
    pub motion: Option<MotionSpec>,
    /// Axis about which the wall's torque is reported (default: its rotation axis, else z
    /// through the origin).
    #[serde(default)]
    pub torque_axis: Option<AxisSpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    pub point: [f64; 3],
    /// Points out of the solid, towards the particles.
    pub normal: [f64; 3],
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSpec {
    /// Centre of the base circle.
    pub base: [f64; 3],
    pub axis: [f64; 3],
    pub radius: f64,
    pub length: f64,
    /// `inside` (a rod; particles outside) or `outside` (a bore; particles inside).
    pub solid: SolidSide,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    /// STL file (binary or ASCII), relative to the scene file.
    pub stl: String,
    /// Multiplies coordinates (e.g. 0.001 for a file in millimetres).
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub translate: [f64; 3],
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    #[serde(default)]
    pub rotation: Option<RotationSpec>,
    #[serde(default)]
    pub translation: Option<OscillationSpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationSpec {
    #[serde(default)]
    pub origin: [f64; 3],
    pub axis: [f64; 3],
    /// rad/s, right-handed about `axis`.
    pub omega: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillationSpec {
    pub amplitude: f64,
    pub frequency: f64,
    pub direction: [f64; 3],
    #[serde(default)]
    pub phase: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    #[serde(default)]
    pub origin: [f64; 3],
    pub axis: [f64; 3],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicSpec {
    #[serde(default)]
    pub x: Option<[f64; 2]>,
    #[serde(default)]
    pub y: Option<[f64; 2]>,
    #[serde(default)]
    pub z: Option<[f64; 2]>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectorSpec {
    #[serde(default)]
    pub origin: [f64; 3],
    pub axis: [f64; 3],
    /// Sectors in the full circle: the sector spans 360°/count.
    pub count: u32,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// Which particles to write to `trajectory.csv`, and how often.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Record every this many steps (the initial state is step 0).
    #[serde(default = "one_u64")]
    pub every: u64,
    /// Stable particle ids (explicit particles first, in file order, then generated ones);
    /// empty with `all: false` records nothing.
    #[serde(default)]
    pub particles: Vec<u32>,
    #[serde(default)]
    pub all: bool,
}

fn one_u64() -> u64 {
    1
}

impl Default for RecordSpec {
    fn default() -> Self {
        RecordSpec {
            every: 1,
            particles: Vec::new(),
            all: false,
        }
    }
}

/// A scene error: the JSON path of the offending field and what is wrong with it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct SceneError {
    pub path: String,
    pub message: String,
}

fn err<T>(path: impl Into<String>, message: impl Into<String>) -> Result<T, SceneError> {
    Err(SceneError {
        path: path.into(),
        message: message.into(),
    })
}

/// Parses a scene document; syntax and type errors name the path of the field.
pub fn parse(text: &str) -> Result<SceneSpec, SceneError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        SceneError {
            path: if path == "." { "scene".into() } else { path },
            message: inner.to_string(),
        }
    })
}

/// A scene made ready to run.
pub struct BuiltScene {
    pub world: World,
    pub duration: f64,
    /// True when `dt` was chosen by the engine (20 % of Rayleigh).
    pub dt_chosen: bool,
    pub dt_rayleigh: f64,
    /// Stable ids to record (sorted), and the interval.
    pub record_ids: Vec<u32>,
    pub record_every: u64,
}

fn finite3(path: &str, a: [f64; 3]) -> Result<Vec3, SceneError> {
    if a.iter().all(|x| x.is_finite()) {
        Ok(v3(a))
    } else {
        err(path, format!("must be finite (got {a:?})"))
    }
}

fn unit3(path: &str, a: [f64; 3]) -> Result<Vec3, SceneError> {
    let v = finite3(path, a)?;
    if v.length() < 1e-300 {
        return err(path, "must be a non-zero direction");
    }
    Ok(v.normalize())
}

fn positive(path: &str, x: f64) -> Result<f64, SceneError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        err(path, format!("must be > 0 (got {x})"))
    }
}

/// Validates a scene and builds its world. `load` reads a file named in the scene (an STL
/// mesh), relative to wherever the scene came from.
pub fn build(
    spec: &SceneSpec,
    load: &dyn Fn(&str) -> Result<Vec<u8>, String>,
) -> Result<BuiltScene, SceneError> {
    if !(spec.duration.is_finite() && spec.duration >= 0.0) {
        return err("duration", format!("must be ≥ 0 (got {})", spec.duration));
    }
    let gravity = finite3("gravity", spec.gravity)?;
    // Materials.
    if spec.materials.is_empty() {
        return err("materials", "at least one material is needed");
    }
    let mut names: Vec<&String> = Vec::new();
    let mut mats: Vec<Material> = Vec::new();
    for (name, m) in &spec.materials {
        let p = format!("materials.{name}");
        positive(&format!("{p}.density"), m.density)?;
        if !(m.poisson.is_finite() && m.poisson > -1.0 && m.poisson <= 0.5) {
            return err(
                format!("{p}.poisson"),
                format!("must be in (-1, 0.5] (got {})", m.poisson),
            );
        }
        let mat = match (m.youngs_modulus, m.shear_modulus) {
            (Some(e), None) => Material::from_youngs(
                name,
                positive(&format!("{p}.youngs_modulus"), e)?,
                m.poisson,
                m.density,
            ),
            (None, Some(g)) => Material::from_shear(
                name,
                positive(&format!("{p}.shear_modulus"), g)?,
                m.poisson,
                m.density,
            ),
            (Some(_), Some(_)) => {
                return err(&p, "give one of youngs_modulus and shear_modulus, not both");
            }
            (None, None) => return err(&p, "give youngs_modulus or shear_modulus"),
        };
        names.push(name);
        mats.push(if m.rigid { mat.rigid() } else { mat });
    }
    let mat_index = |path: &str, name: &str| -> Result<usize, SceneError> {
        names
            .iter()
            .position(|n| n.as_str() == name)
            .ok_or_else(|| SceneError {
                path: path.to_string(),
                message: format!(
                    "unknown material '{name}' (known: {})",
                    names
                        .iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })
    };
    // Interactions.
    let mut table: BTreeMap<(usize, usize), Interaction> = BTreeMap::new();
    for (k, it) in spec.interactions.iter().enumerate() {
        let p = format!("interactions[{k}]");
        let a = mat_index(&format!("{p}.between[0]"), &it.between[0])?;
        let b = mat_index(&format!("{p}.between[1]"), &it.between[1])?;
        if !(it.restitution.is_finite() && it.restitution > 0.0 && it.restitution <= 1.0) {
            return err(
                format!("{p}.restitution"),
                format!("must be in (0, 1] (got {})", it.restitution),
            );
        }
        if !(it.friction.is_finite() && it.friction >= 0.0) {
            return err(
                format!("{p}.friction"),
                format!("must be ≥ 0 (got {})", it.friction),
            );
        }
        if !(it.rolling_friction.is_finite() && it.rolling_friction >= 0.0) {
            return err(
                format!("{p}.rolling_friction"),
                format!("must be ≥ 0 (got {})", it.rolling_friction),
            );
        }
        let key = (a.min(b), a.max(b));
        if table.contains_key(&key) {
            return err(
                &p,
                format!(
                    "a second entry between '{}' and '{}'",
                    it.between[0], it.between[1]
                ),
            );
        }
        table.insert(
            key,
            Interaction {
                restitution: it.restitution,
                friction: it.friction,
                rolling_friction: it.rolling_friction,
                rolling_model: it.rolling_model,
            },
        );
    }
    // Particles: explicit, then generated.
    let mut used_species: Vec<usize> = Vec::new();
    let mut species_of = |m: usize| -> u16 {
        if let Some(s) = used_species.iter().position(|&x| x == m) {
            s as u16
        } else {
            used_species.push(m);
            (used_species.len() - 1) as u16
        }
    };
    let mut plist: Vec<(Particle, usize)> = Vec::new();
    for (k, ps) in spec.particles.iter().enumerate() {
        let p = format!("particles[{k}]");
        let m = mat_index(&format!("{p}.material"), &ps.material)?;
        if mats[m].rigid {
            return err(
                format!("{p}.material"),
                format!("'{}' is rigid: rigid materials are for walls", ps.material),
            );
        }
        let radius = positive(&format!("{p}.radius"), ps.radius)?;
        let part = Particle {
            pos: finite3(&format!("{p}.position"), ps.position)?,
            vel: finite3(&format!("{p}.velocity"), ps.velocity)?,
            omega: finite3(&format!("{p}.angular_velocity"), ps.angular_velocity)?,
            radius,
            species: species_of(m),
        };
        plist.push((part, m));
    }
    for (k, f) in spec.fill.iter().enumerate() {
        let p = format!("fill[{k}]");
        let m = mat_index(&format!("{p}.material"), &f.material)?;
        let existing: Vec<(Vec3, f64)> = plist.iter().map(|(q, _)| (q.pos, q.radius)).collect();
        let placed = fill(f, &existing).map_err(|e| {
            let s = e.to_string();
            match s.split_once(": ") {
                Some((field, msg)) if !field.contains(' ') => SceneError {
                    path: format!("{p}.{field}"),
                    message: msg.to_string(),
                },
                _ => SceneError {
                    path: p.clone(),
                    message: s,
                },
            }
        })?;
        let vel = finite3(&format!("{p}.velocity"), f.velocity)?;
        let sp = species_of(m);
        for (c, r) in placed {
            plist.push((
                Particle {
                    pos: c,
                    vel,
                    omega: Vec3::ZERO,
                    radius: r,
                    species: sp,
                },
                m,
            ));
        }
    }
    // Walls.
    let mut wall_mats: Vec<usize> = Vec::new();
    let mut walls = Vec::new();
    for (k, ws) in spec.walls.iter().enumerate() {
        let p = format!("walls[{k}]");
        let m = mat_index(&format!("{p}.material"), &ws.material)?;
        let wm = match wall_mats.iter().position(|&x| x == m) {
            Some(i) => i,
            None => {
                wall_mats.push(m);
                wall_mats.len() - 1
            }
        };
        let given =
            ws.plane.is_some() as u8 + ws.cylinder.is_some() as u8 + ws.mesh.is_some() as u8;
        if given != 1 {
            return err(&p, "give exactly one of plane, cylinder, mesh");
        }
        let shape = if let Some(pl) = &ws.plane {
            Shape::Plane(Plane::new(
                finite3(&format!("{p}.plane.point"), pl.point)?,
                unit3(&format!("{p}.plane.normal"), pl.normal)?,
            ))
        } else if let Some(c) = &ws.cylinder {
            Shape::Cylinder(Cylinder::new(
                finite3(&format!("{p}.cylinder.base"), c.base)?,
                unit3(&format!("{p}.cylinder.axis"), c.axis)?,
                positive(&format!("{p}.cylinder.radius"), c.radius)?,
                positive(&format!("{p}.cylinder.length"), c.length)?,
                c.solid,
            ))
        } else {
            let ms = ws.mesh.as_ref().unwrap();
            let sp = format!("{p}.mesh.stl");
            let bytes = load(&ms.stl).map_err(|e| SceneError {
                path: sp.clone(),
                message: e,
            })?;
            let tris = crate::geometry::stl::parse_stl(&bytes).map_err(|e| SceneError {
                path: sp.clone(),
                message: format!("'{}': {e}", ms.stl),
            })?;
            let scale = positive(&format!("{p}.mesh.scale"), ms.scale)?;
            let t = finite3(&format!("{p}.mesh.translate"), ms.translate)?;
            let tris: Vec<[Vec3; 3]> = tris
                .iter()
                .map(|tr| [tr[0] * scale + t, tr[1] * scale + t, tr[2] * scale + t])
                .collect();
            let mesh = TriMesh::from_triangles(&tris).map_err(|e| SceneError {
                path: sp.clone(),
                message: format!("'{}': {e}", ms.stl),
            })?;
            Shape::Mesh(Arc::new(mesh))
        };
        let mut motion = Motion::default();
        if let Some(mo) = &ws.motion {
            if let Some(r) = &mo.rotation {
                let rp = format!("{p}.motion.rotation");
                if !r.omega.is_finite() {
                    return err(format!("{rp}.omega"), "must be finite");
                }
                motion.rotation = Some(Rotation {
                    origin: finite3(&format!("{rp}.origin"), r.origin)?,
                    axis: unit3(&format!("{rp}.axis"), r.axis)?,
                    omega: r.omega,
                });
            }
            if let Some(o) = &mo.translation {
                let tp = format!("{p}.motion.translation");
                if !(o.amplitude.is_finite() && o.amplitude >= 0.0) {
                    return err(
                        format!("{tp}.amplitude"),
                        format!("must be ≥ 0 (got {})", o.amplitude),
                    );
                }
                if !(o.frequency.is_finite() && o.frequency >= 0.0) {
                    return err(
                        format!("{tp}.frequency"),
                        format!("must be ≥ 0 (got {})", o.frequency),
                    );
                }
                if !o.phase.is_finite() {
                    return err(format!("{tp}.phase"), "must be finite");
                }
                motion.translation = Some(Oscillation {
                    amplitude: o.amplitude,
                    frequency: o.frequency,
                    direction: unit3(&format!("{tp}.direction"), o.direction)?,
                    phase: o.phase,
                });
            }
        }
        let mut wall = Wall::new(
            ws.name.as_deref().unwrap_or(&format!("wall{k}")),
            shape,
            wm as u16,
        )
        .with_motion(motion);
        if let Some(ax) = &ws.torque_axis {
            wall.torque_origin = finite3(&format!("{p}.torque_axis.origin"), ax.origin)?;
            wall.torque_axis = unit3(&format!("{p}.torque_axis.axis"), ax.axis)?;
        }
        walls.push(wall);
    }
    // Interaction table over the species and wall materials in use.
    let find = |a: usize, b: usize| -> Result<Interaction, SceneError> {
        table
            .get(&(a.min(b), a.max(b)))
            .copied()
            .ok_or_else(|| SceneError {
                path: "interactions".into(),
                message: format!("no entry between '{}' and '{}'", names[a], names[b]),
            })
    };
    let mut ms = MaterialSet::default();
    for &m in &used_species {
        ms.species.push(mats[m].clone());
    }
    for &m in &wall_mats {
        ms.wall_materials.push(mats[m].clone());
    }
    for &a in &used_species {
        for &b in &used_species {
            ms.pp.push(find(a, b)?);
        }
    }
    for &a in &used_species {
        for &w in &wall_mats {
            ms.pw.push(find(a, w)?);
        }
    }
    let mut set = ParticleSet::new();
    for (part, m) in &plist {
        set.push(*part, mats[*m].density);
    }
    // Boundaries.
    let mut per = Periodicity::default();
    for (a, (name, ax)) in [
        ("x", spec.periodic.x),
        ("y", spec.periodic.y),
        ("z", spec.periodic.z),
    ]
    .into_iter()
    .enumerate()
    {
        if let Some([lo, hi]) = ax {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return err(
                    format!("periodic.{name}"),
                    format!("must be [lo, hi] with hi > lo (got [{lo}, {hi}])"),
                );
            }
            per.axes[a] = Some((lo, hi));
        }
    }
    if let Some(s) = &spec.sector {
        if s.count < 2 {
            return err("sector.count", format!("must be ≥ 2 (got {})", s.count));
        }
        let axis = unit3("sector.axis", s.axis)?;
        for a in 0..3 {
            if per.axes[a].is_some() && axis[a].abs() < 1.0 - 1e-12 {
                return err(
                    "sector",
                    "planar periodicity is only allowed along the sector axis",
                );
            }
        }
        per.sector = Some(Sector::new(
            finite3("sector.origin", s.origin)?,
            axis,
            s.count,
        ));
    }
    // Time step.
    let mut tr = f64::INFINITY;
    for (part, m) in &plist {
        tr = tr.min(mats[*m].rayleigh_dt(part.radius));
    }
    let (dt, chosen) = match spec.dt {
        Some(dt) => {
            positive("dt", dt)?;
            if dt > tr && !spec.dt_override {
                return err(
                    "dt",
                    format!(
                        "{dt:.3e} s exceeds the Rayleigh time step {tr:.3e} s of the smallest particle; set \"dt_override\": true to run it anyway"
                    ),
                );
            }
            (dt, false)
        }
        None => {
            if !tr.is_finite() {
                return err("dt", "no particles: give dt explicitly");
            }
            (0.2 * tr, true)
        }
    };
    let skin = match spec.skin {
        Some(s) => positive("skin", s)?,
        None => 0.0,
    };
    let reorder_every = spec.reorder_every.unwrap_or(1);
    if reorder_every == 0 {
        return err("reorder_every", "must be ≥ 1 (1: reorder at every rebuild)");
    }
    let guard = spec.guard;
    positive("guard.max_overlap_fraction", guard.max_overlap_fraction)?;
    positive("guard.max_move_fraction", guard.max_move_fraction)?;
    positive("guard.energy_tolerance", guard.energy_tolerance)?;
    let domain = match &spec.domain {
        Some(b) => {
            let lo = finite3("domain.min", b.min)?;
            let hi = finite3("domain.max", b.max)?;
            if hi.cmple(lo).any() {
                return err("domain.max", "must exceed domain.min on every axis");
            }
            Some((lo, hi))
        }
        None => None,
    };
    if spec.record.every == 0 {
        return err("record.every", "must be ≥ 1");
    }
    let n = set.len() as u32;
    let mut record_ids: Vec<u32> = if spec.record.all {
        (0..n).collect()
    } else {
        spec.record.particles.clone()
    };
    for (k, &id) in record_ids.iter().enumerate() {
        if id >= n {
            return err(
                format!("record.particles[{k}]"),
                format!("no particle {id} (the scene has {n})"),
            );
        }
    }
    record_ids.sort_unstable();
    record_ids.dedup();
    let settings = Settings {
        dt,
        gravity,
        skin,
        clip: spec.normal_clip,
        guard,
        domain,
    };
    let mut world = World::new(set, &ms, walls, per, settings);
    world.neighbours.reorder_every = reorder_every;
    Ok(BuiltScene {
        world,
        duration: spec.duration,
        dt_chosen: chosen,
        dt_rayleigh: tr,
        record_ids,
        record_every: spec.record.every,
    })
}
