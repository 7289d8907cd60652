//! All forces on the particles (docs/model.md §4):
//! `F_i = F_contact + F_wall + F_tension − b v_i` (cohesion and friction
//! slot in beside these). This module holds the hot loop of the engine.

pub mod contact;
pub mod contacts;
pub mod friction;
pub mod history;
pub mod law;
pub mod pairs;
pub mod tangential;
pub mod tension;
pub mod wall;

use crate::math::Real;
use crate::neighbor::VerletList;
use crate::parallel::{self, Acc};
use crate::particles::Particles;
use crate::solver::Finish;
use contact::NormalForce;
use history::{ContactState, PairHistory};
pub use law::{Cohesion, ContactLaw, WallFriction};
use law::{PairLaw, WithPairLaw};
use tension::{ClampPlacement, TensionModel};

/// Everything that produces a force, for one height.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ForceField {
    /// Particle–particle contact law (its adhesion slot holds the
    /// cohesion, §4.9).
    pub contact: ContactLaw,
    /// Particle–bar contact law (its tangential slot holds the bar
    /// friction, §4.10).
    pub wall: ContactLaw,
    /// Tension sharing between filaments.
    pub tension: TensionModel,
    /// Clamp position for this height.
    pub clamp: ClampPlacement,
    /// Virtual damping b (force −b v), kg/s.
    pub virtual_damping: Real,
    /// What the contacts remember, kept by particle ids
    /// ([`history::ContactStore`]); carried from stage to stage by whoever
    /// builds the fields.
    #[serde(skip)]
    pub history: PairHistory,
    /// ΔL of the strain model, carried between evaluations (warm start).
    #[serde(skip)]
    pub extension: Real,
    /// Every particle's two clamp points coincide (set by whoever assigns
    /// the clamps, see [`tension::clamps_symmetric`]): the tension needs one
    /// square root per particle instead of two, with the same bits.
    #[serde(skip)]
    pub symmetric_clamps: bool,
    /// Buffers of the strain model's update.
    #[serde(skip)]
    strain_scratch: tension::StrainScratch,
    /// The bar's speed along the tow's axis z under the tow, m/s (the
    /// sliding protocol, docs/friction.md; 0: the bar stands still).
    pub slide_speed: Real,
    /// The integrator's current time step (the sliding bar's displacement
    /// per evaluation), s.
    pub time_step: Real,
    /// Per-chunk pair-force buffers of the parallel loop.
    #[serde(skip)]
    local: Vec<Buffers>,
    /// The same with the turn, for the frictional loop.
    #[serde(skip)]
    local_turn: Vec<friction::TurnBuffers>,
}

/// How the per-particle pass finds the tension's direction: the two
/// clamp points ([`tension::force_towards`]), one point for both clamps
/// ([`tension::force_towards_one`]), or the directions the strain model's
/// update stored at the same positions (the same bits as the first two).
const PULL_TWO_POINTS: u8 = 0;
const PULL_ONE_POINT: u8 = 1;
const PULL_STORED: u8 = 2;

/// Scalar results of one force evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceTotals {
    /// Elastic energy Σ ½ k δ² of contacts and bar, J.
    pub potential: Real,
}

/// The mechanical energy of the conservative forces (docs/model.md §6), J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Σ ½ k δ² of particle contacts and the bar.
    pub elastic: Real,
    /// −s F_a Σ δ over particle contacts (≤ 0).
    pub cohesion: Real,
    /// The tension's potential ([`TensionModel::potential`]).
    pub tension: Real,
}

impl Energy {
    /// Total potential energy: elastic + cohesion + tension, J (docs/model.md §4.11).
    pub fn potential(&self) -> Real {
        self.elastic + self.cohesion + self.tension
    }
}

impl ForceField {
    /// A force field of particle contact law `contact`, bar law `wall`, tension
    /// model `tension`, clamp placement `clamp` and virtual damping b =
    /// `virtual_damping`, kg/s.
    pub fn new(
        contact: ContactLaw,
        wall: ContactLaw,
        tension: TensionModel,
        clamp: ClampPlacement,
        virtual_damping: Real,
    ) -> Self {
        Self {
            contact,
            wall,
            tension,
            clamp,
            virtual_damping,
            history: PairHistory::default(),
            extension: Real::NAN,
            symmetric_clamps: false,
            strain_scratch: Default::default(),
            slide_speed: 0.0,
            time_step: 0.0,
            local: Vec::new(),
            local_turn: Vec::new(),
        }
    }

    /// The conservative part only (no dashpots, no virtual damping): what a
    /// static relaxer (FIRE) minimises. Friction and cohesion stay.
    pub fn without_dissipation(&self) -> Self {
        Self {
            contact: self.contact.without_damping(),
            wall: self.wall.without_damping(),
            virtual_damping: 0.0,
            ..self.clone()
        }
    }

    /// The same field with the bar and particle contacts `factor` times
    /// softer (restitution kept): FIRE's soft first stage.
    pub fn with_softer_contacts(&self, factor: Real) -> Self {
        Self {
            contact: self.contact.softer(factor),
            wall: self.wall.softer(factor),
            ..self.clone()
        }
    }

