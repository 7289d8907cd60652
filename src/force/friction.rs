//! The frictional force pass (docs/friction.md): the engine's hot loop
//! when the disks turn. Beside the normal forces of [`super::ForceField`]'s
//! frictionless pass, every particle contact carries a Cundall–Strack
//! tangential force and, where the case asks for it, a rolling
//! resistance; the bar contact carries both too, its tangential
//! displacement with a component along the tow's axis z when the bar
//! slides under the tow (the sliding protocol).
//!
//! The turn of a disk is the third degree of freedom u = a θ / √2 with the
//! disk's own mass ([`crate::particles::Particles::turn`]). In it every
//! formula loses the radius: a contact point moves by √2 u̇ through the
//! turn, and a tangential force F_t on the disk (torque −a F_t) is the
//! generalised force −√2 F_t on u.
//!
//! A contact slips by its slip speed times the step just taken: both
//! relaxers evaluate the forces with the velocity of the drift that led
//! there (velocity Verlet's half-step velocity, FIRE's mixed one), so this
//! is the contact points' relative displacement over the step (FIRE's
//! step back after an uphill step is not taken off the stretch).

use super::history::ContactState;
use super::law::{PairLaw, WithPairLaw};
use super::pairs::{self, Pair, PairVisitor};
use super::tangential::{CundallStrack, Stretch};
use super::{ForceField, ForceTotals, PULL_ONE_POINT, PULL_STORED, tension, wall};
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::parallel::{self, Acc};
use crate::particles::Particles;
use crate::solver::Finish;

/// √2: a turn u moves the contact point by √2 u.
const SQRT2: Real = std::f64::consts::SQRT_2;

/// One chunk's pair-force buffers (x, y, turn).
pub(super) type TurnBuffers = (Vec<Real>, Vec<Real>, Vec<Real>);

impl ForceField {
    /// Whether this field makes the disks turn (a Cundall–Strack or
    /// rolling slot in the particle or the bar law): its runs relax three
    /// degrees of freedom per disk and evaluate with
    /// [`ForceField::compute_turning_then`].
    pub fn turns(&self) -> bool {
        self.contact.turns() || self.wall.turns()
    }

    /// The frictional force evaluation: all forces and generalised turn
    /// forces into `p.fx`, `p.fy`, `p.fturn`, then `finish(&[fx, fy, fu],
    /// &mut [vx, vy, vu], 1/m, m)` on every particle (`D` = 3), as
    /// [`ForceField::compute_then`] does for the frictionless field; the
    /// elastic energy (normal and tangential springs) when `energy`.
    /// Bit-identical for any thread count.
    pub fn compute_turning_then<F, const D: usize>(
        &mut self,
        p: &mut Particles,
        list: &VerletList,
        finish: F,
        energy: bool,
    ) -> (ForceTotals, Acc)
    where
        F: Finish<D>,
    {
        assert_eq!(D, 3, "a turning tow has three degrees of freedom per disk");
        self.begin_evaluation(p, list);
        let chunks = list.chunks().len();
        self.local_turn.resize_with(chunks, Default::default);
        let tangential = self.contact.friction().unwrap_or(CundallStrack::NONE);
        let rolling = self.contact.rolling_resistance();
        let pair_energy = self.contact.with_pair_law(FrictionPass {
            p,
            list,
            local: &mut self.local_turn,
            store: Stretch::store_in(&mut self.history),
            attraction: self.contact.attraction(),
            tangential,
            rolling,
            step: self.time_step,
            energy,
        });
        let bar = BarFriction {
            tangential: self.wall.friction().unwrap_or(CundallStrack::NONE),
            rolling: self.wall.rolling_resistance(),
            slide: self.slide_speed,
            step: self.time_step,
        };
        let parts = match self.pull() {
            PULL_STORED => self.turning_particle_pass::<F, D, PULL_STORED>(p, list, &bar, &finish),
            PULL_ONE_POINT => {
                self.turning_particle_pass::<F, D, PULL_ONE_POINT>(p, list, &bar, &finish)
            }
            _ => self
                .turning_particle_pass::<F, D, { super::PULL_TWO_POINTS }>(p, list, &bar, &finish),
        };
        super::totals(pair_energy, &parts)
    }

