//! The output files of one run, written as it goes: per height
//! `particles.csv`, `history.csv`, `fields.csv`, `cg.csv` and the pictures
//! and ParaView files; after each height `spread.csv` and `summary.json`;
//! at the end the run's pictures, the final `summary.json` and the report.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::case::Case;
use crate::io::measurements::{self, Comparison, Measurement};
use crate::io::outputs::{self, HeightInfo, RunInfo};
use crate::io::summary::{Protocol, Summary, Timing, to_json};
use crate::io::table::NumTable;
use crate::io::{csvfiles, fieldfiles, height_dir, report, write_atomic};
use crate::math::MM;
use crate::simulation::HeightResult;

use super::RunError;
use super::observer::{HeightFailed, HeightFinished, Observer, RunFinished, RunStarted, Written};

/// Measured spreads to compare a run with, and the file they came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    /// The measured points.
    pub points: Vec<Measurement>,
    /// The file they came from.
    pub path: PathBuf,
}

impl Measured {
    /// Read a measurements CSV (`h_mm, spread_mm, sd_mm, label`).
    pub fn read(path: &Path) -> Result<Self, RunError> {
        Ok(Self {
            points: measurements::read(path).map_err(RunError::input)?,
            path: path.to_path_buf(),
        })
    }
}

/// What a run writes besides its per-height files.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    /// Compared with the model at the end (in `summary.json`, the spread
    /// picture and the report).
    pub measured: Option<Measured>,
    /// Write `report.html` at the end (also when the case's
    /// `output.report` asks for it).
    pub report: bool,
}

/// The [`Observer`] that writes a run's files into its output folder.
pub struct OutputWriter {
    out: PathBuf,
    outputs: Outputs,
    run_info: Option<RunInfo>,
    protocol: Option<Protocol>,
    started: Instant,
    output_time: Duration,
    written: Option<Written>,
    warnings: Vec<String>,
}

impl OutputWriter {
    /// A writer of the outputs `outputs` into the run folder `out`.
    pub fn new(out: &Path, outputs: Outputs) -> Self {
        Self {
            out: out.to_path_buf(),
            outputs,
            run_info: None,
            protocol: None,
            started: Instant::now(),
            output_time: Duration::ZERO,
            written: None,
            warnings: Vec::new(),
        }
    }

    /// What the end of the run wrote, once it has.
    pub fn written(&self) -> Option<&Written> {
        self.written.as_ref()
    }

    /// The warnings since the last call (files that could not be written
    /// after a failed height).
    pub fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn run_info(&self) -> &RunInfo {
        self.run_info.as_ref().expect("the run has started")
    }

    fn summary(
        &self,
        case: &Case,
        settled: &HeightResult,
        results: &[HeightResult],
        complete: bool,
        comparison: Option<&Comparison>,
        timing: Option<Timing>,
    ) -> String {
        to_json(&Summary {
            program: "towspread",
            version: env!("CARGO_PKG_VERSION"),
            case,
            protocol: self.protocol.clone().expect("the run has started"),
            settled: Some(settled),
            results,
            complete,
            measurements: comparison,
            timing,
        })
    }
}

fn write(path: &Path, text: &str) -> Result<(), RunError> {
    write_atomic(path, text.as_bytes()).map_err(|e| RunError::write(path, e))
}

impl Observer for OutputWriter {
    fn run_started(&mut self, run: &RunStarted) -> Result<(), RunError> {
        self.run_info = Some(RunInfo::from_case(run.case, run.sim.relaxer()));
        std::fs::create_dir_all(&self.out).map_err(|e| {
            RunError::Runtime(format!(
                "cannot create output directory {}: {e}",
                self.out.display()
            ))
        })?;
        self.protocol = Some(run.protocol.clone());
        self.started = Instant::now();
        Ok(())
    }

