//! The 3D chain model against analytic limits (docs/chains.md §6): an
//! elastic chain's stretch, a cantilever's deflection, a chain over a
//! frictionless bar (equal tension both sides, the bar's push T/R per unit
//! length, the force balance), two side-by-side chains' line contact, and
//! Newton's third law.

// Node components are indexed together, as in the model.
#![allow(clippy::needless_range_loop)]

use towspread::geometry::BarGeometry;
use towspread::math::{MM, Real};
use towspread::models::chains::build::{ChainPath, Grading, Layout, TowSpec};
use towspread::models::chains::{Axial, Bar, ChainLaw, ChainTow};
use towspread::solver::{Fire, Model, RelaxContext};

mod common;

fn context(reference_load: Real) -> RelaxContext {
    common::relax_context(reference_load, 10.0)
}

/// FIRE from the time step τ/2 of masses scaled by τ (at most 1.5 τ),
/// to a residual `tol`.
fn relax(tow: &mut ChainTow, reference_load: Real, tol: Real, max_steps: u64) -> u64 {
    let tau = 1e-3;
    tow.scale_masses(tau);
    let fire = Fire::with_defaults(0.5 * tau, 3.0, tol, max_steps, 1.0);
    let out = towspread::solver::Relaxer::Fire(fire)
        .relax::<_, 3>(tow, &context(reference_load))
        .expect("relaxes");
    if !out.converged {
        let worst = (0..tow.mass.len())
            .max_by(|&a, &b| {
                let fa: Real = (0..3).map(|c| tow.f[c][a].powi(2)).sum();
                let fb: Real = (0..3).map(|c| tow.f[c][b].powi(2)).sum();
                fa.total_cmp(&fb)
            })
            .unwrap();
        eprintln!(
            "worst node {worst} of {}: f = {:?} at {:?}",
            tow.mass.len(),
            [tow.f[0][worst], tow.f[1][worst], tow.f[2][worst]],
            tow.position(worst)
        );
    }
    assert!(
        out.converged,
        "not converged: {} after {}",
        out.stop_measure, out.iterations
    );
    out.iterations
}

fn law(axial: Axial, bending: Real, chains: usize, nodes: usize) -> ChainLaw {
    ChainLaw {
        axial,
        bending: vec![bending; chains],
        contact_stiffness: 0.0,
        contact_damping: 0.0,
        bars: Vec::new(),
        virtual_damping: vec![0.0; chains * nodes],
        quadrature: 2,
        contact_zone: None,
        contact_friction: None,
        cohesion: None,
        spacing: 0.0,
    }
}

/// Two chains of `nodes` nodes each (unit masses, radius `a`), their
/// positions `x` one after the other, with neighbour skin `skin`.
fn two_chains(
    x: [Vec<Real>; 3],
    nodes: usize,
    a: Real,
    rest: Vec<Real>,
    law: ChainLaw,
    skin: Real,
) -> ChainTow {
    ChainTow::new(
        2,
        nodes,
        x,
        vec![1.0; 2 * nodes],
        vec![a; 2],
        rest,
        law,
        skin,
    )
}

/// A straight chain along z of `segments` equal segments of total length `length`.
fn straight(segments: usize, length: Real, x0: Real) -> ([Vec<Real>; 3], Vec<Real>) {
    let n = segments + 1;
    let l = length / segments as Real;
    let x = [
        vec![x0; n],
        vec![0.0; n],
        (0..n).map(|k| k as Real * l).collect(),
    ];
    (x, vec![l; segments])
}

#[test]
fn an_elastic_chain_stretches_by_t_l_over_e_a() {
    // E A = 53 N (N = 500 chains of T300), L = 0.2 m, T = 3.9 mN.
    let (ea, length, t, segments) = (53.0, 0.2, 3.924e-3, 20);
    let (x, rest) = straight(segments, length, 0.0);
    let nodes = segments + 1;
    let axial = Axial::Elastic {
        stiffness: vec![ea / length],
        load: None,
    };
    let mut tow = ChainTow::new(
        1,
        nodes,
        x,
        vec![1.0; nodes],
        vec![1e-5],
        rest,
        law(axial, 0.0, 1, nodes),
        1e-5,
    );
    tow.set_fixed(nodes - 1, false);
    tow.loads.push((nodes - 1, [0.0, 0.0, t]));
    relax(&mut tow, t, 1e-9, 200_000);
    let stretch = tow.x[2][nodes - 1] - length;
    let expected = t * length / ea;
    assert!(
        (stretch / expected - 1.0).abs() < 1e-6,
        "{stretch} vs {expected}"
    );
    for &tension in &tow.tension {
        assert!((tension / t - 1.0).abs() < 1e-6);
    }
}

#[test]
fn a_cantilevered_chain_deflects_by_f_l3_over_3_e_i() {
    // Clamped by holding its first segment, whose middle is the clamp
    // plane (docs/chains.md §2.2); the beam is L long from there.
    let (b, f, segments) = (1.0, 1e-3, 16);
    let l = 1.0 / (segments as Real - 0.5);
    let length = l * segments as Real;
    let (x, rest) = straight(segments, length, 0.0);
    let nodes = segments + 1;
    let axial = Axial::Elastic {
        stiffness: vec![1e4 / length],
        load: None,
    };
    let mut tow = ChainTow::new(
        1,
        nodes,
        x,
        vec![1.0; nodes],
        vec![1e-3],
        rest,
        law(axial, b, 1, nodes),
        1e-3,
    );
    tow.set_fixed(1, true);
    tow.set_fixed(nodes - 1, false);
    tow.loads.push((nodes - 1, [0.0, -f, 0.0]));
    relax(&mut tow, f, 1e-3, 200_000);
    let beam = length - 0.5 * l;
    let deflection = -tow.x[1][nodes - 1];
    let expected = f * beam.powi(3) / (3.0 * b);
    assert!(
        (deflection / expected - 1.0).abs() < 0.01,
        "{deflection} vs {expected}"
    );
}

