//! The spiral seal's measurements (physics.md §7), scaled from the simulated sector to the
//! full ring:
//! - leakage: cumulative mass of grains that left the top of the sealed section (removed);
//! - gap mass: mass of grains above the entrance (z > 0) at the instant;
//! - discharge: cumulative mass of grains that had entered the gap and were carried back
//!   out below the entrance (removed once they are a grain diameter below it, so that no
//!   grain is counted twice);
//! - drive torque: the axial torque the grains exert on the bit against its rotation,
//!   averaged over the sample interval (plus a contact ring's friction torque, if any);
//! - axial resistance: the axial force of the grains on the sheath, averaged likewise;
//! - the mass balance in particle counts: fed = in gap + leaked + discharged + in feed
//!   (+ crushed, when the run crushes pinched grains: `run.crush_grains`);
//! - velocity maps of the grains in the gap: unrolled (θ, z) and projected (r, z);
//! - the sealed section's grains in three radial bands (below the rib tops, between them
//!   and the bore, in the bit's texture) with each band's mean axial velocity.

use serde::Serialize;

use crate::math::Vec3;
use crate::scene::seal::build::SealScene;
use crate::world::World;

/// One sample of the series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub leakage_g: f64,
    pub gap_mass_g: f64,
    #[serde(rename = "torque_Nm")]
    pub torque_nm: f64,
    #[serde(rename = "axial_force_N")]
    pub axial_force_n: f64,
    pub discharge_g: f64,
    /// Particle counts in the simulated sector.
    pub fed: u64,
    pub in_gap: u64,
    pub leaked: u64,
    pub discharged: u64,
    pub in_feed: u64,
    /// Mean axial and circumferential velocity of the grains in the gap, m/s.
    pub gap_mean_vz: f64,
    pub gap_mean_vtheta: f64,
    /// Grains in the sealed section (above the entrance slot), and their mean axial and
    /// circumferential velocity relative to the sheath, m/s (0 when there are none).
    pub in_seal: u64,
    pub seal_mean_vz: f64,
    pub seal_mean_vtheta: f64,
    /// Pressure the piston holds on the reservoir, Pa.
    pub feed_pressure_pa: f64,
    /// Grains removed as crushed so far (`run.crush_grains`; 0 without), in the sector.
    pub crushed: u64,
    /// The sealed section's grains by where their centres are, with their mean axial
    /// velocity relative to the sheath (m/s, 0 when there are none): below the rib tops
    /// (in the grooves), between the rib tops (or a smooth sheath) and the bit's bore (the
    /// clearance), and beyond the bore (in the bit's keyways or knurl). The three counts
    /// sum to `in_seal`.
    pub seal_in_grooves: u64,
    pub seal_grooves_vz: f64,
    pub seal_in_clearance: u64,
    pub seal_clearance_vz: f64,
    pub seal_in_texture: u64,
    pub seal_texture_vz: f64,
    /// Mean height of the sealed section's grains above its bottom (the top of the
    /// entrance slot), m, in the sheath's frame. The sum of the grains' heights changes
    /// only by their axial velocities relative to the sheath (and by the grains that
    /// cross the section's ends), so this column and `seal_mean_vz` must agree: over any
    /// stretch, the time integral of `in_seal × seal_mean_vz` is the change of
    /// `in_seal × seal_mean_height` (a gap that starts empty cannot have a negative mean
    /// axial velocity over its run).
    pub seal_mean_height: f64,
}

impl Sample {
    /// Header of `series.csv` (spec §3: the first five columns are fixed).
    pub const CSV_HEADER: &'static str = "t_s,leakage_g,gap_mass_g,torque_Nm,axial_force_N,discharge_g,fed,in_gap,leaked,discharged,in_feed,gap_mean_vz_m_s,gap_mean_vtheta_m_s,feed_pressure_pa,in_seal,seal_mean_vz_m_s,seal_mean_vtheta_m_s,crushed,seal_in_grooves,seal_grooves_vz_m_s,seal_in_clearance,seal_clearance_vz_m_s,seal_in_texture,seal_texture_vz_m_s,seal_mean_height_m";

    pub fn csv_row(&self) -> String {
        format!(
            "{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{},{},{},{:.6e},{:.6e},{:.6e},{},{:.6e},{:.6e},{},{},{:.6e},{},{:.6e},{},{:.6e},{:.6e}",
            self.t_s,
            self.leakage_g,
            self.gap_mass_g,
            self.torque_nm,
            self.axial_force_n,
            self.discharge_g,
            self.fed,
            self.in_gap,
            self.leaked,
            self.discharged,
            self.in_feed,
            self.gap_mean_vz,
            self.gap_mean_vtheta,
            self.feed_pressure_pa,
            self.in_seal,
            self.seal_mean_vz,
            self.seal_mean_vtheta,
            self.crushed,
            self.seal_in_grooves,
            self.seal_grooves_vz,
            self.seal_in_clearance,
            self.seal_clearance_vz,
            self.seal_in_texture,
            self.seal_texture_vz,
            self.seal_mean_height,
        )
    }

