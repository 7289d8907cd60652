//! A persistent team of helper threads for the engine's per-step parallel
//! regions (docs/performance.md).
//!
//! A rayon fork–join costs a few microseconds when the other worker has to
//! be woken or has yielded its core to another process; a step at
//! N = 3000 is ~35 µs of work per thread and has three such regions. The
//! team's helpers instead spin on one atomic word for a short while after
//! each region (then park), so handing a region over costs well under a
//! microsecond while the steps follow each other.
//!
//! Work is claimed, not assigned: the leader publishes `(epoch, count)` in
//! one word, and every thread of the team (the leader is number 0) takes
//! first the item of its own number, then any other still free, each by a
//! compare-and-swap of that item's epoch. A helper that is late, parked or
//! descheduled simply finds every item taken — the leader does them itself
//! — so the team can never deadlock, and which thread ran an item never
//! changes a result (each item writes only its own chunk's data). Trying
//! one's own item first keeps a chunk on the same core from region to
//! region (its arrays stay in that core's cache). A helper still holding
//! an old epoch cannot take an item of a newer one: every item it could
//! try was taken in its epoch already.
//!
//! The team is off unless [`enable`]d (the CLI turns it on for single
//! runs and `bench`, not for sweeps, whose cases already keep the cores
//! busy); one region at a time uses it, others fall back to rayon.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock, TryLockError};
use std::thread::Thread;
use std::time::Instant;

/// Spin iterations (`spin_loop` hints, ~10 ns each) before a helper parks.
const SPIN_BEFORE_PARK: u32 = 20_000;

/// The largest number of items one region may have.
pub const MAX_ITEMS: usize = 256;

static ENABLED: AtomicBool = AtomicBool::new(false);
static TEAM: OnceLock<Team> = OnceLock::new();

/// The team's clocks (see [`Timing`]): off unless [`clock`] switched them on.
static CLOCKS: AtomicBool = AtomicBool::new(false);
/// The clocks' counters: the leader's (regions timed; its own items:
/// count, ns; its wait for the helpers, ns; the regions' wall time, ns)
/// and the helpers' (items: count, ns) on separate cache lines, so that
/// counting does not move a line between the cores between regions.
#[repr(align(128))]
struct Counters<const K: usize>([AtomicU64; K]);
static LEADER: Counters<5> = Counters([const { AtomicU64::new(0) }; 5]);
static HELPERS: Counters<2> = Counters([const { AtomicU64::new(0) }; 2]);
const REGIONS: usize = 0;
const LEADER_ITEMS: usize = 1;
const LEADER_NS: usize = 2;
const WAIT_NS: usize = 3;
const REGION_NS: usize = 4;
const HELPER_ITEMS: usize = 0;
const HELPER_NS: usize = 1;

/// Where the team's regions spend their time, summed over the regions run
/// while the clocks were on (docs/performance.md: the two-thread loss).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Regions run on the team.
    pub regions: u64,
    /// Items the leader ran, and its time in them, s.
    pub leader_items: u64,
    /// The leader's time in its items, s.
    pub leader_seconds: f64,
    /// The leader's wait, after its last item, for the helpers to finish
    /// theirs, s: what a region loses to its slowest thread.
    pub wait_seconds: f64,
    /// Wall time of the regions, from publishing to the last item done, s.
    pub region_seconds: f64,
    /// Items the helpers ran, and their time in them, s.
    pub helper_items: u64,
    /// The helpers' time in their items, s.
    pub helper_seconds: f64,
}

impl Timing {
    /// A helper's mean time per item over the leader's (1 when the cores
    /// run alike and the items hold equal work, as the engine's chunks do).
    pub fn helper_slowdown(&self) -> f64 {
        if self.helper_items == 0 || self.leader_items == 0 || self.leader_seconds == 0.0 {
            return f64::NAN;
        }
        (self.helper_seconds / self.helper_items as f64)
            / (self.leader_seconds / self.leader_items as f64)
    }
}

