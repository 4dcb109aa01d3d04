//! `feed.prefill_gap_mm`: the sealed section's gap starts with grains in its lowest band,
//! clear of the ribs; the particle count closes at every step while those grains fall back
//! out of the gap (discharge), including the samples taken in a step that discharges one.

use sealdem_sim::geometry::Shape;
use sealdem_sim::measure::seal::SealObserver;
use sealdem_sim::scene::seal::build::build;
use sealdem_sim::scene::seal::presets::preset;

/// The spiral preset with grains larger than the rib-top clearance (70–120 µm, as
/// `scripts/paper-sim-coarse`), the grooves open onto a 0.5 mm entrance, no feed pressure
/// and no vibration, a small reservoir and the gap's lowest 0.6 mm prefilled.
fn design() -> sealdem_sim::scene::seal::Design {
    let mut d = preset("paper-sim-spiral").expect("preset exists");
    d.gap.entrance_slot_mm = Some(0.5);
    d.run.min_diameter_um = Some(70.0);
    d.run.max_diameter_um = Some(120.0);
    d.run.stiffness_scale = 1.0;
    d.feed.reservoir_width_mm = 1.0;
    d.feed.reservoir_height_mm = 0.2;
    d.feed.pressure_pa = 0.0;
    d.sheath.vibration_amplitude_mm = 0.0;
    d.feed.prefill_gap_mm = 0.6;
    d
}

#[test]
fn prefilled_grains_sit_in_the_grooves_clear_of_the_walls() {
    let d = design();
    let scene = build(&d).expect("builds");
    let w = &scene.world;
    let l = scene.layout;
    let in_gap: Vec<usize> = (0..w.particles.len())
        .filter(|&i| w.particles.pos[i].z > 0.0)
        .collect();
    assert!(
        in_gap.len() > 100,
        "only {} grains in the gap",
        in_gap.len()
    );
    assert!(
        scene
            .approximations
            .iter()
            .any(|a| a.starts_with("feed.prefill_gap_mm")
                && a.contains(&format!("{} grains", in_gap.len()))),
        "{:?}",
        scene.approximations
    );
    let mut cand = Vec::new();
    let mut hits = Vec::new();
    let mut above_groove_floor = 0;
    for &i in &in_gap {
        let x = w.particles.pos[i];
        let r = w.particles.radius[i];
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        assert!(x.z - r >= l.z_spiral - 1e-12, "grain {i} below the band");
        assert!(
            x.z + r <= l.z_spiral + 0.6e-3 + 1e-12,
            "grain {i} above the band"
        );
        assert!(rho + r <= l.bit_radius + 1e-12, "grain {i} in the bore");
        assert!(
            rho - r >= l.groove_radius - 1e-12,
            "grain {i} in the groove floor"
        );
        if rho - r < l.rib_radius {
            above_groove_floor += 1;
        }
        // No prefilled grain touches the sheath (rib flanks, tops, caps) or the bit.
        for wi in scene.sheath_walls.iter().chain(&scene.bit_walls) {
            if let Shape::Mesh(m) = &w.walls[*wi].shape {
                let xb = w.poses[*wi].to_body(x);
                m.triangles_near(xb, r, &mut cand);
                m.contacts(xb, r, &cand, &mut hits);
                assert!(
                    hits.is_empty(),
                    "grain {i} (r = {r:e} at {x}) overlaps {} by {:e}",
                    w.walls[*wi].name,
                    hits[0].overlap
                );
            }
        }
    }
    // They are in the grooves (below the rib tops), where the ribs act on them.
    assert_eq!(above_groove_floor, in_gap.len());
}

#[test]
fn the_count_closes_at_every_step_while_the_prefill_drains() {
    let mut d = design();
    // Earth's gravity drains the band into the reservoir in about 9 ms instead of 22.
    d.gravity_m_s2 = 9.81;
    let mut scene = build(&d).expect("builds");
    let mut obs = SealObserver::new(&scene);
    scene.world.prepare().expect("starts stable");
    let first = obs.sample(&scene.world);
    assert!(first.in_gap > 0 && first.balance_closes(), "{first:?}");
    // Sample after every step until grains have been discharged in a few steps: each such
    // step's sample sees the discharged grains still in the particle set (they leave at
    // the next step) and must not count them twice.
    let mut discharging_steps = 0;
    let mut last_discharged = 0;
    let max_steps = (0.03 / scene.world.settings.dt) as u64;
    while discharging_steps < 3 && scene.world.steps < max_steps {
        scene.world.step().expect("stays stable");
        obs.after_step(&mut scene.world);
        let s = obs.sample(&scene.world);
        assert!(s.balance_closes(), "step {}: {s:?}", scene.world.steps);
        if s.discharged > last_discharged {
            discharging_steps += 1;
            last_discharged = s.discharged;
        }
    }
    assert!(
        discharging_steps >= 3,
        "only {last_discharged} grains discharged in {} steps",
        scene.world.steps
    );
}

#[test]
fn a_prefill_is_validated() {
    let mut d = design();
    d.feed.prefill_gap_mm = d.gap.seal_length_mm + 1.0;
    let e = d.validate().unwrap_err();
    assert!(
        e.iter().any(|e| e.path == "design.feed.prefill_gap_mm"),
        "{e:?}"
    );
    d.feed.prefill_gap_mm = -0.1;
    let e = d.validate().unwrap_err();
    assert!(
        e.iter().any(|e| e.path == "design.feed.prefill_gap_mm"),
        "{e:?}"
    );
    let mut ring = preset("G1").expect("G1 exists");
    ring.feed.prefill_gap_mm = 0.5;
    let e = ring.validate().unwrap_err();
    assert!(
        e.iter()
            .any(|e| e.path == "design.feed.prefill_gap_mm" && e.message.contains("contact ring")),
        "{e:?}"
    );
}