    /// Take the filaments' cross-sections (strain model) from these radii
    /// (id order) instead of the particles' contact radii, or again from
    /// the particles (`None`): FIRE pads the contact radii in its matched
    /// soft stage without changing the tow.
    pub fn set_filament_radii(&mut self, by_id: Option<Vec<Real>>) {
        self.strain_scratch.filament_radii = by_id;
    }

    /// Update the tensions for the current positions (strain model).
    pub fn update_tension(&mut self, p: &mut Particles) {
        self.tension.update(
            p,
            &self.clamp,
            &mut self.extension,
            &mut self.strain_scratch,
        );
    }

    /// Evaluate all forces into `p.fx`, `p.fy` (and the turns' into
    /// `p.fturn` for a frictional field). `list` must be up to date.
    pub fn compute(&mut self, p: &mut Particles, list: &VerletList) -> ForceTotals {
        if self.turns() {
            return self
                .compute_turning_then::<_, 3>(p, list, |_, _, _, _| [0.0; 4], true)
                .0;
        }
        self.compute_then(p, list, |_, _, _, _| [0.0; 4]).0
    }

    /// Evaluate all forces, then call `finish(&[fx, fy], &mut [vx, vy],
    /// 1/m, m)` on every particle with its final force (an integrator's
    /// kick, a relaxer's sums) and combine what it returns
    /// ([`parallel::combine`]: three sums and a maximum).
    ///
    /// The hot loop of the engine. Two parallel passes over fixed chunks:
    /// the pair loop into per-chunk buffers, then per particle the sum of
    /// the buffers (in chunk order: bit-identical for any thread count),
    /// the bar, tension, damping and friction, and `finish`. A frictional
    /// field ([`ForceField::turns`]) evaluates with the turns, which
    /// `finish` does not see.
    pub fn compute_then<F>(
        &mut self,
        p: &mut Particles,
        list: &VerletList,
        finish: F,
    ) -> (ForceTotals, Acc)
    where
        F: Finish<2>,
    {
        if self.turns() {
            return self.compute_turning_then::<_, 3>(p, list, in_plane(&finish), true);
        }
        self.evaluate(p, list, finish, true)
    }

    /// [`ForceField::compute_then`] without the elastic energy (a relaxer
    /// that does not need it, FIRE, saves its sum over the contacts): the
    /// same forces, the same bits. Returns `finish`'s accumulators.
    pub fn compute_forces_then<F>(&mut self, p: &mut Particles, list: &VerletList, finish: F) -> Acc
    where
        F: Finish<2>,
    {
        if self.turns() {
            return self
                .compute_turning_then::<_, 3>(p, list, in_plane(&finish), false)
                .1;
        }
        self.evaluate(p, list, finish, false).1
    }

    /// [`ForceField::compute_then`] for a model of `D` degrees of freedom
    /// per disk: the frictionless pass for `D` = 2, the frictional one
    /// ([`ForceField::compute_turning_then`]) for `D` = 3.
    pub fn compute_dofs_then<F, const D: usize>(
        &mut self,
        p: &mut Particles,
        list: &VerletList,
        finish: F,
        energy: bool,
    ) -> (ForceTotals, Acc)
    where
        F: Finish<D>,
    {
        if D == 3 {
            self.compute_turning_then::<F, D>(p, list, finish, energy)
        } else {
            self.evaluate::<F, D>(p, list, finish, energy)
        }
    }

    fn evaluate<F, const D: usize>(
        &mut self,
        p: &mut Particles,
        list: &VerletList,
        finish: F,
        energy: bool,
    ) -> (ForceTotals, Acc)
    where
        F: Finish<D>,
    {
        assert_eq!(
            D, 2,
            "a frictionless tow has two degrees of freedom per disk"
        );
        assert!(!self.turns(), "a frictional field turns the disks");
        self.begin_evaluation(p, list);
        self.local
            .resize_with(list.chunks().len(), Default::default);
        let pair_energy = self.contact.with_pair_law(PairPass {
            p,
            list,
            local: &mut self.local,
            history: &mut self.history,
            energy,
        });
        let (mut fx, mut fy) = (std::mem::take(&mut p.fx), std::mem::take(&mut p.fy));
        let (mut vx, mut vy) = (std::mem::take(&mut p.vx), std::mem::take(&mut p.vy));
        let mut tension = std::mem::take(&mut p.tension);
        let arrays = [
            &mut fx[..],
            &mut fy[..],
            &mut vx[..],
            &mut vy[..],
            &mut tension[..],
        ];
        // The loop-invariant choices become constants of the loop.
        let pull = self.pull();
        let w = self.wall.normal_law();
        let parts = if self.wall.wall_friction().is_some() {
            self.particle_pass_pulling::<_, _, true, D>(pull, &w, p, list, arrays, &finish)
        } else {
            self.particle_pass_pulling::<_, _, false, D>(pull, &w, p, list, arrays, &finish)
        };
        (p.fx, p.fy, p.vx, p.vy, p.tension) = (fx, fy, vx, vy, tension);
        totals(pair_energy, &parts)
    }

    /// What every force evaluation starts with: the list checked against
    /// the particles, and the strain model's update (the tensions
    /// themselves come in the per-particle pass).
    fn begin_evaluation(&mut self, p: &mut Particles, list: &VerletList) {
        assert_eq!(
            list.start().len(),
            p.len() + 1,
            "neighbour list is out of date"
        );
        if self.tension.is_dynamic() {
            self.tension.prepare(
                p,
                &self.clamp,
                &mut self.extension,
                &mut self.strain_scratch,
            );
        }
    }