/// Switch the team's clocks on (from zero) or off; returns what they
/// measured until now. They read the time twice per item and per region,
/// so a benchmark times its steps with them off.
pub fn clock(on: bool) -> Timing {
    let leader = |k: usize| LEADER.0[k].load(Ordering::Relaxed);
    let helpers = |k: usize| HELPERS.0[k].load(Ordering::Relaxed);
    let timing = Timing {
        regions: leader(REGIONS),
        leader_items: leader(LEADER_ITEMS),
        leader_seconds: leader(LEADER_NS) as f64 * 1e-9,
        wait_seconds: leader(WAIT_NS) as f64 * 1e-9,
        region_seconds: leader(REGION_NS) as f64 * 1e-9,
        helper_items: helpers(HELPER_ITEMS),
        helper_seconds: helpers(HELPER_NS) as f64 * 1e-9,
    };
    if on {
        for t in LEADER.0.iter().chain(&HELPERS.0) {
            t.store(0, Ordering::Relaxed);
        }
    }
    CLOCKS.store(on, Ordering::SeqCst);
    timing
}

fn add_time(counter: &AtomicU64, since: Instant, until: Instant) {
    counter.fetch_add((until - since).as_nanos() as u64, Ordering::Relaxed);
}

/// Use the team for the parallel regions from now on, or stop using it.
/// The team is created on the first call with `on`, with `helpers` helper
/// threads; later calls only switch it on and off.
pub fn enable(on: bool, helpers: usize) {
    if on && helpers > 0 {
        TEAM.get_or_init(|| Team::new(helpers));
    }
    ENABLED.store(on && helpers > 0, Ordering::SeqCst);
}

/// Whether [`run`] would use the team now.
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Relaxed) && TEAM.get().is_some()
}

/// Run `f(0..count)` on the team, or return false without running anything
/// when the team is off or busy with another region.
pub fn run(count: usize, f: &(dyn Fn(usize) + Sync)) -> bool {
    if !enabled() || count > MAX_ITEMS {
        return false;
    }
    let Some(team) = TEAM.get() else {
        return false;
    };
    let panicked = {
        let mut epoch = match team.leader.try_lock() {
            Ok(guard) => guard,
            Err(TryLockError::WouldBlock) => return false,
            Err(TryLockError::Poisoned(e)) => e.into_inner(),
        };
        *epoch += 1;
        team.lead(*epoch, count, f)
    };
    // Re-raised once the team is free again.
    if panicked {
        panic!("a parallel region panicked");
    }
    true
}

/// The job of one region, on the leader's stack while the region runs.
struct Job<'a> {
    f: &'a (dyn Fn(usize) + Sync),
}

struct Shared {
    /// `epoch << 16 | count`: the published region.
    published: AtomicU64,
    /// Per item: the last epoch in which it was taken.
    taken: Vec<AtomicU64>,
    /// The current region's [`Job`] (valid while an item of it is claimed
    /// and not yet done; left dangling after a region, when no item of it
    /// can be claimed any more).
    job: AtomicPtr<()>,
    /// Items of the current region finished.
    done: AtomicUsize,
    /// An item panicked on a helper.
    panicked: AtomicBool,
    /// Per helper: parked (or about to park) and needing an unpark.
    sleeping: Vec<AtomicBool>,
}

struct Team {
    shared: &'static Shared,
    helpers: Vec<Thread>,
    /// Held by the leader of a region; the last epoch started.
    leader: Mutex<u64>,
}

fn unpack(word: u64) -> (u64, usize) {
    (word >> 16, (word & 0xffff) as usize)
}

impl Shared {
    /// Take item `i` for `epoch` unless it is taken already.
    fn take(&self, i: usize, epoch: u64) -> bool {
        let t = &self.taken[i];
        let mut seen = t.load(Ordering::Acquire);
        while seen < epoch {
            match t.compare_exchange_weak(seen, epoch, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return true,
                Err(now) => seen = now,
            }
        }
        false
    }

