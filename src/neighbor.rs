//! Neighbour search: a cell list that sorts particles by cell (spatial
//! locality) and builds a half Verlet list with a skin, reused until some
//! particle has moved more than half the skin. Cost O(N) per rebuild, O(1)
//! amortised per step.

use crate::math::Real;
use crate::parallel::{Chunk, chunks_for};
use crate::particles::Particles;

/// Pairs (i, j), j > i in storage order, within `a_i + a_j + skin`, in
/// compressed rows: neighbours of i are `nbr[start[i]..start[i + 1]]`.
#[derive(Clone, Debug, Default)]
pub struct VerletList {
    /// Verlet skin, m.
    pub skin: Real,
    start: Vec<u32>,
    nbr: Vec<u32>,
    x_ref: Vec<Real>,
    y_ref: Vec<Real>,
    /// Number of rebuilds so far (a diagnostic).
    pub rebuilds: u64,
    /// Their wall time in all (a diagnostic).
    pub rebuild_time: std::time::Duration,
    /// Fixed chunks of the particles for the parallel loops (bounds depend
    /// on N only), with the reach of their pairs.
    chunks: Vec<Chunk>,
    // Scratch buffers reused across rebuilds.
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    order: Vec<u32>,
}

impl VerletList {
    /// An empty list with Verlet skin `skin`, m: pairs are rebuilt once a
    /// particle has moved half of it.
    pub fn new(skin: Real) -> Self {
        Self {
            skin,
            ..Default::default()
        }
    }

    /// Row offsets: the neighbours of i are `nbr()[start()[i]..start()[i + 1]]`.
    pub fn start(&self) -> &[u32] {
        &self.start
    }

    /// Neighbour indices, every one greater than its row's particle.
    pub fn nbr(&self) -> &[u32] {
        &self.nbr
    }

