//! Cohesion between capsules (docs/chains.md §3.2): the 2D model's sizing
//! law (docs/model.md §4.9) along the line contacts. Every touching
//! quadrature point pulls with s F_a per unit length beside its
//! repulsion, F_a (N/m) taken self-consistently from the contacts at the
//! tow's core over the top of the bar, as the 2D model takes its F_a (N)
//! from the contacts at the core of its cross-section.

use super::ChainTow;
use super::capsule::{add_scaled, dot, sub};
use crate::math::Real;

impl ChainTow {
    /// The mean elastic push per unit length ⟨k δ⟩ (N/m) of the touching
    /// points whose contact point lies within 6 ā of the tow's bottom
    /// centre at the top of the bar, (x_c, 0, 0), x_c the median of the
    /// chains' crossings of z = 0; each point weighted by its share of
    /// its segment. F_a = ⟨k δ⟩ / (1 + s) from it ([`Cohesion::refresh`])
    /// makes the net force per unit length there, k δ − s F_a, F_a on
    /// average (docs/model.md §4.9). None where no point touches there.
    ///
    /// [`Cohesion::refresh`]: crate::force::law::Cohesion::refresh
    pub fn core_push(&self) -> Option<Real> {
        let mut xs: Vec<Real> = (0..self.chains)
            .filter_map(|c| self.crossing(c, 0.0).map(|p| p.0))
            .collect();
        if xs.is_empty() {
            return None;
        }
        xs.sort_by(Real::total_cmp);
        let centre = [xs[xs.len() / 2], 0.0, 0.0];
        let mean_radius = self.radius.iter().sum::<Real>() / self.chains as Real;
        let core2 = (6.0 * mean_radius).powi(2);
        let k = self.law.contact_stiffness;
        let (mut sum, mut weight) = (0.0, 0.0);
        let drift = super::search::drift(&self.x, self.list.reference());
        self.for_each_touching(0..self.list.faces.len(), drift, |t| {
            let lp = &t.point;
            let on_axis = add_scaled(
                self.position(t.first),
                lp.s,
                sub(self.position(t.first + 1), self.position(t.first)),
            );
            // The contact point: a − δ/2 back from the point's surface
            // along the normal, i.e. halfway into the overlap.
            let contact = add_scaled(on_axis, -(t.radius - 0.5 * lp.overlap), lp.n);
            let d = sub(contact, centre);
            if dot(d, d) <= core2 {
                sum += t.weight * k * lp.overlap;
                weight += t.weight;
            }
        });
        (weight > 0.0).then(|| sum / weight)
    }
}