/// One chain over a frictionless bar of radius 3 mm at h = 10 mm.
fn over_bar(axial: Axial, bending: Real) -> (ChainTow, BarGeometry) {
    let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).expect("geometry");
    let grading = Grading {
        margin: 0.5 * MM,
        ..TowSpec::t300(g, 1).grading
    };
    let s = Layout::rig(&g).stations(&grading);
    let a = 8.56e-6;
    let path = ChainPath {
        x: 0.0,
        height: a,
        left: [0.0, 0.0],
        right: [0.0, 0.0],
    };
    let nodes = Layout::rig(&g).nodes(&path, &s);
    let n = nodes.len();
    let x = [0, 1, 2].map(|c| nodes.iter().map(|p| p[c]).collect::<Vec<_>>());
    let rest: Vec<Real> = s.windows(2).map(|w| w[1] - w[0]).collect();
    let mut law = law(axial, bending, 1, n);
    law.bars = vec![Bar::spreader(g.bar_radius, 5e8)];
    (
        ChainTow::new(1, n, x, vec![1.0; n], vec![a], rest, law, 2e-6),
        g,
    )
}

#[test]
fn a_chain_over_a_frictionless_bar_has_one_tension_and_pushes_t_over_r() {
    let t = 3.924e-3;
    // Elastic segments: each carries the tension of its own stretch.
    let (mut tow, g) = over_bar(
        Axial::Elastic {
            stiffness: vec![53.0 / 0.2],
            load: Some(t),
        },
        0.0,
    );
    relax(&mut tow, t * 0.05e-3 / 3e-3, 1e-4, 2_000_000);
    // One tension along the chain, the dead weight's.
    for &tension in &tow.tension {
        assert!((tension / t - 1.0).abs() < 1e-4, "{tension} vs {t}");
    }
    // The bar carries what the two spans pull, T (û_first − û_last) (2 T
    // sin β′ with β′ the spans' angle for the chain's axis at R + a), and
    // T/(R + a) per unit length over the middle of the wrap.
    let unit = |k: usize| {
        let d: Vec<Real> = (0..3).map(|c| tow.x[c][k + 1] - tow.x[c][k]).collect();
        let l = d.iter().map(|v| v * v).sum::<Real>().sqrt();
        d.iter().map(|v| v / l).collect::<Vec<_>>()
    };
    let (first, last) = (unit(0), unit(tow.stations - 2));
    let expected = [0, 1, 2].map(|c| t * (first[c] - last[c]));
    for c in 0..3 {
        let total: Real = tow.bar_force.iter().map(|f| f[c]).sum();
        assert!(
            (total - expected[c]).abs() < 5e-3 * expected[1],
            "component {c}: {total} vs {}",
            expected[c]
        );
    }
    assert!((expected[1] / (2.0 * t * g.beta.sin()) - 1.0).abs() < 0.01);
    let segments = tow.segments();
    let top = segments / 2;
    let per_length = (tow.bar_force[top][1] + tow.bar_force[top - 1][1])
        / (tow.rest_length[top] + tow.rest_length[top - 1]);
    let r = g.bar_radius + tow.radius[0];
    assert!(
        (per_length / (t / r) - 1.0).abs() < 0.01,
        "{per_length} vs {}",
        t / r
    );
    // Nothing sideways, and the forces on the free nodes balance.
    assert!(tow.bar_force.iter().all(|f| f[0] == 0.0));
}

#[test]
fn the_node_spacing_keeps_a_uniformly_pulled_chain_evenly_divided() {
    // The strain law pulls with one tension along the chain, so nothing
    // but the node spacing holds a node at its place along it, while the
    // bar's quadrature points push it along where a segment meets the
    // wrap at an angle. With κ = T/L_0 the chain relaxes to the residual
    // 10⁻³ with every segment within 10⁻³ of its rest length, and its
    // tension within 10⁻³ of the dead weight's everywhere.
    let t = 3.924e-3;
    let axial = Axial::Strain {
        stiffness: vec![53.0 / 0.2],
        load: t,
    };
    let (mut tow, _) = over_bar(axial, 0.0);
    let l0: Real = tow.rest_length.iter().sum();
    tow.law.spacing = t / l0;
    let reference = t * 0.05e-3 / 3e-3;
    relax(&mut tow, reference, 1e-3, 200_000);
    for k in 0..tow.segments() {
        let ratio = tow.segment_length(0, k) / tow.rest_length[k];
        assert!((ratio - 1.0).abs() < 1e-3, "segment {k}: l/l0 = {ratio}");
        assert!(
            (tow.tension[k] / t - 1.0).abs() < 1e-3,
            "segment {k}: {}",
            tow.tension[k]
        );
    }
}

