//! Files: atomic writes, `summary.json`, `spread.csv`, `particles.csv`,
//! `history.csv`, `fields.csv`, `cg.csv`, and reading a positions CSV; the
//! pictures, ParaView files and the HTML report (`outputs`, `vtk`, `report`,
//! drawn by `crate::plot`); measured spreads and their comparison with a run
//! (`measurements`).

pub mod chainfiles;
pub mod checkpoint;
pub mod csvfiles;
pub mod fieldfiles;
pub mod measurements;
pub mod outputs;
pub mod report;
pub mod summary;
pub mod table;
pub mod vtk;

use std::io::Write;
use std::path::Path;

/// Write `contents` to `path` atomically: a temporary file in the same
/// folder, flushed, then renamed over the target.
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// The columns of `particles.csv` (its header), e.g. for `output.colour_by`.
pub fn particle_columns() -> Vec<String> {
    csvfiles::particles_csv(&[])
        .trim_end()
        .split(',')
        .map(String::from)
        .collect()
}

/// The per-particle scalars the pictures and ParaView files can show: the
/// columns of `particles.csv`, plus the Voronoi fields when they are computed.
pub fn picture_columns(fields: bool) -> Vec<String> {
    let mut names = particle_columns();
    if fields {
        names.extend(fieldfiles::FIELD_COLUMNS.iter().map(|s| s.to_string()));
    }
    names
}

/// Folder name of a height: `h_5mm`, `h_2.5mm`.
pub fn height_dir(h_mm: f64) -> String {
    format!("h_{h_mm}mm")
}
