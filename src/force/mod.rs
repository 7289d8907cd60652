//! All forces on the particles (docs/model.md §4):
//! `F_i = F_contact + F_wall + F_tension − b v_i` (cohesion and friction
//! slot in beside these). This module holds the hot loop of the engine.

pub mod contact;
pub mod contacts;
pub mod history;
pub mod pairs;
pub mod tension;
pub mod wall;

use crate::math::Real;
use crate::neighbor::VerletList;
use crate::parallel::{self, Acc};
use crate::particles::Particles;
use crate::solver::Finish;
use contact::{NormalForce, NormalLaw};
use tension::{ClampPlacement, TensionModel};

/// Everything that produces a force, for one height.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ForceField {
    /// Particle–particle normal law.
    pub contact: NormalLaw,
    /// Particle–bar normal law.
    pub wall: NormalLaw,
    /// Tension sharing between filaments.
    pub tension: TensionModel,
    /// Clamp position for this height.
    pub clamp: ClampPlacement,
    /// Virtual damping b (force −b v), kg/s.
    pub virtual_damping: Real,
    /// Cohesion between touching particles (§4.3.5).
    pub cohesion: Cohesion,
    /// Coulomb friction on bar contacts (§4.3.6), if any.
    pub wall_friction: Option<WallFriction>,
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
    /// Per-chunk pair-force buffers of the parallel loop.
    #[serde(skip)]
    local: Vec<(Vec<Real>, Vec<Real>)>,
}

/// How the per-particle pass finds the tension's direction: the two
/// clamp points ([`tension::force_towards`]), one point for both clamps
/// ([`tension::force_towards_one`]), or the directions the strain model's
/// update stored at the same positions (the same bits as the first two).
const PULL_TWO_POINTS: u8 = 0;
const PULL_ONE_POINT: u8 = 1;
const PULL_STORED: u8 = 2;

/// Cohesion (eq. 4.21): touching particles attract with `s · F_a` along −n,
/// F_a the mean contact force near the packing's bottom centre, refreshed
/// periodically and zero at the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Cohesion {
    /// s.
    pub factor: Real,
    /// F_a, N (the last refresh).
    pub reference_force: Real,
}

impl Cohesion {
    /// The attraction s · F_a, N.
    pub fn attraction(&self) -> Real {
        self.factor * self.reference_force
    }
}

/// Coulomb friction of the bar on touching particles: opposes the lateral
/// motion and force, at most μ N. The friction force is
/// `−clip(F_x + (m/Δt) v_x, ±μ N)`: it cancels the other lateral forces and
/// stops the particle within one step when it can, and slides it with μ N
/// when it cannot (so it holds a resting particle and stops a sliding one).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct WallFriction {
    /// μ.
    pub coefficient: Real,
    /// Δt of the integrator, s.
    pub time_step: Real,
}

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

/// A normal law with a constant attraction while in contact (cohesion).
#[derive(Clone, Copy, Debug)]
struct Cohesive<L> {
    law: L,
    attraction: Real,
}

impl<L: NormalForce> NormalForce for Cohesive<L> {
    #[inline(always)]
    fn force(&self, overlap: Real, approach_speed: Real) -> Real {
        self.law.force(overlap, approach_speed) - self.attraction
    }
    /// The elastic energy only (the stopping ratio stays positive).
    #[inline(always)]
    fn energy(&self, overlap: Real) -> Real {
        self.law.energy(overlap)
    }
}

