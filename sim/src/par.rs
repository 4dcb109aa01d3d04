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
