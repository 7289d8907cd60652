//! `fields.csv` (per particle, Voronoi) and `cg.csv` (coarse-grained grid),
//! columns in `docs/fields.md`. Missing values (particles whose cell is
//! left out) are empty fields, never NaN. Stresses in MPa, compressive
//! negative; pressure positive (see `fields::stress`).

use std::fmt::Write as _;

use crate::fields::Fields;
use crate::fields::coarse::CgFields;
use crate::math::Real;

const MPA: Real = 1e-6;

fn opt(v: Option<Real>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.6e}"),
        _ => String::new(),
    }
}

/// `fields.csv`: one row per filament, in filament order.
pub fn fields_csv(f: &Fields) -> String {
    let mut s = String::from(
        "id,x_mm,y_mm,radius_um,tension_n,contacts,on_bar,cell,cell_area_um2,nu,sxx_mpa,syy_mpa,txy_mpa,s1_mpa,s2_mpa,angle_deg,p_mpa,dev_xx_mpa,dev_yy_mpa\n",
    );
    for p in &f.particles {
        let st = p.stress;
        let pr = st.map(|t| t.principal());
        let dev = st.map(|t| t.deviatoric());
        let _ = writeln!(
            s,
            "{},{:.9e},{:.9e},{:.6},{:.6e},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            p.id,
            p.x * 1e3,
            p.y * 1e3,
            p.radius * 1e6,
            p.tension,
            p.contacts,
            p.on_bar,
            p.cell.name(),
            opt(p.cell_area.map(|a| a * 1e12)),
            opt(p.volume_fraction),
            opt(st.map(|t| t.xx * MPA)),
            opt(st.map(|t| t.yy * MPA)),
            opt(st.map(|t| t.shear() * MPA)),
            opt(pr.map(|q| q.s1 * MPA)),
            opt(pr.map(|q| q.s2 * MPA)),
            opt(pr.map(|q| q.angle.to_degrees())),
            opt(st.map(|t| t.pressure() * MPA)),
            opt(dev.map(|d| d.0 * MPA)),
            opt(dev.map(|d| d.1 * MPA)),
        );
    }
    s
}

/// The numeric per-particle field columns of `fields.csv` (beyond what
/// `particles.csv` has), in filament order, NaN where a cell is left out:
/// these colour the cross-section and go into the ParaView files.
pub const FIELD_COLUMNS: [&str; 11] = [
    "cell_area_um2",
    "nu",
    "sxx_mpa",
    "syy_mpa",
    "txy_mpa",
    "s1_mpa",
    "s2_mpa",
    "angle_deg",
    "p_mpa",
    "dev_xx_mpa",
    "dev_yy_mpa",
];

/// The values of [`FIELD_COLUMNS`], one vector per column.
pub fn field_columns(f: &Fields) -> Vec<(String, Vec<Real>)> {
    let nan = Real::NAN;
    let pick = |g: &dyn Fn(&crate::fields::ParticleField) -> Option<Real>| -> Vec<Real> {
        f.particles.iter().map(|p| g(p).unwrap_or(nan)).collect()
    };
    let cols: [Vec<Real>; 11] = [
        pick(&|p| p.cell_area.map(|a| a * 1e12)),
        pick(&|p| p.volume_fraction),
        pick(&|p| p.stress.map(|t| t.xx * MPA)),
        pick(&|p| p.stress.map(|t| t.yy * MPA)),
        pick(&|p| p.stress.map(|t| t.shear() * MPA)),
        pick(&|p| p.stress.map(|t| t.principal().s1 * MPA)),
        pick(&|p| p.stress.map(|t| t.principal().s2 * MPA)),
        pick(&|p| p.stress.map(|t| t.principal().angle.to_degrees())),
        pick(&|p| p.stress.map(|t| t.pressure() * MPA)),
        pick(&|p| p.stress.map(|t| t.deviatoric().0 * MPA)),
        pick(&|p| p.stress.map(|t| t.deviatoric().1 * MPA)),
    ];
    FIELD_COLUMNS
        .iter()
        .map(|n| n.to_string())
        .zip(cols)
        .collect()
}

/// `cg.csv`: one row per grid point (x fastest), the whole support of the
/// kernel, including the strip below the bar the kernel smears into.
pub fn cg_csv(cg: &CgFields) -> String {
    let mut s = String::from("x_mm,y_mm,nu,sxx_mpa,syy_mpa,txy_mpa,s1_mpa,s2_mpa,p_mpa\n");
    for (k, (nu, t)) in cg.volume_fraction.iter().zip(&cg.stress).enumerate() {
        let g = cg.grid.point(k);
        let pr = t.principal();
        let _ = writeln!(
            s,
            "{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            g.x * 1e3,
            g.y * 1e3,
            nu,
            t.xx * MPA,
            t.yy * MPA,
            t.shear() * MPA,
            pr.s1 * MPA,
            pr.s2 * MPA,
            t.pressure() * MPA
        );
    }
    s
}
