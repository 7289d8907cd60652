//! Tension in the filaments and the force it exerts on the cross-section
//! (docs/model.md §4 "Tension", thesis §4.2.4, §4.3.1–§4.3.3).
//!
//! Each particle is tied to one point on each clamp; the clamp bundle's
//! centroid sits at (0, −h), a free length `z` away along the tow. The force
//! is `F = −T_i Σ_s Δ_s / d_i^s` with `Δ_s = (x_i − x_i^s, y_i − y_i^s)` and
//! `d_i^s = √(Δx² + Δy² + z²)`, i.e. `−T_i ∇(d_left + d_right)`.

use rand::seq::SliceRandom;

use crate::math::{Real, Vec2};
use crate::particles::Particles;

/// How the tension is shared between the filaments, at one height.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum TensionModel {
    /// `T_i = T/N` for every particle (§4.2.2).
    Constant {
        /// Total tension T (one side), N.
        total: Real,
    },
    /// Strain-dependent (§4.3.1, eq. 4.15–4.16).
    Strain(StrainTension),
}

/// `T_i = max(0, L_i − L_0 + ΔL) · E A_i / (L_0 + L_e)` with the filament
/// length `L_i = d_i^left + d_i^right + 2 β (R + y_i)`, the reference
/// `L_0 = 2 (d + β R)`, `A_i = π a_i²` and ΔL solved exactly so that
/// `Σ T_i = T`. Slack filaments carry nothing.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StrainTension {
    /// T, N.
    pub total: Real,
    /// E, Pa.
    pub modulus: Real,
    /// L_e: extra (hanging) length that softens the filaments, m.
    pub extra_length: Real,
    /// β at this height, rad.
    pub beta: Real,
    /// R, m.
    pub bar_radius: Real,
    /// L_0 = 2 (d + β R), m.
    pub reference_length: Real,
}

impl TensionModel {
    /// Total tension T in the tow (one side), N.
    pub fn total(&self) -> Real {
        match self {
            TensionModel::Constant { total } => *total,
            TensionModel::Strain(s) => s.total,
        }
    }

    /// Set `p.tension` for the current configuration. `extension` carries
    /// ΔL from one call to the next (a warm start; the solve is exact);
    /// `scratch` holds buffers reused from call to call.
    pub fn update(
        &self,
        p: &mut Particles,
        clamp: &ClampPlacement,
        extension: &mut Real,
        scratch: &mut StrainScratch,
    ) {
        match self {
            TensionModel::Constant { total } => {
                let t = total / p.len() as Real;
                p.tension.fill(t);
            }
            TensionModel::Strain(s) => s.update(p, clamp, extension, scratch),
        }
    }

    /// [`TensionModel::update`] for the force pass: the strain model stops
    /// short of `p.tension`, which the force pass fills from the strains,
    /// stiffnesses and ΔL left in `scratch` and `extension`
    /// ([`StrainScratch::taut_parts`]; the same expression, the same bits).
    pub(crate) fn prepare(
        &self,
        p: &mut Particles,
        clamp: &ClampPlacement,
        extension: &mut Real,
        scratch: &mut StrainScratch,
    ) {
        match self {
            TensionModel::Constant { .. } => self.update(p, clamp, extension, scratch),
            TensionModel::Strain(s) => s.prepare(p, clamp, extension, scratch),
        }
    }

    /// The potential whose negative gradient is the tension force, J:
    /// `Σ T_i (d_i^left + d_i^right)` for constant tension; for the strain
    /// model `Σ ½ c_i (L_i − L_0 + ΔL)₊² − T ΔL` at the current ΔL
    /// (`extension`), whose gradient is `T_i ∇L_i` because ΔL makes it
    /// stationary (`Σ T_i = T`). The strain model's force leaves out the
    /// wrap term's `2 β T_i ŷ` of that gradient (the clamp directions
    /// already carry the pull towards the bar): its work is
    /// [`TensionModel::wrap_angle`] × `Σ T_i Δy_i`, not part of this.
    /// `filament_radii` (id order) stand in for the particles' radii in the
    /// strain model's stiffness (see `StrainScratch::filament_radii`).
    pub fn potential(
        &self,
        p: &Particles,
        clamp: &ClampPlacement,
        extension: Real,
        filament_radii: Option<&[Real]>,
    ) -> Real {
        match self {
            TensionModel::Constant { .. } => {
                let [sl, sr] = clamp.sides;
                (0..p.len())
                    .map(|i| {
                        let (dl, dr) = free_lengths(p, clamp, i);
                        p.tension[i] * (sl * dl + sr * dr)
                    })
                    .sum()
            }
            TensionModel::Strain(s) => {
                let dl = if extension.is_finite() {
                    extension
                } else {
                    0.0
                };
                let radius =
                    |i: usize| filament_radii.map_or(p.radius[i], |by_id| by_id[p.id[i] as usize]);
                let stored: Real = s
                    .lengths(p, clamp)
                    .iter()
                    .enumerate()
                    .map(|(i, l)| {
                        let e = (l - s.reference_length + dl).max(0.0);
                        0.5 * s.stiffness(radius(i)) * e * e
                    })
                    .sum();
                stored - s.total * dl + unequal_sides_potential(p, clamp)
            }
        }
    }

    /// The wrap angle 2β whose term the strain model's force leaves out
    /// (see [`TensionModel::potential`]); 0 for constant tension.
    pub fn wrap_angle(&self) -> Real {
        match self {
            TensionModel::Constant { .. } => 0.0,
            TensionModel::Strain(s) => 2.0 * s.beta,
        }
    }

    /// True when the tensions depend on the positions (and are updated
    /// every force evaluation).
    pub fn is_dynamic(&self) -> bool {
        matches!(self, TensionModel::Strain(_))
    }
}

impl StrainTension {
    /// Axial stiffness `E A_i / (L_0 + L_e)` of particle i, N/m.
    pub fn stiffness(&self, radius: Real) -> Real {
        self.modulus * std::f64::consts::PI * radius * radius
            / (self.reference_length + self.extra_length)
    }

