//! Per-contact state (docs/model.md §4.1): what a contact law remembers
//! from step to step (a tangential spring's stretch, a rolling angle),
//! kept by particle identity across the neighbour list's rebuilds and the
//! cell sort that permutes the particles.
//!
//! The states lie in one array aligned with the list's pairs
//! ([`VerletList::nbr`]; a pair's index is [`super::pairs::Pair::slot`]),
//! so the pair loop reads and writes them in order. After a rebuild,
//! [`ContactStore::sync`] moves every state to its pair's new slot, found
//! by the two particles' ids; a pair that left the list (farther apart
//! than the skin, so not touching) loses its state, a new pair starts
//! from the default. A state without data (`()`, the frictionless laws)
//! costs nothing: `sync` returns at once and the array holds no memory.

use std::collections::HashMap;

use crate::neighbor::VerletList;
use crate::particles::Particles;

/// What one contact remembers.
pub trait ContactState: Copy + Default + PartialEq + std::fmt::Debug + Send + Sync {
    /// The state seen from the other particle (the pair's order in the
    /// list flipped by a re-sort): e.g. a tangential displacement changes
    /// sign.
    fn reversed(self) -> Self;

    /// This state's store in `history`.
    fn store_in(history: &mut PairHistory) -> &mut ContactStore<Self>;
}

/// The frictionless laws remember nothing.
impl ContactState for () {
    fn reversed(self) -> Self {}

    fn store_in(history: &mut PairHistory) -> &mut ContactStore<Self> {
        &mut history.stateless
    }
}

/// The per-contact history of a run: one store per kind of state a law
/// can keep, the law's own picked by [`ContactState::store_in`]. It lives
/// with the force field and follows the particles from stage to stage.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairHistory {
    stateless: ContactStore<()>,
    /// The Cundall–Strack tangential stretch of each contact.
    stretch: ContactStore<super::tangential::Stretch>,
    /// The store of the force loop's wiring test (a law that counts the
    /// evaluations each contact has been touching).
    #[cfg(test)]
    pub(crate) age: ContactStore<u32>,
}

impl PairHistory {
    /// The tangential and rolling stretches of the contacts.
    pub fn stretch(&self) -> &ContactStore<super::tangential::Stretch> {
        &self.stretch
    }

    /// The store of the tangential stretches.
    pub fn stretch_mut(&mut self) -> &mut ContactStore<super::tangential::Stretch> {
        &mut self.stretch
    }
}

/// A contact's age in force evaluations while touching (the wiring test's
/// state: it does not change with the pair's orientation).
#[cfg(test)]
impl ContactState for u32 {
    fn reversed(self) -> Self {
        self
    }
    fn store_in(history: &mut PairHistory) -> &mut ContactStore<Self> {
        &mut history.age
    }
}

/// The states of every listed pair, aligned with the list's pairs.
#[derive(Clone, Debug, Default)]
pub struct ContactStore<S> {
    states: Vec<S>,
    /// The (id_i, id_j) of every slot, in the list's order (only for a
    /// state with data).
    keys: Vec<(u32, u32)>,
    /// The list's rebuild count when the slots were last matched to it.
    synced_at: Option<u64>,
}

/// Two stores are equal when they hold the same states for the same pairs
/// (whenever they were last matched to a list; a state without data holds
/// nothing to compare).
impl<S: ContactState> PartialEq for ContactStore<S> {
    fn eq(&self, other: &Self) -> bool {
        std::mem::size_of::<S>() == 0 || (self.keys == other.keys && self.states == other.states)
    }
}

impl<S: ContactState> ContactStore<S> {
    /// The state of every slot (index: [`super::pairs::Pair::slot`]).
    pub fn states(&self) -> &[S] {
        &self.states
    }

    /// The same, to be written by the pair loop.
    pub fn states_mut(&mut self) -> &mut [S] {
        &mut self.states
    }

