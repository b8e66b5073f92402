//! The material builds' one parallel loop: independent items computed on
//! the machine's cores, their results in index order (so that a build is
//! the same on any number of cores: each item is a function of its index
//! alone, and whatever sums them runs afterwards, in order).

/// One thread for every [`map`] (for the tests that compare a build on
/// one core with one on several).
pub static SERIAL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// `f(0), f(1), …, f(n − 1)`, computed on up to
/// `std::thread::available_parallelism()` scoped threads (at most 8, and
/// one where `n` is 1 or the count is unknown), item k on thread k mod T.
/// A panic in `f` propagates to the caller.
pub fn map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let cores = if SERIAL.load(std::sync::atomic::Ordering::Relaxed) {
        1
    } else {
        std::thread::available_parallelism().map_or(1, |t| t.get())
    };
    let threads = cores.clamp(1, 8).min(n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let f = &f;
    let parts: Vec<Vec<T>> = std::thread::scope(|s| {
        let handles: Vec<_> =
            (0..threads).map(|t| s.spawn(move || (t..n).step_by(threads).map(f).collect::<Vec<T>>())).collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    });
    // Interleave back: item k is part k mod T's (k / T)-th.
    let mut iters: Vec<_> = parts.into_iter().map(Vec::into_iter).collect();
    (0..n).map(|k| iters[k % threads].next().expect("every item computed")).collect()
}

#[cfg(test)]
mod tests {
    /// Results come back in index order, whatever the thread count.
    #[test]
    fn map_keeps_the_index_order() {
        for n in [0usize, 1, 2, 3, 7, 48] {
            let v = super::map(n, |k| k * k);
            assert_eq!(v, (0..n).map(|k| k * k).collect::<Vec<_>>());
        }
    }
}
