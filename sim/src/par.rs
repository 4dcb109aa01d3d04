//! Deterministic data-parallel helpers: work is split into chunks whose size depends on the
//! problem, never on the thread count, and per-chunk results come back in chunk order.
//! With the `parallel` feature off everything runs on the calling thread.

#[cfg(feature = "parallel")]
use rayon::prelude::*;

/// Calls `f(chunk_index, range)` for each chunk of `0..n` and collects the results in order.
pub fn map_ranges<R, F>(n: usize, chunk: usize, f: F) -> Vec<R>
where
    R: Send,
    F: Fn(usize, std::ops::Range<usize>) -> R + Sync + Send,
{
    let chunks = n.div_ceil(chunk.max(1));
    let run = |c: usize| f(c, c * chunk..((c + 1) * chunk).min(n));
    #[cfg(feature = "parallel")]
    {
        (0..chunks).into_par_iter().map(run).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        (0..chunks).map(run).collect()
    }
}

/// Chunks of one mutable slice, `f(first_index, chunk)`, results in order.
pub fn map_chunks1<A, R, F>(a: &mut [A], chunk: usize, f: F) -> Vec<R>
where
    A: Send,
    R: Send,
    F: Fn(usize, &mut [A]) -> R + Sync + Send,
{
    #[cfg(feature = "parallel")]
    {
        a.par_chunks_mut(chunk)
            .enumerate()
            .map(|(c, s)| f(c * chunk, s))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        a.chunks_mut(chunk)
            .enumerate()
            .map(|(c, s)| f(c * chunk, s))
            .collect()
    }
}

/// Chunks of two equally long mutable slices, `f(first_index, a_chunk, b_chunk)`.
pub fn map_chunks2<A, B, R, F>(a: &mut [A], b: &mut [B], chunk: usize, f: F) -> Vec<R>
where
    A: Send,
    B: Send,
    R: Send,
    F: Fn(usize, &mut [A], &mut [B]) -> R + Sync + Send,
{
    debug_assert_eq!(a.len(), b.len());
    #[cfg(feature = "parallel")]
    {
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .enumerate()
            .map(|(c, (x, y))| f(c * chunk, x, y))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        a.chunks_mut(chunk)
            .zip(b.chunks_mut(chunk))
            .enumerate()
            .map(|(c, (x, y))| f(c * chunk, x, y))
            .collect()
    }
}

/// Chunks of three equally long mutable slices.
pub fn map_chunks3<A, B, C, R, F>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    chunk: usize,
    f: F,
) -> Vec<R>
where
    A: Send,
    B: Send,
    C: Send,
    R: Send,
    F: Fn(usize, &mut [A], &mut [B], &mut [C]) -> R + Sync + Send,
{
    debug_assert_eq!(a.len(), b.len());
    debug_assert_eq!(a.len(), c.len());
    #[cfg(feature = "parallel")]
    {
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(c.par_chunks_mut(chunk))
            .enumerate()
            .map(|(k, ((x, y), z))| f(k * chunk, x, y, z))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        a.chunks_mut(chunk)
            .zip(b.chunks_mut(chunk))
            .zip(c.chunks_mut(chunk))
            .enumerate()
            .map(|(k, ((x, y), z))| f(k * chunk, x, y, z))
            .collect()
    }
}

/// `src` gathered by `idx` into `out` (`out[k] = src[idx[k]]`, resized to `idx.len()`, its
/// capacity reused), in fixed chunks (of 1,024: 20 for 20,000 particles).
pub fn gather_into<T: Copy + Default + Send + Sync>(src: &[T], idx: &[u32], out: &mut Vec<T>) {
    out.resize(idx.len(), T::default());
    map_chunks1(out, 1024, |start, o| {
        let idx = &idx[start..start + o.len()];
        for (v, &i) in o.iter_mut().zip(idx) {
            *v = src[i as usize];
        }
    });
}

/// `f(index, item)` for each item, results in order.
pub fn map_items<T, R, F>(items: Vec<T>, f: F) -> Vec<R>
where
    T: Send,
    R: Send,
    F: Fn(usize, T) -> R + Sync + Send,
{
    #[cfg(feature = "parallel")]
    {
        items
            .into_par_iter()
            .enumerate()
            .map(|(k, t)| f(k, t))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items
            .into_iter()
            .enumerate()
            .map(|(k, t)| f(k, t))
            .collect()
    }
}

/// Runs `a` and `b`, on two threads if the pool has them, and returns both results (the
/// same results either way: the two must not depend on each other).
pub fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    {
        (a(), b())
    }
}

/// In-place inclusive prefix sum of `v` (`v[k] = v[0] + … + v[k]`), in fixed chunks: each
/// chunk's own sums, then each chunk offset by the totals of those before it (integers: the
/// same result as the sequential sum).
pub fn inclusive_scan(v: &mut [u32], chunk: usize) {
    let totals = map_chunks1(v, chunk, |_, c| {
        let mut acc = 0u32;
        for x in c.iter_mut() {
            acc += *x;
            *x = acc;
        }
        acc
    });
    let mut offsets = Vec::with_capacity(totals.len());
    let mut acc = 0u32;
    for t in totals {
        offsets.push(acc);
        acc += t;
    }
    let offsets = &offsets;
    map_chunks1(v, chunk, |start, c| {
        let off = offsets[start / chunk];
        if off != 0 {
            for x in c.iter_mut() {
                *x += off;
            }
        }
    });
}

