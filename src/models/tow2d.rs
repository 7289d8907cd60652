//! The 2D tow as a [`Model`] (docs/model.md §4–§6): the particles of the
//! cross-section, their neighbour list and the force field of one height.
//! Everything the relaxers do to the tow goes through here: the force
//! pass, the soft start (softer and padded contacts), the conservative
//! part, the energy watch's terms, the domain and overlap checks, and
//! FIRE's coarse lateral preconditioner ([`coarse`]).

pub mod coarse;

use crate::force::ForceField;
use crate::force::law::{Damping, Normal, Rolling, Tangential};
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::observables;
use crate::parallel::Acc;
use crate::particles::Particles;
use crate::solver::{Divergence, Dofs, Finish, Guard, MechanicalEnergy, Model};
use coarse::LateralCoarse;

/// The 2D tow at one height, borrowed for a relaxation.
pub struct TowModel<'a> {
    /// The forces of this height.
    pub field: &'a mut ForceField,
    /// The particles (re-sorted by the neighbour list's rebuilds).
    pub particles: &'a mut Particles,
    /// Their neighbour list.
    pub list: &'a mut VerletList,
    /// The damping slots, virtual damping and bar friction while
    /// dissipation is off.
    dissipative: Option<Dissipative>,
    /// The real normal slots (contacts, bar) while the contacts are softened.
    stiff: Option<[(Normal, Damping); 2]>,
    /// The real radii (id order) while the contact radii are padded.
    real_radii: Option<Vec<Real>>,
    /// FIRE's coarse lateral preconditioner, while one runs.
    coarse: Option<LateralCoarse>,
}

/// The parts of the field that [`Model::set_dissipation`] switches: the
/// contacts' and the bar's damping slots, the virtual damping, and the
/// tangential and rolling slots of both (their dashpots; the thesis's
/// bar friction's time step, which the static relaxer sets).
type Dissipative = (Damping, Damping, Real, [(Tangential, Rolling); 2]);

/// What the energy watch keeps of the tow between two looks: the work of
/// the strain model's wrap term (see [`TowModel::energy`]).
#[derive(Clone, Debug, Default)]
pub struct WrapWork {
    /// Work so far, J.
    work: Real,
    /// y and T_i by particle id at the last look.
    last: Vec<(Real, Real)>,
}

impl<'a> TowModel<'a> {
    /// The tow of `particles` (with `list`) under `field`.
    pub fn new(
        field: &'a mut ForceField,
        particles: &'a mut Particles,
        list: &'a mut VerletList,
    ) -> Self {
        Self {
            field,
            particles,
            list,
            dissipative: None,
            stiff: None,
            real_radii: None,
            coarse: None,
        }
    }
}