impl ForceField {
    /// A force field of particle contact law `contact`, bar law `wall`, tension
    /// model `tension`, clamp placement `clamp` and virtual damping b =
    /// `virtual_damping`, kg/s.
    pub fn new(
        contact: NormalLaw,
        wall: NormalLaw,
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
            cohesion: Cohesion::default(),
            wall_friction: None,
            extension: Real::NAN,
            symmetric_clamps: false,
            strain_scratch: Default::default(),
            local: Vec::new(),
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

    /// Evaluate all forces into `p.fx`, `p.fy`. `list` must be up to date.
    pub fn compute(&mut self, p: &mut Particles, list: &VerletList) -> ForceTotals {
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
    /// the bar, tension, damping and friction, and `finish`.
    pub fn compute_then<F>(
        &mut self,
        p: &mut Particles,
        list: &VerletList,
        finish: F,
    ) -> (ForceTotals, Acc)
    where
        F: Finish<2>,
    {
        self.evaluate(p, list, finish, true)
    }

    /// [`ForceField::compute_then`] without the elastic energy (a relaxer
    /// that does not need it, FIRE, saves its sum over the contacts): the
    /// same forces, the same bits. Returns `finish`'s accumulators.
    pub fn compute_forces_then<F>(&mut self, p: &mut Particles, list: &VerletList, finish: F) -> Acc
    where
        F: Finish<2>,
    {
        self.evaluate(p, list, finish, false).1
    }

    fn evaluate<F>(
        &mut self,
        p: &mut Particles,
        list: &VerletList,
        finish: F,
        energy: bool,
    ) -> (ForceTotals, Acc)
    where
        F: Finish<2>,
    {
        assert_eq!(
            list.start().len(),
            p.len() + 1,
            "neighbour list is out of date"
        );
        if self.tension.is_dynamic() {
            // The tensions themselves come in the per-particle pass.
            self.tension.prepare(
                p,
                &self.clamp,
                &mut self.extension,
                &mut self.strain_scratch,
            );
        }
        let chunks = list.chunks();
        self.local.resize_with(chunks.len(), Default::default);
        let attraction = self.cohesion.attraction();
        let local = &mut self.local;
        let pair_energy = match self.contact {
            // Without a dashpot the loop need not compute approach speeds.
            NormalLaw::LinearSpringDashpot(law) if law.damping == 0.0 => {
                let spring = contact::LinearSpring {
                    stiffness: law.stiffness,
                };
                pair_pass_with(&spring, attraction, p, list, local, energy)
            }
            NormalLaw::LinearSpringDashpot(law) => {
                pair_pass_with(&law, attraction, p, list, local, energy)
            }
        };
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
        // The loop-invariant choices become constants of the loop. The
        // strain model's update has just stored the clamp directions.
        let pull = if self.tension.is_dynamic() {
            PULL_STORED
        } else if self.symmetric_clamps {
            PULL_ONE_POINT
        } else {
            PULL_TWO_POINTS
        };
        let NormalLaw::LinearSpringDashpot(w) = self.wall;
        let parts = if self.wall_friction.is_some() {
            self.particle_pass_pulling::<_, _, true>(pull, &w, p, list, arrays, &finish)
        } else {
            self.particle_pass_pulling::<_, _, false>(pull, &w, p, list, arrays, &finish)
        };
        (p.fx, p.fy, p.vx, p.vy, p.tension) = (fx, fy, vx, vy, tension);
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

    /// [`Self::particle_pass`] with `pull` (one of `PULL_*`) made a constant.
    fn particle_pass_pulling<W: NormalForce, F, const FRICTION: bool>(
        &self,
        pull: u8,
        wall: &W,
        p: &Particles,
        list: &VerletList,
        arrays: [&mut [Real]; 5],
        finish: &F,
    ) -> parallel::Parts<(Real, Acc)>
    where
        F: Finish<2>,
    {
        match pull {
            PULL_STORED => {
                self.particle_pass::<_, _, PULL_STORED, FRICTION>(wall, p, list, arrays, finish)
            }
            PULL_ONE_POINT => {
                self.particle_pass::<_, _, PULL_ONE_POINT, FRICTION>(wall, p, list, arrays, finish)
            }
            _ => {
                self.particle_pass::<_, _, PULL_TWO_POINTS, FRICTION>(wall, p, list, arrays, finish)
            }
        }
    }

    /// Per particle: reduce the pair buffers, add bar, tension, damping and
    /// friction, store the force and call `finish`. Returns per chunk the
    /// bar's elastic energy and `finish`'s accumulators.
    /// `PULL`: how the tension's direction is found (`PULL_*`);
    /// `FRICTION`: bar friction is on.
    fn particle_pass<W: NormalForce, F, const PULL: u8, const FRICTION: bool>(
        &self,
        wall: &W,
        p: &Particles,
        list: &VerletList,
        arrays: [&mut [Real]; 5],
        finish: &F,
    ) -> parallel::Parts<(Real, Acc)>
    where
        F: Finish<2>,
    {
        let chunks = list.chunks();
        let local = &self.local;
        let pulls = self.strain_scratch.pulls();
        let parts = self.strain_scratch.taut_parts();
        let extension = self.extension;
        let b = self.virtual_damping;
        let friction = self.wall_friction.unwrap_or(WallFriction {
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
                    fxk -= friction_force(friction, fxk, vx[l], mass[l], normal);
                }
                fx[l] = fxk;
                fy[l] = fyk;
                let mut v = [vx[l], vy[l]];
                let done = finish(&[fxk, fyk], &mut v, inv_mass[l], mass[l]);
                [vx[l], vy[l]] = v;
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
        let attraction = self.cohesion.attraction();
        match self.contact {
            NormalLaw::LinearSpringDashpot(law) if attraction == 0.0 => {
                add_contact_forces(&law, p, list, fx, fy, contacts)
            }
            NormalLaw::LinearSpringDashpot(law) => {
                add_contact_forces(&Cohesive { law, attraction }, p, list, fx, fy, contacts)
            }
        }
    }

    fn add_wall(&self, p: &Particles, fy: &mut [Real]) -> Real {
        match self.wall {
            NormalLaw::LinearSpringDashpot(l) => wall::add_wall_forces(&l, p, fy),
        }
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
        let Some(fr) = self.wall_friction else { return };
        for i in 0..p.len() {
            fx[i] -= friction_force(fr, fx[i], p.vx[i], p.mass[i], normal[i]);
        }
    }

    /// The potential energy of the current configuration, by kind (a serial
    /// pass; the divergence guard calls it every few hundred steps).
    /// `list` must be up to date.
    pub fn energy(&self, p: &Particles, list: &VerletList) -> Energy {
        let (contact, wall) = match (self.contact, self.wall) {
            (NormalLaw::LinearSpringDashpot(c), NormalLaw::LinearSpringDashpot(w)) => (c, w),
        };
        let attraction = self.cohesion.attraction();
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
        if self.cohesion.factor == 0.0 {
            return 0.0;
        }
        let mut xs = p.x.clone();
        xs.sort_by(Real::total_cmp);
        let centre_x = xs[xs.len() / 2];
        let mean_a = p.radius.iter().sum::<Real>() / p.len() as Real;
        let reach2 = (6.0 * mean_a).powi(2);
        let (mut sum, mut count) = (0.0, 0usize);
        let NormalLaw::LinearSpringDashpot(law) = self.contact;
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
        let old = self.cohesion.reference_force;
        let new = if count > 0 {
            (sum / count as Real / (1.0 + self.cohesion.factor)).max(0.0)
        } else {
            0.0
        };
        self.cohesion.reference_force = new;
        if new == old {
            0.0
        } else {
            (new - old).abs() / new.abs().max(old.abs())
        }
    }

    /// Every particle–particle and particle–bar contact with its force
    /// vector, contact point and branch vectors, from the same laws as
    /// [`ForceField::compute`] (see [`contacts::enumerate`]). Call it on
    /// [`ForceField::without_dissipation`] for the static forces.
    /// Cohesion is part of each pair's force; bar friction is the bar
    /// contact's tangential force.
    pub fn contacts(&self, p: &Particles, list: &VerletList) -> Vec<contacts::Contact> {
        let attraction = self.cohesion.attraction();
        let mut out = match (self.contact, self.wall) {
            (NormalLaw::LinearSpringDashpot(c), NormalLaw::LinearSpringDashpot(w))
                if attraction == 0.0 =>
            {
                contacts::enumerate(&c, &w, p, list)
            }
            (NormalLaw::LinearSpringDashpot(law), NormalLaw::LinearSpringDashpot(w)) => {
                contacts::enumerate(&Cohesive { law, attraction }, &w, p, list)
            }
        };
        if self.wall_friction.is_some() {
            let b = self.breakdown(p, list);
            for c in out
                .iter_mut()
                .filter(|c| c.partner == contacts::Partner::Bar)
            {
                c.force.x = b.wall_x[c.i];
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
        tension::add_tension_forces(p, &self.clamp, &mut b.tension_x, &mut b.tension_y);
        self.add_damping(p, &mut b.damping_x, &mut b.damping_y);
        if self.wall_friction.is_some() {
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

/// The friction the bar exerts (to be subtracted from the lateral force
/// `lateral`): `clip(F_x + (m/Δt) v_x, ±μ N)`, zero off the bar.
#[inline(always)]
fn friction_force(fr: WallFriction, lateral: Real, vx: Real, mass: Real, normal: Real) -> Real {
    if normal > 0.0 {
        let limit = fr.coefficient * normal;
        (lateral + mass / fr.time_step * vx).clamp(-limit, limit)
    } else {
        0.0
    }
}

/// [`pair_pass`] with the law, wrapped in [`Cohesive`] when there is an
/// attraction.
fn pair_pass_with<L: NormalForce>(
    law: &L,
    attraction: Real,
    p: &Particles,
    list: &VerletList,
    local: &mut [(Vec<Real>, Vec<Real>)],
    energy: bool,
) -> Real {
    if attraction == 0.0 {
        pair_pass(law, p, list, local, energy)
    } else {
        let law = Cohesive {
            law: *law,
            attraction,
        };
        pair_pass(&law, p, list, local, energy)
    }
}

/// The pair loop over every chunk into its buffer; returns the elastic
/// energy (0 unless `energy`).
fn pair_pass<L: NormalForce>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    local: &mut [(Vec<Real>, Vec<Real>)],
    energy: bool,
) -> Real {
    let chunks = list.chunks();
    let run = |(c, (bx, by)): (&crate::parallel::Chunk, &mut (Vec<Real>, Vec<Real>))| {
        bx.clear();
        bx.resize(c.reach - c.start, 0.0);
        by.clear();
        by.resize(c.reach - c.start, 0.0);
        if energy {
            pair_rows::<L, true>(law, p, list, Some(c), bx, by, None)
        } else {
            pair_rows::<L, false>(law, p, list, Some(c), bx, by, None)
        }
    };
    let energies = crate::parallel::map_items(chunks.iter().zip(local.iter_mut()), run);
    energies.iter().sum()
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
pub fn add_contact_forces<L: NormalForce>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    fx: &mut [Real],
    fy: &mut [Real],
    contacts: Option<&mut Vec<u32>>,
) -> Real {
    let n = p.len();
    assert_eq!(list.start().len(), n + 1, "neighbour list is out of date");
    pair_rows::<L, true>(
        law,
        p,
        list,
        None,
        fx,
        fy,
        contacts.map(|c| c.as_mut_slice()),
    )
}

/// The pair kernel over the rows of `chunk` (one of `list`'s chunks;
/// forces added to its buffers `fx`, `fy` at index `particle −
/// chunk.start`) or of every particle (`None`: the whole arrays); the
/// elastic energy summed when `ENERGY` (else 0).
#[inline(always)]
fn pair_rows<L: NormalForce, const ENERGY: bool>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    chunk: Option<&crate::parallel::Chunk>,
    fx: &mut [Real],
    fy: &mut [Real],
    contacts: Option<&mut [u32]>,
) -> Real {
    let n = p.len();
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
    match contacts {
        Some(c) => pair_kernel::<L, true, ENERGY>(law, p, list, rows, offset, reach, fx, fy, c),
        None => pair_kernel::<L, false, ENERGY>(law, p, list, rows, offset, reach, fx, fy, &mut []),
    }
}

/// The kernel itself, a [`pairs::PairVisitor`] without bounds checks on
/// the buffers: every neighbour of `rows` is below `reach` (a chunk's
/// reach, computed from its rows when the list was built, or N), which
/// the buffers must cover: checked once here instead of at every access.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_kernel<L: NormalForce, const COUNT: bool, const ENERGY: bool>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    rows: std::ops::Range<usize>,
    offset: usize,
    reach: usize,
    fx: &mut [Real],
    fy: &mut [Real],
    contacts: &mut [u32],
) -> Real {
    let n = p.len();
    assert!(list.start().len() == n + 1 && rows.end <= n && rows.start >= offset);
    assert!(reach >= rows.end);
    assert!(reach <= n && reach - offset <= fx.len() && reach - offset <= fy.len());
    assert!(!COUNT || reach - offset <= contacts.len());
    let mut kernel = PairKernel::<L, COUNT, ENERGY> {
        law,
        vx: &p.vx[..n],
        vy: &p.vy[..n],
        offset,
        fx,
        fy,
        contacts,
        vi: (0.0, 0.0),
        fi: (0.0, 0.0),
        energy: 0.0,
    };
    pairs::visit_pairs(p, list, rows, 0.0, &mut kernel);
    kernel.energy
}

/// The pair forces of [`pair_kernel`]: per row the velocity of i and the
/// force on it accumulated, each pair's force added equal and opposite.
struct PairKernel<'a, L, const COUNT: bool, const ENERGY: bool> {
    law: &'a L,
    vx: &'a [Real],
    vy: &'a [Real],
    offset: usize,
    fx: &'a mut [Real],
    fy: &'a mut [Real],
    contacts: &'a mut [u32],
    /// Velocity of the row's particle.
    vi: (Real, Real),
    /// Force on the row's particle so far.
    fi: (Real, Real),
    energy: Real,
}

impl<L: NormalForce, const COUNT: bool, const ENERGY: bool> pairs::PairVisitor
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
        // ≤ the buffer lengths (asserted in `pair_kernel`).
        unsafe {
            let approach = -((self.vi.0 - *self.vx.get_unchecked(j)) * t.nx
                + (self.vi.1 - *self.vy.get_unchecked(j)) * t.ny);
            let f = self.law.force(t.overlap, approach);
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