    /// How the per-particle pass finds the tension's direction (`PULL_*`):
    /// the directions the strain model's update has just stored, one
    /// clamp point, or two.
    fn pull(&self) -> u8 {
        if self.tension.is_dynamic() {
            PULL_STORED
        } else if self.symmetric_clamps {
            PULL_ONE_POINT
        } else {
            PULL_TWO_POINTS
        }
    }

    /// [`Self::particle_pass`] with `pull` (one of `PULL_*`) made a constant.
    fn particle_pass_pulling<W: NormalForce, F, const FRICTION: bool, const D: usize>(
        &self,
        pull: u8,
        wall: &W,
        p: &Particles,
        list: &VerletList,
        arrays: [&mut [Real]; 5],
        finish: &F,
    ) -> parallel::Parts<(Real, Acc)>
    where
        F: Finish<D>,
    {
        match pull {
            PULL_STORED => {
                self.particle_pass::<_, _, PULL_STORED, FRICTION, D>(wall, p, list, arrays, finish)
            }
            PULL_ONE_POINT => self
                .particle_pass::<_, _, PULL_ONE_POINT, FRICTION, D>(wall, p, list, arrays, finish),
            _ => self
                .particle_pass::<_, _, PULL_TWO_POINTS, FRICTION, D>(wall, p, list, arrays, finish),
        }
    }

    /// Per particle: reduce the pair buffers, add bar, tension, damping and
    /// friction, store the force and call `finish`. Returns per chunk the
    /// bar's elastic energy and `finish`'s accumulators.
    /// `PULL`: how the tension's direction is found (`PULL_*`);
    /// `FRICTION`: bar friction is on.
    fn particle_pass<W: NormalForce, F, const PULL: u8, const FRICTION: bool, const D: usize>(
        &self,
        wall: &W,
        p: &Particles,
        list: &VerletList,
        arrays: [&mut [Real]; 5],
        finish: &F,
    ) -> parallel::Parts<(Real, Acc)>
    where
        F: Finish<D>,
    {
        let chunks = list.chunks();
        let local = &self.local;
        let pulls = self.strain_scratch.pulls();
        let parts = self.strain_scratch.taut_parts();
        let extension = self.extension;
        let b = self.virtual_damping;
        let friction = self.wall.wall_friction().unwrap_or(WallFriction {
            coefficient: 0.0,
            time_step: 1.0,
        });
        parallel::for_chunks(chunks, arrays, |chunk, [fx, fy, vx, vy, tension]| {
            // The pair forces: this chunk's buffer, then the overflow of the
            // earlier chunks whose pairs reach into it, in chunk order.
            let me = chunks
                .iter()
                .position(|c| c.start == chunk.start)
                .unwrap_or(0);
            let len = chunk.len();
            fx.copy_from_slice(&local[me].0[..len]);
            fy.copy_from_slice(&local[me].1[..len]);
            for (c, (bx, by)) in chunks[..me].iter().zip(&local[..me]) {
                for k in chunk.start..c.reach.min(chunk.end) {
                    fx[k - chunk.start] += bx[k - c.start];
                    fy[k - chunk.start] += by[k - c.start];
                }
            }
            let mut energy = 0.0;
            let mut acc = [0.0; 4];
            // This chunk's slices of every array (no bounds checks below).
            let r = chunk.start..chunk.end;
            let (x, y, radius) = (&p.x[r.clone()], &p.y[r.clone()], &p.radius[r.clone()]);
            let (mass, inv_mass) = (&p.mass[r.clone()], &p.inv_mass[r.clone()]);
            let (clx, cly) = (&p.clamp_left_x[r.clone()], &p.clamp_left_y[r.clone()]);
            let (crx, cry) = (&p.clamp_right_x[r.clone()], &p.clamp_right_y[r.clone()]);
            let (pull_x, pull_y, strain, stiffness) = if PULL == PULL_STORED {
                (
                    &pulls.0[r.clone()],
                    &pulls.1[r.clone()],
                    &parts.0[r.clone()],
                    &parts.1[r],
                )
            } else {
                (&[][..], &[][..], &[][..], &[][..])
            };
            let (fx, fy, vx, vy, tension) = (
                &mut fx[..len],
                &mut fy[..len],
                &mut vx[..len],
                &mut vy[..len],
                &mut tension[..len],
            );
            for l in 0..len {
                let (mut fxk, mut fyk) = (fx[l], fy[l]);
                let mut normal = 0.0;
                if let Some((f, e)) = wall::bar_force(wall, y[l], vy[l], radius[l]) {
                    normal = f;
                    fyk += f;
                    energy += e;
                }
                let (tx, ty) = if PULL == PULL_STORED {
                    let t = tension::taut_tension(stiffness[l], strain[l], extension);
                    tension[l] = t;
                    (-t * pull_x[l], -t * pull_y[l])
                } else if PULL == PULL_ONE_POINT {
                    tension::force_towards_one(
                        &self.clamp,
                        x[l],
                        y[l],
                        tension[l],
                        (clx[l], cly[l]),
                    )
                } else {
                    tension::force_towards(
                        &self.clamp,
                        x[l],
                        y[l],
                        tension[l],
                        (clx[l], cly[l]),
                        (crx[l], cry[l]),
                    )
                };
                fxk += tx - b * vx[l];
                fyk += ty - b * vy[l];
                if FRICTION {
                    fxk -= friction.force(fxk, vx[l], mass[l], normal);
                }
                fx[l] = fxk;
                fy[l] = fyk;
                // D = 2 (asserted by the caller).
                let force: [Real; D] = std::array::from_fn(|c| [fxk, fyk][c]);
                let mut v: [Real; D] = std::array::from_fn(|c| [vx[l], vy[l]][c]);
                let done = finish(&force, &mut v, inv_mass[l], mass[l]);
                (vx[l], vy[l]) = (v[0], v[1]);
                acc = parallel::combine(acc, done);
            }
            (energy, acc)
        })
    }

