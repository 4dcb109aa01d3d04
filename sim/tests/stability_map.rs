//! Three points of the stability map (sealdem_sim::verify::stability): a time step well
//! inside the stable range gives the reference bed; one just past the edge and one far past
//! it must both be stopped by the guard — never finish with a wrong number.

use sealdem_sim::material::RollingModel;
use sealdem_sim::verify::stability::{MapSettings, Verdict, judge, reference, run_point};

fn settings() -> MapSettings {
    MapSettings {
        particles: 300,
        ..MapSettings::default()
    }
}

#[test]
fn the_guard_passes_a_stable_step_and_stops_just_and_grossly_unstable_ones() {
    let s = settings();
    let model = RollingModel::Epsd;
    let (reference, _) = reference(&s, model, 0.1, 2).unwrap();
    let mut stable = run_point(&s, model, 0.2);
    judge(&reference, &mut stable);
    assert_eq!(
        stable.verdict,
        Verdict::Accurate,
        "height error {:.3}, coordination error {:.3}",
        stable.height_error,
        stable.coordination_error
    );
    for f in [JUST_UNSTABLE, 2.0] {
        let mut p = run_point(&s, model, f);
        judge(&reference, &mut p);
        assert_eq!(
            p.verdict,
            Verdict::Caught,
            "dt = {f} dt_R: finished={} height error {:.3} coordination error {:.3}",
            p.finished,
            p.height_error,
            p.coordination_error
        );
    }
}

/// The smallest fraction of the Rayleigh step at which this bed fails (measured with
/// `sealdem stability`; see docs/stability/).
const JUST_UNSTABLE: f64 = 0.6;

/// Prints the map for this bed (explore with `cargo test -p sealdem-sim --release --test
/// stability_map -- --ignored --nocapture`).
#[test]
#[ignore]
fn print_the_map() {
    let s = settings();
    for m in [RollingModel::ConstantTorque, RollingModel::Epsd] {
        let (r, _) = reference(&s, m, 0.05, 3).unwrap();
        println!("{r:?}");
        for f in sealdem_sim::verify::stability::FRACTIONS {
            let mut p = run_point(&s, m, f);
            judge(&r, &mut p);
            println!(
                "{m:?} f={f} finished={} check={:?} at={:?} h={:.5} z={:.3} eh={:.4} ez={:.4} ov={:.3} {:?} {:.1}s",
                p.finished,
                p.check,
                p.failed_at_s,
                p.mean_height_m,
                p.coordination,
                p.height_error,
                p.coordination_error,
                p.max_overlap_fraction,
                p.verdict,
                p.wall_seconds
            );
        }
    }
}
