//! `sealdem bench`: the dense-bed (and dilute-gas) throughput benchmark. The bed is built
//! and settled once; then the same settled state is timed for each requested thread count.
//! Only the steps after settling are timed. Prints particle-steps per second, contacts per
//! particle, the time per stage and the peak memory.

use std::time::Instant;

use sealdem_sim::World;
use sealdem_sim::scene::bench;
use serde_json::json;

/// Peak resident memory of this process, bytes (Linux `VmHWM`).
pub fn peak_rss_bytes() -> Option<u64> {
    status_bytes("VmHWM:")
}

/// Current resident memory of this process, bytes (Linux `VmRSS`).
pub fn rss_bytes() -> Option<u64> {
    status_bytes("VmRSS:")
}

fn status_bytes(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// CPU time used so far by all threads of this process, seconds (the sum of the first
/// field of every `/proc/self/task/*/schedstat`, in ns). Threads that have ended are not
/// counted, so a difference spans only threads that lived throughout.
pub fn process_cpu_seconds() -> Option<f64> {
    let mut ns: u64 = 0;
    for t in std::fs::read_dir("/proc/self/task").ok()? {
        let path = t.ok()?.path().join("schedstat");
        let s = std::fs::read_to_string(path).ok()?;
        ns += s.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

/// CPU time used so far by the calling thread, seconds (`/proc/thread-self/schedstat`, ns).
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<u64>().ok()? as f64 * 1e-9)
}

/// CPU time used so far by the threads of the current rayon pool, seconds. With the
/// machine shared, CPU time is the figure that other processes' load distorts least (for
/// one thread); the pool's own threads are counted, not the process's, whose other threads
/// (an earlier pool winding down) would come and go during the timing.
pub fn pool_cpu_seconds() -> Option<f64> {
    rayon::broadcast(|_| thread_cpu_seconds()).into_iter().sum()
}

pub fn machine() -> serde_json::Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    json!({
        "cpu": cpu,
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "loadavg_at_start": load.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
    })
}

