//! Deterministic data parallelism over fixed chunks of particles.
//!
//! The particles (sorted by cell) are cut into chunks whose bounds depend
//! on N only — never on the number of threads — and every reduction adds
//! per-chunk partial results in chunk order. So a run gives the same bits
//! with 1, 2 or 16 threads (a test checks it). Small systems are one chunk
//! and run inline without touching the thread pool. Several chunks go to
//! the spinning helper team ([`crate::team`]) when it is on and free, else
//! to rayon's pool.

use std::sync::Mutex;

use rayon::prelude::*;
use smallvec::SmallVec;

use crate::math::Real;

/// Particles per chunk, roughly: large enough that a chunk's work (~40 µs
/// at N = 1500) dwarfs the cost of handing it to a thread.
pub const CHUNK_TARGET: usize = 1500;
/// Upper bound on the chunk count (keeps per-chunk buffers small).
pub const MAX_CHUNKS: usize = 64;

/// A contiguous range of particles; `reach` is one past the largest
/// neighbour index of any pair whose first particle is in the chunk.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Chunk {
    /// First particle of the chunk.
    pub start: usize,
    /// One past the last particle of the chunk.
    pub end: usize,
    /// One past the largest neighbour index of the chunk's pairs.
    pub reach: usize,
}

impl Chunk {
    /// Number of particles in the chunk.
    pub fn len(&self) -> usize {
        self.end - self.start
    }
    /// Whether the chunk holds no particle.
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// Chunk bounds for `n` particles (reach = end until a list sets it).
pub fn chunks_for(n: usize) -> Vec<Chunk> {
    let count = (n / CHUNK_TARGET).clamp(1, MAX_CHUNKS);
    (0..count)
        .map(|c| {
            let start = c * n / count;
            let end = (c + 1) * n / count;
            Chunk {
                start,
                end,
                reach: end,
            }
        })
        .collect()
}

/// Per-chunk results: inline for up to four chunks (N < 7500), so that a
/// step's parallel regions allocate nothing at the sizes where their
/// bookkeeping is a measurable part of a step.
pub type Parts<R> = SmallVec<[R; 4]>;

/// Run `f` on every chunk index, in parallel when there are several, and
/// return the results in chunk order.
pub fn map_chunks<R: Send>(count: usize, f: impl Fn(usize) -> R + Sync + Send) -> Parts<R> {
    map_items(0..count, f)
}

/// Run `f` on every item (each taken once, by value), in parallel when
/// there are several: on the [`crate::team`] when it is on and free, else
/// on rayon's pool. Results in item order, whichever thread ran an item.
pub fn map_items<T: Send, R: Send>(
    items: impl IntoIterator<Item = T>,
    f: impl Fn(T) -> R + Sync + Send,
) -> Parts<R> {
    let items: Parts<T> = items.into_iter().collect();
    if items.len() <= 1 || (rayon::current_num_threads() == 1 && !crate::team::enabled()) {
        return items.into_iter().map(f).collect();
    }
    let slots: Parts<Mutex<(Option<T>, Option<R>)>> = items
        .into_iter()
        .map(|t| Mutex::new((Some(t), None)))
        .collect();
    let work = |k: usize| {
        let item = lock(&slots[k]).0.take().expect("every item runs once");
        let r = f(item);
        lock(&slots[k]).1 = Some(r);
    };
    if !crate::team::run(slots.len(), &work) {
        (0..slots.len()).into_par_iter().for_each(work);
    }
    slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .1
                .expect("every item ran")
        })
        .collect()
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Four accumulators with fixed combination rules: the first three add,
/// the last takes the maximum (e.g. Σ F·v, Σ v², Σ F², max |F|²).
pub type Acc = [Real; 4];

/// Combine two accumulators: the first three add, the last takes the maximum.
pub fn combine(a: Acc, b: Acc) -> Acc {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3].max(b[3])]
}

/// Combine per-chunk accumulators in chunk order.
pub fn combine_all(parts: &[Acc]) -> Acc {
    parts.iter().fold([0.0; 4], |a, &b| combine(a, b))
}