#[test]
fn two_side_by_side_chains_push_with_the_contact_stiffness_per_unit_length() {
    // Two straight parallel chains 2a − δ apart, their nodes staggered by
    // a third of a segment or two: the contact force per unit length is
    // k δ whatever the stagger, equal and opposite; with cohesion s F_a
    // less, and F_a refreshes to k δ / (1 + s), the mean at the core.
    use towspread::force::law::Cohesion;
    use towspread::solver::Model;
    let (a, k, delta, segments) = (1e-3, 1e4, 1e-5, 10);
    let length = 0.1;
    let stagger = length / segments as Real / 3.0;
    let sized = Cohesion {
        factor: 4.0,
        reference_force: 0.03 * k * delta,
    };
    for (shift, cohesion) in [
        (0.0, None),
        (stagger, None),
        (2.0 * stagger, None),
        (stagger, Some(sized)),
    ] {
        let (mut x, rest) = straight(segments, length, 0.0);
        let (x2, _) = straight(segments, length, 2.0 * a - delta);
        for c in 0..3 {
            x[c].extend(&x2[c]);
        }
        let nodes = segments + 1;
        for z in &mut x[2][nodes..] {
            *z += shift;
        }
        // Both about z = 0, where the cohesion's core is.
        for z in &mut x[2] {
            *z -= 0.5 * length;
        }
        let axial = Axial::Constant {
            tension: vec![0.0; 2],
        };
        let mut law = law(axial, 0.0, 2, nodes);
        law.contact_stiffness = k;
        law.quadrature = 4;
        law.cohesion = cohesion;
        let mut tow = two_chains(x, nodes, a, rest, law, 1e-4);
        for i in 0..2 * nodes {
            tow.set_fixed(i, false);
        }
        tow.forces_then(false, |_, _, _, _| [0.0; 4]);
        let pull = cohesion.map_or(0.0, |c| c.attraction());
        let (f1, f2): (Real, Real) = (
            tow.f[0][..nodes].iter().sum(),
            tow.f[0][nodes..].iter().sum(),
        );
        assert!((f1 + f2).abs() < 1e-12 * f1.abs(), "third law: {f1} {f2}");
        // Away from the chains' ends every node of the first chain carries
        // k δ over its segment length, half from its own quadrature points
        // and half from the other chain's.
        let l = length / segments as Real;
        let per_node = (k * delta - pull) * l;
        for j in 2..nodes - 2 {
            let fx = tow.f[0][j];
            assert!(
                (-fx / per_node - 1.0).abs() < 1e-9,
                "shift {shift}, node {j}: {fx} vs {per_node}"
            );
        }
        if let Some(c) = cohesion {
            // The chains run along z through the plane z = 0 and touch
            // all along: every point of the core carries k δ.
            let change = Model::<3>::refresh(&mut tow);
            let reference = tow.law.cohesion.unwrap().reference_force;
            let expected = k * delta / (1.0 + c.factor);
            assert!((reference / expected - 1.0).abs() < 1e-12, "{reference}");
            assert!((change - (1.0 - c.reference_force / expected)).abs() < 1e-12);
            assert_eq!(Model::<3>::refresh(&mut tow), 0.0);
        }
        for c in 1..3 {
            let total: Real = tow.f[c].iter().sum();
            assert!(total.abs() < 1e-15, "no force along {c}: {total}");
        }
    }
}

#[test]
fn every_force_is_minus_the_gradient_of_the_energy() {
    let strain = Axial::Strain {
        stiffness: vec![53.0 / 0.2; 2],
        load: 2.0 * 3.924e-3,
    };
    gradient_check(strain.clone(), 0.0, None);
    // The node spacing, as stiff as the chain itself so that its share
    // of every force is large.
    gradient_check(strain.clone(), 53.0 / 0.2, None);
    // Cohesion: −s F_a per unit length of overlap, a third of the
    // contacts' typical push.
    let sized = towspread::force::law::Cohesion {
        factor: 4.0,
        reference_force: 4e8 * 1e-7,
    };
    gradient_check(strain, 0.0, Some(sized));
    let constant = Axial::Constant {
        tension: vec![3.924e-3; 2],
    };
    gradient_check(constant, 53.0 / 0.2, None);
    gradient_check(
        Axial::Elastic {
            stiffness: vec![53.0 / 0.2; 2],
            load: Some(2.0 * 3.924e-3),
        },
        0.0,
        None,
    );
}

fn gradient_check(axial: Axial, spacing: Real, cohesion: Option<towspread::force::law::Cohesion>) {
    // A bent, strained chain over the bar beside a second one, touching
    // it: axial strain with the dead weight's ℓ, bending, line contacts
    // and the bar, against central differences of the energy.
    let (tow, _) = over_bar(
        Axial::Elastic {
            stiffness: vec![53.0 / 0.2],
            load: Some(3.924e-3),
        },
        2.7e-11 * 6.0,
    );
    let n = tow.stations;
    let mut x = tow.x.clone();
    for c in 0..3 {
        x[c].extend(tow.x[c].clone());
    }
    for i in n..2 * n {
        x[0][i] += 1.6e-5;
        x[1][i] += 3e-6 * ((i % 7) as Real - 3.0) / 3.0;
        x[2][i] += 1e-6 * ((i % 5) as Real);
    }
    let mut law = tow.law.clone();
    law.bending = vec![2.7e-11 * 6.0; 2];
    law.contact_stiffness = 4e8;
    law.virtual_damping = vec![0.0; 2 * n];
    law.axial = axial;
    law.spacing = spacing;
    law.cohesion = cohesion;
    let rest = tow.rest_length.clone();
    let mut two = ChainTow::new(2, n, x, vec![1.0; 2 * n], vec![8.56e-6; 2], rest, law, 4e-6);
    assert!(!two.list.pairs.is_empty());
    two.forces_then(false, |_, _, _, _| [0.0; 4]);
    let forces = two.f.clone();
    let h = 1e-9;
    let mut checked = 0;
    for i in (1..2 * n - 1).step_by(7) {
        if two.fixed[i] {
            continue;
        }
        for c in 0..3 {
            let x0 = two.x[c][i];
            two.x[c][i] = x0 + h;
            two.forces_then(false, |_, _, _, _| [0.0; 4]);
            let up = two.energy(&mut ()).potential;
            two.x[c][i] = x0 - h;
            two.forces_then(false, |_, _, _, _| [0.0; 4]);
            let down = two.energy(&mut ()).potential;
            two.x[c][i] = x0;
            let numeric = -(up - down) / (2.0 * h);
            let f = forces[c][i];
            let scale = f.abs().max(1e-7);
            assert!(
                (numeric - f).abs() < 1e-3 * scale,
                "node {i} component {c}: force {f}, −dE/dx {numeric}"
            );
            checked += 1;
        }
    }
    assert!(checked > 50);
}