fn time_steps(world: &mut World, steps: u64) -> anyhow::Result<(f64, f64, Option<f64>)> {
    world.timers = Default::default();
    let mut contacts = 0.0;
    let cpu0 = pool_cpu_seconds();
    let t0 = Instant::now();
    sealdem_sim::par::keep_awake(|| -> anyhow::Result<()> {
        // The contacts are counted after steps 1, 11, 21, …; between, the steps run in
        // stretches (`run_steps` is the same bits as one step at a time, with one pass over
        // the particles fewer per step).
        let mut done = 0;
        while done < steps {
            let stretch = if done == 0 { 1 } else { 10.min(steps - done) };
            world
                .run_steps(stretch)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            done += stretch;
            if (done - 1) % 10 == 0 {
                contacts += (2 * world.pair_contacts + world.wall_contacts) as f64;
            }
        }
        Ok(())
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (cpu0, pool_cpu_seconds()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let samples = steps.div_ceil(10).max(1) as f64;
    Ok((
        wall,
        contacts / samples / world.particles.len().max(1) as f64,
        cpu,
    ))
}

/// Writes the world's particles as a LAMMPS/LIGGGHTS data file (`atom_style sphere` /
/// `granular`: id type diameter density x y z, then the velocities section), so that the
/// peers of `bench/peers.sh` start from exactly the particles sealdem starts from. The box
/// is the periodic interval along periodic axes and [0, max z + 2 d] along z otherwise.
pub fn write_peer_data(world: &World, path: &std::path::Path) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let p = &world.particles;
    let zmax = p.pos.iter().map(|x| x.z).fold(0.0f64, f64::max);
    let dmax = 2.0 * p.max_radius();
    let mut bounds = [(0.0, 0.0); 3];
    for (a, b) in bounds.iter_mut().enumerate() {
        *b = world.periodicity.axes[a].unwrap_or((0.0, zmax + 2.0 * dmax));
    }
    let mut s = String::new();
    writeln!(s, "sealdem bench initial state ({} spheres)\n", p.len())?;
    writeln!(s, "{} atoms\n1 atom types\n", p.len())?;
    for (a, ax) in ["x", "y", "z"].iter().enumerate() {
        writeln!(s, "{:.17e} {:.17e} {ax}lo {ax}hi", bounds[a].0, bounds[a].1)?;
    }
    writeln!(s, "\nAtoms\n")?;
    for i in 0..p.len() {
        let r = p.radius[i];
        let rho = p.mass[i] / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
        let x = p.pos[i];
        writeln!(
            s,
            "{} 1 {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
            i + 1,
            2.0 * r,
            rho,
            x.x,
            x.y,
            x.z
        )?;
    }
    writeln!(s, "\nVelocities\n")?;
    for i in 0..p.len() {
        let (v, w) = (p.vel[i], p.omega[i]);
        writeln!(
            s,
            "{} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
            i + 1,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        )?;
    }
    std::fs::write(path, s).map_err(|e| anyhow::anyhow!("--export-data {}: {e}", path.display()))
}

/// The neighbour-list options of `sealdem bench`.
#[derive(Clone, Copy, Debug)]
pub struct Lists {
    /// `--reorder-every`.
    pub reorder_every: u32,
    /// `--active-margin`.
    pub active_margin: f64,
}

pub fn run(
    n: usize,
    steps: u64,
    threads: Vec<usize>,
    json_out: bool,
    case: &str,
    export_data: Option<std::path::PathBuf>,
    lists: Lists,
) -> anyhow::Result<i32> {
    let Lists {
        reorder_every,
        active_margin,
    } = lists;
    if n < 100 {
        anyhow::bail!("--particles: must be at least 100 (got {n})");
    }
    if reorder_every == 0 {
        anyhow::bail!("--reorder-every: must be at least 1 (1: reorder at every rebuild)");
    }
    if !(0.0..=1.0).contains(&active_margin) {
        anyhow::bail!(
            "--active-margin: must be in [0, 1] (a fraction of the skin; got {active_margin})"
        );
    }
    if threads.contains(&0) {
        anyhow::bail!("--threads: every count must be at least 1");
    }
    let machine = machine();
    let t_setup = Instant::now();
    // Build and settle on all cores.
    let case_s = case.to_string();
    let (world, settle_steps) =
        crate::cli::with_threads(None, move || -> anyhow::Result<(World, u64)> {
            let mut world = match case_s.as_str() {
                "dense" => bench::dense_bed(n, 1),
                "lattice" => bench::lattice_bed(n),
                "dilute" => bench::dilute_gas(n, 1),
                other => anyhow::bail!("--case: unknown case '{other}' (dense, lattice, dilute)"),
            };
            world.neighbours.reorder_every = reorder_every;
            world.neighbours.active_margin = active_margin;
            if let Some(path) = &export_data {
                write_peer_data(&world, path)?;
            }
            let mut settle = 0;
            if case_s == "dense" {
                settle = sealdem_sim::par::keep_awake(|| bench::settle(&mut world, 200_000))
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            } else {
                world.prepare().map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            Ok((world, settle))
        })??;
    let setup_s = t_setup.elapsed().as_secs_f64();
    let rss_setup = rss_bytes();
    let (mean_z, h95, phi) = bench::bed_stats(&world);
    let counts = if threads.is_empty() { vec![0] } else { threads };
    let mut runs = Vec::new();
    let mut world = Some(world);
    for (k, &t) in counts.iter().enumerate() {
        // The last count runs on the settled world itself (no copy), so that peak memory is
        // that of one world.
        let mut w = if k + 1 == counts.len() {
            world.take().expect("present until the last count")
        } else {
            world.as_ref().expect("present").clone()
        };
        let builds0 = w.neighbours.builds;
        let refreshes0 = w.neighbours.active.refreshes;
        let (wall, cpp, cpu) =
            crate::cli::with_threads(if t == 0 { None } else { Some(t) }, || {
                time_steps(&mut w, steps)
            })??;
        let np = w.particles.len();
        let ps = np as f64 * steps as f64 / wall;
        let used = if t == 0 {
            rayon::current_num_threads()
        } else {
            t
        };
        runs.push(json!({
            "threads": used,
            "wall_seconds": wall,
            "particle_steps_per_second": ps,
            "cpu_seconds": cpu,
            "particle_steps_per_cpu_second": cpu.map(|c| np as f64 * steps as f64 / c),
            "contacts_per_particle": cpp,
            "neighbour_builds": w.neighbours.builds - builds0,
            "active_refreshes": w.neighbours.active.refreshes - refreshes0,
            "stage_seconds": w.timers,
        }));
        if k + 1 == counts.len() {
            world = Some(w);
        }
    }
    let world = world.expect("returned by the last count");
    let rss = peak_rss_bytes();
    let np = world.particles.len();
    let out = json!({
        "case": case,
        "particles": np,
        "steps": steps,
        "dt": world.settings.dt,
        "reorder_every": reorder_every,
        "settle_steps": settle_steps,
        "setup_seconds": setup_s,
        "pairs_in_list": world.neighbours.pairs.len(),
        "active_margin": active_margin,
        "active_pairs": if world.neighbours.active.valid {
            world.neighbours.active.list.len()
        } else {
            world.neighbours.pairs.len()
        },
        "bed_mean_z_m": mean_z,
        "bed_height95_m": h95,
        "bed_solid_fraction": phi,
        "runs": runs,
        "peak_rss_bytes": rss,
        "peak_rss_bytes_per_particle": rss.map(|r| r as f64 / np as f64),
        "rss_after_setup_bytes_per_particle": rss_setup.map(|r| r as f64 / np as f64),
        "machine": machine,
        "version": env!("CARGO_PKG_VERSION"),
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(0);
    }
    println!(
        "case {case}: {np} particles, {steps} timed steps, dt {:.3e} s (settled in {settle_steps} steps)",
        world.settings.dt
    );
    println!(
        "pairs: {} listed, {} active at the end (margin at least {active_margin} skin)",
        out["pairs_in_list"], out["active_pairs"]
    );
    for r in out["runs"].as_array().expect("array") {
        let st = &r["stage_seconds"];
        println!(
            "{} thread(s): {:.4e} particle-steps/s, {:.3} contacts/particle, {} rebuilds, {} refreshes of the active pairs; stages (s): neighbour {:.3} contacts {:.3} integration {:.3} measurement {:.3} (total {:.3})",
            r["threads"],
            r["particle_steps_per_second"].as_f64().unwrap_or(0.0),
            r["contacts_per_particle"].as_f64().unwrap_or(0.0),
            r["neighbour_builds"],
            r["active_refreshes"],
            st["neighbour_s"].as_f64().unwrap_or(0.0),
            st["contacts_s"].as_f64().unwrap_or(0.0),
            st["integration_s"].as_f64().unwrap_or(0.0),
            st["measurement_s"].as_f64().unwrap_or(0.0),
            r["wall_seconds"].as_f64().unwrap_or(0.0),
        );
    }
    if case != "dilute" {
        println!(
            "bed: mean centre height {:.3} mm, 95 % height {:.3} mm, solid fraction {phi:.3}",
            mean_z * 1e3,
            h95 * 1e3
        );
    }
    if let Some(r) = rss {
        println!(
            "peak RSS: {:.1} MB ({:.0} bytes per particle)",
            r as f64 / 1e6,
            r as f64 / np as f64
        );
    }
    println!("machine: {}", out["machine"]);
    Ok(0)
}
