//! Continuum fields (docs/model.md §7): hexagonal packings, static
//! balance on real equilibria, the coarse-graining identity, principal
//! stresses.

mod common;

use towspread::case::Case;
use towspread::fields::stress::Tensor2;
use towspread::fields::voronoi::CellStatus;
use towspread::fields::{self, FieldSettings, Fields};
use towspread::force::ContactLaw;
use towspread::force::ForceField;
use towspread::force::contact::LinearSpringDashpot;
use towspread::force::tension::{ClampPlacement, TensionModel};
use towspread::math::{MM, Real};
use towspread::neighbor::VerletList;
use towspread::particles::Particles;
use towspread::simulation::Simulation;

const HEX_NU: Real = 0.906_899_682_117_108_9; // π / (2√3)

/// A parallelogram patch of touching disks of radius `a` (a convex patch,
/// so every particle off its hull has all six neighbours), lowest row at
/// height `y0`.
fn hex_patch(m: usize, a: Real, y0: Real) -> Particles {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for j in 0..m {
        for i in 0..m {
            x.push(2.0 * a * i as Real + a * j as Real);
            y.push(y0 + 3f64.sqrt() * a * j as Real);
        }
    }
    let n = x.len();
    Particles::new(x, y, vec![a; n], vec![1.0; n])
}

/// Forces that vanish for touching disks (a contact law at zero overlap).
fn quiet_field() -> ForceField {
    let law = LinearSpringDashpot {
        stiffness: 1.0,
        damping: 0.0,
    };
    ForceField::new(
        ContactLaw::spring_dashpot(law),
        ContactLaw::spring_dashpot(law),
        TensionModel::Constant { total: 0.0 },
        ClampPlacement::new(-1.0, 1.0),
        0.0,
    )
}

fn fields_of(p: &Particles, settings: &FieldSettings) -> Fields {
    let mut p = p.clone();
    let mut list = VerletList::new(0.3 * p.radius[0]);
    list.rebuild(&mut p);
    fields::compute(&quiet_field(), &p, &list, 1e-3, settings).unwrap()
}

/// Every interior Voronoi cell of a perfect hexagonal patch is the regular
/// hexagon of area 2√3 a², ν = π/(2√3) to 1e-6 (thesis §4.5: "ν ≅ 0.91");
/// on the bar, the bottom row's cells are clipped at y = 0 by the mirror
/// images: area (2 + √3) a², ν = π/(2+√3).
#[test]
fn hexagonal_patch_has_the_close_packed_volume_fraction() {
    let a = 8.56e-6;
    let m = 14;
    // Far above the bar: the mirror images do not touch the patch.
    let f = fields_of(&hex_patch(m, a, 30.0 * a), &FieldSettings::default());
    let ok: Vec<_> = f
        .particles
        .iter()
        .filter(|q| q.cell == CellStatus::Ok)
        .collect();
    // The hull of the parallelogram has 4(m − 1) particles; all others are interior.
    assert_eq!(ok.len(), m * m - 4 * (m - 1), "interior cells");
    for q in &ok {
        let nu = q.volume_fraction.unwrap();
        assert!((nu - HEX_NU).abs() < 1e-6, "particle {}: ν = {nu}", q.id);
        assert!((q.cell_area.unwrap() - 2.0 * 3f64.sqrt() * a * a).abs() < 1e-6 * a * a);
    }
    assert!(f.summary.cells_unbounded + f.summary.cells_open == 4 * (m - 1));
    // Resting on the bar.
    let f = fields_of(
        &hex_patch(m, a, a * (1.0 - 1e-9)),
        &FieldSettings::default(),
    );
    let bottom: Vec<_> = f
        .particles
        .iter()
        .filter(|q| q.on_bar && q.cell == CellStatus::Ok)
        .collect();
    assert_eq!(bottom.len(), m - 2, "bottom row minus its two ends");
    for q in &bottom {
        let nu = q.volume_fraction.unwrap();
        assert!(
            (nu - std::f64::consts::PI / (2.0 + 3f64.sqrt())).abs() < 1e-6,
            "bottom {}: ν = {nu}",
            q.id
        );
    }
    for q in f
        .particles
        .iter()
        .filter(|q| !q.on_bar && q.cell == CellStatus::Ok)
    {
        assert!((q.volume_fraction.unwrap() - HEX_NU).abs() < 1e-6);
    }
}