    /// Thread `me` of the team runs what it can take of region `epoch`
    /// (`count` items): its own item first, then the others in turn (a
    /// panic in an item sets `panicked`).
    /// Returns the number of items it ran.
    fn work(&self, epoch: u64, count: usize, me: usize) -> u64 {
        let clocks = me > 0 && CLOCKS.load(Ordering::Relaxed);
        let mut ran = 0;
        for j in 0..count {
            let i = (me + j) % count;
            if !self.take(i, epoch) {
                continue;
            }
            // SAFETY: item `i` of `epoch` is taken by this thread and not
            // yet done, so the leader of `epoch` is still waiting in `lead`
            // and its `Job` (published before the epoch, read after our
            // acquiring CAS, which follows our acquiring read of the epoch)
            // is alive.
            let job = unsafe { &*(self.job.load(Ordering::Acquire) as *const Job<'_>) };
            let start = clocks.then(Instant::now);
            if catch_unwind(AssertUnwindSafe(|| (job.f)(i))).is_err() {
                // Before `done`: the leader reads the flag once all are done.
                self.panicked.store(true, Ordering::Release);
            }
            if let Some(start) = start {
                add_time(&HELPERS.0[HELPER_NS], start, Instant::now());
                HELPERS.0[HELPER_ITEMS].fetch_add(1, Ordering::Relaxed);
            }
            ran += 1;
            self.done.fetch_add(1, Ordering::AcqRel);
        }
        ran
    }
}

impl Team {
    fn new(helpers: usize) -> Self {
        let shared: &'static Shared = Box::leak(Box::new(Shared {
            published: AtomicU64::new(0),
            taken: (0..MAX_ITEMS).map(|_| AtomicU64::new(0)).collect(),
            job: AtomicPtr::new(std::ptr::null_mut()),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            sleeping: (0..helpers).map(|_| AtomicBool::new(false)).collect(),
        }));
        let helpers = (0..helpers)
            .map(|k| {
                std::thread::Builder::new()
                    .name(format!("towspread-team-{k}"))
                    .spawn(move || helper(shared, k))
                    .expect("spawn a team thread")
                    .thread()
                    .clone()
            })
            .collect();
        Self {
            shared,
            helpers,
            leader: Mutex::new(0),
        }
    }

    /// Run region `epoch`; true if an item panicked.
    fn lead(&self, epoch: u64, count: usize, f: &(dyn Fn(usize) + Sync)) -> bool {
        let s = self.shared;
        let published = CLOCKS.load(Ordering::Relaxed).then(Instant::now);
        let job = Job { f };
        s.job
            .store(&job as *const Job<'_> as *mut (), Ordering::Release);
        s.done.store(0, Ordering::Release);
        s.published
            .store(epoch << 16 | count as u64, Ordering::SeqCst);
        for (k, t) in self.helpers.iter().enumerate() {
            if s.sleeping[k].swap(false, Ordering::SeqCst) {
                t.unpark();
            }
        }
        let own = published.map(|_| Instant::now());
        let ran = s.work(epoch, count, 0);
        let own_done = published.map(|_| Instant::now());
        while s.done.load(Ordering::Acquire) < count {
            std::hint::spin_loop();
        }
        if let (Some(published), Some(own), Some(own_done)) = (published, own, own_done) {
            let all_done = Instant::now();
            add_time(&LEADER.0[LEADER_NS], own, own_done);
            add_time(&LEADER.0[WAIT_NS], own_done, all_done);
            add_time(&LEADER.0[REGION_NS], published, all_done);
            LEADER.0[LEADER_ITEMS].fetch_add(ran, Ordering::Relaxed);
            LEADER.0[REGIONS].fetch_add(1, Ordering::Relaxed);
        }
        // The job pointer is left as it is: no helper can take an item of
        // this epoch any more (all are done), so none reads it again; a
        // store here (and a read-modify-write of `panicked` where a read
        // does) would wait for the helper's copy of their cache line on
        // the way to the next region (~190 cycles a region, measured).
        s.panicked.load(Ordering::Acquire) && s.panicked.swap(false, Ordering::AcqRel)
    }
}