    /// Per particle: the pair buffers reduced in chunk order, the bar's
    /// normal, tangential and rolling forces, the tension, the virtual
    /// damping (of x, y and the turn); the forces stored and `finish`
    /// called. Returns per chunk the bar's elastic energy and
    /// `finish`'s accumulators.
    fn turning_particle_pass<F, const D: usize, const PULL: u8>(
        &self,
        p: &mut Particles,
        list: &VerletList,
        bar: &BarFriction,
        finish: &F,
    ) -> parallel::Parts<(Real, Acc)>
    where
        F: Finish<D>,
    {
        let chunks = list.chunks();
        let local = &self.local_turn;
        let pulls = self.strain_scratch.pulls();
        let parts = self.strain_scratch.taut_parts();
        let extension = self.extension;
        let b = self.virtual_damping;
        let wall = self.wall.normal_law();
        let Particles {
            x,
            y,
            vx,
            vy,
            fx,
            fy,
            radius,
            mass,
            inv_mass,
            tension,
            clamp_left_x,
            clamp_left_y,
            clamp_right_x,
            clamp_right_y,
            vturn,
            fturn,
            bar_slide,
            bar_slide_z,
            bar_roll,
            ..
        } = p;
        let (x, y, radius) = (&x[..], &y[..], &radius[..]);
        let arrays = [
            &mut fx[..],
            &mut fy[..],
            &mut fturn[..],
            &mut vx[..],
            &mut vy[..],
            &mut vturn[..],
            &mut tension[..],
            &mut bar_slide[..],
            &mut bar_slide_z[..],
            &mut bar_roll[..],
        ];
        parallel::for_chunks(chunks, arrays, |chunk, arrays| {
            let me = chunks
                .iter()
                .position(|c| c.start == chunk.start)
                .unwrap_or(0);
            let len = chunk.len();
            let [fx, fy, fu, vx, vy, vu, tension, slide, slide_z, roll] =
                arrays.map(|a| &mut a[..len]);
            fx.copy_from_slice(&local[me].0[..len]);
            fy.copy_from_slice(&local[me].1[..len]);
            fu.copy_from_slice(&local[me].2[..len]);
            for (c, (bx, by, bu)) in chunks[..me].iter().zip(&local[..me]) {
                for k in chunk.start..c.reach.min(chunk.end) {
                    fx[k - chunk.start] += bx[k - c.start];
                    fy[k - chunk.start] += by[k - c.start];
                    fu[k - chunk.start] += bu[k - c.start];
                }
            }
            let mut energy = 0.0;
            let mut acc = [0.0; 4];
            let r = chunk.start..chunk.end;
            let (x, y, a) = (&x[r.clone()], &y[r.clone()], &radius[r.clone()]);
            let (mass, inv_mass) = (&mass[r.clone()], &inv_mass[r.clone()]);
            for l in 0..len {
                let k = chunk.start + l;
                let (mut fxk, mut fyk, mut fuk) = (fx[l], fy[l], fu[l]);
                match wall::bar_force(&wall, y[l], vy[l], a[l]) {
                    Some((normal, e)) => {
                        fyk += normal;
                        energy += e;
                        let state = [&mut slide[l], &mut slide_z[l], &mut roll[l]];
                        let (tx, tu, stored) = bar.force(state, [vx[l], vu[l]], normal);
                        fxk += tx;
                        fuk += tu;
                        energy += stored;
                    }
                    None => (slide[l], slide_z[l], roll[l]) = (0.0, 0.0, 0.0),
                }
                let (tx, ty) = match PULL {
                    PULL_STORED => {
                        let t = tension::taut_tension(parts.1[k], parts.0[k], extension);
                        tension[l] = t;
                        (-t * pulls.0[k], -t * pulls.1[k])
                    }
                    PULL_ONE_POINT => tension::force_towards_one(
                        &self.clamp,
                        x[l],
                        y[l],
                        tension[l],
                        (clamp_left_x[k], clamp_left_y[k]),
                    ),
                    _ => tension::force_towards(
                        &self.clamp,
                        x[l],
                        y[l],
                        tension[l],
                        (clamp_left_x[k], clamp_left_y[k]),
                        (clamp_right_x[k], clamp_right_y[k]),
                    ),
                };
                fxk += tx - b * vx[l];
                fyk += ty - b * vy[l];
                // The virtual damping acts on the turn too: a disk that
                // touches nothing would otherwise spin for ever.
                fuk -= b * vu[l];
                (fx[l], fy[l], fu[l]) = (fxk, fyk, fuk);
                let force: [Real; D] = std::array::from_fn(|c| [fxk, fyk, fuk][c]);
                let mut v: [Real; D] = std::array::from_fn(|c| [vx[l], vy[l], vu[l]][c]);
                let done = finish(&force, &mut v, inv_mass[l], mass[l]);
                (vx[l], vy[l], vu[l]) = (v[0], v[1], v[2]);
                acc = parallel::combine(acc, done);
            }
            (energy, acc)
        })
    }