    /// The neighbours j > i of particle i.
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.nbr[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// The fixed chunks of the parallel loops. Each chunk's `reach` is one
    /// past the largest neighbour any of its rows lists (the force loop's
    /// buffers rely on it; the fields are private so it stays true).
    pub fn chunks(&self) -> &[Chunk] {
        &self.chunks
    }

    /// Positions at the last build (displacement checks).
    pub fn reference(&self) -> (&[Real], &[Real]) {
        (&self.x_ref, &self.y_ref)
    }

    /// Largest allowed squared displacement since the build: (skin/2)².
    pub fn displacement_limit2(&self) -> Real {
        0.25 * self.skin * self.skin
    }

    /// Pairs in the list.
    pub fn pairs(&self) -> usize {
        self.nbr.len()
    }

    /// True when some particle moved more than half the skin since the last
    /// build (so a pair could have come into contact unseen).
    pub fn needs_rebuild(&self, p: &Particles) -> bool {
        if self.x_ref.len() != p.len() {
            return true;
        }
        let limit = 0.25 * self.skin * self.skin;
        p.x.iter()
            .zip(&p.y)
            .zip(self.x_ref.iter().zip(&self.y_ref))
            .any(|((x, y), (x0, y0))| {
                let dx = x - x0;
                let dy = y - y0;
                let d2 = dx * dx + dy * dy;
                d2 > limit || d2.is_nan()
            })
    }

    /// Rebuild if needed; returns true when it rebuilt (and re-sorted `p`).
    pub fn update(&mut self, p: &mut Particles) -> bool {
        if self.needs_rebuild(p) {
            self.rebuild(p);
            true
        } else {
            false
        }
    }

    /// Sort the particles by cell and rebuild the list.
    pub fn rebuild(&mut self, p: &mut Particles) {
        let started = std::time::Instant::now();
        self.sort_and_build(p);
        self.rebuild_time += started.elapsed();
    }

    fn sort_and_build(&mut self, p: &mut Particles) {
        let n = p.len();
        self.rebuilds += 1;
        if n == 0 {
            self.start = vec![0];
            self.nbr.clear();
            self.x_ref.clear();
            self.y_ref.clear();
            return;
        }
        let a_max = p.radius.iter().cloned().fold(0.0, Real::max);
        let (mut x_min, mut x_max, mut y_min, mut y_max) = (
            Real::INFINITY,
            Real::NEG_INFINITY,
            Real::INFINITY,
            Real::NEG_INFINITY,
        );
        for i in 0..n {
            x_min = x_min.min(p.x[i]);
            x_max = x_max.max(p.x[i]);
            y_min = y_min.min(p.y[i]);
            y_max = y_max.max(p.y[i]);
        }
        // Cells at least one interaction range wide; widen them if the
        // particles are so scattered that the grid would dwarf N.
        let mut cell = 2.0 * a_max + self.skin;
        let span_x = (x_max - x_min).max(0.0);
        let span_y = (y_max - y_min).max(0.0);
        while ((span_x / cell) as u64 + 1) * ((span_y / cell) as u64 + 1) > 4 * n as u64 + 64 {
            cell *= 2.0;
        }
        let nx = (span_x / cell) as usize + 1;
        let ny = (span_y / cell) as usize + 1;
        let inv = 1.0 / cell;
        let cell_xy = |x: Real, y: Real| -> (usize, usize) {
            let ix = (((x - x_min) * inv) as usize).min(nx - 1);
            let iy = (((y - y_min) * inv) as usize).min(ny - 1);
            (ix, iy)
        };

        // Counting sort by cell index (row-major, y outer) for locality.
        self.cell_of.clear();
        self.cell_of.extend((0..n).map(|i| {
            let (ix, iy) = cell_xy(p.x[i], p.y[i]);
            (ix * ny + iy) as u32
        }));
        self.cell_start.clear();
        self.cell_start.resize(nx * ny + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..nx * ny {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        {
            let mut fill = self.cell_start.clone();
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.order[fill[c as usize] as usize] = i as u32;
                fill[c as usize] += 1;
            }
        }
        let order = std::mem::take(&mut self.order);
        p.permute(&order);
        self.order = order;
        // After the permutation particle k sits in cell order; cell_start still applies.

        self.start.clear();
        self.start.reserve(n + 1);
        self.nbr.clear();
        let skin = self.skin;
        // Column-major cells (x outer): the tow is wide and thin, so a
        // neighbour cell is at most ~ny cells ahead and j − i stays small.
        for ix in 0..nx {
            for iy in 0..ny {
                let c = ix * ny + iy;
                let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                for i in s..e {
                    self.start.push(self.nbr.len() as u32);
                    let (xi, yi, ai) = (p.x[i], p.y[i], p.radius[i]);
                    let push_range = |lo: usize, hi: usize, nbr: &mut Vec<u32>| {
                        for j in lo..hi {
                            let dx = xi - p.x[j];
                            let dy = yi - p.y[j];
                            let reach = ai + p.radius[j] + skin;
                            if dx * dx + dy * dy < reach * reach {
                                nbr.push(j as u32);
                            }
                        }
                    };
                    // Same cell: only later particles.
                    push_range(i + 1, e, &mut self.nbr);
                    // Half stencil of the cells after this one in storage
                    // order, (0,+1), (+1,−1), (+1,0), (+1,+1): every listed
                    // neighbour j is > i.
                    let stencil: [(isize, isize); 4] = [(0, 1), (1, -1), (1, 0), (1, 1)];
                    for (ddx, ddy) in stencil {
                        let jx = ix as isize + ddx;
                        let jy = iy as isize + ddy;
                        if jx >= nx as isize || jy < 0 || jy >= ny as isize {
                            continue;
                        }
                        let cj = jx as usize * ny + jy as usize;
                        let (sj, ej) = (
                            self.cell_start[cj] as usize,
                            self.cell_start[cj + 1] as usize,
                        );
                        push_range(sj, ej, &mut self.nbr);
                    }
                }
            }
        }
        self.start.push(self.nbr.len() as u32);
        self.set_chunks(n);
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&p.x);
        self.y_ref.clear();
        self.y_ref.extend_from_slice(&p.y);
    }

    /// Chunks for the parallel force loop, with the reach of their pairs.
    fn set_chunks(&mut self, n: usize) {
        self.chunks = chunks_for(n);
        for c in &mut self.chunks {
            let row = &self.nbr[self.start[c.start] as usize..self.start[c.end] as usize];
            c.reach = row
                .iter()
                .map(|&j| j as usize + 1)
                .max()
                .unwrap_or(0)
                .max(c.end);
        }
    }

    /// The list's state (`start`, `nbr`, reference positions x, y) for a
    /// checkpoint; [`VerletList::restore`] brings it back bit for bit.
    pub fn state(&self) -> (&[u32], &[u32], &[Real], &[Real]) {
        (&self.start, &self.nbr, &self.x_ref, &self.y_ref)
    }

    /// Restore a state taken by [`VerletList::state`] for `n` particles
    /// (in the order they had then); checks that it is consistent.
    pub fn restore(
        &mut self,
        n: usize,
        start: Vec<u32>,
        nbr: Vec<u32>,
        x_ref: Vec<Real>,
        y_ref: Vec<Real>,
        rebuilds: u64,
    ) -> Result<(), String> {
        let ok = n > 0
            && start.len() == n + 1
            && x_ref.len() == n
            && y_ref.len() == n
            && start.windows(2).all(|w| w[0] <= w[1])
            && start[n] as usize == nbr.len()
            && nbr.iter().all(|&j| (j as usize) < n);
        if !ok {
            return Err(format!(
                "inconsistent neighbour list for {n} particles ({} starts, {} pairs)",
                start.len(),
                nbr.len()
            ));
        }
        self.start = start;
        self.nbr = nbr;
        self.x_ref = x_ref;
        self.y_ref = y_ref;
        self.rebuilds = rebuilds;
        self.set_chunks(n);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random_particles(n: usize, seed: u64) -> Particles {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let x = (0..n).map(|_| rng.random_range(-30.0..30.0)).collect();
        let y = (0..n).map(|_| rng.random_range(0.0..10.0)).collect();
        let r = (0..n).map(|_| rng.random_range(0.4..0.6)).collect();
        Particles::new(x, y, r, vec![1.0; n])
    }

    #[test]
    fn finds_exactly_the_pairs_of_a_brute_force_search() {
        let mut p = random_particles(800, 7);
        let mut list = VerletList::new(0.15);
        list.rebuild(&mut p);
        let mut from_list: Vec<(u32, u32)> = Vec::new();
        for i in 0..p.len() {
            for &j in &list.nbr[list.start[i] as usize..list.start[i + 1] as usize] {
                let (a, b) = (p.id[i], p.id[j as usize]);
                from_list.push((a.min(b), a.max(b)));
            }
        }
        from_list.sort_unstable();
        let before = from_list.len();
        from_list.dedup();
        assert_eq!(before, from_list.len(), "no pair listed twice");
        let mut brute = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = ((p.x[i] - p.x[j]).powi(2) + (p.y[i] - p.y[j]).powi(2)).sqrt();
                if d < p.radius[i] + p.radius[j] + 0.15 {
                    let (a, b) = (p.id[i], p.id[j]);
                    brute.push((a.min(b), a.max(b)));
                }
            }
        }
        brute.sort_unstable();
        assert!(brute.len() > 100);
        assert_eq!(from_list, brute);
        // Every listed neighbour comes later, within its chunk's reach.
        for c in &list.chunks {
            for i in c.start..c.end {
                for &j in &list.nbr[list.start[i] as usize..list.start[i + 1] as usize] {
                    assert!(j as usize > i && (j as usize) < c.reach);
                }
            }
        }
    }

    #[test]
    fn rebuilds_only_after_half_a_skin() {
        let mut p = random_particles(50, 3);
        let mut list = VerletList::new(0.2);
        assert!(list.update(&mut p));
        assert!(!list.update(&mut p));
        p.x[10] += 0.099;
        assert!(!list.needs_rebuild(&p));
        p.x[10] += 0.002;
        assert!(list.needs_rebuild(&p));
        p.y[3] = Real::NAN;
        assert!(
            list.needs_rebuild(&p),
            "a NaN position forces a rebuild (and is caught by divergence checks)"
        );
    }
}