/// How long a thread kept awake by [`keep_awake`] polls for work without finding any
/// before it starts to sleep between polls (so that a pool left idle during a long
/// sequential stretch, or nested under another pool's run, stops using a core).
#[cfg(feature = "parallel")]
const AWAKE_IDLE_BEFORE_SLEEP: std::time::Duration = std::time::Duration::from_millis(2);

/// Runs `f` on the calling thread while the other threads of the current rayon pool stay
/// awake, polling for the jobs that `f`'s parallel loops hand out, instead of falling
/// asleep between loops. A time step has a handful of parallel loops of tens to hundreds
/// of microseconds each, with short sequential stretches between them; a rayon worker
/// that has gone to sleep in such a stretch takes tens of microseconds to wake up on a
/// virtual machine (the idle vCPU halts), which on the two-core machine of BENCHMARKS.md
/// cost more than the second thread saved. MPI codes do the same: their ranks busy-poll.
///
/// Results are unchanged (the loops' chunks do not depend on which thread runs them). On a
/// pool of one thread, or outside a pool, this is `f()`. A polling thread without work
/// yields the core to any other runnable thread between polls, and after 2 ms without work
/// it sleeps 0.2 ms between polls until work comes again.
pub fn keep_awake<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(feature = "parallel")]
    {
        use std::sync::atomic::{AtomicBool, Ordering};
        let Some(owner) = rayon::current_thread_index() else {
            return f();
        };
        let n = rayon::current_num_threads();
        if n < 2 {
            return f();
        }
        let stop = AtomicBool::new(false);
        // Set when `f` returns or unwinds: the scope waits for the pollers, which must end.
        struct Stop<'a>(&'a AtomicBool);
        impl Drop for Stop<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let stop = &stop;
        rayon::in_place_scope(|s| {
            let _stop = Stop(stop);
            for _ in 1..n {
                s.spawn(move |_| poll_for_work(stop, owner));
            }
            f()
        })
    }
    #[cfg(not(feature = "parallel"))]
    {
        f()
    }
}

/// The body of a thread kept awake: runs the pool's jobs as they come until `stop`.
#[cfg(feature = "parallel")]
fn poll_for_work(stop: &std::sync::atomic::AtomicBool, owner: usize) {
    use std::sync::atomic::Ordering;
    use std::time::{Duration, Instant};
    // The owner of `f` may pick this job up itself while it waits for one of its loops;
    // polling there would never return to `f`.
    if rayon::current_thread_index() == Some(owner) {
        return;
    }
    let mut idle_since: Option<Instant> = None;
    while !stop.load(Ordering::Acquire) {
        match rayon::yield_now() {
            Some(rayon::Yield::Executed) => idle_since = None,
            Some(rayon::Yield::Idle) => {
                let t = *idle_since.get_or_insert_with(Instant::now);
                if t.elapsed() > AWAKE_IDLE_BEFORE_SLEEP {
                    std::thread::sleep(Duration::from_micros(200));
                } else {
                    // Runnable, so the core does not halt, but giving way to any other
                    // thread that wants it (another job's pool on the same cores).
                    std::thread::yield_now();
                }
            }
            None => return,
        }
    }
}

/// Number of threads the current pool would use (1 without the `parallel` feature).
pub fn threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

#[cfg(all(test, feature = "parallel"))]
mod tests {
    use super::*;

    fn pool(n: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a pool")
    }

    fn sums() -> Vec<f64> {
        map_ranges(100_000, 1024, |_, r| r.map(|i| (i as f64).sqrt()).sum())
    }

    #[test]
    fn the_chunked_scan_is_the_prefix_sum() {
        let v: Vec<u32> = (0..10_000u32).map(|k| (k * 7919) % 13).collect();
        let mut seq = v.clone();
        for k in 1..seq.len() {
            seq[k] += seq[k - 1];
        }
        for chunk in [1, 7, 1024, 20_000] {
            let mut par = v.clone();
            pool(2).install(|| inclusive_scan(&mut par, chunk));
            assert_eq!(par, seq, "chunk {chunk}");
        }
    }

    #[test]
    fn kept_awake_the_loops_give_the_same_results() {
        let plain = pool(1).install(sums);
        for n in [1, 2, 3] {
            let awake = pool(n).install(|| keep_awake(|| (0..50).map(|_| sums()).last()));
            assert_eq!(awake.as_deref(), Some(&plain[..]), "{n} threads");
        }
        // Outside a pool it is a plain call.
        assert_eq!(keep_awake(|| 7), 7);
    }

    #[test]
    fn kept_awake_nested_and_unwinding_returns() {
        let p = pool(2);
        // Nested: the inner call's pollers end with it, the outer's with the outer.
        let r = p.install(|| keep_awake(|| keep_awake(sums).len() + keep_awake(sums).len()));
        assert_eq!(r, 2 * 98);
        // A panic in `f` stops the pollers (else the scope would wait for them forever).
        let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            p.install(|| {
                keep_awake(|| {
                    let _ = sums();
                    panic!("stop")
                })
            })
        }));
        assert!(res.is_err());
        // The pool still works.
        assert_eq!(p.install(|| keep_awake(sums)).len(), 98);
    }
}