/// The tow relaxes its disks' positions (`D` = 2) or, with friction
/// ([`ForceField::turns`]), their positions and turns (`D` = 3,
/// docs/friction.md).
impl<const D: usize> Model<D> for TowModel<'_> {
    type WatchMemory = WrapWork;

    fn len(&self) -> usize {
        self.particles.len()
    }

    fn id(&self, i: usize) -> u32 {
        self.particles.id[i]
    }

    #[inline]
    fn dofs(&mut self) -> Dofs<'_, D> {
        assert!(D == 2 || D == 3, "a disk moves in x, y and turns");
        let p = &mut *self.particles;
        debug_assert_eq!(
            self.list.chunks().last().map_or(0, |c| c.end),
            p.len(),
            "list built for these particles"
        );
        let (xr, yr) = self.list.reference();
        let mut x = [&mut p.x[..], &mut p.y[..], &mut p.turn[..]].into_iter();
        let mut v = [&mut p.vx[..], &mut p.vy[..], &mut p.vturn[..]].into_iter();
        let mut f = [&mut p.fx[..], &mut p.fy[..], &mut p.fturn[..]].into_iter();
        // The turn is not spatial (`spatial: 2`): no reference of its own.
        let mut reference = [xr, yr, xr].into_iter();
        Dofs {
            x: std::array::from_fn(|_| x.next().expect("D ≤ 3")),
            v: std::array::from_fn(|_| v.next().expect("D ≤ 3")),
            f: std::array::from_fn(|_| f.next().expect("D ≤ 3")),
            mass: &p.mass,
            inv_mass: &p.inv_mass,
            chunks: self.list.chunks(),
            reference: std::array::from_fn(|_| reference.next().expect("D ≤ 3")),
            spatial: 2,
            rebuild_limit2: self.list.displacement_limit2(),
        }
    }

    fn rebuild_neighbours(&mut self) {
        self.list.rebuild(self.particles);
    }

    fn update_neighbours(&mut self) {
        self.list.update(self.particles);
    }

    #[inline]
    fn forces_then<F: Finish<D>>(&mut self, with_energy: bool, finish: F) -> (Real, Acc) {
        let (totals, acc) =
            self.field
                .compute_dofs_then::<F, D>(self.particles, self.list, finish, with_energy);
        (if with_energy { totals.potential } else { 0.0 }, acc)
    }

    fn refresh(&mut self) -> Real {
        self.field.refresh(self.particles, self.list)
    }

    fn set_time_step(&mut self, dt: Real) {
        if let Tangential::ThesisClip(f) = &mut self.field.wall.tangential {
            f.time_step = dt;
        }
        self.field.time_step = dt;
    }

    fn set_dissipation(&mut self, on: bool) {
        let f = &mut *self.field;
        if on {
            if let Some((contact, wall, damping, [cf, wf])) = self.dissipative.take() {
                (f.contact.damping, f.wall.damping) = (contact, wall);
                f.virtual_damping = damping;
                // The friction's dashpots and time step as they were (the
                // static relaxer set its own).
                (f.contact.tangential, f.contact.rolling) = cf;
                (f.wall.tangential, f.wall.rolling) = wf;
            }
        } else if self.dissipative.is_none() {
            self.dissipative = Some((
                f.contact.damping,
                f.wall.damping,
                f.virtual_damping,
                [
                    (f.contact.tangential, f.contact.rolling),
                    (f.wall.tangential, f.wall.rolling),
                ],
            ));
            // What `ForceField::without_dissipation` does, without its copy
            // of the whole field (the cohesion it refreshes stays).
            let (contact, wall) = (f.contact.without_damping(), f.wall.without_damping());
            (f.contact.tangential, f.contact.rolling) = (contact.tangential, contact.rolling);
            (f.wall.tangential, f.wall.rolling) = (wall.tangential, wall.rolling);
            (f.contact.damping, f.wall.damping, f.virtual_damping) =
                (Damping::None, Damping::None, 0.0);
        }
    }

    /// Cohesion keeps one stage: its reference force F_a builds up from
    /// zero over a fixed number of iterations (§4.3.5), so a pile that
    /// flows in fewer iterations spreads before the attraction holds it.
    /// Friction keeps one stage too: the stretches a softer stage builds
    /// hold the pile where the real contacts would have let it go.
    fn allows_soft_start(&self) -> bool {
        self.field.contact.cohesion().is_none() && !self.field.turns()
    }

    fn soften(&mut self, factor: Real) {
        let f = &mut *self.field;
        if self.stiff.is_none() {
            self.stiff = Some([
                (f.contact.normal, f.contact.damping),
                (f.wall.normal, f.wall.damping),
            ]);
        }
        (f.contact, f.wall) = (f.contact.softer(factor), f.wall.softer(factor));
    }

    /// The contact radii padded by [`matched_pads`]; the strain model keeps
    /// the real cross-sections ([`ForceField::set_filament_radii`]).
    fn match_soft_contacts(&mut self, factor: Real) {
        let p = &mut *self.particles;
        let pads = matched_pads(p, self.list, factor);
        let radii = p.radii_by_id();
        for (a, pad) in p.radius.iter_mut().zip(&pads) {
            *a += pad;
        }
        self.field.set_filament_radii(Some(radii.clone()));
        self.real_radii = Some(radii);
        self.list.rebuild(p);
    }

    fn harden(&mut self) {
        if let Some(radii) = self.real_radii.take() {
            self.particles.set_radii_by_id(&radii);
            self.field.set_filament_radii(None);
            self.list.rebuild(self.particles);
        }
        if let Some([contact, wall]) = self.stiff.take() {
            let f = &mut *self.field;
            (
                (f.contact.normal, f.contact.damping),
                (f.wall.normal, f.wall.damping),
            ) = (contact, wall);
        }
    }

    /// The contacts' and the bar's springs, cohesion and the tension's
    /// potential. The strain model's force is not a gradient: it leaves
    /// out the wrap term `2 β T_i ŷ` (see
    /// [`crate::force::tension::TensionModel::potential`]), whose work
    /// `2β Σ T_i Δy_i` is added up between looks (trapezoid rule; T_i
    /// varies slowly). The reference is the attraction s·F_a.
    fn energy(&self, memory: &mut WrapWork) -> MechanicalEnergy {
        let (field, p) = (&*self.field, &*self.particles);
        let energy = field.energy(p, self.list);
        let wrap = field.tension.wrap_angle();
        if wrap != 0.0 {
            if memory.last.len() == p.len() {
                let mut work = 0.0;
                for i in 0..p.len() {
                    let (y0, t0) = memory.last[p.id[i] as usize];
                    work += 0.5 * (t0 + p.tension[i]) * (p.y[i] - y0);
                }
                memory.work += wrap * work;
            } else {
                memory.last = vec![(0.0, 0.0); p.len()];
            }
            for i in 0..p.len() {
                memory.last[p.id[i] as usize] = (p.y[i], p.tension[i]);
            }
        }
        MechanicalEnergy {
            potential: energy.potential(),
            elastic: energy.elastic,
            magnitude: energy.tension.abs() + energy.cohesion.abs(),
            nonconservative_work: memory.work,
            reference: field.contact.attraction(),
        }
    }

    /// A particle with |x| or y beyond the guard's domain or below the
    /// bar by more than its radius, then an overlap beyond the guard's
    /// limit (a fraction of the radius).
    fn check(&self, iteration: u64, guard: &Guard) -> Result<(), Divergence> {
        let p = &*self.particles;
        for i in 0..p.len() {
            if p.x[i].abs() > guard.domain || p.y[i] > guard.domain || p.y[i] < -p.radius[i] {
                return Err(Divergence {
                    iteration,
                    quantity: format!(
                        "particle {} left the domain at (x, y) = ({:.4e}, {:.4e}) m",
                        p.id[i], p.x[i], p.y[i]
                    ),
                    hint: crate::solver::HINT_TIME_STEP.into(),
                });
            }
        }
        let worst = observables::max_overlap(p, self.list);
        if worst > guard.overlap_limit {
            return Err(Divergence {
                iteration,
                quantity: format!("overlap reached {:.3} of a radius (limit {})", worst, guard.overlap_limit),
                hint: "contacts are too soft for the load or the time step too large: raise solver.stiffness_n_per_m if it is set (else lower solver.max_overlap), or lower solver.time_step_fraction".into(),
            });
        }
        Ok(())
    }

    fn observable(&self) -> Real {
        observables::spread(self.particles)
    }

    /// The coarse preconditioner moves the disks in the plane only: none
    /// for a turning tow.
    fn start_preconditioner(&mut self, gain: Real) -> bool {
        if D != 2 {
            return false;
        }
        self.coarse = Some(LateralCoarse::new(gain));
        true
    }

    fn preconditioned_kick(&mut self, dt: Real, it: u64) -> (Real, Real) {
        let coarse = self
            .coarse
            .as_mut()
            .expect("start_preconditioner before the kick");
        coarse.refresh(self.field, self.particles, self.list, it);
        coarse.kick(self.particles, self.list, dt)
    }

    fn metric_kinetic_energy(&mut self) -> Option<Real> {
        let p = &*self.particles;
        self.coarse.as_mut().map(|c| c.metric_kinetic_energy(p))
    }

    fn stop_preconditioner(&mut self) {
        self.coarse = None;
    }
}

