//! The library's runner: the stages of a run in order to its observers,
//! and a run stopped after a height and continued from its checkpoint
//! ending with the very results of a run never stopped.

mod common;

use std::sync::{Arc, Mutex};

use towspread::io::checkpoint::Checkpoint;
use towspread::runner::observer::{HeightFinished, RunFinished, RunStarted, Settled};
use towspread::runner::{Observer, Outcome, RunError, Runner, Silent, Stage, Study};
use towspread::simulation::HeightResult;
use towspread::solver::ProgressHook;

/// Two heights, 60 particles, no pictures.
fn case() -> towspread::case::Case {
    common::small_case(&[
        "model.particles=60",
        "setup.heights_mm=[5, 10]",
        "output.plots=false",
        "output.vtk=false",
    ])
}

/// Every hook called, as a line, and the progress calls counted.
#[derive(Clone, Default)]
struct Recorder {
    lines: Arc<Mutex<Vec<String>>>,
    ticks: Arc<Mutex<u64>>,
}

impl Recorder {
    fn push(&self, line: String) {
        self.lines.lock().unwrap().push(line);
    }
    fn lines(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }
}

impl Observer for Recorder {
    fn run_started(&mut self, run: &RunStarted) -> Result<(), RunError> {
        self.push(format!(
            "started {} resumed {:?}",
            run.protocol.solver,
            run.resumed.map(<[HeightResult]>::len)
        ));
        Ok(())
    }
    fn stage_started(&mut self, stage: &Stage) -> Option<ProgressHook> {
        self.push(format!("stage {}", stage.label));
        let ticks = self.ticks.clone();
        Some(ProgressHook::new(100, move |_, _| {
            *ticks.lock().unwrap() += 1
        }))
    }
    fn stage_stopped(&mut self, stage: &Stage) {
        self.push(format!("stopped {:?}", stage.kind));
    }
    fn settled(&mut self, s: &Settled) -> Result<(), RunError> {
        self.push(format!("settled {}", s.settled.h_mm));
        Ok(())
    }
    fn height_finished(&mut self, h: &HeightFinished) -> Result<(), RunError> {
        // The files of the height are written before the observers hear of it.
        assert!(h.sim.spec.heights.len() == 2 && h.results.len() == h.k + 1);
        self.push(format!("height {} {}", h.k, h.result.h_mm));
        Ok(())
    }
    fn run_finished(&mut self, run: &RunFinished) -> Result<(), RunError> {
        let written = run.written.expect("the output writer ran first");
        assert!(written.report.is_none() && written.comparison.is_none());
        self.push(format!("finished {}", run.results.len()));
        Ok(())
    }
    fn run_failed(&mut self, error: &RunError) {
        let kind = match error {
            RunError::Input(_) => "input",
            RunError::Runtime(_) => "runtime",
            RunError::Interrupted(_) => "interrupted",
        };
        self.push(format!("failed {kind}"));
    }
}

#[test]
fn an_observer_sees_the_stages_in_order() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = Recorder::default();
    let results = Runner::new(case(), tmp.path(), None)
        .unwrap()
        .observe(Box::new(rec.clone()))
        .run()
        .unwrap();
    assert_eq!(results.len(), 2);
    assert_eq!(
        rec.lines(),
        [
            "started fire resumed None",
            "stage settling h = 1 mm",
            "stopped Settling",
            "settled 1",
            "stage h = 5 mm",
            "stopped Height(0)",
            "height 0 5",
            "stage h = 10 mm",
            "stopped Height(1)",
            "height 1 10",
            "finished 2",
        ]
    );
    assert!(
        *rec.ticks.lock().unwrap() > 0,
        "the progress hook is called"
    );
    for f in [
        "summary.json",
        "spread.csv",
        "checkpoint.bin",
        "h_10mm/particles.csv",
    ] {
        assert!(tmp.path().join(f).is_file(), "{f}");
    }
}

#[test]
fn a_stopped_run_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, part) = (tmp.path().join("whole"), tmp.path().join("part"));
    let expected = Runner::new(case(), &whole, None).unwrap().run().unwrap();

    let rec = Recorder::default();
    let stopped = Runner::new(case(), &part, None)
        .unwrap()
        .stop_after_heights(Some(1))
        .observe(Box::new(rec.clone()))
        .run();
    let Err(RunError::Interrupted(message)) = stopped else {
        panic!("stopped after a height: {stopped:?}");
    };
    assert!(message.contains("after h = 5 mm"), "{message}");
    assert_eq!(rec.lines().last().unwrap(), "failed interrupted");
    assert_eq!(Checkpoint::read(&part).unwrap().unwrap().results.len(), 1);

    let rec = Recorder::default();
    let runner = Runner::resume(case(), &part, None).unwrap();
    assert_eq!(runner.restored().map(<[HeightResult]>::len), Some(1));
    let resumed = runner.observe(Box::new(rec.clone())).run().unwrap();
    assert_eq!(
        rec.lines(),
        [
            "started fire resumed Some(1)",
            "stage h = 10 mm",
            "stopped Height(1)",
            "height 1 10",
            "finished 2",
        ]
    );
    assert_eq!(common::untimed(&resumed), common::untimed(&expected));
    let state = |d: &std::path::Path| Checkpoint::read(d).unwrap().unwrap().state;
    assert_eq!(state(&part), state(&whole));
    let file = |d: &std::path::Path| std::fs::read(d.join("h_10mm/particles.csv")).unwrap();
    assert_eq!(file(&part), file(&whole));
}

#[test]
fn a_stopped_sweep_resumes_to_the_values_of_an_unstopped_one() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, part) = (tmp.path().join("whole"), tmp.path().join("part"));
    let mut sweep = case();
    sweep.sweep = Some(toml::from_str("\"model.seed\" = [1, 2]").unwrap());
    let Outcome::Sweep(expected) = Study::new(sweep.clone(), &whole).run(&Silent).unwrap() else {
        panic!("a sweep");
    };
    assert_eq!((expected.values, expected.failures.len()), (2, 0));
    let stopped = Study::new(sweep, &part)
        .stop_after_heights(Some(1))
        .run(&Silent);
    assert!(
        matches!(stopped, Err(RunError::Interrupted(_))),
        "{stopped:?}"
    );
    let Outcome::Sweep(resumed) = Study::resume(&part, None).unwrap().run(&Silent).unwrap() else {
        panic!("a sweep");
    };
    assert_eq!(resumed.rows.len(), 2);
    for ((va, a), (vb, b)) in expected.rows.iter().zip(&resumed.rows) {
        assert_eq!((va, common::untimed(a)), (vb, common::untimed(b)));
    }
    assert_eq!(
        Study::resume(&part, None).unwrap().run(&Silent),
        Ok(Outcome::Sweep(resumed))
    );
}