    /// Filament length L_i of every particle (eq. 4.15).
    pub fn lengths(&self, p: &Particles, clamp: &ClampPlacement) -> Vec<Real> {
        (0..p.len())
            .map(|i| {
                let (dl, dr) = free_lengths(p, clamp, i);
                dl + dr + 2.0 * self.beta * (self.bar_radius + p.y[i])
            })
            .collect()
    }

    /// [`StrainTension::prepare`], then `T_i = c_i (s_i + ΔL)₊` into
    /// `p.tension`.
    fn update(
        &self,
        p: &mut Particles,
        clamp: &ClampPlacement,
        extension: &mut Real,
        scratch: &mut StrainScratch,
    ) {
        self.prepare(p, clamp, extension, scratch);
        let n = p.len();
        let extension = *extension;
        let (strain, stiffness) = scratch.taut_parts();
        let chunks = crate::parallel::chunks_for(n);
        crate::parallel::for_chunks(&chunks, [&mut p.tension[..n]], |c, [tension]| {
            let (strain, stiffness) = (&strain[c.start..c.end], &stiffness[c.start..c.end]);
            let tension = &mut tension[..c.len()];
            for i in 0..c.len() {
                tension[i] = taut_tension(stiffness[i], strain[i], extension);
            }
        });
    }

    /// The same numbers as [`StrainTension::lengths`] and
    /// [`StrainTension::stiffness`], in one pass into reused buffers
    /// (parallel over the engine's fixed chunks) that also stores each
    /// particle's clamp directions for the force pass and takes the first
    /// Newton step of the ΔL solve from the previous ΔL; then ΔL (see
    /// [`extension_from_parts`]), all but the tensions themselves.
    fn prepare(
        &self,
        p: &mut Particles,
        clamp: &ClampPlacement,
        extension: &mut Real,
        scratch: &mut StrainScratch,
    ) {
        let n = p.len();
        let StrainScratch {
            strain,
            stiffness,
            pull_x,
            pull_y,
            filament_radii,
        } = scratch;
        for v in [&mut *strain, &mut *stiffness, &mut *pull_x, &mut *pull_y] {
            v.resize(n, 0.0);
        }
        let z2 = clamp.z * clamp.z;
        let [sl, sr] = clamp.sides;
        let held = filament_radii.as_deref();
        let guess = *extension;
        // Per particle, so in parallel over the engine's fixed chunks
        // (the same numbers for any thread count); the partial sums are
        // combined in chunk order.
        let chunks = crate::parallel::chunks_for(n);
        let parts = crate::parallel::for_chunks(
            &chunks,
            [
                &mut strain[..n],
                &mut stiffness[..n],
                &mut pull_x[..n],
                &mut pull_y[..n],
            ],
            |c, [strain, stiffness, pull_x, pull_y]| {
                let r = c.start..c.end;
                let (x, y, a, id) = (
                    &p.x[r.clone()],
                    &p.y[r.clone()],
                    &p.radius[r.clone()],
                    &p.id[r.clone()],
                );
                let (clx, cly) = (&p.clamp_left_x[r.clone()], &p.clamp_left_y[r.clone()]);
                let (crx, cry) = (&p.clamp_right_x[r.clone()], &p.clamp_right_y[r]);
                let len = c.len();
                let (strain, stiffness) = (&mut strain[..len], &mut stiffness[..len]);
                let (pull_x, pull_y) = (&mut pull_x[..len], &mut pull_y[..len]);
                // Three loops, the first free of branches so that its
                // square roots and divisions run two to an instruction.
                // The expressions of `force_towards`: the force pass's
                // −T_i (pull_x, pull_y) has its bits (and, for coinciding
                // clamp points, those of `force_towards_one`: q + q).
                for i in 0..len {
                    let dxl = x[i] - clx[i];
                    let dyl = y[i] - (clamp.centroid_y + cly[i]);
                    let dxr = x[i] - crx[i];
                    let dyr = y[i] - (clamp.centroid_y + cry[i]);
                    let dl = (dxl * dxl + dyl * dyl + z2).sqrt();
                    let dr = (dxr * dxr + dyr * dyr + z2).sqrt();
                    let (inv_l, inv_r) = (1.0 / dl, 1.0 / dr);
                    pull_x[i] = sl * dxl * inv_l + sr * dxr * inv_r;
                    pull_y[i] = sl * dyl * inv_l + sr * dyr * inv_r;
                    strain[i] = (dl + dr) + 2.0 * self.beta * (self.bar_radius + y[i])
                        - self.reference_length;
                }
                match held {
                    None => {
                        for i in 0..len {
                            stiffness[i] = self.stiffness(a[i]);
                        }
                    }
                    Some(by_id) => {
                        for i in 0..len {
                            stiffness[i] = self.stiffness(by_id[id[i] as usize]);
                        }
                    }
                }
                let mut part = NewtonPart::default();
                for i in 0..len {
                    part.add(strain[i], stiffness[i], guess);
                }
                part
            },
        );
        *extension = extension_from_parts(&parts, guess, self.total)
            .unwrap_or_else(|start| solve_extension(strain, stiffness, self.total, start));
    }
}

/// The part of the strain model's force that unequal sides add,
/// `−T_i Σ_s (σ_s − 1) Δ_s/d_s`, as a potential at the current tensions:
/// `Σ T_i Σ_s (σ_s − 1) d_s` (its gradient at fixed T_i; T_i moves slowly
/// near an equilibrium, so the energy watch sees it to first order). Zero
/// under equal weights.
fn unequal_sides_potential(p: &Particles, clamp: &ClampPlacement) -> Real {
    if clamp.sides == EQUAL_SIDES {
        return 0.0;
    }
    let [sl, sr] = clamp.sides;
    (0..p.len())
        .map(|i| {
            let (dl, dr) = free_lengths(p, clamp, i);
            p.tension[i] * ((sl - 1.0) * dl + (sr - 1.0) * dr)
        })
        .sum()
}