    fn height_finished(&mut self, h: &HeightFinished) -> Result<(), RunError> {
        let (case, r) = (h.case, h.result);
        let run_info = self.run_info();
        // The time spent on pictures and ParaView files.
        let mut spent = Duration::ZERO;
        let dir = self.out.join(height_dir(r.h_mm));
        std::fs::create_dir_all(&dir)
            .map_err(|e| RunError::Runtime(format!("cannot create {}: {e}", dir.display())))?;
        let pictures = run_info.plots || run_info.vtk;
        let mut particles_text = None;
        if case.output.particles || pictures {
            let records = h.sim.records(r.h_mm * MM)?;
            particles_text = Some(csvfiles::particles_csv(&records));
        }
        if case.output.particles
            && let Some(text) = &particles_text
        {
            write(&dir.join("particles.csv"), text)?;
        }
        if case.output.history {
            write(&dir.join("history.csv"), &csvfiles::history_csv(&r.history))?;
        }
        let mut field_columns = None;
        if let Some(f) = h.fields {
            write(&dir.join("fields.csv"), &fieldfiles::fields_csv(f))?;
            write(&dir.join("cg.csv"), &fieldfiles::cg_csv(&f.cg))?;
            field_columns = Some(fieldfiles::field_columns(f));
        }
        if pictures {
            let t0 = Instant::now();
            let table = particles_text
                .as_deref()
                .map(|text| NumTable::parse(text, "particles"))
                .transpose()
                .map_err(RunError::runtime)?
                .map(|mut t| {
                    // The Voronoi fields, when computed, are scalars to show too.
                    for (name, values) in field_columns.take().unwrap_or_default() {
                        t.names.push(name);
                        t.columns.push(values);
                    }
                    t
                });
            let history = outputs::history_rows(&r.history);
            outputs::height_outputs(
                &dir,
                table.as_ref(),
                Some(&history),
                run_info,
                &HeightInfo::of(r),
            )?;
            spent += t0.elapsed();
        }
        if let Some(tow) = h.chains {
            let t0 = Instant::now();
            crate::io::chainfiles::height_files(
                &dir,
                tow,
                &case.chains.sections_mm,
                r.chains.as_ref().map_or(&[][..], |c| &c.bars),
                r.chains.as_ref().and_then(|c| c.tow2d_spread_mm),
                run_info,
                &HeightInfo::of(r),
            )?;
            spent += t0.elapsed();
        }
        self.output_time += spent;
        write(
            &self.out.join("spread.csv"),
            &csvfiles::spread_csv(h.results),
        )?;
        write(
            &self.out.join("summary.json"),
            &self.summary(case, h.settled, h.results, false, None, None),
        )
    }

    fn height_failed(&mut self, h: &HeightFailed) -> Result<(), RunError> {
        write(
            &self.out.join("summary.json"),
            &self.summary(h.case, h.settled, h.results, false, None, None),
        )?;
        // The finished heights' spread picture and ParaView collection are
        // still useful; the run's own error is the one to report.
        let infos: Vec<HeightInfo> = h.results.iter().map(HeightInfo::of).collect();
        if let Err(o) = outputs::run_outputs(&self.out, &infos, self.run_info(), None) {
            self.warnings.push(format!("cannot write {o}"));
        }
        Ok(())
    }

    fn run_finished(&mut self, run: &RunFinished) -> Result<(), RunError> {
        let (case, results) = (run.case, run.results);
        let t0 = Instant::now();
        let measured = self.outputs.measured.as_ref();
        let source = measured.map(|m| outputs::source_name(&m.path));
        let comparison = measured.map(|m| {
            let model: Vec<(f64, f64)> = results.iter().map(|r| (r.h_mm, r.spread_mm)).collect();
            measurements::compare(&model, &m.points, &m.path.display().to_string())
        });
        let infos: Vec<HeightInfo> = results.iter().map(HeightInfo::of).collect();
        outputs::run_outputs(
            &self.out,
            &infos,
            self.run_info(),
            measured.map(|m| m.points.as_slice()).zip(source.as_deref()),
        )?;
        self.output_time += t0.elapsed();
        let timing = Timing {
            total_seconds: self.started.elapsed().as_secs_f64(),
            output_seconds: self.output_time.as_secs_f64(),
        };
        write(
            &self.out.join("summary.json"),
            &self.summary(
                case,
                run.settled,
                results,
                true,
                comparison.as_ref(),
                Some(timing),
            ),
        )?;
        let report = if self.outputs.report || case.output.report {
            Some(report::write_report(&self.out).map_err(RunError::Runtime)?)
        } else {
            None
        };
        self.written = Some(Written {
            output_seconds: self.output_time.as_secs_f64(),
            report,
            comparison,
        });
        Ok(())
    }
}