/// Run `f` on every chunk with that chunk's slices of the `arrays` (index
/// `k − chunk.start`), in parallel when there are several chunks; results
/// in chunk order. Read-only data is captured by `f` and indexed globally.
pub fn for_chunks<const M: usize, R: Send>(
    chunks: &[Chunk],
    arrays: [&mut [Real]; M],
    f: impl Fn(&Chunk, [&mut [Real]; M]) -> R + Sync + Send,
) -> Parts<R> {
    let mut cut = Cut::new(arrays);
    let items = chunks.iter().map(|c| (c, cut.next(c)));
    map_items(items, |(c, s)| f(c, s))
}

/// [`for_chunks`] over two groups of arrays (e.g. the positions and the
/// velocities of a model, `D` components each).
pub fn for_chunks2<'a, const A: usize, const B: usize, R: Send>(
    chunks: &[Chunk],
    first: [&'a mut [Real]; A],
    second: [&'a mut [Real]; B],
    f: impl Fn(&Chunk, [&mut [Real]; A], [&mut [Real]; B]) -> R + Sync + Send,
) -> Parts<R> {
    let (mut cut_a, mut cut_b) = (Cut::new(first), Cut::new(second));
    let items = chunks.iter().map(|c| (c, cut_a.next(c), cut_b.next(c)));
    map_items(items, |(c, a, b)| f(c, a, b))
}

/// Cuts arrays into consecutive chunks' slices, without allocating.
struct Cut<'a, const M: usize> {
    /// Each array's part after the chunks cut so far, which starts at `at`.
    rest: [&'a mut [Real]; M],
    at: usize,
}

impl<'a, const M: usize> Cut<'a, M> {
    fn new(arrays: [&'a mut [Real]; M]) -> Self {
        Self {
            rest: arrays,
            at: 0,
        }
    }

    /// The slices of chunk `c` (chunks come in order).
    fn next(&mut self, c: &Chunk) -> [&'a mut [Real]; M] {
        let at = self.at;
        let slices = std::array::from_fn(|m| {
            let (head, tail) = std::mem::take(&mut self.rest[m]).split_at_mut(c.end - at);
            self.rest[m] = tail;
            &mut head[c.start - at..]
        });
        self.at = c.end;
        slices
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_range_and_depend_on_n_only() {
        for n in [0usize, 1, 500, 1499, 3000, 30_000, 1_000_000] {
            let c = chunks_for(n);
            assert_eq!(c[0].start, 0);
            assert_eq!(c.last().unwrap().end, n);
            assert!(c.windows(2).all(|w| w[0].end == w[1].start));
            assert!(c.len() <= MAX_CHUNKS);
        }
        assert_eq!(chunks_for(3000).len(), 2);
        assert_eq!(chunks_for(500).len(), 1);
    }

    /// Every chunk gets its own slice of each array, however many chunks
    /// (inline results up to four, on the heap beyond), and the results
    /// come in chunk order.
    #[test]
    fn for_chunks_hands_every_chunk_its_own_slices_in_order() {
        for n in [10usize, 3000, 20_000] {
            let chunks = chunks_for(n);
            let mut a: Vec<Real> = (0..n).map(|i| i as Real).collect();
            let mut b = vec![0.0; n];
            let out = for_chunks(&chunks, [&mut a, &mut b], |c, [a, b]| {
                assert_eq!((a.len(), b.len()), (c.len(), c.len()));
                for k in 0..c.len() {
                    assert_eq!(a[k], (c.start + k) as Real);
                    b[k] = 2.0 * a[k];
                }
                c.start
            });
            let starts: Vec<usize> = chunks.iter().map(|c| c.start).collect();
            assert_eq!(out.to_vec(), starts, "n = {n}");
            assert!(b.iter().enumerate().all(|(i, &v)| v == 2.0 * i as Real));
            let squares = map_chunks(chunks.len(), |c| c * c);
            assert_eq!(
                squares.to_vec(),
                (0..chunks.len()).map(|c| c * c).collect::<Vec<_>>()
            );
        }
    }
}