/// A helper: wait for a new epoch (spin, then park), work on it, repeat.
fn helper(s: &'static Shared, k: usize) {
    let mut seen = 0u64;
    loop {
        let mut spins = 0u32;
        let (epoch, count) = loop {
            let (e, count) = unpack(s.published.load(Ordering::Acquire));
            if e != seen {
                break (e, count);
            }
            if spins < SPIN_BEFORE_PARK {
                spins += 1;
                std::hint::spin_loop();
                continue;
            }
            // Park: say so, look once more (the leader publishes, then
            // reads the flag; both sequentially consistent), then sleep.
            s.sleeping[k].store(true, Ordering::SeqCst);
            let (e, count) = unpack(s.published.load(Ordering::SeqCst));
            if e != seen {
                s.sleeping[k].store(false, Ordering::SeqCst);
                break (e, count);
            }
            std::thread::park();
            s.sleeping[k].store(false, Ordering::SeqCst);
            spins = 0;
        };
        seen = epoch;
        s.work(epoch, count, k + 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    /// Every item runs exactly once per region, over many regions in a
    /// row, whichever thread takes it.
    #[test]
    fn every_item_runs_once() {
        enable(true, 1);
        let hits: Vec<AtomicUsize> = (0..8).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..2000 {
            let f = |i: usize| {
                hits[i].fetch_add(1, Ordering::Relaxed);
            };
            // Another test may hold the team for a while: wait for it.
            while !run(8, &f) {
                std::thread::yield_now();
            }
        }
        assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 2000));
    }

    /// The clocks account for every region and item they saw: the items'
    /// time, wherever they ran, covers the work put in them, and a region
    /// lasts at least as long as the leader's items and wait.
    #[test]
    fn the_clocks_account_for_the_work_of_every_region() {
        enable(true, 1);
        let spin = std::time::Duration::from_micros(200);
        let f = |i: usize| {
            if i == 1 {
                let t = Instant::now();
                while t.elapsed() < spin {
                    std::hint::spin_loop();
                }
            }
        };
        clock(true);
        let mut ran = 0u64;
        while ran < 50 {
            if run(2, &f) {
                ran += 1;
            } else {
                std::thread::yield_now();
            }
        }
        let t = clock(false);
        // Other tests may share the team (and its clocks) meanwhile, so
        // every check is a bound.
        assert!(t.regions >= 50, "{t:?}");
        assert!(t.leader_items + t.helper_items >= 100, "{t:?}");
        assert!(
            t.leader_seconds + t.helper_seconds >= 50.0 * spin.as_secs_f64(),
            "{t:?}"
        );
        assert!(
            t.region_seconds >= t.leader_seconds + t.wait_seconds,
            "{t:?}"
        );
        assert!(t.wait_seconds >= 0.0 && t.region_seconds < 10.0, "{t:?}");
        let even = Timing {
            leader_items: 4,
            leader_seconds: 2.0,
            helper_items: 2,
            helper_seconds: 1.5,
            ..Timing::default()
        };
        assert_eq!(even.helper_slowdown(), 1.5);
        assert!(Timing::default().helper_slowdown().is_nan());
    }

    /// A panic in an item, on whichever thread, reaches the leader once the
    /// region is over, and the team works on afterwards.
    #[test]
    fn a_panicking_item_panics_the_leader_and_leaves_the_team_usable() {
        enable(true, 1);
        let mut panicked = 0;
        for _ in 0..200 {
            let f = |i: usize| {
                if i == 1 {
                    panic!("item 1");
                }
            };
            // Another test may hold the team for a while (`run` returns
            // false then, having run nothing): wait for it, so that every
            // round runs a region.
            loop {
                match std::panic::catch_unwind(|| run(2, &f)) {
                    Err(_) => {
                        panicked += 1;
                        break;
                    }
                    Ok(ran) => {
                        assert!(!ran, "a region that ran the panicking item returned");
                        std::thread::yield_now();
                    }
                }
            }
        }
        assert_eq!(
            panicked, 200,
            "every region with the panicking item panicked"
        );
        let count = AtomicUsize::new(0);
        let f = |_: usize| {
            count.fetch_add(1, Ordering::Relaxed);
        };
        while !run(4, &f) {}
        assert_eq!(count.load(Ordering::Relaxed), 4);
    }
}
