//! Contact forces per unit length (docs/model.md §7, thesis §4.4): each 2D
//! particle stands for a cylinder of height `h_p = 2 R sin β` resting on the
//! bar, so a contact's force per unit length is `f = F / h_p`, the quantity
//! whose dyads with branch vectors give stresses in Pa.

use crate::force::contacts::{Contact, Partner};
use crate::math::{Real, Vec2};

/// One contact, forces per unit length. Indices are storage indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineContact {
    /// The particle the force acts on.
    pub i: usize,
    /// The other particle, `None` for the bar.
    pub j: Option<usize>,
    /// Force per unit length on `i`, N/m (`j` receives `−f`).
    pub f: Vec2,
    /// Contact point, m.
    pub point: Vec2,
    /// Centre of i → contact point, m.
    pub branch_i: Vec2,
    /// Centre of j → contact point, m (`None` for the bar).
    pub branch_j: Option<Vec2>,
}

/// Divide every contact's force by the contact length `h_p` (m).
pub fn per_unit_length(contacts: &[Contact], contact_length: Real) -> Vec<LineContact> {
    assert!(contact_length > 0.0, "contact length h_p must be positive");
    let inv = 1.0 / contact_length;
    contacts
        .iter()
        .map(|c| {
            let (j, branch_j) = match c.partner {
                Partner::Particle { j, branch } => (Some(j), Some(branch)),
                Partner::Bar => (None, None),
            };
            LineContact {
                i: c.i,
                j,
                f: c.force * inv,
                point: c.point,
                branch_i: c.branch,
                branch_j,
            }
        })
        .collect()
}

/// The distribution of particle–particle contact forces, `P(f/⟨f⟩)`, as a
/// histogram of `|f|/⟨|f|⟩`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceHistogram {
    /// Particle–particle contacts counted.
    pub contacts: usize,
    /// ⟨|f|⟩, N/m.
    pub mean_n_per_m: Real,
    /// Bin width in units of ⟨|f|⟩; bin k holds `[k w, (k+1) w)`.
    pub bin_width: Real,
    /// Contacts per bin.
    pub counts: Vec<usize>,
    /// Contacts at or beyond the last bin's upper edge.
    pub above: usize,
    /// Largest |f|/⟨|f|⟩.
    pub max_ratio: Real,
}

/// Histogram of `|f|/⟨|f|⟩` over particle–particle contacts with `bins`
/// bins of width `bin_width`; `None` without such contacts.
pub fn force_histogram(
    contacts: &[LineContact],
    bin_width: Real,
    bins: usize,
) -> Option<ForceHistogram> {
    let forces: Vec<Real> = contacts
        .iter()
        .filter(|c| c.j.is_some())
        .map(|c| c.f.norm())
        .collect();
    if forces.is_empty() {
        return None;
    }
    let mean = forces.iter().sum::<Real>() / forces.len() as Real;
    let mut counts = vec![0; bins];
    let mut above = 0;
    let mut max_ratio: Real = 0.0;
    for f in &forces {
        let r = f / mean;
        max_ratio = max_ratio.max(r);
        let k = (r / bin_width).floor() as usize;
        if k < bins {
            counts[k] += 1;
        } else {
            above += 1;
        }
    }
    Some(ForceHistogram {
        contacts: forces.len(),
        mean_n_per_m: mean,
        bin_width,
        counts,
        above,
        max_ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(f: Real) -> LineContact {
        LineContact {
            i: 0,
            j: Some(1),
            f: Vec2::new(0.6 * f, 0.8 * f),
            point: Vec2::default(),
            branch_i: Vec2::default(),
            branch_j: Some(Vec2::default()),
        }
    }

    #[test]
    fn histogram_counts_ratios_to_the_mean() {
        let mut c: Vec<LineContact> = [1.0, 1.0, 2.0, 4.0, 12.0]
            .iter()
            .map(|&f| pair(f))
            .collect();
        // A bar contact is not a particle–particle contact.
        c.push(LineContact {
            j: None,
            branch_j: None,
            ..pair(100.0)
        });
        let h = force_histogram(&c, 0.5, 4).unwrap();
        // Mean 4: ratios 0.25, 0.25, 0.5, 1.0, 3.0.
        assert_eq!(h.contacts, 5);
        assert!((h.mean_n_per_m - 4.0).abs() < 1e-12);
        assert_eq!(h.counts, vec![2, 1, 1, 0]);
        assert_eq!(h.above, 1);
        assert!((h.max_ratio - 3.0).abs() < 1e-12);
        assert!(force_histogram(&c[5..], 0.5, 4).is_none());
    }
}