/// `T_i = c_i max(0, s_i + ΔL)` (eq. 4.16).
#[inline(always)]
pub(crate) fn taut_tension(stiffness: Real, strain: Real, extension: Real) -> Real {
    stiffness * (strain + extension).max(0.0)
}

/// One chunk's share of a Newton step of the ΔL solve at the guess x₀:
/// `Σ c (s + x₀)` and `Σ c` over the taut filaments (s + x₀ > 0), the
/// smallest taut and the largest slack `s + x₀` (how far ΔL may move
/// before the set of taut filaments changes).
#[derive(Clone, Copy, Debug)]
struct NewtonPart {
    load: Real,
    slope: Real,
    least_taut: Real,
    most_slack: Real,
}

impl Default for NewtonPart {
    fn default() -> Self {
        NewtonPart {
            load: 0.0,
            slope: 0.0,
            least_taut: Real::INFINITY,
            most_slack: Real::NEG_INFINITY,
        }
    }
}

impl NewtonPart {
    #[inline(always)]
    fn add(&mut self, s: Real, c: Real, guess: Real) {
        let e = s + guess;
        if e > 0.0 {
            self.load += c * e;
            self.slope += c;
            self.least_taut = self.least_taut.min(e);
        } else {
            self.most_slack = self.most_slack.max(e);
        }
    }
}

/// ΔL from the chunks' Newton parts at `guess` (combined in chunk order):
/// `x₁ = x₀ − (Σ c (s + x₀) − T) / Σ c`, the exact root of the piece of
/// the piecewise-linear `Σ c (s + ΔL)₊` that holds at x₀, whenever the
/// same filaments are taut at x₁ (no `s + x₀` crosses zero on the way:
/// the common case, ΔL moving little from one evaluation to the next).
/// Otherwise `Err(start)`: the serial [`solve_extension`] from the best
/// start known.
fn extension_from_parts(parts: &[NewtonPart], guess: Real, total: Real) -> Result<Real, Real> {
    if !guess.is_finite() {
        return Err(guess);
    }
    let (mut load, mut slope) = (-total, 0.0);
    let (mut least_taut, mut most_slack) = (Real::INFINITY, Real::NEG_INFINITY);
    for part in parts {
        load += part.load;
        slope += part.slope;
        least_taut = least_taut.min(part.least_taut);
        most_slack = most_slack.max(part.most_slack);
    }
    if slope == 0.0 {
        return Err(guess);
    }
    let next = guess - load / slope;
    let step = next - guess;
    let same_taut = if step < 0.0 {
        least_taut + step > 0.0
    } else {
        most_slack + step <= 0.0
    };
    if same_taut && next.is_finite() {
        Ok(next)
    } else {
        Err(next)
    }
}

/// Buffers of the strain model's update (strains and stiffnesses per
/// particle), kept between force evaluations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StrainScratch {
    strain: Vec<Real>,
    stiffness: Vec<Real>,
    /// `Σ_s Δ_s / d_s` per particle at the positions of the last update:
    /// the tension force is `−T_i` times it (read by the force pass).
    pull_x: Vec<Real>,
    pull_y: Vec<Real>,
    /// The filaments' radii by id while the particles' contact radii are
    /// padded (FIRE's matched soft stage); `None`: the particles' radii.
    pub(crate) filament_radii: Option<Vec<Real>>,
}

impl StrainScratch {
    /// `Σ_s Δ_s / d_s` of every particle (x and y) at the last update's
    /// positions; empty before the first.
    pub(crate) fn pulls(&self) -> (&[Real], &[Real]) {
        (&self.pull_x, &self.pull_y)
    }

    /// Strains `s_i = L_i − L_0` and stiffnesses `c_i` of the last update.
    pub(crate) fn taut_parts(&self) -> (&[Real], &[Real]) {
        (&self.strain, &self.stiffness)
    }
}

/// The ΔL with `Σ c_i max(0, s_i + ΔL) = total` (c_i > 0, total > 0).
///
/// The left side is convex, piecewise linear and increasing, so Newton's
/// method from any point lands at or right of the root after one step and
/// then descends monotonically, ending exactly (to round-off) once the set
/// of taut filaments is right — typically one or two O(N) passes from the
/// previous step's ΔL. A sort-based exact solve is the fallback.
pub fn solve_extension(s: &[Real], c: &[Real], total: Real, guess: Real) -> Real {
    let s_max = s.iter().cloned().fold(Real::NEG_INFINITY, Real::max);
    let mut x = if guess.is_finite() { guess } else { -s_max };
    let mut previous_taut = usize::MAX;
    for _ in 0..64 {
        let (mut f, mut df, mut taut) = (-total, 0.0, 0usize);
        for i in 0..s.len() {
            let e = s[i] + x;
            if e > 0.0 {
                f += c[i] * e;
                df += c[i];
                taut += 1;
            }
        }
        if df == 0.0 {
            // All slack: start where the longest filament just becomes taut.
            x = -s_max + total / c.iter().cloned().fold(0.0, Real::max);
            continue;
        }
        let next = x - f / df;
        if taut == previous_taut && (next - x).abs() <= 1e-15 * (x.abs() + s_max.abs()) {
            return next;
        }
        previous_taut = taut;
        x = next;
    }
    solve_extension_sorted(s, c, total)
}

/// Exact solve by sorting: with the filaments ordered by decreasing s, the
/// first k taut give ΔL = (total − Σ_{≤k} c s) / Σ_{≤k} c; take the k for
/// which exactly those k are taut.
pub fn solve_extension_sorted(s: &[Real], c: &[Real], total: Real) -> Real {
    let mut order: Vec<usize> = (0..s.len()).collect();
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    let (mut cs, mut cc) = (0.0, 0.0);
    for (k, &i) in order.iter().enumerate() {
        cs += c[i] * s[i];
        cc += c[i];
        let x = (total - cs) / cc;
        let next_slack = order.get(k + 1).is_none_or(|&j| s[j] + x <= 0.0);
        if s[i] + x >= 0.0 && next_slack {
            return x;
        }
    }
    (total - cs) / cc
}