    /// The header for rows of `fields` columns: the first `fields` of [`Self::CSV_HEADER`].
    /// Columns are only ever appended, so a row stored by an earlier version (fewer
    /// columns) keeps a header that matches it. The whole header for `fields` at or past
    /// its length.
    pub fn csv_header_for(fields: usize) -> &'static str {
        match Self::CSV_HEADER
            .match_indices(',')
            .nth(fields.saturating_sub(1))
        {
            Some((cut, _)) if fields > 0 => &Self::CSV_HEADER[..cut],
            _ => Self::CSV_HEADER,
        }
    }

    /// Names of the sealed section's radial bands, in the order of [`Self::seal_bands`]
    /// (the stems of their `series.csv` columns and summary keys).
    pub const SEAL_BANDS: [&'static str; 3] = ["grooves", "clearance", "texture"];

    /// The sealed section's bands (grooves, clearance, texture): each one's grains and
    /// mean axial velocity relative to the sheath, m/s.
    pub fn seal_bands(&self) -> [(u64, f64); 3] {
        [
            (self.seal_in_grooves, self.seal_grooves_vz),
            (self.seal_in_clearance, self.seal_clearance_vz),
            (self.seal_in_texture, self.seal_texture_vz),
        ]
    }

    /// True when the counts close: fed = in gap + leaked + discharged + in feed + crushed.
    pub fn balance_closes(&self) -> bool {
        self.fed == self.in_gap + self.leaked + self.discharged + self.in_feed + self.crushed
    }
}

/// A sum over `n` grains divided by `n`, 0 when there are none.
fn mean(sum: f64, n: u64) -> f64 {
    if n > 0 { sum / n as f64 } else { 0.0 }
}

/// One cell of a velocity map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MapCell {
    pub a: f64,
    pub z_mm: f64,
    pub count: u64,
    pub mean_va: f64,
    pub mean_vz: f64,
}

#[derive(Clone, Debug)]
struct Map {
    na: usize,
    nz: usize,
    a0: f64,
    a1: f64,
    z1: f64,
    count: Vec<u64>,
    sum_a: Vec<f64>,
    sum_z: Vec<f64>,
}

impl Map {
    fn new(na: usize, nz: usize, a0: f64, a1: f64, z1: f64) -> Self {
        Map {
            na,
            nz,
            a0,
            a1,
            z1,
            count: vec![0; na * nz],
            sum_a: vec![0.0; na * nz],
            sum_z: vec![0.0; na * nz],
        }
    }
    fn add(&mut self, a: f64, z: f64, va: f64, vz: f64) {
        let ia = ((a - self.a0) / (self.a1 - self.a0) * self.na as f64).floor();
        let iz = (z / self.z1 * self.nz as f64).floor();
        if ia < 0.0 || iz < 0.0 || ia >= self.na as f64 || iz >= self.nz as f64 {
            return;
        }
        let k = iz as usize * self.na + ia as usize;
        self.count[k] += 1;
        self.sum_a[k] += va;
        self.sum_z[k] += vz;
    }
    fn cells(&self, a_scale: f64) -> Vec<MapCell> {
        let mut out = Vec::with_capacity(self.na * self.nz);
        for iz in 0..self.nz {
            for ia in 0..self.na {
                let k = iz * self.na + ia;
                let c = self.count[k];
                out.push(MapCell {
                    a: (self.a0 + (ia as f64 + 0.5) / self.na as f64 * (self.a1 - self.a0))
                        * a_scale,
                    z_mm: (iz as f64 + 0.5) / self.nz as f64 * self.z1 * 1e3,
                    count: c,
                    mean_va: if c > 0 { self.sum_a[k] / c as f64 } else { 0.0 },
                    mean_vz: if c > 0 { self.sum_z[k] / c as f64 } else { 0.0 },
                });
            }
        }
        out
    }
}

/// The seal observer: call [`SealObserver::after_step`] after every step and
/// [`SealObserver::sample`] at every sample time.
#[derive(Clone, Debug)]
pub struct SealObserver {
    sectors: f64,
    z_top: f64,
    frame_wall: usize,
    leaked_count: u64,
    leaked_mass: f64,
    z_discharge: f64,
    bit_walls: Vec<usize>,
    sheath_walls: Vec<usize>,
    piston_wall: usize,
    /// Bottom of the sealed section (top of the entrance slot), sheath frame.
    z_spiral: f64,
    /// The radii that bound the sealed section's bands: the rib tops (or a smooth
    /// sheath's surface) and the bit's bore.
    rib_radius: f64,
    bit_radius: f64,
    piston_area: f64,
    ring_torque: f64,
    /// Sign that makes the drive torque positive when it resists the bit's rotation.
    torque_sign: f64,
    entered: Vec<bool>,
    fed: u64,
    discharged_count: u64,
    discharged_mass: f64,
    torque_acc: f64,
    axial_acc: f64,
    pressure_acc: f64,
    steps_acc: u64,
    theta_z: Map,
    r_z: Map,
    scratch: Vec<usize>,
}