#[test]
fn a_tow_of_chains_steps_to_the_same_bits_on_one_and_two_threads() {
    // 60 chains (two chunks of the parallel pass) over the bar, 300
    // damped steps from the bundle, with its rebuilds; frictionless, and
    // with friction between the capsules (whose stretches each chunk
    // writes for the pairs it owns).
    use towspread::force::tangential::CundallStrack;
    use towspread::solver::DampedDynamics;
    let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).expect("geometry");
    let trajectory = |threads: usize, friction: bool| {
        common::on_threads(threads, || {
            let mut tow = TowSpec::t300(g, 60).build();
            if friction {
                let k = tow.law.contact_stiffness;
                tow.law.contact_friction = Some(CundallStrack {
                    stiffness: 2.0 / 7.0 * k,
                    damping: 0.0,
                    coefficient: 0.2,
                });
            }
            tow.scale_masses(1e-6);
            towspread::solver::Model::<3>::set_time_step(&mut tow, 0.5e-6);
            let stepper = DampedDynamics {
                time_step: 0.5e-6,
                energy_tolerance: 0.0,
                window: 1,
                max_steps: 1,
            };
            for _ in 0..300 {
                stepper.step::<_, 3>(&mut tow);
            }
            assert!(tow.list.rebuilds > 1);
            if friction {
                assert!(tow.contact_history.stuck_points() > 1000);
            }
            (tow.x.clone(), tow.v.clone())
        })
    };
    for friction in [false, true] {
        let one = trajectory(1, friction);
        let two = trajectory(2, friction);
        assert!(
            one == two,
            "one and two threads differ (friction {friction})"
        );
        assert!(one.0[0].iter().all(|x| x.is_finite()));
    }
}

/// A chain wrapped θ round a bar (R = 3 mm) with friction μ, a tail of
/// 1 mm on each side, the bar sliding at `slide_speed` under it, its
/// stiffness for end tensions up to `ratio` T₁ (T₁ = 1 mN); with the
/// outward directions of its two tails in the (z, y) plane.
fn wrapped(mu: Real, theta: Real, ratio: Real, slide_speed: Real) -> (ChainTow, [[Real; 2]; 2]) {
    use towspread::force::tangential::CundallStrack;
    let (r, a, t1) = (3e-3, 1e-5, 1e-3);
    let k_bar = t1 * ratio.max(1.0) / r / (2e-3 * a);
    let (arc_step, tail, tail_nodes) = (0.05e-3, 1e-3, 10);
    let arc_nodes = (r * theta / arc_step).ceil() as usize;
    let rc = r + a - 1e-3 * a;
    // Tail A (reversed), the arc, tail B: positions in the (y, z) plane
    // about the bar's axis, then shifted to the model's frame.
    let at = |phi: Real| [rc * phi.sin(), rc * phi.cos()];
    let tangent = |phi: Real| [phi.cos(), -phi.sin()];
    let mut pts: Vec<[Real; 2]> = Vec::new();
    let (pa, pb) = (-0.5 * theta, 0.5 * theta);
    for k in (1..=tail_nodes).rev() {
        let (p, t) = (at(pa), tangent(pa));
        let d = tail * k as Real / tail_nodes as Real;
        pts.push([p[0] - d * t[0], p[1] - d * t[1]]);
    }
    for k in 0..=arc_nodes {
        pts.push(at(pa + theta * k as Real / arc_nodes as Real));
    }
    for k in 1..=tail_nodes {
        let (p, t) = (at(pb), tangent(pb));
        let d = tail * k as Real / tail_nodes as Real;
        pts.push([p[0] + d * t[0], p[1] + d * t[1]]);
    }
    let n = pts.len();
    let x = [
        vec![0.0; n],
        pts.iter().map(|p| p[1] - r).collect(),
        pts.iter().map(|p| p[0]).collect(),
    ];
    let rest: Vec<Real> = pts
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .collect();
    let length: Real = rest.iter().sum();
    let axial = Axial::Elastic {
        stiffness: vec![20.0 / length],
        load: None,
    };
    let mut law = law(axial, 0.0, 1, n);
    law.bars = vec![Bar {
        friction: Some(CundallStrack {
            stiffness: 2.0 / 7.0 * k_bar,
            damping: 0.0,
            coefficient: mu,
        }),
        slide_speed,
        ..Bar::spreader(r, k_bar)
    }];
    law.quadrature = 2;
    let tow = ChainTow::new(1, n, x, vec![1.0; n], vec![a], rest, law, 1e-6);
    (tow, [tangent(pa).map(|t| -t), tangent(pb)])
}