/// How filaments are held at the two side bars (§4.2.4, §4.3.2–§4.3.3).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "clamp", rename_all = "snake_case")]
pub enum ClampModel {
    /// Every filament at the clamp centroid (the simplified model).
    Point,
    /// The clamp holds the initial circular bundle ("actual boundary").
    Bundle,
    /// The bundle, with the filament correspondence shuffled independently
    /// at each clamp.
    Randomized,
    /// The bundle rotated by −angle at the left clamp and +angle at the right.
    Twisted {
        /// Twist angle φ, rad.
        angle: Real,
    },
}

impl ClampModel {
    /// Set the clamp offsets of every particle from the initial bundle
    /// `bundle` (positions of particle k = id k); the offsets are relative
    /// to the bundle's centroid. `rng` shuffles the randomized clamp.
    pub fn assign(&self, p: &mut Particles, bundle: &[Vec2], rng: &mut impl rand::Rng) {
        let n = bundle.len();
        let offsets = bundle_offsets(bundle);
        let (left, right): (Vec<Vec2>, Vec<Vec2>) = match *self {
            ClampModel::Point => (vec![Vec2::default(); n], vec![Vec2::default(); n]),
            ClampModel::Bundle => (offsets.clone(), offsets),
            ClampModel::Randomized => {
                let mut l = offsets.clone();
                let mut r = offsets;
                l.shuffle(rng);
                r.shuffle(rng);
                (l, r)
            }
            ClampModel::Twisted { angle } => (
                offsets.iter().map(|o| o.rotated(-angle)).collect(),
                offsets.iter().map(|o| o.rotated(angle)).collect(),
            ),
        };
        for i in 0..p.len() {
            let k = p.id[i] as usize;
            p.clamp_left_x[i] = left[k].x;
            p.clamp_left_y[i] = left[k].y;
            p.clamp_right_x[i] = right[k].x;
            p.clamp_right_y[i] = right[k].y;
        }
    }
}

/// Every site of `bundle` as an offset from the bundle's centroid.
pub fn bundle_offsets(bundle: &[Vec2]) -> Vec<Vec2> {
    let n = bundle.len() as Real;
    let cx = bundle.iter().map(|b| b.x).sum::<Real>() / n;
    let cy = bundle.iter().map(|b| b.y).sum::<Real>() / n;
    bundle
        .iter()
        .map(|b| Vec2::new(b.x - cx, b.y - cy))
        .collect()
}

/// Where the clamps are for the current height, and how hard each side
/// pulls.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ClampPlacement {
    /// y of the clamp bundle's centroid: −h, m.
    pub centroid_y: Real,
    /// Horizontal free length z between tangent point and clamp, m.
    pub z: Real,
    /// Each side's tension (left, right) as a multiple of the filament's
    /// tension T_i (docs/model.md §4.5): [`EQUAL_SIDES`] under equal
    /// weights; a stage with unequal weights pulls harder on one side.
    pub sides: [Real; 2],
}

/// Both sides pulling with T_i (equal weights).
pub const EQUAL_SIDES: [Real; 2] = [1.0, 1.0];

impl ClampPlacement {
    /// The clamps at `centroid_y` and free length `z`, equal weights.
    pub fn new(centroid_y: Real, z: Real) -> Self {
        Self {
            centroid_y,
            z,
            sides: EQUAL_SIDES,
        }
    }

    /// Whether the two sides pull alike.
    pub fn equal_sides(&self) -> bool {
        self.sides[0] == self.sides[1]
    }
}

/// Add `−T_i Σ_s Δ_s/d_s` to (fx, fy).
pub fn add_tension_forces(p: &Particles, clamp: &ClampPlacement, fx: &mut [Real], fy: &mut [Real]) {
    let n = p.len();
    let (fx, fy) = (&mut fx[..n], &mut fy[..n]);
    for i in 0..n {
        let (tx, ty) = tension_force(p, clamp, i);
        fx[i] += tx;
        fy[i] += ty;
    }
}

/// The tension force `−T_i Σ_s Δ_s/d_s` on particle i.
#[inline(always)]
pub fn tension_force(p: &Particles, clamp: &ClampPlacement, i: usize) -> (Real, Real) {
    force_towards(
        clamp,
        p.x[i],
        p.y[i],
        p.tension[i],
        (p.clamp_left_x[i], p.clamp_left_y[i]),
        (p.clamp_right_x[i], p.clamp_right_y[i]),
    )
}

/// [`tension_force`] from the particle's numbers: position (x, y),
/// tension `t` and its clamp offsets `left`, `right`.
#[inline(always)]
pub fn force_towards(
    clamp: &ClampPlacement,
    x: Real,
    y: Real,
    t: Real,
    left: (Real, Real),
    right: (Real, Real),
) -> (Real, Real) {
    let z2 = clamp.z * clamp.z;
    let dxl = x - left.0;
    let dyl = y - (clamp.centroid_y + left.1);
    let dxr = x - right.0;
    let dyr = y - (clamp.centroid_y + right.1);
    let inv_l = 1.0 / (dxl * dxl + dyl * dyl + z2).sqrt();
    let inv_r = 1.0 / (dxr * dxr + dyr * dyr + z2).sqrt();
    // Each side's share (1 under equal weights: the same bits).
    let [sl, sr] = clamp.sides;
    (
        -t * (sl * dxl * inv_l + sr * dxr * inv_r),
        -t * (sl * dyl * inv_l + sr * dyr * inv_r),
    )
}

/// [`tension_force`] for a particle whose two clamp points coincide (point
/// and bundle clamps): one square root instead of two, the same bits
/// (`q + q = 2 q` exactly).
#[inline(always)]
pub fn tension_force_symmetric(p: &Particles, clamp: &ClampPlacement, i: usize) -> (Real, Real) {
    force_towards_one(
        clamp,
        p.x[i],
        p.y[i],
        p.tension[i],
        (p.clamp_left_x[i], p.clamp_left_y[i]),
    )
}