/// How far the bit's texture (keyways, knurl) reaches outwards beyond its bore, m.
fn texture_depth(d: &crate::scene::seal::Design) -> f64 {
    use crate::scene::seal::design::Interface;
    1e-3 * match &d.bit.interface {
        Interface::Grid {
            keyway_depth_mm, ..
        } => *keyway_depth_mm,
        Interface::Knurl { depth_mm, .. } => *depth_mm,
        _ => 0.0,
    }
}

impl SealObserver {
    pub fn new(scene: &SealScene) -> Self {
        let l = &scene.layout;
        let n_ids = scene
            .world
            .particles
            .id
            .iter()
            .copied()
            .max()
            .map_or(0, |m| m as usize + 1);
        let r_max = scene.world.particles.max_radius();
        let omega = scene.design.bit.speed_rpm;
        SealObserver {
            sectors: l.sectors as f64,
            z_top: l.z_top,
            z_spiral: l.z_spiral,
            rib_radius: l.rib_radius,
            bit_radius: l.bit_radius,
            frame_wall: scene.frame_wall,
            leaked_count: 0,
            leaked_mass: 0.0,
            z_discharge: -2.0 * r_max,
            bit_walls: scene.bit_walls.clone(),
            sheath_walls: scene.sheath_walls.clone(),
            piston_wall: scene.piston_wall,
            piston_area: std::f64::consts::PI
                * (l.bit_radius * l.bit_radius
                    - l.reservoir_inner_radius * l.reservoir_inner_radius)
                / l.sectors as f64,
            ring_torque: scene.ring_torque_nm,
            torque_sign: if omega >= 0.0 { -1.0 } else { 1.0 },
            entered: vec![false; n_ids],
            fed: scene.fed_count as u64,
            discharged_count: 0,
            discharged_mass: 0.0,
            torque_acc: 0.0,
            axial_acc: 0.0,
            pressure_acc: 0.0,
            steps_acc: 0,
            theta_z: Map::new(24, 40, 0.0, l.sector_angle, l.z_top),
            // Radially from the groove roots (or the entrance wall) to the bottom of the
            // bit's texture: only where grains can be.
            r_z: Map::new(
                24,
                40,
                l.groove_radius.min(l.bit_radius - l.entrance_slot),
                l.bit_radius + texture_depth(&scene.design),
                l.z_top,
            ),
            scratch: Vec::new(),
        }
    }

    /// Accumulates the loads of the last step, marks grains that entered the gap, and
    /// removes (as discharge) grains carried back out of it.
    pub fn after_step(&mut self, w: &mut World) {
        let mut torque = 0.0;
        for &b in &self.bit_walls {
            torque += w.wall_loads[b].axial_torque;
        }
        let mut axial = 0.0;
        for &s in &self.sheath_walls {
            axial += w.wall_loads[s].force.z;
        }
        self.torque_acc += torque;
        self.axial_acc += axial;
        self.pressure_acc += -w.wall_loads[self.piston_wall].force.z / self.piston_area;
        self.steps_acc += 1;
        self.scratch.clear();
        let p = &w.particles;
        let dz = w.poses[self.frame_wall].offset.z;
        for i in 0..p.len() {
            // A grain crushed in this step is counted as crushed only.
            if w.is_pending_removal(i) {
                continue;
            }
            let id = p.id[i] as usize;
            // Heights are measured in the sheath's frame: the entrance moves with it.
            let z = p.pos[i].z - dz;
            if z > self.z_top {
                self.scratch.push(i);
                self.leaked_count += 1;
                self.leaked_mass += p.mass[i];
            } else if z > 0.0 {
                self.entered[id] = true;
            } else if self.entered[id] && z < self.z_discharge {
                self.scratch.push(i);
                self.discharged_count += 1;
                self.discharged_mass += p.mass[i];
                self.entered[id] = false;
            }
        }
        if !self.scratch.is_empty() {
            let s = std::mem::take(&mut self.scratch);
            w.remove(&s);
            self.scratch = s;
        }
    }