/// Damped dynamics of `tow` for `steps` steps at 0.3 τ with virtual
/// damping b = `damping` m/τ, calling `each` after every step.
fn damped_run(
    tow: &mut ChainTow,
    steps: usize,
    damping: Real,
    mut each: impl FnMut(usize, &ChainTow),
) {
    use towspread::solver::DampedDynamics;
    let tau = 1e-3;
    tow.scale_masses(tau);
    tow.law.virtual_damping = tow.mass.iter().map(|m| damping * m / tau).collect();
    let dt = 0.3 * tau;
    towspread::solver::Model::<3>::set_time_step(tow, dt);
    let stepper = DampedDynamics {
        time_step: dt,
        energy_tolerance: 0.0,
        window: 1,
        max_steps: 1,
    };
    for step in 0..steps {
        stepper.step::<_, 3>(tow);
        each(step, tow);
    }
}

/// [`wrapped`] on a still bar, its two ends pulled along their tails with
/// T₁ and T₂ = `ratio` T₁: damped dynamics for `steps` steps; returns how
/// far its T₂ end moved over the last tenth of them, m.
fn capstan(mu: Real, theta: Real, ratio: Real, steps: usize) -> Real {
    let t1 = 1e-3;
    let (mut tow, [out_a, out_b]) = wrapped(mu, theta, ratio, 0.0);
    let n = tow.stations;
    tow.set_fixed(0, false);
    tow.set_fixed(n - 1, false);
    tow.loads.push((0, [0.0, t1 * out_a[1], t1 * out_a[0]]));
    let t2 = ratio * t1;
    tow.loads.push((n - 1, [0.0, t2 * out_b[1], t2 * out_b[0]]));
    let mut mark = 0.0;
    damped_run(&mut tow, steps, 0.005, |step, tow| {
        if step == 9 * steps / 10 {
            mark = tow.x[2][n - 1];
        }
    });
    (tow.x[2][n - 1] - mark).abs()
}

#[test]
fn a_chain_on_a_rough_bar_holds_below_the_capstan_ratio_and_slides_above() {
    // T₂/T₁ = e^{μθ}: hold at 2 % below it, slide at 2 % above, for
    // μθ = 1 and 2.
    for (mu, theta) in [(0.5f64, 2.0f64), (0.5, 4.0)] {
        let limit: Real = (mu * theta).exp();
        let below = capstan(mu, theta, 0.98 * limit, 100_000);
        let above = capstan(mu, theta, 1.02 * limit, 100_000);
        eprintln!(
            "μθ = {}: moved {below:.3e} m below, {above:.3e} m above",
            mu * theta
        );
        assert!(
            above > 100.0 * below.max(1e-12),
            "μθ = {}: below {below}, above {above}",
            mu * theta
        );
    }
}

#[test]
fn a_chain_over_a_sliding_bar_carries_the_capstan_ratio_across_the_wrap() {
    // The +z end held, the −z end pulled with T₁ along its tail, the tow
    // sliding over the bar towards +z (or −z): kinetic friction all along
    // the wrap, so the held side's tension is T₁ e^{±μθ}.
    let t1 = 1e-3;
    for (mu, theta) in [(0.5f64, 2.0f64), (0.5, 4.0)] {
        for sign in [1.0, -1.0] {
            let (mut tow, [out_a, _]) = wrapped(mu, theta, (mu * theta).exp(), sign * 0.1);
            tow.set_fixed(0, false);
            tow.loads.push((0, [0.0, t1 * out_a[1], t1 * out_a[0]]));
            // Light damping (0.005 m/τ) leaves the μθ = 2 belt ringing by
            // ±10 %.
            damped_run(&mut tow, 150_000, 0.02, |_, _| {});
            let segments = tow.segments();
            let (first, last) = (tow.tension[0], tow.tension[segments - 1]);
            let expected = (sign * mu * theta).exp();
            eprintln!(
                "μθ = {}, sliding {sign:+}: T₁ {first:.5e} N, T₂/T₁ {:.5} against {expected:.5}",
                mu * theta,
                last / first
            );
            assert!((first / t1 - 1.0).abs() < 1e-3, "T₁ = {first}");
            assert!(
                (last / first / expected - 1.0).abs() < 0.005,
                "μθ = {}, sliding {sign:+}: {} against {expected}",
                mu * theta,
                last / first
            );
        }
    }
}