/// [`tension_force_symmetric`] from the particle's numbers.
#[inline(always)]
pub fn force_towards_one(
    clamp: &ClampPlacement,
    x: Real,
    y: Real,
    t: Real,
    both: (Real, Real),
) -> (Real, Real) {
    let z2 = clamp.z * clamp.z;
    let dx = x - both.0;
    let dy = y - (clamp.centroid_y + both.1);
    let inv = 1.0 / (dx * dx + dy * dy + z2).sqrt();
    let (qx, qy) = (dx * inv, dy * inv);
    let [sl, sr] = clamp.sides;
    (-t * (sl * qx + sr * qx), -t * (sl * qy + sr * qy))
}

/// True when every particle's left and right clamp points coincide.
pub fn clamps_symmetric(p: &Particles) -> bool {
    p.clamp_left_x == p.clamp_right_x && p.clamp_left_y == p.clamp_right_y
}

/// Free lengths `(d_left, d_right)` of particle i.
pub fn free_lengths(p: &Particles, clamp: &ClampPlacement, i: usize) -> (Real, Real) {
    free_lengths_of(
        clamp,
        p.x[i],
        p.y[i],
        (p.clamp_left_x[i], p.clamp_left_y[i]),
        (p.clamp_right_x[i], p.clamp_right_y[i]),
    )
}

