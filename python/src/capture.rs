//! What a study's runs leave in memory for Python (every height's result,
//! particles, relaxation history and continuum fields, keyed by the run's
//! label) and what they say while they run (the progress the driver shows).
//! Both come from one observer per run, told after the library's writers.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};

use towspread::case::Variant;
use towspread::io::fieldfiles;
use towspread::math::{MM, Real};
use towspread::runner::observer::{HeightFailed, HeightFinished, RunStarted, Settled};
use towspread::runner::{Observer, RunError, Stage, StudyObserver};
use towspread::simulation::HeightResult;
use towspread::solver::{HistoryPoint, ProgressHook, StopFlag};

/// One column of a table: floats, integers, booleans or text.
pub enum Column {
    /// float64.
    F(Vec<Real>),
    /// int64.
    I(Vec<i64>),
    /// bool.
    B(Vec<bool>),
    /// str.
    S(Vec<String>),
}

/// Named columns, in order.
pub type Table = Vec<(&'static str, Column)>;

/// One finished height of one run.
pub struct HeightCapture {
    /// The height's result (as in `summary.json`).
    pub result: HeightResult,
    /// `particles.csv`'s columns (full precision).
    pub particles: Table,
    /// `history.csv`'s columns.
    pub history: Table,
    /// `fields.csv`'s columns, when the case computes the fields.
    pub fields: Option<Table>,
    /// `cg.csv`'s columns and the grid's (nx, ny).
    pub coarse: Option<(Table, (usize, usize))>,
}

/// One run of a study.
#[derive(Default)]
pub struct RunCapture {
    /// `summary.json`'s `protocol`.
    pub protocol: Option<serde_json::Value>,
    /// The settling stage's result.
    pub settled: Option<HeightResult>,
    /// The finished heights, in order.
    pub heights: Vec<HeightCapture>,
    /// Why the run failed, if it did.
    pub error: Option<String>,
}

/// The progress of a study, as the driver shows it.
#[derive(Default)]
pub struct Progress {
    /// Units done (stages, or a fit's evaluations).
    pub done: usize,
    /// Units in all (0: not known).
    pub total: usize,
    /// Count a finished stage as a unit (not for a fit).
    pub count_stages: bool,
    /// What each running stage is doing, by its run's label.
    pub running: BTreeMap<String, String>,
    /// Lines said since the driver last looked, each with `done` when said.
    pub lines: Vec<(usize, String)>,
    /// Warnings since the driver last looked.
    pub warnings: Vec<String>,
    /// Bumped on every change.
    pub version: u64,
}

impl Progress {
    /// One line of `running`, with how many others run beside it.
    pub fn status(&self) -> String {
        let mut it = self.running.values();
        match (it.next(), self.running.len()) {
            (None, _) => String::new(),
            (Some(s), 1) => s.clone(),
            (Some(s), n) => format!("{s} (+{} running)", n - 1),
        }
    }
}

/// What the observers of a study share with the driver.
pub struct Shared {
    /// Keep every run's results and arrays.
    capture: bool,
    /// Follow the solver (a progress hook per stage).
    follow: bool,
    runs: Mutex<BTreeMap<String, RunCapture>>,
    progress: Mutex<Progress>,
    /// Set to stop: the runs' observers end their run at the next stage
    /// (for a fit, whose runs have no stop flag of their own; None for a
    /// study, whose relaxers stop on the flag themselves and say how to
    /// continue).
    stop: Option<StopFlag>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Shared {
    /// Observers that keep the runs (`capture`) and follow the solver
    /// (`follow`).
    pub fn new(
        capture: bool,
        follow: bool,
        total: usize,
        count_stages: bool,
        stop: Option<StopFlag>,
    ) -> Arc<Self> {
        Arc::new(Self {
            capture,
            follow,
            stop,
            runs: Mutex::new(BTreeMap::new()),
            progress: Mutex::new(Progress {
                total,
                count_stages,
                ..Progress::default()
            }),
        })
    }

    /// The progress, locked.
    pub fn progress(&self) -> MutexGuard<'_, Progress> {
        lock(&self.progress)
    }

    /// Add a line to say.
    pub fn say(&self, line: String) {
        let mut p = self.progress();
        let done = p.done;
        p.lines.push((done, line));
        p.version += 1;
    }

    /// Add a warning.
    pub fn warn(&self, message: String) {
        let mut p = self.progress();
        p.warnings.push(message);
        p.version += 1;
    }

    /// The runs kept, taken out.
    pub fn take_runs(&self) -> BTreeMap<String, RunCapture> {
        std::mem::take(&mut *lock(&self.runs))
    }

    /// An error that ends the run once a stop was asked for.
    fn stopped(&self) -> Result<(), RunError> {
        if self.stop.as_ref().is_some_and(StopFlag::is_set) {
            return Err(RunError::Interrupted("interrupted".into()));
        }
        Ok(())
    }

    fn run(&self, label: &str, f: impl FnOnce(&mut RunCapture)) {
        if self.capture {
            f(lock(&self.runs).entry(label.to_owned()).or_default());
        }
    }
}

/// The study observer: one [`RunObserver`] per run.
pub struct StudyCapture(pub Arc<Shared>);

impl StudyObserver for StudyCapture {
    fn run_observer(&self, variant: Option<&Variant>) -> Option<Box<dyn Observer>> {
        Some(Box::new(RunObserver {
            shared: self.0.clone(),
            label: variant.map(|v| v.label.clone()).unwrap_or_default(),
        }))
    }
}

/// One run's observer.
struct RunObserver {
    shared: Arc<Shared>,
    label: String,
}

impl RunObserver {
    /// `[label] ` before a line of a study's run.
    fn prefix(&self) -> String {
        if self.label.is_empty() {
            String::new()
        } else {
            format!("[{}] ", self.label)
        }
    }
}

/// `particles.csv`'s columns at full precision.
fn particle_table(h: &HeightFinished) -> Result<Table, RunError> {
    let records = h.sim.records(h.result.h_mm * MM)?;
    let f = |g: fn(&towspread::simulation::ParticleRecord) -> Real| {
        Column::F(records.iter().map(g).collect())
    };
    Ok(vec![
        ("x_mm", f(|r| r.x * 1e3)),
        ("y_mm", f(|r| r.y * 1e3)),
        ("radius_um", f(|r| r.radius * 1e6)),
        ("fx_n", f(|r| r.fx)),
        ("fy_n", f(|r| r.fy)),
        ("tension_n", f(|r| r.tension)),
        (
            "contacts",
            Column::I(records.iter().map(|r| r.contacts as i64).collect()),
        ),
    ])
}

/// `history.csv`'s columns (NaN energy ratio for FIRE).
fn history_table(history: &[HistoryPoint]) -> Table {
    vec![
        (
            "iteration",
            Column::I(history.iter().map(|h| h.iteration as i64).collect()),
        ),
        (
            "spread_mm",
            Column::F(history.iter().map(|h| h.spread * 1e3).collect()),
        ),
        (
            "energy_ratio",
            Column::F(history.iter().map(|h| h.energy_ratio).collect()),
        ),
        (
            "residual",
            Column::F(history.iter().map(|h| h.residual).collect()),
        ),
    ]
}

/// `fields.csv`'s columns (NaN where a cell is left out) and `cg.csv`'s.
fn field_tables(f: &towspread::fields::Fields) -> (Table, (Table, (usize, usize))) {
    let p = &f.particles;
    let mut table: Table = vec![
        ("id", Column::I(p.iter().map(|p| i64::from(p.id)).collect())),
        ("x_mm", Column::F(p.iter().map(|p| p.x * 1e3).collect())),
        ("y_mm", Column::F(p.iter().map(|p| p.y * 1e3).collect())),
        (
            "radius_um",
            Column::F(p.iter().map(|p| p.radius * 1e6).collect()),
        ),
        (
            "tension_n",
            Column::F(p.iter().map(|p| p.tension).collect()),
        ),
        (
            "contacts",
            Column::I(p.iter().map(|p| i64::from(p.contacts)).collect()),
        ),
        ("on_bar", Column::B(p.iter().map(|p| p.on_bar).collect())),
        (
            "cell",
            Column::S(p.iter().map(|p| p.cell.name().to_owned()).collect()),
        ),
    ];
    for (name, values) in fieldfiles::field_columns(f) {
        let name = fieldfiles::FIELD_COLUMNS
            .iter()
            .find(|c| **c == name)
            .copied()
            .unwrap_or("field");
        table.push((name, Column::F(values)));
    }
    const MPA: Real = 1e-6;
    let cg = &f.cg;
    let points: Vec<_> = (0..cg.grid.len()).map(|k| cg.grid.point(k)).collect();
    let s = &cg.stress;
    let coarse: Table = vec![
        (
            "x_mm",
            Column::F(points.iter().map(|g| g.x * 1e3).collect()),
        ),
        (
            "y_mm",
            Column::F(points.iter().map(|g| g.y * 1e3).collect()),
        ),
        ("nu", Column::F(cg.volume_fraction.clone())),
        ("sxx_mpa", Column::F(s.iter().map(|t| t.xx * MPA).collect())),
        ("syy_mpa", Column::F(s.iter().map(|t| t.yy * MPA).collect())),
        (
            "txy_mpa",
            Column::F(s.iter().map(|t| t.shear() * MPA).collect()),
        ),
        (
            "s1_mpa",
            Column::F(s.iter().map(|t| t.principal().s1 * MPA).collect()),
        ),
        (
            "s2_mpa",
            Column::F(s.iter().map(|t| t.principal().s2 * MPA).collect()),
        ),
        (
            "p_mpa",
            Column::F(s.iter().map(|t| t.pressure() * MPA).collect()),
        ),
    ];
    (table, (coarse, (cg.grid.nx, cg.grid.ny)))
}

impl Observer for RunObserver {
    fn run_started(&mut self, run: &RunStarted) -> Result<(), RunError> {
        self.shared.stopped()?;
        let protocol = serde_json::to_value(run.protocol).map_err(RunError::runtime)?;
        self.shared
            .run(&self.label, |r| r.protocol = Some(protocol));
        Ok(())
    }

    fn stage_started(&mut self, stage: &Stage) -> Option<ProgressHook> {
        if !self.shared.follow {
            return None;
        }
        let (tolerance, measure) = stage.stop_rule;
        let what = format!("{}{}", self.prefix(), stage.label);
        {
            let mut p = self.shared.progress();
            p.running
                .insert(self.label.clone(), format!("{what}: starting"));
            p.version += 1;
        }
        let (shared, label) = (self.shared.clone(), self.label.clone());
        Some(ProgressHook::new(1000, move |iteration, m| {
            let mut p = shared.progress();
            p.running.insert(
                label.clone(),
                format!(
                    "{what}: iteration {iteration}, {measure} {m:.2e} (stops below {tolerance:.0e})"
                ),
            );
            p.version += 1;
        }))
    }

    fn stage_stopped(&mut self, _stage: &Stage) {
        let mut p = self.shared.progress();
        p.running.remove(&self.label);
        if p.count_stages {
            p.done += 1;
        }
        p.version += 1;
    }

    fn settled(&mut self, s: &Settled) -> Result<(), RunError> {
        self.shared.stopped()?;
        let r = s.settled;
        if self.shared.follow {
            self.shared.say(format!(
                "{}settled at h = {} mm: spread {:.4} mm after {} iterations ({:.2} s)",
                self.prefix(),
                r.h_mm,
                r.spread_mm,
                r.iterations,
                r.seconds
            ));
        }
        self.shared
            .run(&self.label, |c| c.settled = Some(r.clone()));
        Ok(())
    }

    fn height_finished(&mut self, h: &HeightFinished) -> Result<(), RunError> {
        self.shared.stopped()?;
        let r = h.result;
        if self.shared.follow {
            self.shared.say(format!(
                "{}h = {} mm: spread {:.4} mm, spread95 {:.4} mm, thickness {:.4} mm after {} iterations{} ({:.2} s)",
                self.prefix(),
                r.h_mm,
                r.spread_mm,
                r.spread95_mm,
                r.thickness_mm,
                r.iterations,
                if r.converged { "" } else { ", NOT converged" },
                r.seconds
            ));
        }
        if !r.converged {
            self.shared.warn(format!(
                "{}h = {} mm did not converge within solver.max_steps = {}",
                self.prefix(),
                r.h_mm,
                h.case.solver.max_steps
            ));
        }
        if !self.shared.capture {
            return Ok(());
        }
        let particles = particle_table(h)?;
        let (fields, coarse) = match h.fields {
            Some(f) => {
                let (t, c) = field_tables(f);
                (Some(t), Some(c))
            }
            None => (None, None),
        };
        let capture = HeightCapture {
            result: r.clone(),
            particles,
            history: history_table(&r.history),
            fields,
            coarse,
        };
        self.shared.run(&self.label, |c| c.heights.push(capture));
        Ok(())
    }

    fn height_failed(&mut self, h: &HeightFailed) -> Result<(), RunError> {
        self.shared.say(format!(
            "{}h = {} mm failed: {}",
            self.prefix(),
            h.case.setup.heights_mm[h.k],
            h.error
        ));
        Ok(())
    }

    fn run_failed(&mut self, error: &RunError) {
        let message = error.message().to_owned();
        self.shared.run(&self.label, |c| c.error = Some(message));
        let mut p = self.shared.progress();
        p.running.remove(&self.label);
        p.version += 1;
    }

    fn warning(&mut self, message: &str) {
        self.shared.warn(format!("{}{message}", self.prefix()));
    }
}