    /// The springs' energy of the frictional contacts: ½ k_t ξ² and ½ k_r
    /// ξ_r² of every particle contact and every bar contact (the bar's
    /// z-stretch left out: the sliding bar drives it, not the tow), J.
    pub fn friction_energy(&self, p: &Particles) -> Real {
        let mut e = 0.0;
        if self.contact.turns() {
            let t = self.contact.friction().unwrap_or(CundallStrack::NONE);
            let r = self
                .contact
                .rolling_resistance()
                .unwrap_or(CundallStrack::NONE);
            for s in self.history.stretch().states() {
                e += t.energy(s.slide) + r.energy(s.roll);
            }
        }
        if self.wall.turns() {
            let t = self.wall.friction().unwrap_or(CundallStrack::NONE);
            let r = self
                .wall
                .rolling_resistance()
                .unwrap_or(CundallStrack::NONE);
            for i in 0..p.len() {
                e += t.energy(p.bar_slide[i]) + r.energy(p.bar_roll[i]);
            }
        }
        e
    }

    /// The static tangential force of a touching pair (i, j) with normal
    /// n from j to i, on i: −k_t ξ along t = (−n_y, n_x), ξ the pair's
    /// stored stretch (within the Coulomb limit by construction; no
    /// dashpot); `by_ids` from [`FrictionLookup::new`].
    pub fn static_pair_friction(
        &self,
        lookup: &FrictionLookup,
        p: &Particles,
        (i, j): (usize, usize),
        (nx, ny): (Real, Real),
    ) -> (Real, Real) {
        let Some(t) = self.contact.friction() else {
            return (0.0, 0.0);
        };
        let s = super::history::ContactStore::lookup(&lookup.0, p.id[i], p.id[j]);
        let f = -t.stiffness * s.slide;
        (-f * ny, f * nx)
    }

    /// The static lateral force of the bar on particle `i` (touching it):
    /// −k_t ξ along t = (−1, 0), i.e. +k_t ξ along x.
    pub fn static_bar_friction(&self, p: &Particles, i: usize) -> Real {
        self.wall
            .friction()
            .map_or(0.0, |w| w.stiffness * p.bar_slide[i])
    }
}

/// The stored stretches by pair ids, for the static forces of the outputs.
pub struct FrictionLookup(std::collections::HashMap<(u32, u32), Stretch>);

impl FrictionLookup {
    /// The stretches of `field`'s contacts.
    pub fn new(field: &ForceField) -> Self {
        Self(field.history.stretch().by_ids())
    }
}

/// The bar contact's friction for one evaluation.
struct BarFriction {
    tangential: CundallStrack,
    rolling: Option<CundallStrack>,
    /// The bar's speed along z under the tow, m/s (0: static).
    slide: Real,
    /// The step just taken, s.
    step: Real,
}

impl BarFriction {
    /// The bar's tangential and rolling force on a disk touching it with
    /// normal force `normal`, moving at (v_x, u̇): (F_x, F_u, stored
    /// energy). The bar's normal is (0, 1), its tangent t = (−1, 0); the
    /// contact point slips along t at −v_x − √2 u̇ and along z at −(the
    /// bar's speed).
    #[inline(always)]
    fn force(
        &self,
        [slide, slide_z, roll]: [&mut Real; 3],
        [vx, vu]: [Real; 2],
        normal: Real,
    ) -> (Real, Real, Real) {
        let speed = -vx - SQRT2 * vu;
        let law = &self.tangential;
        let ft = if self.slide == 0.0 {
            law.force(slide, speed * self.step, speed, normal).force
        } else {
            let mut xi = [*slide, *slide_z];
            let along = [speed, -self.slide];
            let moved = along.map(|v| v * self.step);
            let (f, _) = law.force_vec(&mut xi, &moved, &along, normal);
            (*slide, *slide_z) = (xi[0], xi[1]);
            f[0]
        };
        let mut energy = law.energy(*slide);
        // Along t = (−1, 0) on the disk; its torque −a F_t is −√2 F_t on u.
        let (fx, mut fu) = (-ft, -SQRT2 * ft);
        if let Some(r) = &self.rolling {
            // a_eff = a: the rolling speed a ω = √2 u̇ and the torque a F_r.
            let rolling = SQRT2 * vu;
            let fr = r.force(roll, rolling * self.step, rolling, normal).force;
            fu += SQRT2 * fr;
            energy += r.energy(*roll);
        }
        (fx, fu, energy)
    }
}