/// The coarse-grained volume fraction in the interior of a large hexagonal
/// patch tends to π/(2√3). With the default kernel (w = a, cut-off 3w) the
/// lattice still shows through (measured 2.2 %); with w = 2a the lattice
/// harmonics vanish and what is left is the cut-off's ringing (0.4 %);
/// with the cut-off moved to 6w the value is exact to 1e-6.
#[test]
fn coarse_grained_volume_fraction_tends_to_the_hexagonal_value() {
    let a = 1.0e-5;
    let m = 40;
    let p = hex_patch(m, a, 100.0 * a);
    let cx = p.x.iter().sum::<Real>() / p.len() as Real;
    let cy = p.y.iter().sum::<Real>() / p.len() as Real;
    // The rhombus (side 2ma, 60°) has an inscribed circle of radius √3 m a / 2; stay inside it.
    let inside = 0.4 * 3f64.sqrt() * m as Real * a;
    for (width, cutoff, tol) in [(1.0, 3.0, 0.025), (2.0, 3.0, 5e-3), (2.0, 6.0, 1e-6)] {
        let settings = FieldSettings {
            cg_width_radii: width,
            cg_cutoff: cutoff,
            ..FieldSettings::default()
        };
        let f = fields_of(&p, &settings);
        let reach = f.cg.kernel.reach();
        let (mut worst, mut seen): (Real, usize) = (0.0, 0);
        for (k, nu) in f.cg.volume_fraction.iter().enumerate() {
            let g = f.cg.grid.point(k);
            if (g.x - cx).hypot(g.y - cy) < inside - reach {
                worst = worst.max((nu - HEX_NU).abs());
                seen += 1;
            }
        }
        assert!(seen > 200, "{seen} interior grid points");
        assert!(
            worst < tol,
            "w = {width} a, cut-off {cutoff} w: |ν − π/2√3| up to {worst}"
        );
    }
}

fn run(extra: &[&str]) -> Simulation {
    let case = common::small_case(extra);
    let mut sim = Simulation::new(case.spec()).unwrap();
    sim.run().unwrap();
    sim
}

/// On a real equilibrium: (1) the coarse-grained stress integrated over the
/// cross-section equals Σ_contacts f ⊗ b (pairs: b = r_j − r_i; bar:
/// contact point − centre), computed here from positions, to 1e-6, and
/// equals Σ_i A_i σ_i summed from the Voronoi side; (2) that total is the
/// virial of the tension forces, Σ_i r_i ⊗ t_i / h_p (static balance: the
/// contacts carry exactly what the tension applies), to the solver's
/// residual; (3) the principal stresses of every cell satisfy
/// σ_1 + σ_2 = σ_xx + σ_yy, σ_1 σ_2 = det σ, P = −(σ_1 + σ_2)/2 to
/// round-off, and the stress is symmetric and compressive in the bulk.
#[test]
fn equilibrium_fields_obey_the_integral_identities() {
    let sim = run(&[]);
    let h = sim.spec.heights[0];
    let f = fields::of_simulation(&sim, h, &FieldSettings::default()).unwrap();
    let hp = f.contact_length;
    let q = &f.particles;
    let pos = |k: usize| (q[k].x, q[k].y);
    // Σ f ⊗ b from positions.
    let mut expect = Tensor2::default();
    let mut bar = 0;
    for c in &f.contacts {
        let (xi, yi) = pos(c.i);
        let b = match c.j {
            Some(j) => {
                let (xj, yj) = pos(j);
                (xj - xi, yj - yi)
            }
            None => {
                bar += 1;
                (0.0, -yi)
            }
        };
        expect += Tensor2 {
            xx: c.f.x * b.0,
            xy: c.f.x * b.1,
            yx: c.f.y * b.0,
            yy: c.f.y * b.1,
        };
    }
    assert!(
        bar > 10 && f.contacts.len() > 150,
        "{bar} of {}",
        f.contacts.len()
    );
    let cell = f.cg.grid.spacing * f.cg.grid.spacing;
    let mut cg = Tensor2::default();
    f.cg.stress.iter().for_each(|t| cg += t.scaled(cell));
    let mut voronoi = Tensor2::default();
    q.iter().for_each(|p| voronoi += p.moment);
    let scale = expect.xx.abs() + expect.yy.abs();
    for (name, got) in [("cg", cg), ("voronoi", voronoi)] {
        for (a, b) in [
            (got.xx, expect.xx),
            (got.xy, expect.xy),
            (got.yx, expect.yx),
            (got.yy, expect.yy),
        ] {
            assert!((a - b).abs() < 1e-6 * scale, "{name}: {a} vs {b}");
        }
    }
    assert!(
        expect.xx < 0.0 && expect.yy < 0.0,
        "compressive: {expect:?}"
    );

    // The virial of the tension: Σ_i r_i ⊗ t_i / h_p, with the residual
    // forces' moment as the bound.
    let field = sim.field(h, 0.0).unwrap().without_dissipation();
    let b = field.breakdown(&sim.particles, &sim.list);
    let p = &sim.particles;
    let (mut vxx, mut vyy, mut bound) = (0.0, 0.0, 0.0);
    for i in 0..p.len() {
        vxx += p.x[i] * b.tension_x[i] / hp;
        vyy += p.y[i] * b.tension_y[i] / hp;
        let (rx, ry) = b.total(i);
        bound += rx.hypot(ry) * p.x[i].hypot(p.y[i]) / hp;
    }
    assert!(bound < 1e-3 * scale, "residual moment {bound} vs {scale}");
    assert!(
        (expect.xx - vxx).abs() <= bound + 1e-9 * scale,
        "xx {} vs {vxx}",
        expect.xx
    );
    assert!(
        (expect.yy - vyy).abs() <= bound + 1e-9 * scale,
        "yy {} vs {vyy}",
        expect.yy
    );

    // Principal stresses, every particle with a cell.
    let ok: Vec<_> = q.iter().filter(|p| p.cell == CellStatus::Ok).collect();
    assert!(ok.len() > 40, "{} cells", ok.len());
    for p in &ok {
        let s = p.stress.unwrap();
        let pr = s.principal();
        let m = s.xx.abs() + s.yy.abs() + s.shear().abs();
        assert!((pr.s1 + pr.s2 - (s.xx + s.yy)).abs() <= 1e-13 * m);
        assert!((pr.s1 * pr.s2 - s.det()).abs() <= 1e-13 * m * m);
        assert!((s.pressure() + 0.5 * (pr.s1 + pr.s2)).abs() <= 1e-13 * m);
        assert!(
            (s.xy - s.yx).abs() <= 1e-12 * m,
            "central forces: symmetric"
        );
        if p.contacts >= 3 {
            assert!(s.pressure() > 0.0, "particle {} in compression", p.id);
        }
    }
}

