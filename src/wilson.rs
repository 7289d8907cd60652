//! Wilson's analytical spreading model (docs/model.md §7, thesis §2.1).

use crate::math::Real;

/// Wilson's spread width `w = (12 A h)^(1/3)` for tow cross-section `A` and
/// height `h` (any consistent length unit in, the same unit out).
pub fn spread_width(cross_section: Real, height: Real) -> Real {
    (12.0 * cross_section * height).cbrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_thesis_table() {
        // docs/model.md §7: 1.876, 2.363, 2.978, 3.409 mm at h = 5, 10, 20, 30 mm, A = 0.11 mm².
        for (h, w) in [(5.0, 1.876), (10.0, 2.363), (20.0, 2.978), (30.0, 3.409)] {
            assert!(
                (spread_width(0.11, h) - w).abs() < 6e-4,
                "h={h}: {}",
                spread_width(0.11, h)
            );
        }
    }
}