/// The frictional pair loop over every chunk into its buffers, each chunk
/// with its slice of the contacts' stretches; returns the elastic energy
/// (normal and tangential springs; 0 unless `energy`).
struct FrictionPass<'a> {
    p: &'a Particles,
    list: &'a VerletList,
    local: &'a mut [TurnBuffers],
    store: &'a mut super::history::ContactStore<Stretch>,
    /// The attraction s F_a (the Coulomb limit uses the repulsive part).
    attraction: Real,
    tangential: CundallStrack,
    rolling: Option<CundallStrack>,
    /// The step just taken, s.
    step: Real,
    energy: bool,
}

impl WithPairLaw for FrictionPass<'_> {
    type Output = Real;

    fn run<L: PairLaw>(self, law: &L) -> Real {
        let Self {
            p,
            list,
            local,
            store,
            attraction,
            tangential,
            rolling,
            step,
            energy,
        } = self;
        store.sync(p, list);
        let states = store.chunk_states_mut(list);
        let start = list.start();
        let run =
            |((c, buffers), states): ((&parallel::Chunk, &mut TurnBuffers), &mut [Stretch])| {
                let (bx, by, bu) = buffers;
                for b in [&mut *bx, &mut *by, &mut *bu] {
                    b.clear();
                    b.resize(c.reach - c.start, 0.0);
                }
                let mut kernel = FrictionKernel {
                    law,
                    attraction,
                    tangential,
                    rolling: rolling.unwrap_or(CundallStrack::NONE),
                    step,
                    p,
                    offset: c.start,
                    fx: bx,
                    fy: by,
                    fu: bu,
                    states,
                    first_slot: start[c.start] as usize,
                    row: Row::default(),
                    energy: 0.0,
                };
                assert!(c.reach <= p.len() && kernel.fx.len() >= c.reach - c.start);
                match (rolling.is_some(), energy) {
                    (true, true) => kernel.walk::<true, true>(list, c),
                    (true, false) => kernel.walk::<true, false>(list, c),
                    (false, true) => kernel.walk::<false, true>(list, c),
                    (false, false) => kernel.walk::<false, false>(list, c),
                }
            };
        let energies =
            parallel::map_items(list.chunks().iter().zip(local.iter_mut()).zip(states), run);
        energies.iter().sum()
    }
}

/// The row particle's velocity and accumulated forces.
#[derive(Clone, Copy, Default)]
struct Row {
    /// (v_x, v_y, u̇).
    speed: [Real; 3],
    /// Force (x, y, turn) on the row's particle so far.
    force: [Real; 3],
}

/// The frictional pair kernel of one chunk (see [`FrictionPass`]).
struct FrictionKernel<'a, L> {
    law: &'a L,
    attraction: Real,
    tangential: CundallStrack,
    rolling: CundallStrack,
    /// The step just taken, s.
    step: Real,
    p: &'a Particles,
    offset: usize,
    fx: &'a mut [Real],
    fy: &'a mut [Real],
    fu: &'a mut [Real],
    states: &'a mut [Stretch],
    first_slot: usize,
    row: Row,
    energy: Real,
}

impl<L: PairLaw> FrictionKernel<'_, L> {
    /// Walk the chunk's rows (every listed pair: a pair that stopped
    /// touching forgets its stretch).
    fn walk<const ROLL: bool, const ENERGY: bool>(
        &mut self,
        list: &VerletList,
        c: &parallel::Chunk,
    ) -> Real {
        let slots = list.start()[c.start] as usize..list.start()[c.end] as usize;
        assert!(slots.start == self.first_slot && slots.len() == self.states.len());
        // What the unchecked accesses below rely on: every array of the N
        // particles, every neighbour of the rows below the chunk's reach,
        // which the buffers cover.
        let p = self.p;
        let n = p.len();
        assert!(
            [&p.vx, &p.vy, &p.vturn, &p.radius]
                .iter()
                .all(|a| a.len() == n)
        );
        assert!(c.end <= c.reach && c.reach <= n && c.start == self.offset);
        assert!(
            [&self.fx, &self.fy, &self.fu]
                .iter()
                .all(|b| b.len() >= c.reach - c.start)
        );
        let mut visitor = Visit::<'_, '_, L, ROLL, ENERGY>(self);
        pairs::visit_pairs(
            visitor.0.p,
            list,
            c.start..c.end,
            Real::INFINITY,
            &mut visitor,
        );
        self.energy
    }

    /// The velocity (v_x, v_y, u̇) of particle `i`.
    ///
    /// # Safety
    /// `i` < N (asserted for every array's length in [`Self::walk`]).
    #[inline(always)]
    unsafe fn speed(&self, i: usize) -> [Real; 3] {
        let p = self.p;
        // SAFETY: the caller's i < N, the length of every array.
        unsafe {
            [
                *p.vx.get_unchecked(i),
                *p.vy.get_unchecked(i),
                *p.vturn.get_unchecked(i),
            ]
        }
    }
}