    fn add_contacts(
        &self,
        p: &Particles,
        list: &VerletList,
        fx: &mut [Real],
        fy: &mut [Real],
        contacts: Option<&mut Vec<u32>>,
    ) -> Real {
        struct Add<'a> {
            p: &'a Particles,
            list: &'a VerletList,
            fx: &'a mut [Real],
            fy: &'a mut [Real],
            contacts: Option<&'a mut Vec<u32>>,
        }
        impl WithPairLaw for Add<'_> {
            type Output = Real;
            fn run<L: PairLaw>(self, law: &L) -> Real {
                add_contact_forces(law, self.p, self.list, self.fx, self.fy, self.contacts)
            }
        }
        self.contact.with_pair_law(Add {
            p,
            list,
            fx,
            fy,
            contacts,
        })
    }

    fn add_wall(&self, p: &Particles, fy: &mut [Real]) -> Real {
        wall::add_wall_forces(&self.wall.normal_law(), p, fy)
    }

    fn add_damping(&self, p: &Particles, fx: &mut [Real], fy: &mut [Real]) {
        if self.virtual_damping != 0.0 {
            let b = self.virtual_damping;
            for i in 0..p.len() {
                fx[i] -= b * p.vx[i];
                fy[i] -= b * p.vy[i];
            }
        }
    }

    /// Add the bar's friction to `fx`, which holds every other lateral force.
    fn add_friction(&self, p: &Particles, normal: &[Real], fx: &mut [Real]) {
        let Some(fr) = self.wall.wall_friction() else {
            return;
        };
        for i in 0..p.len() {
            fx[i] -= fr.force(fx[i], p.vx[i], p.mass[i], normal[i]);
        }
    }

    /// The potential energy of the current configuration, by kind (a serial
    /// pass; the divergence guard calls it every few hundred steps).
    /// `list` must be up to date.
    pub fn energy(&self, p: &Particles, list: &VerletList) -> Energy {
        let (contact, wall) = (self.contact.normal_law(), self.wall.normal_law());
        let attraction = self.contact.attraction();
        let mut e = Energy::default();
        pairs::for_each_listed(p, list, |pair| {
            let overlap = pair.overlap_hypot();
            if overlap > 0.0 {
                e.elastic += contact.energy(overlap);
                e.cohesion -= attraction * overlap;
            }
        });
        for i in 0..p.len() {
            if let Some((_, stored)) = wall::bar_force(&wall, p.y[i], 0.0, p.radius[i]) {
                e.elastic += stored;
            }
        }
        if self.turns() {
            e.elastic += self.friction_energy(p);
        }
        e.tension = self.tension.potential(
            p,
            &self.clamp,
            self.extension,
            self.strain_scratch.filament_radii.as_deref(),
        );
        e
    }

    /// Recompute the cohesion reference F_a (§4.3.5): the mean net normal
    /// force of the particle contacts whose contact point lies within three
    /// mean diameters of the packing's bottom centre (median x, on the bar).
    /// Returns the relative change (0 when there is no cohesion).
    ///
    /// The net force of a contact is its elastic force minus the attraction
    /// s·F_a itself, so F_a is taken as the self-consistent value
    /// F_a = ⟨kδ⟩ − s F_a, i.e. ⟨kδ⟩ / (1 + s). (Using the previous F_a on
    /// the right instead makes the refresh an iteration F ← ⟨kδ⟩ − s F that
    /// oscillates and grows for s > 1 before the packing can follow; at
    /// equilibrium both read the same mean net force.)
    pub fn refresh(&mut self, p: &Particles, list: &VerletList) -> Real {
        let law = self.contact.normal_law();
        let Some(cohesion) = self.contact.cohesion_mut() else {
            return 0.0;
        };
        let mut xs = p.x.clone();
        xs.sort_by(Real::total_cmp);
        let centre_x = xs[xs.len() / 2];
        let mean_a = p.radius.iter().sum::<Real>() / p.len() as Real;
        let reach2 = (6.0 * mean_a).powi(2);
        let (mut sum, mut count) = (0.0, 0usize);
        pairs::for_each_listed(p, list, |pair| {
            let i = pair.i;
            let r = pair.dx.hypot(pair.dy);
            let overlap = pair.reach - r;
            if overlap <= 0.0 {
                return;
            }
            // Contact point: on the line of centres, a_i − δ/2 from i.
            let t = (p.radius[i] - 0.5 * overlap) / r;
            let (cx, cy) = (p.x[i] - t * pair.dx, p.y[i] - t * pair.dy);
            if (cx - centre_x).powi(2) + cy * cy <= reach2 {
                sum += law.force(overlap, 0.0);
                count += 1;
            }
        });
        cohesion.refresh((count > 0).then(|| sum / count as Real))
    }

    /// Every particle–particle and particle–bar contact with its force
    /// vector, contact point and branch vectors, from the same laws as
    /// [`ForceField::compute`] (see [`contacts::enumerate`]). Call it on
    /// [`ForceField::without_dissipation`] for the static forces.
    /// Cohesion is part of each pair's force; bar friction is the bar
    /// contact's tangential force.
    pub fn contacts(&self, p: &Particles, list: &VerletList) -> Vec<contacts::Contact> {
        struct Enumerate<'a> {
            wall: contact::LinearSpringDashpot,
            p: &'a Particles,
            list: &'a VerletList,
        }
        impl WithPairLaw for Enumerate<'_> {
            type Output = Vec<contacts::Contact>;
            fn run<L: PairLaw>(self, law: &L) -> Self::Output {
                contacts::enumerate(law, &self.wall, self.p, self.list)
            }
        }
        let mut out = self.contact.with_pair_law(Enumerate {
            wall: self.wall.normal_law(),
            p,
            list,
        });
        if self.wall.wall_friction().is_some() {
            let b = self.breakdown(p, list);
            for c in out
                .iter_mut()
                .filter(|c| c.partner == contacts::Partner::Bar)
            {
                c.force.x = b.wall_x[c.i];
            }
        }
        if self.turns() {
            let lookup = friction::FrictionLookup::new(self);
            for c in &mut out {
                match c.partner {
                    contacts::Partner::Bar => c.force.x += self.static_bar_friction(p, c.i),
                    contacts::Partner::Particle { j, .. } => {
                        // n from j to i: −branch of i over its length.
                        let len = c.branch.x.hypot(c.branch.y);
                        let n = (-c.branch.x / len, -c.branch.y / len);
                        let (fx, fy) = self.static_pair_friction(&lookup, p, (c.i, j), n);
                        c.force.x += fx;
                        c.force.y += fy;
                    }
                }
            }
        }
        out
    }

    /// The forces split by origin, per particle (outputs, `towspread forces`).
    pub fn breakdown(&self, p: &Particles, list: &VerletList) -> ForceBreakdown {
        let n = p.len();
        let mut b = ForceBreakdown {
            contact_x: vec![0.0; n],
            contact_y: vec![0.0; n],
            wall_x: vec![0.0; n],
            wall_y: vec![0.0; n],
            tension_x: vec![0.0; n],
            tension_y: vec![0.0; n],
            damping_x: vec![0.0; n],
            damping_y: vec![0.0; n],
            contacts: vec![0; n],
        };
        self.add_contacts(
            p,
            list,
            &mut b.contact_x,
            &mut b.contact_y,
            Some(&mut b.contacts),
        );
        self.add_wall(p, &mut b.wall_y);
        if self.turns() {
            // The static Cundall–Strack forces of the stored stretches.
            let lookup = friction::FrictionLookup::new(self);
            pairs::for_each_touching(p, list, |pair, t| {
                let (fx, fy) =
                    self.static_pair_friction(&lookup, p, (pair.i, pair.j), (t.nx, t.ny));
                b.contact_x[pair.i] += fx;
                b.contact_y[pair.i] += fy;
                b.contact_x[pair.j] -= fx;
                b.contact_y[pair.j] -= fy;
            });
            for i in 0..n {
                if p.y[i] < p.radius[i] {
                    b.wall_x[i] += self.static_bar_friction(p, i);
                }
            }
        }
        tension::add_tension_forces(p, &self.clamp, &mut b.tension_x, &mut b.tension_y);
        self.add_damping(p, &mut b.damping_x, &mut b.damping_y);
        if self.wall.wall_friction().is_some() {
            let mut lateral: Vec<Real> = (0..n)
                .map(|i| b.contact_x[i] + b.tension_x[i] + b.damping_x[i])
                .collect();
            let before = lateral.clone();
            self.add_friction(p, &b.wall_y, &mut lateral);
            for i in 0..n {
                b.wall_x[i] = lateral[i] - before[i];
            }
        }
        for i in 0..n {
            if p.y[i] < p.radius[i] {
                b.contacts[i] += 1;
            }
        }
        b
    }
}

