//! The chain model's files at one height (docs/chains.md §8), beside the
//! 2D files of its cross-section at the top of the bar:
//! `spread_along_z.csv` (and its picture), `top_view.svg/png`,
//! `chains.vtp` (ParaView polylines), `section_z<z>mm.csv`, the
//! cross-section at each plane of `chains.sections_mm` as a particle file,
//! `bars.csv` (every bar's spread and push) and `section_bar<k>.csv`, the
//! cross-section at bar k's apex in its own frame.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::outputs::{HeightInfo, OutputError, RunInfo, picture, write};
use super::vtk;
use crate::math::{MM, Real};
use crate::models::chains::ChainTow;
use crate::models::chains::observe::{BarSpread, SectionDisk, SpreadPoint};
use crate::plot::chains::{SpreadAlongZ, TopView};

/// `spread_along_z.csv`: one row per plane z.
pub fn spread_along_z_csv(points: &[SpreadPoint]) -> String {
    let mut s = String::from("z_mm,spread_mm,depth_mm,chains\n");
    for p in points {
        let _ = writeln!(
            s,
            "{:.6},{:.6},{:.6},{}",
            p.z_mm, p.spread_mm, p.depth_mm, p.chains
        );
    }
    s
}

/// A cross-section as `particles.csv`'s columns it has (x_mm, y_mm,
/// radius_um, tension_n), one row per filament bundle in id order, so that
/// `towspread run --initial` and the 2D tools read it.
pub fn section_csv(disks: &[SectionDisk]) -> String {
    let mut s = String::from("x_mm,y_mm,radius_um,tension_n\n");
    for d in disks {
        let _ = writeln!(
            s,
            "{:.9e},{:.9e},{:.6},{:.6e}",
            d.x * 1e3,
            d.y * 1e3,
            d.radius * 1e6,
            d.tension
        );
    }
    s
}

/// `bars.csv`: one row per bar of the line, in the tow's order.
pub fn bars_csv(bars: &[BarSpread]) -> String {
    let mut s =
        String::from("bar,z_mm,side,radius_mm,apex_mm,wrap_deg,spread_mm,depth_mm,force_n\n");
    for (k, b) in bars.iter().enumerate() {
        let _ = writeln!(
            s,
            "{k},{:.6},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e}",
            b.z_mm, b.side, b.radius_mm, b.apex_mm, b.wrap_deg, b.spread_mm, b.depth_mm, b.force_n
        );
    }
    s
}

/// The file name of the cross-section at `z_mm`.
pub fn section_name(z_mm: Real) -> String {
    format!("section_z{z_mm}mm.csv")
}

/// Write the chain model's files of one height into its folder `dir`.
pub fn height_files(
    dir: &Path,
    tow: &ChainTow,
    sections_mm: &[Real],
    bars: &[BarSpread],
    tow2d_mm: Option<Real>,
    run: &RunInfo,
    h: &HeightInfo,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    let profile = tow.spread_profile();
    write(
        &dir.join("spread_along_z.csv"),
        spread_along_z_csv(&profile).as_bytes(),
        &mut written,
    )?;
    for &z in sections_mm {
        let text = section_csv(&tow.section(z * MM));
        write(&dir.join(section_name(z)), text.as_bytes(), &mut written)?;
    }
    write(
        &dir.join("bars.csv"),
        bars_csv(bars).as_bytes(),
        &mut written,
    )?;
    for b in 0..tow.law.bars.len() {
        let text = section_csv(&tow.bar_section(b));
        write(
            &dir.join(format!("section_bar{b}.csv")),
            text.as_bytes(),
            &mut written,
        )?;
    }
    // Each bar's contact along z: ± R sin(θ/2) about its apex.
    let bars_mm: Vec<(Real, Real)> = tow
        .law
        .bars
        .iter()
        .zip(bars)
        .map(|(b, s)| {
            let half = b.radius * (0.5 * s.wrap_deg.to_radians()).sin() / MM;
            (b.axis[1] / MM - half, b.axis[1] / MM + half)
        })
        .collect();
    let reach_mm = bars_mm
        .iter()
        .map(|&(from, to)| from.abs().max(to.abs()))
        .fold(0.0, Real::max);
    if run.plots && run.formats.any() {
        let spread = SpreadAlongZ {
            points: profile
                .iter()
                .map(|p| (p.z_mm, p.spread_mm, p.depth_mm))
                .collect(),
            h_mm: h.h_mm,
            bars_mm: bars_mm.clone(),
            tow2d_mm,
        };
        picture(dir, "spread_along_z", &spread, run.formats, &mut written)?;
        let top = TopView {
            chains: (0..tow.chains)
                .map(|c| {
                    (0..tow.stations)
                        .map(|k| {
                            let i = tow.node(c, k);
                            (tow.x[2][i] / MM, tow.x[0][i] / MM)
                        })
                        .collect()
                })
                .collect(),
            h_mm: h.h_mm,
            bars_mm,
            half_length_mm: (3.0 * reach_mm + 5.0).min(tow_half_length(tow) / MM),
        };
        picture(dir, "top_view", &top, run.formats, &mut written)?;
    }
    if run.vtk {
        write(
            &dir.join("chains.vtp"),
            vtk::chains_vtp(tow).as_bytes(),
            &mut written,
        )?;
    }
    Ok(written)
}

/// The largest |z| of the chains' nodes (the side bars), m.
fn tow_half_length(tow: &ChainTow) -> Real {
    tow.x[2].iter().fold(0.0, |m: Real, z| m.max(z.abs()))
}