    /// The states cut by the rows of `list`'s chunks (the slots of the
    /// pairs whose first particle lies in each chunk), for the parallel
    /// pair loop. The store must be synced to `list`.
    pub fn chunk_states_mut(&mut self, list: &VerletList) -> Vec<&mut [S]> {
        assert_eq!(self.states.len(), list.pairs(), "store synced to the list");
        let start = list.start();
        let mut rest = &mut self.states[..];
        let mut taken = 0;
        list.chunks()
            .iter()
            .map(|c| {
                let (head, tail) =
                    std::mem::take(&mut rest).split_at_mut(start[c.end] as usize - taken);
                taken = start[c.end] as usize;
                rest = tail;
                head
            })
            .collect()
    }

    /// Every stored state by the pair's ids (as last matched to a list).
    pub fn by_ids(&self) -> HashMap<(u32, u32), S> {
        self.keys
            .iter()
            .copied()
            .zip(self.states.iter().copied())
            .collect()
    }

    /// The state of the pair (`id_i`, `id_j`) in `by_ids` (a map of
    /// [`ContactStore::by_ids`]), seen from `id_i`; the default when the
    /// pair has none.
    pub fn lookup(by_ids: &HashMap<(u32, u32), S>, id_i: u32, id_j: u32) -> S {
        match by_ids.get(&(id_i, id_j)) {
            Some(&s) => s,
            None => by_ids
                .get(&(id_j, id_i))
                .map_or_else(S::default, |s| s.reversed()),
        }
    }

    /// The states and their pairs' ids, for a checkpoint.
    pub fn entries(&self) -> (&[(u32, u32)], &[S]) {
        (&self.keys, &self.states)
    }

    /// A store of the given pairs' states (a checkpoint's), matched to
    /// the next list it is synced to.
    pub fn from_entries(keys: Vec<(u32, u32)>, states: Vec<S>) -> Self {
        assert_eq!(keys.len(), states.len(), "one state per pair");
        Self {
            states,
            keys,
            synced_at: None,
        }
    }