#[test]
fn a_strain_chain_over_a_sliding_bar_takes_the_capstan_gradient_through_its_spacing() {
    // Both ends held, the strain law's dead weight, bar friction μ = 2 on
    // a bar sliding towards +z, relaxed by FIRE: the kinetic friction runs
    // along the wrap, the node spacing κ carries the tension's change
    // along the chain, and the +z span's tension is the −z span's times
    // e^{μθ}, θ the angle between the spans. The strain law fixes the
    // mean: the tensions weighted by the rest shares add up to T.
    use towspread::force::tangential::CundallStrack;
    let (t, mu) = (3.924e-3, 2.0);
    for spacing in [300.0, 3000.0] {
        let (mut tow, _) = over_bar(
            Axial::Strain {
                stiffness: vec![53.0 / 0.2],
                load: t,
            },
            0.0,
        );
        let l0: Real = tow.rest_length.iter().sum();
        tow.law.spacing = spacing * t / l0;
        let bar = &mut tow.law.bars[0];
        bar.friction = Some(CundallStrack {
            stiffness: 2.0 / 7.0 * bar.stiffness,
            damping: 0.0,
            coefficient: mu,
        });
        bar.slide_speed = 0.1;
        // 354 370 and 482 221 iterations.
        relax(&mut tow, t * 0.05e-3 / 3e-3, 1e-4, 1_000_000);
        let segments = tow.segments();
        let unit = |k: usize| {
            let i = tow.node(0, k);
            let d = [0, 1, 2].map(|c| tow.x[c][i + 1] - tow.x[c][i]);
            let l = d.iter().map(|v| v * v).sum::<Real>().sqrt();
            d.map(|v| v / l)
        };
        let (first, last) = (unit(0), unit(segments - 1));
        let theta = (0..3).map(|c| first[c] * last[c]).sum::<Real>().acos();
        let (t1, t2) = (tow.tension[0], tow.tension[segments - 1]);
        let mean: Real = (0..segments)
            .map(|k| tow.rest_fraction[k] * tow.tension[k])
            .sum();
        // How far the nodes left their shares of the chain's length.
        let length = tow.chain_length(0);
        let shift = (0..segments)
            .map(|k| (tow.segment_length(0, k) / tow.rest_fraction[k] / length - 1.0).abs())
            .fold(0.0, Real::max);
        eprintln!(
            "κ = {spacing} T/L₀: T₂/T₁ = {:.5} against e^(μθ) = {:.5} (θ = {theta:.5}), mean {:.6e} N, segments off their share by {shift:.2e}",
            t2 / t1,
            (mu * theta).exp(),
            mean
        );
        assert!(
            ((t2 / t1).ln() / (mu * theta) - 1.0).abs() < 0.005,
            "κ = {spacing}: T₂/T₁ = {} against {}",
            t2 / t1,
            (mu * theta).exp()
        );
        assert!((mean / t - 1.0).abs() < 1e-3, "mean {mean} against {t}");
    }
}

#[test]
fn capsules_pressed_into_each_other_are_a_divergence_with_a_diagnosis() {
    let (a, segments, length) = (1e-3, 4, 0.01);
    let (mut x, rest) = straight(segments, length, 0.0);
    let nodes = segments + 1;
    for overlap in [0.1, 0.6] {
        let (x2, _) = straight(segments, length, 2.0 * a * (1.0 - overlap));
        let mut both = x.clone();
        for c in 0..3 {
            both[c].extend(&x2[c]);
        }
        let axial = Axial::Constant {
            tension: vec![0.0; 2],
        };
        let tow = ChainTow::new(
            2,
            nodes,
            both,
            vec![1.0; 2 * nodes],
            vec![a; 2],
            rest.clone(),
            law(axial, 0.0, 2, nodes),
            1e-4,
        );
        let guard = context(1.0).guard;
        let result = tow.check(7, &guard);
        if overlap < guard.overlap_limit {
            assert!(result.is_ok(), "{result:?}");
        } else {
            let e = result.expect_err("an absurd overlap");
            assert!(
                e.quantity.contains("chains 0 and 1 overlap by 0.600"),
                "{}",
                e.quantity
            );
            assert_eq!(e.iteration, 7);
        }
    }
    x[0][0] = 20.0;
    let tow = ChainTow::new(
        1,
        nodes,
        x,
        vec![1.0; nodes],
        vec![a],
        rest,
        law(Axial::Constant { tension: vec![0.0] }, 0.0, 1, nodes),
        1e-4,
    );
    let e = tow
        .check(3, &context(1.0).guard)
        .expect_err("out of the domain");
    assert!(e.quantity.contains("left the domain"), "{}", e.quantity);
}

/// Chain A pressed onto chain B (held in place) with N over its length
/// and pulled along its axis by `pull`: two straight chains of 20
/// segments over 1 mm, capsule friction μ = 0.3, k_t = 2/7 k. Returns the
/// tow and N.
fn pressed_pair(pull_ratio: Real) -> (ChainTow, Real) {
    use towspread::force::tangential::CundallStrack;
    let (a, length, segments, normal) = (1e-5, 1e-3, 20, 1e-3);
    let k = 1e8;
    let nodes = segments + 1;
    let delta = normal / (k * length);
    let (mut x, rest) = straight(segments, length, 0.0);
    let (mut top, _) = straight(segments, length, 0.0);
    top[1].iter_mut().for_each(|y| *y = 2.0 * a - delta);
    for c in 0..3 {
        x[c].append(&mut top[c]);
    }
    let axial = Axial::Elastic {
        stiffness: vec![2000.0 / length; 2],
        load: None,
    };
    let mut law = law(axial, 0.0, 2, nodes);
    law.contact_stiffness = k;
    law.contact_friction = Some(CundallStrack {
        stiffness: 2.0 / 7.0 * k,
        damping: 0.0,
        coefficient: 0.3,
    });
    let mut tow = two_chains(x, nodes, a, rest, law, 1e-6);
    let l = length / segments as Real;
    for j in 0..nodes {
        tow.set_fixed(j, true);
        tow.set_fixed(nodes + j, false);
        let share = if j == 0 || j == segments { 0.5 } else { 1.0 };
        tow.loads
            .push((nodes + j, [0.0, -normal / length * l * share, 0.0]));
    }
    tow.loads
        .push((2 * nodes - 1, [0.0, 0.0, pull_ratio * 0.3 * normal]));
    (tow, normal)
}