/// One chunk's pair-force buffers (x, y).
type Buffers = (Vec<Real>, Vec<Real>);

/// An evaluation's totals: the pair energy and the chunks' bar energies,
/// and the chunks' accumulators combined in chunk order.
fn totals(pair_energy: Real, parts: &parallel::Parts<(Real, Acc)>) -> (ForceTotals, Acc) {
    let wall_energy: Real = parts.iter().map(|(e, _)| e).sum();
    let acc = parts
        .iter()
        .fold([0.0; 4], |acc, (_, a)| parallel::combine(acc, *a));
    (
        ForceTotals {
            potential: pair_energy + wall_energy,
        },
        acc,
    )
}

/// A finish of the plane (x, y) called from the frictional pass, which
/// leaves the turn as it is.
fn in_plane<F: Finish<2>>(finish: &F) -> impl Finish<3> + '_ {
    move |f: &[Real; 3], v: &mut [Real; 3], inv_m: Real, m: Real| {
        let mut plane = [v[0], v[1]];
        let done = finish(&[f[0], f[1]], &mut plane, inv_m, m);
        (v[0], v[1]) = (plane[0], plane[1]);
        done
    }
}

/// The pair loop over every chunk into its buffer, each chunk with its
/// slice of the contacts' states; returns the elastic energy (0 unless
/// `energy`).
struct PairPass<'a> {
    p: &'a Particles,
    list: &'a VerletList,
    local: &'a mut [Buffers],
    history: &'a mut PairHistory,
    energy: bool,
}