/// [`free_lengths`] from the particle's position and clamp offsets.
#[inline(always)]
pub fn free_lengths_of(
    clamp: &ClampPlacement,
    x: Real,
    y: Real,
    left: (Real, Real),
    right: (Real, Real),
) -> (Real, Real) {
    // The expressions of `force_towards` (and of the strain update).
    let z2 = clamp.z * clamp.z;
    let (dxl, dyl) = (x - left.0, y - (clamp.centroid_y + left.1));
    let (dxr, dyr) = (x - right.0, y - (clamp.centroid_y + right.1));
    let dl = (dxl * dxl + dyl * dyl + z2).sqrt();
    let dr = (dxr * dxr + dyr * dyr + z2).sqrt();
    (dl, dr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// High stiffness (L_e = 0), β = 0.1, R = 3 mm, the load `total` and
    /// the clamp a free length `d` away at h = 10 mm.
    fn strain_at(total: Real, d: Real) -> (StrainTension, ClampPlacement) {
        let strain = StrainTension {
            total,
            modulus: 230e9,
            extra_length: 0.0,
            beta: 0.1,
            bar_radius: 3e-3,
            reference_length: 2.0 * (d + 0.1 * 3e-3),
        };
        let clamp = ClampPlacement::new(-10e-3, d);
        (strain, clamp)
    }

    /// Padded contact radii with the filament radii held (FIRE's matched
    /// stage) give the strain model the same tensions, bit for bit, and
    /// the same potential as the unpadded tow.
    #[test]
    fn held_filament_radii_keep_the_strain_tensions_exactly() {
        let n = 40;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let x: Vec<Real> = (0..n).map(|_| rng.random_range(-0.5e-3..0.5e-3)).collect();
        let y: Vec<Real> = (0..n).map(|_| rng.random_range(0.0..0.1e-3)).collect();
        let a: Vec<Real> = (0..n).map(|_| rng.random_range(3.0e-6..4.0e-6)).collect();
        let mut p = Particles::new(x, y, a, vec![1.0; n]);
        p.permute(&(0..n as u32).rev().collect::<Vec<_>>());
        let (strain, clamp) = strain_at(1.0, 0.0962);
        let model = TensionModel::Strain(strain);
        let (mut ext, mut scratch) = (Real::NAN, StrainScratch::default());
        model.update(&mut p, &clamp, &mut ext, &mut scratch);
        let (tension, energy) = (p.tension.clone(), model.potential(&p, &clamp, ext, None));
        let radii = p.radii_by_id();
        for (k, r) in p.radius.iter_mut().enumerate() {
            *r += 1e-9 * (1 + k % 3) as Real;
        }
        let mut held = StrainScratch {
            filament_radii: Some(radii.clone()),
            ..Default::default()
        };
        let mut ext2 = Real::NAN;
        model.update(&mut p, &clamp, &mut ext2, &mut held);
        assert_eq!(ext.to_bits(), ext2.to_bits());
        assert_eq!(tension, p.tension);
        assert_eq!(
            energy.to_bits(),
            model.potential(&p, &clamp, ext2, Some(&radii)).to_bits()
        );
        // Without the held radii the padded tow would be stiffer.
        let mut ext3 = Real::NAN;
        model.update(&mut p, &clamp, &mut ext3, &mut StrainScratch::default());
        assert_ne!(tension, p.tension);
    }

    #[test]
    fn force_is_minus_tension_times_gradient_of_free_lengths() {
        let mut p = Particles::new(
            vec![0.4e-3, -1.1e-3],
            vec![0.05e-3, 0.2e-3],
            vec![8e-6; 2],
            vec![1.0; 2],
        );
        p.tension = vec![3.9e-3, 2.0e-3];
        // Distinct clamp points on the two sides, as a twisted clamp has.
        p.clamp_left_x = vec![0.02e-3, -0.03e-3];
        p.clamp_left_y = vec![0.01e-3, 0.04e-3];
        p.clamp_right_x = vec![-0.05e-3, 0.01e-3];
        p.clamp_right_y = vec![0.02e-3, -0.02e-3];
        let clamp = ClampPlacement::new(-10e-3, 95.9e-3);
        let mut fx = vec![0.0; 2];
        let mut fy = vec![0.0; 2];
        add_tension_forces(&p, &clamp, &mut fx, &mut fy);
        let h = 1e-9;
        for i in 0..2 {
            let len = |p: &Particles| {
                let (l, r) = free_lengths(p, &clamp, i);
                l + r
            };
            let mut q = p.clone();
            q.x[i] += h;
            let lxp = len(&q);
            q.x[i] -= 2.0 * h;
            let lxm = len(&q);
            let mut q = p.clone();
            q.y[i] += h;
            let lyp = len(&q);
            q.y[i] -= 2.0 * h;
            let lym = len(&q);
            let gx = (lxp - lxm) / (2.0 * h);
            let gy = (lyp - lym) / (2.0 * h);
            let (ex, ey) = (-p.tension[i] * gx, -p.tension[i] * gy);
            assert!(
                (fx[i] - ex).abs() < 1e-6 * fy[i].abs(),
                "fx {} vs {}",
                fx[i],
                ex
            );
            assert!(
                (fy[i] - ey).abs() < 1e-6 * fy[i].abs(),
                "fy {} vs {}",
                fy[i],
                ey
            );
        }
        // The point-clamp limit: y-force is −2 T (y + h)/d (eq. 4.13).
        let mut q = p.clone();
        q.clamp_left_x.fill(0.0);
        q.clamp_left_y.fill(0.0);
        q.clamp_right_x.fill(0.0);
        q.clamp_right_y.fill(0.0);
        let mut fx = vec![0.0; 2];
        let mut fy = vec![0.0; 2];
        add_tension_forces(&q, &clamp, &mut fx, &mut fy);
        let d = (q.x[0].powi(2) + (q.y[0] + 10e-3).powi(2) + clamp.z.powi(2)).sqrt();
        assert!((fy[0] + 2.0 * q.tension[0] * (q.y[0] + 10e-3) / d).abs() < 1e-15);
        assert!((fx[0] + 2.0 * q.tension[0] * q.x[0] / d).abs() < 1e-15);
    }

    #[test]
    fn the_symmetric_shortcut_gives_the_same_bits() {
        let mut p = Particles::new(
            vec![0.4e-3, -1.1e-3, 0.0],
            vec![0.05e-3, 0.2e-3, 1e-5],
            vec![8e-6; 3],
            vec![1.0; 3],
        );
        p.tension = vec![3.9e-3, 2.0e-3, 1.0e-3];
        p.clamp_left_x = vec![0.02e-3, -0.03e-3, 0.0];
        p.clamp_left_y = vec![0.01e-3, 0.04e-3, 0.0];
        p.clamp_right_x = p.clamp_left_x.clone();
        p.clamp_right_y = p.clamp_left_y.clone();
        assert!(clamps_symmetric(&p));
        let clamp = ClampPlacement::new(-10e-3, 95.9e-3);
        for i in 0..3 {
            assert_eq!(
                tension_force(&p, &clamp, i),
                tension_force_symmetric(&p, &clamp, i)
            );
        }
        p.clamp_right_y[1] += 1e-6;
        assert!(!clamps_symmetric(&p));
    }

    /// The strain update's stored clamp directions give the tension force
    /// of `tension_force` bit for bit (two clamp points and one), and its
    /// strains are those of `lengths`.
    #[test]
    fn the_stored_clamp_directions_give_the_tension_force_bit_for_bit() {
        let n = 64;
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let mut p = Particles::new(
            (0..n).map(|_| rng.random_range(-1e-3..1e-3)).collect(),
            (0..n).map(|_| rng.random_range(0.0..0.2e-3)).collect(),
            (0..n).map(|_| rng.random_range(3.0e-6..4.0e-6)).collect(),
            vec![1.0; n],
        );
        for i in 0..n {
            p.clamp_left_x[i] = rng.random_range(-0.2e-3..0.2e-3);
            p.clamp_left_y[i] = rng.random_range(-0.2e-3..0.2e-3);
        }
        let (strain, equal) = strain_at(1.962, 0.035);
        for (symmetric, sides) in [
            (true, EQUAL_SIDES),
            (false, EQUAL_SIDES),
            (true, [1.5, 0.5]),
            (false, [0.25, 1.75]),
        ] {
            let clamp = ClampPlacement { sides, ..equal };
            if symmetric {
                p.clamp_right_x = p.clamp_left_x.clone();
                p.clamp_right_y = p.clamp_left_y.clone();
            } else {
                p.clamp_right_x = p.clamp_left_y.iter().map(|v| -v).collect();
                p.clamp_right_y = p.clamp_left_x.clone();
            }
            assert_eq!(clamps_symmetric(&p), symmetric);
            let mut scratch = StrainScratch::default();
            let mut extension = Real::NAN;
            TensionModel::Strain(strain).update(&mut p, &clamp, &mut extension, &mut scratch);
            let (gx, gy) = scratch.pulls();
            for i in 0..n {
                let t = p.tension[i];
                assert_eq!(
                    (-t * gx[i], -t * gy[i]),
                    tension_force(&p, &clamp, i),
                    "{i}"
                );
            }
            let lengths = strain.lengths(&p, &clamp);
            for (s, l) in scratch.strain.iter().zip(&lengths) {
                assert_eq!(*s, l - strain.reference_length);
            }
        }
    }

    /// Unequal sides: the constant model's force is minus the gradient of
    /// its potential `Σ T_i Σ_s σ_s d_s` (central differences), each side
    /// pulling with its share; where a filament's two clamp points
    /// coincide, shares summing to 2 pull as equal sides do.
    #[test]
    fn each_side_pulls_with_its_share() {
        let n = 12;
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let mut p = Particles::new(
            (0..n).map(|_| rng.random_range(-1e-3..1e-3)).collect(),
            (0..n).map(|_| rng.random_range(0.0..0.2e-3)).collect(),
            vec![3.5e-6; n],
            vec![1.0; n],
        );
        for i in 0..n {
            p.clamp_left_x[i] = rng.random_range(-0.2e-3..0.2e-3);
            p.clamp_left_y[i] = rng.random_range(-0.2e-3..0.2e-3);
            p.clamp_right_x[i] = rng.random_range(-0.2e-3..0.2e-3);
            p.clamp_right_y[i] = rng.random_range(-0.2e-3..0.2e-3);
        }
        let clamp = ClampPlacement {
            sides: [1.7, 0.3],
            ..ClampPlacement::new(-10e-3, 95.9e-3)
        };
        let model = TensionModel::Constant { total: 1.962 };
        let mut ext = Real::NAN;
        model.update(&mut p, &clamp, &mut ext, &mut StrainScratch::default());
        let potential = |q: &Particles| model.potential(q, &clamp, ext, None);
        let step = 1e-9;
        for i in 0..n {
            let (fx, fy) = tension_force(&p, &clamp, i);
            let mut q = p.clone();
            q.x[i] += step;
            let plus = potential(&q);
            q.x[i] -= 2.0 * step;
            let gx = (plus - potential(&q)) / (2.0 * step);
            let mut q = p.clone();
            q.y[i] += step;
            let plus = potential(&q);
            q.y[i] -= 2.0 * step;
            let gy = (plus - potential(&q)) / (2.0 * step);
            let scale = fx.hypot(fy);
            assert!((fx + gx).abs() < 1e-5 * scale, "{i}: {fx} vs {}", -gx);
            assert!((fy + gy).abs() < 1e-5 * scale, "{i}: {fy} vs {}", -gy);
            // Each side's pull is its share of the filament's tension.
            let pull = |sides| {
                force_towards(
                    &ClampPlacement { sides, ..clamp },
                    p.x[i],
                    p.y[i],
                    p.tension[i],
                    (p.clamp_left_x[i], p.clamp_left_y[i]),
                    (p.clamp_right_x[i], p.clamp_right_y[i]),
                )
            };
            let (left, right) = (pull([1.0, 0.0]), pull([0.0, 1.0]));
            assert!((fx - (1.7 * left.0 + 0.3 * right.0)).abs() < 1e-12 * scale);
            assert!((fy - (1.7 * left.1 + 0.3 * right.1)).abs() < 1e-12 * scale);
        }
        // Coinciding clamp points: the shares only add up.
        p.clamp_right_x = p.clamp_left_x.clone();
        p.clamp_right_y = p.clamp_left_y.clone();
        let even = ClampPlacement::new(-10e-3, 95.9e-3);
        for i in 0..n {
            let (ux, uy) = tension_force(&p, &clamp, i);
            let (ex, ey) = tension_force(&p, &even, i);
            assert!(
                (ux - ex).abs() < 1e-15 * ex.hypot(ey) && (uy - ey).abs() < 1e-15 * ex.hypot(ey)
            );
        }
    }

    /// The Newton step of the parallel pass: exact (Σ T = T, the sorted
    /// solve's ΔL) when the taut set holds at the new ΔL, refused when a
    /// filament would change sides, and the parts' order of combination
    /// is fixed.
    #[test]
    fn the_chunked_newton_step_is_exact_or_refused() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (mut exact_steps, mut refused) = (0, 0);
        for trial in 0..300 {
            let n = 20 + trial % 80;
            let s: Vec<Real> = (0..n).map(|_| rng.random_range(-1e-4..1e-4)).collect();
            let c: Vec<Real> = (0..n).map(|_| rng.random_range(1e3..2e3)).collect();
            let total = rng.random_range(0.05..3.0);
            let root = solve_extension_sorted(&s, &c, total);
            // A guess near the root (as from the previous evaluation) or far.
            let guess =
                root + rng.random_range(-1.0..1.0) * if trial % 2 == 0 { 1e-8 } else { 1e-4 };
            let parts: Vec<NewtonPart> = s
                .chunks(n / 3 + 1)
                .zip(c.chunks(n / 3 + 1))
                .map(|(s, c)| {
                    let mut part = NewtonPart::default();
                    for (s, c) in s.iter().zip(c) {
                        part.add(*s, *c, guess);
                    }
                    part
                })
                .collect();
            let taut = |x: Real| s.iter().map(|s| s + x > 0.0).collect::<Vec<_>>();
            match extension_from_parts(&parts, guess, total) {
                Ok(x) => {
                    exact_steps += 1;
                    assert_eq!(taut(x), taut(guess), "the taut set held");
                    let sum: Real = s.iter().zip(&c).map(|(s, c)| c * (s + x).max(0.0)).sum();
                    assert!(
                        (sum - total).abs() <= 1e-12 * total,
                        "Σ T = {sum} vs {total}"
                    );
                    assert!(
                        (x - root).abs() <= 1e-12 * (root.abs() + 1e-4),
                        "{x} vs {root}"
                    );
                }
                Err(start) => {
                    refused += 1;
                    assert!(start.is_finite());
                    // The serial solve from there still finds the root.
                    let x = solve_extension(&s, &c, total, start);
                    assert!((x - root).abs() <= 1e-12 * (root.abs() + 1e-4));
                }
            }
        }
        assert!(
            exact_steps > 100 && refused > 20,
            "{exact_steps} exact, {refused} refused"
        );
        // No previous ΔL (the first evaluation): the serial solve.
        assert!(
            extension_from_parts(&[], Real::NAN, 1.0)
                .unwrap_err()
                .is_nan()
        );
    }

    #[test]
    fn constant_tension_shares_the_load() {
        let mut p = Particles::new(vec![0.0; 4], vec![0.0; 4], vec![1.0; 4], vec![1.0; 4]);
        let clamp = ClampPlacement::new(-1.0, 1.0);
        TensionModel::Constant { total: 2.0 }.update(
            &mut p,
            &clamp,
            &mut 0.0,
            &mut StrainScratch::default(),
        );
        assert_eq!(p.tension, vec![0.5; 4]);
    }

    #[test]
    fn extension_solve_is_exact_and_never_negative() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for trial in 0..200 {
            let n = 1 + trial % 50;
            let s: Vec<Real> = (0..n).map(|_| rng.random_range(-1e-4..1e-4)).collect();
            let c: Vec<Real> = (0..n).map(|_| rng.random_range(1e3..2e3)).collect();
            let total = rng.random_range(0.01..3.0);
            let guess = if trial % 3 == 0 {
                Real::NAN
            } else {
                rng.random_range(-1e-3..1e-3)
            };
            let x = solve_extension(&s, &c, total, guess);
            let t: Vec<Real> = s
                .iter()
                .zip(&c)
                .map(|(s, c)| c * (s + x).max(0.0))
                .collect();
            let sum: Real = t.iter().sum();
            assert!(
                (sum - total).abs() <= 1e-12 * total,
                "Σ T = {sum} vs {total}"
            );
            assert!(t.iter().all(|&t| t >= 0.0));
            let exact = solve_extension_sorted(&s, &c, total);
            assert!(
                (x - exact).abs() <= 1e-12 * (x.abs() + 1e-4),
                "{x} vs {exact}"
            );
        }
        // Some filaments slack: a wide spread of strains and a small load.
        let s = vec![1e-3, 0.0, -1e-3, -2e-3];
        let c = vec![1.0e3; 4];
        // Only the longest is taut: 1e3 (1e-3 + ΔL) = 0.5 → ΔL = −0.5e-3.
        let x = solve_extension(&s, &c, 0.5, 0.0);
        assert!((x - (-0.5e-3)).abs() < 1e-15, "{x}");
        // A larger load makes two taut: 1e3 (1e-3 + 0 + 2ΔL) = 2 → ΔL = 0.5e-3.
        let x = solve_extension(&s, &c, 2.0, -1.0);
        assert!((x - 0.5e-3).abs() < 1e-15, "{x}");
    }

    #[test]
    fn strain_tension_sums_to_the_load_and_tends_to_constant_for_long_hanging_tows() {
        // A pile of 50 particles at different heights and lateral places.
        let n = 50;
        let x: Vec<Real> = (0..n).map(|i| (i as Real - 25.0) * 17e-6).collect();
        let y: Vec<Real> = (0..n).map(|i| 8.56e-6 + (i % 5) as Real * 15e-6).collect();
        let mut p = Particles::new(x, y, vec![8.56e-6; n], vec![1.0; n]);
        let clamp = ClampPlacement::new(-10e-3, 95.9e-3);
        let d = (10e-3f64).hypot(95.9e-3);
        let beta: Real = (10e-3f64 / 95.9e-3).atan();
        let model = |extra: Real| StrainTension {
            total: 1.962,
            modulus: 230e9,
            extra_length: extra,
            beta,
            bar_radius: 3e-3,
            reference_length: 2.0 * (d + beta * 3e-3),
        };
        let mut ext = Real::NAN;
        TensionModel::Strain(model(0.0)).update(
            &mut p,
            &clamp,
            &mut ext,
            &mut StrainScratch::default(),
        );
        let sum: Real = p.tension.iter().sum();
        assert!((sum - 1.962).abs() < 1e-12, "Σ T_i = {sum}");
        assert!(p.tension.iter().all(|&t| t >= 0.0));
        let spread = |t: &[Real]| {
            let (lo, hi) = t.iter().fold((Real::INFINITY, 0.0 as Real), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
            (hi - lo) / (1.962 / n as Real)
        };
        // Higher filaments are longer and carry more (thesis fig. 4.18).
        let stiff = spread(&p.tension);
        assert!(
            stiff > 0.05,
            "the tensions differ in the stiff tow: {stiff}"
        );
        for (extra, bound) in [(0.3, stiff), (1e3, 1e-3), (1e9, 1e-9)] {
            TensionModel::Strain(model(extra)).update(
                &mut p,
                &clamp,
                &mut ext,
                &mut StrainScratch::default(),
            );
            let s = spread(&p.tension);
            assert!(s < bound, "L_e = {extra} m: relative spread of T_i {s}");
            assert!((p.tension.iter().sum::<Real>() - 1.962).abs() < 1e-12);
        }
    }

    #[test]
    fn clamps_place_the_bundle() {
        let bundle = vec![
            Vec2::new(-1.0, 2.0),
            Vec2::new(1.0, 2.0),
            Vec2::new(0.0, 4.0),
        ];
        let mut p = Particles::new(vec![0.0; 3], vec![0.0; 3], vec![1.0; 3], vec![1.0; 3]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        ClampModel::Bundle.assign(&mut p, &bundle, &mut rng);
        let cy = 8.0 / 3.0;
        assert_eq!((p.clamp_left_x[0], p.clamp_left_y[0]), (-1.0, 2.0 - cy));
        assert_eq!(p.clamp_left_x, p.clamp_right_x);
        let mut q = p.clone();
        ClampModel::Twisted { angle: 0.0 }.assign(&mut q, &bundle, &mut rng);
        assert_eq!(p, q, "a twisted clamp with φ = 0 is the bundle clamp");
        ClampModel::Twisted { angle: 0.5 }.assign(&mut q, &bundle, &mut rng);
        for i in 0..3 {
            // Rotations keep the distance to the centroid and turn by ∓φ.
            let l = Vec2::new(q.clamp_left_x[i], q.clamp_left_y[i]);
            let r = Vec2::new(q.clamp_right_x[i], q.clamp_right_y[i]);
            let o = Vec2::new(p.clamp_left_x[i], p.clamp_left_y[i]);
            assert!((l.norm() - o.norm()).abs() < 1e-12 && (r.norm() - o.norm()).abs() < 1e-12);
            let turn = |a: Vec2| (o.x * a.y - o.y * a.x).atan2(o.dot(a));
            assert!((turn(l) + 0.5).abs() < 1e-12 && (turn(r) - 0.5).abs() < 1e-12);
        }
        let mut big = Particles::new(
            vec![0.0; 200],
            vec![0.0; 200],
            vec![1.0; 200],
            vec![1.0; 200],
        );
        let bundle: Vec<Vec2> = (0..200)
            .map(|k| Vec2::new(k as Real, (k * k % 7) as Real))
            .collect();
        ClampModel::Randomized.assign(&mut big, &bundle, &mut rng);
        let moved_left = (0..200)
            .filter(|&i| big.clamp_left_x[i] != bundle[i].x - 99.5)
            .count();
        assert!(moved_left > 190, "the left correspondence is shuffled");
        assert_ne!(
            big.clamp_left_x, big.clamp_right_x,
            "independently at each clamp"
        );
        let mut sorted = big.clamp_left_x.clone();
        sorted.sort_by(Real::total_cmp);
        assert!(
            (sorted[0] + 99.5).abs() < 1e-12 && (sorted[199] - 99.5).abs() < 1e-12,
            "a permutation of the bundle"
        );
    }
}
