//! What a parallel loop costs when the pool's other thread has gone to sleep between loops,
//! and what `par::keep_awake` saves (BENCHMARKS.md, "Keeping the pool awake").
//!
//!     cargo run --release -p sealdem-sim --example wake -- [N] [GAP_US] [ROUNDS]
//!
//! Each round runs 2,000 loops of `N` square roots in chunks of 2,048 (the integration's
//! chunk), with `GAP_US` microseconds of work on the calling thread between loops (a time
//! step's sequential stretches), on one thread, on two, and on two kept awake; it prints the
//! microseconds per loop, gap included.
use std::time::Instant;

use rayon::prelude::*;
use sealdem_sim::par;

fn work(v: &mut [f64]) {
    for x in v.iter_mut() {
        *x = (*x * 1.000_000_1 + 0.5).sqrt();
    }
}

fn per_loop(v: &mut [f64], gap_us: u64) -> f64 {
    let t0 = Instant::now();
    for _ in 0..2000 {
        v.par_chunks_mut(2048).for_each(work);
        let g = Instant::now();
        while (g.elapsed().as_micros() as u64) < gap_us {
            std::hint::spin_loop();
        }
    }
    t0.elapsed().as_secs_f64() / 2000.0 * 1e6
}

fn main() {
    let arg = |k: usize, d: u64| {
        std::env::args()
            .nth(k)
            .map_or(d, |s| s.parse().expect("a number"))
    };
    let (n, gap, rounds) = (arg(1, 20_000) as usize, arg(2, 20), arg(3, 3));
    println!("{n} square roots per loop, {gap} µs between loops; µs per loop, gap included:");
    println!("round | 1 thread | 2 threads | 2 threads kept awake");
    for r in 1..=rounds {
        let mut v = vec![1.0f64; n];
        let pool = |t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .expect("a pool")
        };
        let one = pool(1).install(|| per_loop(&mut v, gap));
        let p2 = pool(2);
        let two = p2.install(|| per_loop(&mut v, gap));
        let awake = p2.install(|| par::keep_awake(|| per_loop(&mut v, gap)));
        println!("{r} | {one:.1} | {two:.1} | {awake:.1}");
    }
}