impl WithPairLaw for PairPass<'_> {
    type Output = Real;

    fn run<L: PairLaw>(self, law: &L) -> Real {
        let Self {
            p,
            list,
            local,
            history,
            energy,
        } = self;
        let store = L::State::store_in(history);
        store.sync(p, list);
        let states = store.chunk_states_mut(list);
        let chunks = list.chunks();
        let start = list.start();
        let run =
            |((c, buffers), states): ((&crate::parallel::Chunk, &mut Buffers), &mut [L::State])| {
                let (bx, by) = buffers;
                bx.clear();
                bx.resize(c.reach - c.start, 0.0);
                by.clear();
                by.resize(c.reach - c.start, 0.0);
                let rows = Rows {
                    chunk: Some(c),
                    states,
                    first_slot: start[c.start] as usize,
                };
                if energy {
                    pair_rows::<L, true>(law, p, list, rows, bx, by, None)
                } else {
                    pair_rows::<L, false>(law, p, list, rows, bx, by, None)
                }
            };
        let energies =
            crate::parallel::map_items(chunks.iter().zip(local.iter_mut()).zip(states), run);
        energies.iter().sum()
    }
}

/// Per-particle forces by origin, N. `contacts` counts particle and bar contacts.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceBreakdown {
    /// Particle contact forces x.
    pub contact_x: Vec<Real>,
    /// Particle contact forces y.
    pub contact_y: Vec<Real>,
    /// Bar forces x (friction).
    pub wall_x: Vec<Real>,
    /// Bar forces y (normal reaction).
    pub wall_y: Vec<Real>,
    /// Tension forces x.
    pub tension_x: Vec<Real>,
    /// Tension forces y.
    pub tension_y: Vec<Real>,
    /// Virtual damping forces −b v_x.
    pub damping_x: Vec<Real>,
    /// Virtual damping forces −b v_y.
    pub damping_y: Vec<Real>,
    /// Particle and bar contacts of each particle.
    pub contacts: Vec<u32>,
}

impl ForceBreakdown {
    /// Net force on particle `i`, summed over the origins, N.
    pub fn total(&self, i: usize) -> (Real, Real) {
        (
            self.contact_x[i] + self.wall_x[i] + self.tension_x[i] + self.damping_x[i],
            self.contact_y[i] + self.wall_y[i] + self.tension_y[i] + self.damping_y[i],
        )
    }
}

/// The pair loop over the half Verlet list: normal contact forces, applied
/// equal and opposite (Newton's third law holds exactly). Returns the
/// elastic energy. `contacts`, when given, counts contacts per particle.
/// Every contact starts from its law's default state (a law with memory
/// sees each contact as new; the force loop keeps the real ones).
pub fn add_contact_forces<L: PairLaw>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    fx: &mut [Real],
    fy: &mut [Real],
    contacts: Option<&mut Vec<u32>>,
) -> Real {
    let n = p.len();
    assert_eq!(list.start().len(), n + 1, "neighbour list is out of date");
    let mut states = vec![L::State::default(); list.pairs()];
    let rows = Rows {
        chunk: None,
        states: &mut states,
        first_slot: 0,
    };
    pair_rows::<L, true>(
        law,
        p,
        list,
        rows,
        fx,
        fy,
        contacts.map(|c| c.as_mut_slice()),
    )
}

/// The rows a pair loop walks: one of the list's chunks, or every
/// particle (`None`), with the states of their pairs' slots (`states[k]`
/// is slot `first_slot + k`).
struct Rows<'a, 'c, S> {
    chunk: Option<&'c crate::parallel::Chunk>,
    states: &'a mut [S],
    first_slot: usize,
}

/// The pair kernel over the rows of `chunk` (one of `list`'s chunks;
/// forces added to its buffers `fx`, `fy` at index `particle −
/// chunk.start`) or of every particle (`None`: the whole arrays); the
/// elastic energy summed when `ENERGY` (else 0).
#[inline(always)]
fn pair_rows<L: PairLaw, const ENERGY: bool>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    rows: Rows<'_, '_, L::State>,
    fx: &mut [Real],
    fy: &mut [Real],
    contacts: Option<&mut [u32]>,
) -> Real {
    let n = p.len();
    let Rows {
        chunk,
        states,
        first_slot,
    } = rows;
    // Rows, buffer offset, and one past the largest neighbour they list.
    let (rows, offset, reach) = match chunk {
        Some(c) => {
            assert!(
                list.chunks().iter().any(|k| std::ptr::eq(k, c)),
                "a chunk of this list"
            );
            (c.start..c.end, c.start, c.reach)
        }
        None => (0..n, 0, n),
    };
    let kernel = PairKernel::<L, true, ENERGY> {
        law,
        vx: &p.vx[..n],
        vy: &p.vy[..n],
        offset,
        fx,
        fy,
        contacts: &mut [],
        states,
        first_slot,
        vi: (0.0, 0.0),
        fi: (0.0, 0.0),
        energy: 0.0,
    };
    match contacts {
        Some(c) => pair_kernel(
            PairKernel {
                contacts: c,
                ..kernel
            },
            p,
            list,
            rows,
            reach,
        ),
        None => pair_kernel(kernel.counting::<false>(), p, list, rows, reach),
    }
}