/// The thesis's check (§4.5): the bar's normal force divided by
/// (contact width × h_p) equals the Voronoi-averaged σ_yy of the bottom
/// layer, within 5 %, on the thesis's own case (500 particles, h = 5 mm).
/// The Voronoi average sits half a layer above the bar and misses part of
/// the bottom layer's own tension load, so the agreement improves with the
/// number of layers (docs/fields.md gives the numbers: 7.7 % with 100
/// particles at h = 10 mm, 1.9 % here).
#[test]
fn bar_pressure_matches_the_bottom_layer_stress() {
    let sim = run(&["model.particles=500", "setup.heights_mm=[5]"]);
    let h = sim.spec.heights[0];
    let f = fields::of_simulation(&sim, h, &FieldSettings::default()).unwrap();
    let c = &f.summary.bar_check;
    assert!(c.bottom_cells > 30, "{c:?}");
    // The bar force is the one the balance reports.
    let field = sim.field(h, 0.0).unwrap();
    let (balance, _) = towspread::observables::balance(&field, &sim.particles, &sim.list);
    assert!((c.normal_force_n - balance.bar_reaction_n).abs() < 1e-12 * c.normal_force_n);
    assert!((c.contact_width_mm - balance.contact_width / MM).abs() < 1e-9);
    let ratio = c.ratio.unwrap();
    assert!((ratio - 1.0).abs() < 0.05, "{c:?}");
    assert!(c.bottom_syy_mpa.unwrap() < 0.0);
}

/// Thesis §4.5: a bidisperse tow's pressure field is more inhomogeneous
/// (higher coefficient of variation of P over interior particles) and
/// carries far more shear stress than the monodisperse one. Here
/// "bidisperse 2" (R_s = 0.9, n_1 = 0.5, same ⟨a⟩) against monodisperse,
/// 500 particles at h = 5 mm, both from the same kind of starting bundle
/// (measured: CV 0.60 vs 0.47, ⟨|τ_xy|⟩ 0.047 vs 0.0048 MPa; more seeds
/// and R_s = 0.973 in docs/fields.md).
#[test]
fn bidisperse_pressure_is_more_inhomogeneous_than_monodisperse() {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let case = Case::default_case(&[
        "model.particles=500".into(),
        "setup.heights_mm=[5]".into(),
        "output.history=false".into(),
        "solver.force_tolerance=1e-4".into(),
    ])
    .unwrap();
    let summary = |ratio: Real| {
        let n = 500;
        let mean = case.spec().material.particle_radius(n);
        let a2 = mean / (0.5 * ratio + 0.5);
        let mut radii: Vec<Real> = (0..n)
            .map(|k| if k < n / 2 { ratio * a2 } else { a2 })
            .collect();
        radii.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        let pos = towspread::tow::hex_bundle(&radii);
        let state = (
            pos.iter().map(|p| p.x).collect(),
            pos.iter().map(|p| p.y).collect(),
            radii,
        );
        let mut sim = Simulation::with_state(case.spec(), Some(state)).unwrap();
        assert!(sim.run().unwrap()[0].converged);
        fields::of_simulation(&sim, 5.0 * MM, &FieldSettings::default())
            .unwrap()
            .summary
    };
    let mono = summary(1.0);
    let bi = summary(0.9);
    let (cm, cb) = (mono.pressure_cv.unwrap(), bi.pressure_cv.unwrap());
    assert!(
        cb > 1.15 * cm,
        "CV of P: bidisperse {cb} vs monodisperse {cm}"
    );
    let (tm, tb) = (
        mono.shear_mean_abs_mpa.unwrap(),
        bi.shear_mean_abs_mpa.unwrap(),
    );
    assert!(
        tb > 4.0 * tm,
        "⟨|τ_xy|⟩: bidisperse {tb} vs monodisperse {tm}"
    );
    // Same load, similar mean pressure (the pressure level is set by the tension).
    let (pm, pb) = (
        mono.pressure_mean_mpa.unwrap(),
        bi.pressure_mean_mpa.unwrap(),
    );
    assert!((pb - pm).abs() < 0.1 * pm, "⟨P⟩ {pb} vs {pm}");
}