/// Damped steps of [`pressed_pair`] at 0.3 τ with light virtual damping:
/// A's mean z displacement at the end and its mean speed over the second
/// half, and the summed virtual damping of A's nodes.
fn pull_pressed_pair(tow: &mut ChainTow, steps: usize) -> (Real, Real, Real) {
    let nodes = tow.stations;
    let mean_z = |tow: &ChainTow| {
        (nodes..2 * nodes)
            .map(|i| tow.x[2][i] - tow.x[2][i - nodes])
            .sum::<Real>()
            / nodes as Real
    };
    let mut half = 0.0;
    damped_run(tow, steps, 0.005, |step, tow| {
        if step + 1 == steps / 2 {
            half = mean_z(tow);
        }
    });
    let z = mean_z(tow);
    let dt = tow.time_step;
    let speed = (z - half) / (dt * (steps - steps / 2) as Real);
    let damping: Real = tow.law.virtual_damping[nodes..].iter().sum();
    (z, speed, damping)
}

#[test]
fn a_capsule_pulled_along_a_rough_neighbour_sticks_below_mu_n_and_slides_above() {
    let steps = 20_000;
    // Below the limit: it holds, stretched by P / (k_t L) (every point
    // of A and of B carries half its length's spring).
    let (mut tow, normal) = pressed_pair(0.9);
    let (z, speed, _) = pull_pressed_pair(&mut tow, steps);
    let expected = 0.9 * 0.3 * normal / (2.0 / 7.0 * 1e8 * 1e-3);
    assert!(
        (z / expected - 1.0).abs() < 0.005,
        "stick: {z:.4e} m against P/(k_t L) = {expected:.4e} m"
    );
    let crept = speed * 0.3e-3 * (steps / 2) as Real;
    eprintln!(
        "stick {z:.4e} m (P/(k_t L) {expected:.4e}), crept {crept:.3e} m over the second half"
    );
    assert!(crept.abs() < 1e-2 * expected, "crept {crept:.3e} m");
    assert!(tow.contact_history.stuck_points() > 0);
    // Above it, A slides at the speed where the virtual damping takes
    // what μN leaves of the pull: (P − μN) / Σ b.
    let (mut tow, normal) = pressed_pair(1.5);
    let (z, speed, damping) = pull_pressed_pair(&mut tow, steps);
    let terminal = 0.5 * 0.3 * normal / damping;
    eprintln!("slide {speed:.4e} m/s ((P − μN)/Σb {terminal:.4e}), moved {z:.3e} m");
    assert!(
        (speed / terminal - 1.0).abs() < 0.005,
        "slide: {speed:.4e} m/s against (P − μN)/Σb = {terminal:.4e} m/s"
    );
    assert!(z > 10.0 * expected);
}

#[test]
fn capsule_friction_keeps_newtons_third_law_and_its_stretch_through_a_rebuild() {
    // A slides over B (both free, no loads, no virtual damping): every
    // evaluation's forces add up to zero with the tangential springs
    // stretched, and a rebuild of the list at the same state changes no
    // force.
    let (mut tow, _) = pressed_pair(0.0);
    let nodes = tow.stations;
    tow.loads.clear();
    for i in 0..2 * nodes {
        tow.set_fixed(i, false);
        if i >= nodes {
            tow.v[0][i] = 3e-3;
            tow.v[2][i] = 1e-2;
        }
    }
    towspread::solver::Model::<3>::set_time_step(&mut tow, 1e-7);
    let mut largest: Real = 0.0;
    for _ in 0..5 {
        tow.forces_then(false, |_, _, _, _| [0.0; 4]);
        for c in 0..3 {
            let total: Real = tow.f[c].iter().sum();
            largest = tow.f[c].iter().fold(largest, |m, f| m.max(f.abs()));
            assert!(total.abs() < 1e-12 * largest, "component {c}: {total}");
        }
    }
    assert!(
        tow.f[2][..nodes].iter().sum::<Real>() > 0.0,
        "B dragged along z"
    );
    assert_eq!(tow.contact_history.stuck_points(), 4 * 20);
    // The same state after a rebuild: no slip (v = 0), the same forces.
    for c in 0..3 {
        tow.v[c].fill(0.0);
    }
    tow.forces_then(false, |_, _, _, _| [0.0; 4]);
    let before = tow.f.clone();
    let builds = tow.list.rebuilds;
    tow.rebuild();
    assert!(tow.list.rebuilds > builds);
    tow.forces_then(false, |_, _, _, _| [0.0; 4]);
    for c in 0..3 {
        for i in 0..2 * nodes {
            assert!(
                (tow.f[c][i] - before[c][i]).abs() <= 1e-12 * largest,
                "node {i}, component {c}: {} vs {}",
                tow.f[c][i],
                before[c][i]
            );
        }
    }
}

/// The winding of every pair of chains: how far the offset of chain j
/// from chain i turns, in the cross-section normal to the tow's centre
/// line (the chains' centroid), from one notch to the other, rad. The
/// notches are held, so it changes only by whole turns, and only where
/// two chains pass through each other.
fn pair_windings(tow: &ChainTow) -> Vec<Real> {
    let (n, stations) = (tow.chains, tow.stations);
    let centre: Vec<[Real; 3]> = (0..stations)
        .map(|k| {
            std::array::from_fn(|a| {
                (0..n).map(|c| tow.x[a][tow.node(c, k)]).sum::<Real>() / n as Real
            })
        })
        .collect();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let mut total = 0.0;
            let mut last: Option<Real> = None;
            for k in 0..stations {
                let (before, after) = (
                    centre[k.saturating_sub(1)],
                    centre[(k + 1).min(stations - 1)],
                );
                let (dy, dz) = (after[1] - before[1], after[2] - before[2]);
                let len = dy.hypot(dz);
                let (pi, pj) = (tow.position(tow.node(i, k)), tow.position(tow.node(j, k)));
                let r: [Real; 3] = std::array::from_fn(|a| pj[a] - pi[a]);
                let angle = (r[1] * dz / len - r[2] * dy / len).atan2(r[0]);
                if let Some(l) = last {
                    let step = angle - l;
                    total += step - std::f64::consts::TAU * (step / std::f64::consts::TAU).round();
                }
                last = Some(angle);
            }
            out.push(total);
        }
    }
    out
}