/// Per particle (storage order), the pad of its contact radius that gives
/// the contacts `factor` times softer the centre distances of the real
/// ones at the current (soft) forces: a contact with soft overlap δ
/// closes to δ/`factor` at the real stiffness, so the pair wants
/// (1 − 1/`factor`) δ shared by its two particles, a bar contact the whole
/// (1 − 1/`factor`) δ for its particle; each particle takes the mean of
/// what its contacts want (0 without contacts). `list` must be up to date.
pub fn matched_pads(p: &Particles, list: &VerletList, factor: Real) -> Vec<Real> {
    let n = p.len();
    let closing = 1.0 - 1.0 / factor;
    let (mut want, mut count) = (vec![0.0; n], vec![0u32; n]);
    let mut add = |k: usize, pad: Real| {
        want[k] += pad;
        count[k] += 1;
    };
    crate::observables::for_each_overlap(p, list, |i, j, overlap| match j {
        Some(j) => {
            add(i, 0.5 * closing * overlap);
            add(j, 0.5 * closing * overlap);
        }
        None => add(i, closing * overlap),
    });
    want.iter()
        .zip(&count)
        .map(|(&w, &c)| if c > 0 { w / c as Real } else { 0.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two disks of radius a touching with overlap δ, both `bar` into the
    /// bar (none when negative), a third far away.
    fn three(a: Real, overlap: Real, bar: Real) -> (Particles, VerletList) {
        let y0 = a - bar;
        let mut p = Particles::new(
            vec![0.0, 2.0 * a - overlap, 40.0 * a],
            vec![y0, y0, 10.0 * a],
            vec![a; 3],
            vec![1.0; 3],
        );
        let mut list = VerletList::new(0.3 * a);
        list.rebuild(&mut p);
        (p, list)
    }

    #[test]
    fn matched_pads_give_the_soft_contacts_the_real_centre_distances() {
        let (a, overlap, factor) = (4e-6, 2e-8, 8.0);
        let closing = 1.0 - 1.0 / factor;
        // Pair only: each disk takes half of (1 − 1/f) δ, so the padded
        // soft contact (the same force, so the same overlap δ) sits at the
        // real contact's centre distance 2a − δ/f.
        let (p, list) = three(a, overlap, -1e-7);
        let pads = matched_pads(&p, &list, factor);
        let by_id = |id: u32| pads[p.id.iter().position(|&k| k == id).unwrap()];
        assert!((by_id(0) - 0.5 * closing * overlap).abs() < 1e-12 * overlap);
        assert!((by_id(1) - 0.5 * closing * overlap).abs() < 1e-12 * overlap);
        assert_eq!(by_id(2), 0.0);
        let padded = 2.0 * a + by_id(0) + by_id(1) - overlap;
        let real = 2.0 * a - overlap / factor;
        assert!((padded - real).abs() < 1e-9 * overlap);
        // On the bar as well: each disk's pad is the mean of the pair's
        // half share and the bar's whole share.
        let bar = 3e-8;
        let (p, list) = three(a, overlap, bar);
        let pads = matched_pads(&p, &list, factor);
        let first = pads[p.id.iter().position(|&k| k == 0).unwrap()];
        let expected = 0.5 * (0.5 * closing * overlap + closing * bar);
        assert!(
            (first - expected).abs() < 1e-9 * expected,
            "{first} vs {expected}"
        );
        // One stage's factor: nothing to match.
        assert!(matched_pads(&p, &list, 1.0).iter().all(|&x| x == 0.0));
    }
}