/// The kernel itself, a [`pairs::PairVisitor`] without bounds checks on
/// the buffers: every neighbour of `rows` is below `reach` (a chunk's
/// reach, computed from its rows when the list was built, or N), which
/// the buffers must cover, and every slot of the rows has its state:
/// checked once here instead of at every access.
#[inline(always)]
fn pair_kernel<L: PairLaw, const COUNT: bool, const ENERGY: bool>(
    mut kernel: PairKernel<'_, L, COUNT, ENERGY>,
    p: &Particles,
    list: &VerletList,
    rows: std::ops::Range<usize>,
    reach: usize,
) -> Real {
    let n = p.len();
    let offset = kernel.offset;
    assert!(list.start().len() == n + 1 && rows.end <= n && rows.start >= offset);
    assert!(reach >= rows.end);
    assert!(reach <= n && reach - offset <= kernel.fx.len() && reach - offset <= kernel.fy.len());
    assert!(!COUNT || reach - offset <= kernel.contacts.len());
    let slots = list.start()[rows.start] as usize..list.start()[rows.end] as usize;
    assert!(
        slots.start == kernel.first_slot && slots.len() == kernel.states.len(),
        "the states of the rows' slots"
    );
    pairs::visit_pairs(p, list, rows, 0.0, &mut kernel);
    kernel.energy
}

/// The pair forces of [`pair_kernel`]: per row the velocity of i and the
/// force on it accumulated, each pair's force added equal and opposite.
struct PairKernel<'a, L: PairLaw, const COUNT: bool, const ENERGY: bool> {
    law: &'a L,
    vx: &'a [Real],
    vy: &'a [Real],
    offset: usize,
    fx: &'a mut [Real],
    fy: &'a mut [Real],
    contacts: &'a mut [u32],
    /// The states of the rows' slots, from slot `first_slot` on.
    states: &'a mut [L::State],
    first_slot: usize,
    /// Velocity of the row's particle.
    vi: (Real, Real),
    /// Force on the row's particle so far.
    fi: (Real, Real),
    energy: Real,
}

impl<'a, L: PairLaw, const COUNT: bool, const ENERGY: bool> PairKernel<'a, L, COUNT, ENERGY> {
    /// The same kernel with contact counting `C`.
    fn counting<const C: bool>(self) -> PairKernel<'a, L, C, ENERGY> {
        PairKernel {
            law: self.law,
            vx: self.vx,
            vy: self.vy,
            offset: self.offset,
            fx: self.fx,
            fy: self.fy,
            contacts: self.contacts,
            states: self.states,
            first_slot: self.first_slot,
            vi: self.vi,
            fi: self.fi,
            energy: self.energy,
        }
    }
}

