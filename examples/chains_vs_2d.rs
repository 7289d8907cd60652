//! The 3D chain tow at one height, relaxed by FIRE: spread at the top of
//! the bar, iterations and time. `cargo run --release --example
//! chains_vs_2d -- CHAINS H_MM R_MM [strain|constant] [FINE_MM] [ZONE_MM]`;
//! `START=particles.csv` starts the chains from a 2D cross-section;
//! `BENDING=1` adds the filaments' bending stiffness, `BAR_MU=0.2` bar
//! friction.
use std::time::Instant;
use towspread::geometry::BarGeometry;
use towspread::math::{MM, Real};
use towspread::models::chains::build::TowSpec;
use towspread::solver::{Fire, Guard, RelaxContext, Relaxer};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let chains: usize = args.get(1).map_or(50, |a| a.parse().expect("chains"));
    let h: Real = args.get(2).map_or(10.0, |a| a.parse().expect("h"));
    let r: Real = args.get(3).map_or(3.0, |a| a.parse().expect("R"));
    let strain = args.get(4).is_none_or(|a| a == "strain");
    let fine: Real = args.get(5).map_or(0.05, |a| a.parse().expect("fine"));
    let mut spec = TowSpec::t300(
        BarGeometry::new(96.2 * MM, r * MM, h * MM).expect("geometry"),
        chains,
    );
    spec.hanging_length = strain.then_some(0.0);
    spec.grading.fine = fine * MM;
    spec.contact_zone = args.get(6).map(|a| a.parse::<Real>().expect("zone") * MM);
    // BENDING=1: the filaments' own bending stiffness (docs/chains.md §2.2).
    if std::env::var("BENDING").is_ok_and(|v| v == "1") {
        spec.bending = spec.filament_bending();
    }
    // An optional 2D particles.csv (id order) to start the chains from.
    let start: Option<Vec<[Real; 2]>> = std::env::var("START").ok().map(|path| {
        std::fs::read_to_string(path)
            .expect("START file")
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<Real> = l
                    .split(',')
                    .take(2)
                    .map(|x| x.parse().expect("number"))
                    .collect();
                [v[0] * MM, v[1] * MM]
            })
            .collect()
    });
    let mut tow = spec.build_over(start.as_deref());
    // BAR_MU=μ: Cundall–Strack friction on the bar (k_t = 2/7 k).
    if let Ok(mu) = std::env::var("BAR_MU") {
        let bar = &mut tow.law.bars[0];
        bar.friction = Some(towspread::force::tangential::CundallStrack {
            stiffness: 2.0 / 7.0 * bar.stiffness,
            damping: 0.0,
            coefficient: mu.parse().expect("BAR_MU"),
        });
    }
    let tau = 1e-6;
    tow.scale_masses(tau);
    println!(
        "{} chains x {} nodes, {} pairs, k = {:.3e} N/m2",
        tow.chains,
        tow.stations,
        tow.list.pairs.len(),
        tow.law.contact_stiffness
    );
    let ctx = RelaxContext::quiet(spec.reference_load(), Guard::standard(1.0, 1000));
    let t = Instant::now();
    let mut total = 0;
    for round in 0..15 {
        let factor: Real = std::env::var("FIRE_MAX").map_or(1.0, |v| v.parse().expect("FIRE_MAX"));
        let fire = Fire::with_defaults(0.5 * tau, factor, 1e-3, 20_000, 1.0);
        let out = Relaxer::Fire(fire)
            .relax::<_, 3>(&mut tow, &ctx)
            .expect("relaxes");
        total += out.iterations;
        println!(
            "round {round}: {} it, residual {:.2e}, spread at top {:.4} mm, {:.1} s",
            total,
            out.stop_measure,
            tow.spread_at(0.0) / MM,
            t.elapsed().as_secs_f64()
        );
        let zs = [
            -90.0, -50.0, -20.0, -5.0, -1.0, 0.0, 1.0, 5.0, 20.0, 50.0, 90.0,
        ];
        println!(
            "  spread along z: {}",
            zs.iter()
                .map(|z| format!("{z}:{:.3}", tow.spread_at(z * MM) / MM))
                .collect::<Vec<_>>()
                .join(" ")
        );
        if out.converged {
            break;
        }
    }
}