/// [`FrictionKernel`] as a pair visitor with its rolling and energy
/// choices made constants.
struct Visit<'k, 'a, L, const ROLL: bool, const ENERGY: bool>(&'k mut FrictionKernel<'a, L>);

impl<L: PairLaw, const ROLL: bool, const ENERGY: bool> PairVisitor
    for Visit<'_, '_, L, ROLL, ENERGY>
{
    #[inline(always)]
    fn begin_row(&mut self, i: usize) {
        let k = &mut *self.0;
        // SAFETY: i is a row of the chunk, < N.
        k.row = Row {
            speed: unsafe { k.speed(i) },
            force: [0.0; 3],
        };
    }

    #[inline(always)]
    fn pair(&mut self, pair: &Pair) {
        let k = &mut *self.0;
        let slot = pair.slot - k.first_slot;
        // SAFETY (every unchecked access below): the slot is one of the
        // rows' (asserted in `walk`: the states cover them), j < reach ≤ N
        // and j − offset < reach − offset ≤ the buffers' length.
        if !pair.touching() {
            unsafe { *k.states.get_unchecked_mut(slot) = Stretch::default() };
            return;
        }
        let (i, j) = (pair.i, pair.j);
        let t = pair.touch();
        let speed_j = unsafe { k.speed(j) };
        let state = unsafe { k.states.get_unchecked_mut(slot) };
        let si = k.row.speed;
        // Along n: the approach speed; along t = (−n_y, n_x): the slip
        // speed of i's contact point relative to j's, and its slip over
        // the step (docs/friction.md).
        let dv = [si[0] - speed_j[0], si[1] - speed_j[1]];
        let approach = -(dv[0] * t.nx + dv[1] * t.ny);
        let slip_speed = -dv[0] * t.ny + dv[1] * t.nx - SQRT2 * (si[2] + speed_j[2]);
        let slip = slip_speed * k.step;
        let f_n = k.law.force(t.overlap, approach);
        let repulsion = f_n + k.attraction;
        let f_t = k
            .tangential
            .force(&mut state.slide, slip, slip_speed, repulsion)
            .force;
        let (cx, cy) = (f_n * t.nx - f_t * t.ny, f_n * t.ny + f_t * t.nx);
        // Torques −a_i F_t and −a_j F_t: −√2 F_t on both turns.
        let mut ui = -SQRT2 * f_t;
        let mut uj = -SQRT2 * f_t;
        if ENERGY {
            k.energy += k.law.energy(t.overlap) + k.tangential.energy(state.slide);
        }
        if ROLL {
            // a_eff (θ_i − θ_j) with θ = √2 u / a.
            let (ai, aj) = unsafe { (*k.p.radius.get_unchecked(i), *k.p.radius.get_unchecked(j)) };
            let a_eff = ai * aj / (ai + aj);
            let (ci, cj) = (SQRT2 * a_eff / ai, SQRT2 * a_eff / aj);
            let rolling = ci * si[2] - cj * speed_j[2];
            let f_r = k
                .rolling
                .force(&mut state.roll, rolling * k.step, rolling, repulsion)
                .force;
            // Torques a_eff F_r on i and −a_eff F_r on j.
            ui += ci * f_r;
            uj -= cj * f_r;
            if ENERGY {
                k.energy += k.rolling.energy(state.roll);
            }
        }
        k.row.force[0] += cx;
        k.row.force[1] += cy;
        k.row.force[2] += ui;
        let o = j - k.offset;
        unsafe {
            *k.fx.get_unchecked_mut(o) -= cx;
            *k.fy.get_unchecked_mut(o) -= cy;
            *k.fu.get_unchecked_mut(o) += uj;
        }
    }

    #[inline(always)]
    fn end_row(&mut self, i: usize) {
        let k = &mut *self.0;
        let o = i - k.offset;
        k.fx[o] += k.row.force[0];
        k.fy[o] += k.row.force[1];
        k.fu[o] += k.row.force[2];
    }
}