    /// The sample at the world's current time (loads averaged since the last sample).
    pub fn sample(&mut self, w: &World) -> Sample {
        let p = &w.particles;
        let dz = w.poses[self.frame_wall].offset.z;
        let mut gap_mass = 0.0;
        let mut in_gap = 0u64;
        let mut in_feed = 0u64;
        let mut svz = 0.0;
        let mut svt = 0.0;
        let (mut in_seal, mut seal_vz, mut seal_vt, mut seal_h) = (0u64, 0.0, 0.0, 0.0);
        let mut band_n = [0u64; 3];
        let mut band_vz = [0.0f64; 3];
        for i in 0..p.len() {
            // Grains leaked or discharged in the last step are already counted as such;
            // they leave the particle set at the next step.
            if w.is_pending_removal(i) {
                continue;
            }
            let x = p.pos[i] - Vec3::new(0.0, 0.0, dz);
            if x.z > 0.0 {
                in_gap += 1;
                gap_mass += p.mass[i];
                let rho = (x.x * x.x + x.y * x.y).sqrt();
                let et = if rho > 0.0 {
                    Vec3::new(-x.y / rho, x.x / rho, 0.0)
                } else {
                    Vec3::ZERO
                };
                let er = if rho > 0.0 {
                    Vec3::new(x.x / rho, x.y / rho, 0.0)
                } else {
                    Vec3::ZERO
                };
                // Velocities relative to the sheath.
                let v = p.vel[i] - w.poses[self.frame_wall].velocity;
                let vt = v.dot(et);
                svz += v.z;
                svt += vt;
                if x.z > self.z_spiral {
                    in_seal += 1;
                    seal_vz += v.z;
                    seal_vt += vt;
                    seal_h += x.z - self.z_spiral;
                    let band = if rho < self.rib_radius {
                        0
                    } else if rho < self.bit_radius {
                        1
                    } else {
                        2
                    };
                    band_n[band] += 1;
                    band_vz[band] += v.z;
                }
                let phi = x.y.atan2(x.x).rem_euclid(std::f64::consts::TAU);
                self.theta_z.add(phi, x.z, vt, v.z);
                self.r_z.add(rho, x.z, v.dot(er), v.z);
            } else {
                in_feed += 1;
            }
        }
        let n = self.steps_acc.max(1) as f64;
        let s = Sample {
            t_s: w.time,
            leakage_g: (self.leaked_mass + w.outflow_mass) * 1e3 * self.sectors,
            gap_mass_g: gap_mass * 1e3 * self.sectors,
            torque_nm: self.torque_sign * self.torque_acc / n * self.sectors + self.ring_torque,
            axial_force_n: self.axial_acc / n * self.sectors,
            discharge_g: self.discharged_mass * 1e3 * self.sectors,
            fed: self.fed,
            in_gap,
            leaked: self.leaked_count + w.outflow_count,
            discharged: self.discharged_count,
            in_feed,
            gap_mean_vz: mean(svz, in_gap),
            gap_mean_vtheta: mean(svt, in_gap),
            feed_pressure_pa: self.pressure_acc / n,
            crushed: w.crushed.len() as u64,
            in_seal,
            seal_mean_vz: mean(seal_vz, in_seal),
            seal_mean_vtheta: mean(seal_vt, in_seal),
            seal_in_grooves: band_n[0],
            seal_grooves_vz: mean(band_vz[0], band_n[0]),
            seal_in_clearance: band_n[1],
            seal_clearance_vz: mean(band_vz[1], band_n[1]),
            seal_in_texture: band_n[2],
            seal_texture_vz: mean(band_vz[2], band_n[2]),
            seal_mean_height: mean(seal_h, in_seal),
        };
        self.torque_acc = 0.0;
        self.axial_acc = 0.0;
        self.pressure_acc = 0.0;
        self.steps_acc = 0;
        s
    }

    /// Velocity map unrolled onto (θ in degrees, z): mean circumferential and axial speed.
    pub fn theta_z_map(&self) -> Vec<MapCell> {
        self.theta_z.cells(180.0 / std::f64::consts::PI)
    }

    /// Velocity map projected onto (r in mm, z): mean radial and axial speed.
    pub fn r_z_map(&self) -> Vec<MapCell> {
        self.r_z.cells(1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::Sample;

    #[test]
    fn header_matches_rows_of_any_version() {
        let row = Sample::default().csv_row();
        let n = row.split(',').count();
        assert_eq!(Sample::CSV_HEADER.split(',').count(), n);
        assert_eq!(Sample::csv_header_for(n), Sample::CSV_HEADER);
        assert_eq!(Sample::csv_header_for(n + 3), Sample::CSV_HEADER);
        // A row of 18 columns (before the radial bands): the header ends at `crushed`.
        assert!(Sample::csv_header_for(18).ends_with(",seal_mean_vtheta_m_s,crushed"));
        assert_eq!(Sample::csv_header_for(18).split(',').count(), 18);
        assert_eq!(Sample::csv_header_for(1), "t_s");
    }
}