#[test]
fn a_twisted_tow_keeps_its_helices_through_its_relaxation() {
    // 20 chains twisted 30.4 turns/m (±2.9 turns from the top to each
    // notch) over R = 3 mm at h = 10 mm, contacts everywhere, relaxed by
    // FIRE as the runner does: no pair of chains passes through another,
    // so every pair's winding is the one laid in. Without contacts on
    // the free spans the helices pull straight through one another.
    let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).expect("geometry");
    let relaxed = |zone: Option<Real>| {
        let mut spec = TowSpec::t300(g, 20);
        spec.twist = 30.4;
        spec.contact_zone = zone;
        let mut tow = spec.build();
        let laid = pair_windings(&tow);
        tow.scale_masses(1e-6);
        let fire = Fire::with_defaults(0.5e-6, 1.0, 1e-3, 20_000, 1.0);
        towspread::solver::Relaxer::Fire(fire)
            .relax::<_, 3>(&mut tow, &context(spec.reference_load()))
            .expect("relaxes");
        let passes: Vec<Real> = pair_windings(&tow)
            .iter()
            .zip(&laid)
            .map(|(now, then)| ((now - then) / std::f64::consts::TAU).round())
            .collect();
        (laid, passes.iter().filter(|&&p| p != 0.0).count())
    };
    let (laid, passed) = relaxed(None);
    // A rigid twist turns every pair by 2π t L₀ = 36.9 rad.
    let full = std::f64::consts::TAU * 30.4 * 0.1934;
    assert!(
        laid.iter().all(|w| (w - full).abs() < 0.05 * full),
        "laid windings {laid:?}"
    );
    assert_eq!(passed, 0, "{passed} pairs passed through each other");
    let (_, passed) = relaxed(Some(1.0 * MM));
    assert!(
        passed > 100,
        "{passed} of 190 pairs passed without span contacts"
    );
}

/// A line of bars whose apexes lie on the bundle's straight path from
/// notch to notch wraps no chain: the tow as laid is in equilibrium (FIRE
/// stops at once) and keeps its round bundle's width on every bar. The
/// same line with its middle bar raised 3 mm bends the tow round it and
/// is far from equilibrium as laid.
#[test]
fn a_straight_line_of_bars_wraps_nothing_and_spreads_nothing() {
    use towspread::geometry::line::{BarSide, Line, LineBar};
    let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).expect("geometry");
    let chains = 20;
    let spec = TowSpec::t300(g, chains);
    let a = spec.radius();
    let bundle = towspread::tow::hex_bundle(&vec![a; chains]);
    let cy = bundle.iter().map(|b| b.y).sum::<Real>() / chains as Real;
    let width = |xs: &mut dyn Iterator<Item = Real>| {
        let v: Vec<Real> = xs.collect();
        let (lo, hi) = v
            .iter()
            .fold((Real::INFINITY, Real::NEG_INFINITY), |(l, h), &x| {
                (l.min(x), h.max(x))
            });
        hi - lo + 2.0 * a
    };
    let bundle_width = width(&mut bundle.iter().map(|b| b.x));
    let line = |raise: Real| Line {
        notches: [[-96.2 * MM, 0.0], [96.2 * MM, 0.0]],
        bars: [(-40.0, 3.0, 0.0), (0.0, 5.0, raise), (40.0, 2.0, 0.0)]
            .iter()
            .map(|&(z, r, up)| LineBar {
                axis: [z * MM, -cy + up - r * MM],
                radius: r * MM,
                side: BarSide::Below,
            })
            .collect(),
    };
    let run = |raise: Real| {
        let mut spec = spec.clone();
        spec.line = line(raise);
        let mut tow = spec.build();
        tow.scale_masses(1e-6);
        let fire = Fire::with_defaults(0.5e-6, 1.0, 1e-3, 2_000, 1.0);
        let out = towspread::solver::Relaxer::Fire(fire)
            .relax::<_, 3>(&mut tow, &context(spec.reference_load()))
            .expect("relaxes");
        (tow, out)
    };
    let (tow, out) = run(0.0);
    assert!(out.converged && out.iterations <= 5, "{out:?}");
    for b in &tow.law.bars {
        let spread = tow.spread_at(b.axis[1]);
        assert!(
            (spread / bundle_width - 1.0).abs() < 1e-6,
            "{spread} vs the bundle's {bundle_width} at z = {}",
            b.axis[1]
        );
        // Every chain runs level over the bar.
        for c in 0..chains {
            let (_, y) = tow.crossing(c, b.axis[1]).unwrap();
            let site = bundle[tow.filament[c]].y - cy;
            assert!((y - site).abs() < 1e-9, "chain {c}: {y} vs {site}");
        }
    }
    let (tow, out) = run(3.0 * MM);
    assert!(!out.converged && out.iterations == 2_000, "{out:?}");
    assert!(tow.spread_at(0.0) > 1.05 * bundle_width);
}