    /// Match the slots to `list` (built for `p`) after a rebuild: every
    /// pair listed before and now keeps its state (reversed when its
    /// order flipped), a new pair starts from the default.
    pub fn sync(&mut self, p: &Particles, list: &VerletList) {
        if std::mem::size_of::<S>() == 0 {
            // One (empty) state per pair, without memory.
            self.states.resize(list.pairs(), S::default());
            return;
        }
        if self.synced_at == Some(list.rebuilds) {
            return;
        }
        let mut old: HashMap<(u32, u32), S> = self
            .keys
            .iter()
            .zip(&self.states)
            .map(|(&k, &s)| (k, s))
            .collect();
        self.keys.clear();
        self.states.clear();
        for i in 0..p.len() {
            let id_i = p.id[i];
            for &j in list.row(i) {
                let id_j = p.id[j as usize];
                let state = match old.remove(&(id_i, id_j)) {
                    Some(s) => s,
                    None => old
                        .remove(&(id_j, id_i))
                        .map_or_else(S::default, S::reversed),
                };
                self.keys.push((id_i, id_j));
                self.states.push(state);
            }
        }
        self.synced_at = Some(list.rebuilds);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Real;

    /// A tangential stretch: a vector that flips with the pair.
    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct Stretch(Real, Real);

    impl ContactState for Stretch {
        fn reversed(self) -> Self {
            Stretch(-self.0, -self.1)
        }
        fn store_in(_: &mut PairHistory) -> &mut ContactStore<Self> {
            unreachable!("a test state without a store of the history")
        }
    }

    fn pile() -> (Particles, VerletList) {
        let n = 60;
        let x = (0..n).map(|k| (k % 10) as Real * 1.9).collect();
        let y = (0..n).map(|k| (k / 10) as Real * 1.9).collect();
        let mut p = Particles::new(x, y, vec![1.0; n], vec![1.0; n]);
        let mut list = VerletList::new(0.5);
        list.rebuild(&mut p);
        (p, list)
    }

    /// The state each pair should carry: a function of the ids, oriented
    /// from the first id to the second.
    fn mark(a: u32, b: u32) -> Stretch {
        Stretch(a as Real + 0.25 * b as Real, 1.0)
    }

    #[test]
    fn states_follow_their_pairs_through_a_re_sort() {
        let (mut p, mut list) = pile();
        let mut store = ContactStore::<Stretch>::default();
        store.sync(&p, &list);
        assert_eq!(store.states().len(), list.pairs());
        assert!(store.states().iter().all(|s| *s == Stretch::default()));
        // Give every pair its mark.
        let mut slot = 0;
        for i in 0..p.len() {
            for &j in list.row(i) {
                store.states_mut()[slot] = mark(p.id[i], p.id[j as usize]);
                slot += 1;
            }
        }
        // Mirror the pile (x → −x, y → −y): the cell sort reverses the
        // order, so every pair's order in the list flips.
        for k in 0..p.len() {
            p.x[k] = -p.x[k];
            p.y[k] = -p.y[k];
        }
        let ids_before = p.id.clone();
        list.rebuild(&mut p);
        assert_ne!(p.id, ids_before, "the rebuild re-sorted the particles");
        store.sync(&p, &list);
        let mut slot = 0;
        let mut flipped = 0;
        for i in 0..p.len() {
            for &j in list.row(i) {
                let (a, b) = (p.id[i], p.id[j as usize]);
                let s = store.states()[slot];
                if s != mark(a, b) {
                    assert_eq!(s, mark(b, a).reversed(), "pair ({a}, {b})");
                    flipped += 1;
                }
                slot += 1;
            }
        }
        assert!(flipped > 0);
        // A pair pulled apart beyond the skin loses its state; brought
        // back, it starts afresh.
        let far = p.id.iter().position(|&id| id == 0).unwrap();
        p.x[far] += 100.0;
        list.rebuild(&mut p);
        store.sync(&p, &list);
        let far = p.id.iter().position(|&id| id == 0).unwrap();
        p.x[far] -= 100.0;
        list.rebuild(&mut p);
        store.sync(&p, &list);
        let mut slot = 0;
        for i in 0..p.len() {
            for &j in list.row(i) {
                let (a, b) = (p.id[i], p.id[j as usize]);
                let s = store.states()[slot];
                if a == 0 || b == 0 {
                    assert_eq!(s, Stretch::default());
                } else {
                    assert!(s == mark(a, b) || s == mark(b, a).reversed());
                }
                slot += 1;
            }
        }
    }

    /// Each chunk's slice holds the slots of its rows' pairs.
    #[test]
    fn chunk_slices_are_the_rows_slots() {
        let n = 4000;
        let x = (0..n).map(|k| (k % 80) as Real * 1.9).collect();
        let y = (0..n).map(|k| (k / 80) as Real * 1.9).collect();
        let mut p = Particles::new(x, y, vec![1.0; n], vec![1.0; n]);
        let mut list = VerletList::new(0.5);
        list.rebuild(&mut p);
        assert!(list.chunks().len() > 1);
        let mut store = ContactStore::<Stretch>::default();
        store.sync(&p, &list);
        for (k, s) in store.states_mut().iter_mut().enumerate() {
            s.0 = k as Real;
        }
        let chunks = list.chunks().to_vec();
        let start = list.start().to_vec();
        let slices = store.chunk_states_mut(&list);
        assert_eq!(slices.len(), chunks.len());
        for (c, s) in chunks.iter().zip(slices) {
            let first = start[c.start] as usize;
            assert_eq!(s.len(), start[c.end] as usize - first);
            assert!(
                s.iter()
                    .enumerate()
                    .all(|(k, st)| st.0 == (first + k) as Real)
            );
        }
    }

    #[test]
    fn a_state_without_data_costs_nothing() {
        let (p, list) = pile();
        let mut store = ContactStore::<()>::default();
        store.sync(&p, &list);
        assert_eq!(store.states().len(), list.pairs());
        assert!(store.keys.is_empty());
        assert_eq!(std::mem::size_of::<()>(), 0);
    }
}