impl<L: PairLaw, const COUNT: bool, const ENERGY: bool> pairs::PairVisitor
    for PairKernel<'_, L, COUNT, ENERGY>
{
    #[inline(always)]
    fn begin_row(&mut self, i: usize) {
        // SAFETY: i < n (a row of the walk), the velocity slices have n entries.
        unsafe {
            self.vi = (*self.vx.get_unchecked(i), *self.vy.get_unchecked(i));
        }
        self.fi = (0.0, 0.0);
    }

    #[inline(always)]
    fn pair(&mut self, pair: &pairs::Pair) {
        if !pair.touching() {
            return;
        }
        let (i, j) = (pair.i, pair.j);
        let t = pair.touch();
        // SAFETY: j < reach ≤ n and j − offset, i − offset < reach − offset
        // ≤ the buffer lengths; slot − first_slot < the states' length
        // (asserted in `pair_kernel`).
        unsafe {
            let approach = -((self.vi.0 - *self.vx.get_unchecked(j)) * t.nx
                + (self.vi.1 - *self.vy.get_unchecked(j)) * t.ny);
            let state = self.states.get_unchecked_mut(pair.slot - self.first_slot);
            let f = self.law.pair_force(t.overlap, approach, state);
            let (cx, cy) = (f * t.nx, f * t.ny);
            self.fi.0 += cx;
            self.fi.1 += cy;
            *self.fx.get_unchecked_mut(j - self.offset) -= cx;
            *self.fy.get_unchecked_mut(j - self.offset) -= cy;
            if ENERGY {
                self.energy += self.law.energy(t.overlap);
            }
            if COUNT {
                *self.contacts.get_unchecked_mut(i - self.offset) += 1;
                *self.contacts.get_unchecked_mut(j - self.offset) += 1;
            }
        }
    }

    #[inline(always)]
    fn end_row(&mut self, i: usize) {
        // SAFETY: as in `pair`.
        unsafe {
            *self.fx.get_unchecked_mut(i - self.offset) += self.fi.0;
            *self.fy.get_unchecked_mut(i - self.offset) += self.fi.1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::contact::LinearSpringDashpot;
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn jammed(n: usize) -> Particles {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let side = (n as Real).sqrt() * 1.7;
        let x = (0..n).map(|_| rng.random_range(0.0..side)).collect();
        let y = (0..n).map(|_| rng.random_range(0.0..side)).collect();
        let r = (0..n).map(|_| rng.random_range(0.9..1.1)).collect();
        let mut p = Particles::new(x, y, r, vec![1.0; n]);
        for i in 0..n {
            p.vx[i] = rng.random_range(-1.0..1.0);
            p.vy[i] = rng.random_range(-1.0..1.0);
        }
        p
    }

    /// A law that remembers: a spring that counts, per contact, the
    /// evaluations it has been touching (and forgets when it opens).
    #[derive(Clone, Copy)]
    struct Aging(LinearSpringDashpot);

    impl NormalForce for Aging {
        fn force(&self, overlap: Real, approach_speed: Real) -> Real {
            self.0.force(overlap, approach_speed)
        }
        fn energy(&self, overlap: Real) -> Real {
            self.0.energy(overlap)
        }
    }

    impl PairLaw for Aging {
        type State = u32;
        fn pair_force(&self, overlap: Real, approach: Real, age: &mut u32) -> Real {
            *age += 1;
            self.force(overlap, approach)
        }
    }

    /// The force loop keeps every contact's state by particle ids: through
    /// the parallel chunks, through re-sorting rebuilds and for any thread
    /// count; a pair that never touches keeps the default.
    #[test]
    fn the_force_loop_keeps_each_contacts_state() {
        let law = Aging(LinearSpringDashpot {
            stiffness: 1e4,
            damping: 0.0,
        });
        let ages = |threads: usize, rebuild_every: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut p = jammed(5000);
                let mut list = VerletList::new(0.2);
                list.rebuild(&mut p);
                assert!(list.chunks().len() > 1, "several chunks");
                let mut history = PairHistory::default();
                let mut local = Vec::new();
                for step in 0..7 {
                    if step % rebuild_every == 0 {
                        // Shift the pile so that the cell sort permutes it.
                        for x in &mut p.x {
                            *x = -*x;
                        }
                        list.rebuild(&mut p);
                    }
                    local.resize_with(list.chunks().len(), Default::default);
                    PairPass {
                        p: &p,
                        list: &list,
                        local: &mut local,
                        history: &mut history,
                        energy: false,
                    }
                    .run(&law);
                }
                // Each touching pair's age by ids.
                let mut by_ids = std::collections::BTreeMap::new();
                let mut slot = 0;
                for i in 0..p.len() {
                    for &j in list.row(i) {
                        let (a, b) = (p.id[i], p.id[j as usize]);
                        by_ids.insert((a.min(b), a.max(b)), history.age.states()[slot]);
                        slot += 1;
                    }
                }
                by_ids
            })
        };
        let reference = ages(1, 100);
        let touching = reference.values().filter(|&&a| a == 7).count();
        assert!(
            touching > 1000,
            "{touching} contacts touched at all 7 evaluations"
        );
        assert!(reference.values().all(|&a| a == 7 || a == 0));
        assert_eq!(ages(2, 100), reference);
        assert_eq!(ages(1, 1), reference, "rebuilt before every evaluation");
        assert_eq!(ages(2, 3), reference);
    }

    #[test]
    fn contact_forces_obey_newtons_third_law() {
        let mut p = jammed(400);
        let mut list = VerletList::new(0.2);
        list.rebuild(&mut p);
        let law = LinearSpringDashpot {
            stiffness: 1e4,
            damping: 3.0,
        };
        let mut fx = vec![0.0; p.len()];
        let mut fy = vec![0.0; p.len()];
        let mut contacts = vec![0; p.len()];
        add_contact_forces(&law, &p, &list, &mut fx, &mut fy, Some(&mut contacts));
        let total: u32 = contacts.iter().sum();
        assert!(total > 200, "the configuration has many contacts ({total})");
        let scale: Real = fx.iter().map(|f| f.abs()).sum();
        let (sx, sy): (Real, Real) = (fx.iter().sum(), fy.iter().sum());
        assert!(
            sx.abs() < 1e-13 * scale && sy.abs() < 1e-13 * scale,
            "Σ F = ({sx}, {sy}) vs scale {scale}"
        );
        // Pair by pair: two disks alone give equal and opposite forces.
        let mut q = Particles::new(
            vec![0.0, 1.9],
            vec![0.0, 0.3],
            vec![1.0, 1.0],
            vec![1.0, 2.0],
        );
        q.vx = vec![0.3, -0.1];
        let mut l2 = VerletList::new(0.1);
        l2.rebuild(&mut q);
        let mut fx = vec![0.0; 2];
        let mut fy = vec![0.0; 2];
        add_contact_forces(&law, &q, &l2, &mut fx, &mut fy, None);
        assert!(fx[0] != 0.0 && fy[0] != 0.0);
        assert_eq!(fx[0], -fx[1]);
        assert_eq!(fy[0], -fy[1]);
    }
}
