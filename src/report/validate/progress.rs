//! Progress of the validation's runs on stderr: on a terminal a bar over the estimated
//! cost of all runs, with the runs under way and an estimate of the time left; otherwise
//! (a log, CI) one line per finished run: scene, engine and protocol, seconds.

use crate::jobs::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;

/// Costs are summed in these units on the bar (its length is a cost, not a count).
const COST_UNIT: f64 = 1e3;

pub(super) struct RunProgress {
    bar: Option<ProgressBar>,
    state: Mutex<State>,
}

struct State {
    running: Vec<String>,
    done: usize,
    total: usize,
}

impl RunProgress {
    /// `costs`: every job's estimated cost (`jobs::Job::cost`).
    pub(super) fn new(costs: &[f64]) -> RunProgress {
        let total: f64 = costs.iter().sum();
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::with_draw_target(
                Some((total * COST_UNIT).ceil() as u64),
                ProgressDrawTarget::stderr(),
            );
            b.set_style(
                ProgressStyle::with_template(
                    "validate [{elapsed_precise}] {wide_bar} about {eta} left\n  {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        });
        RunProgress {
            bar,
            state: Mutex::new(State {
                running: Vec::new(),
                done: 0,
                total: costs.len(),
            }),
        }
    }

    fn show(&self, st: &State) {
        if let Some(b) = &self.bar {
            b.set_message(format!(
                "{}/{} runs done; running: {}",
                st.done,
                st.total,
                st.running.join(", ")
            ));
        }
    }

    pub(super) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for RunProgress {
    fn started(&self, label: &str) {
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        st.running.push(label.to_string());
        self.show(&st);
    }

    fn finished(&self, label: &str, seconds: f64, cost: f64) {
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(k) = st.running.iter().position(|l| l == label) {
            st.running.remove(k);
        }
        st.done += 1;
        match &self.bar {
            Some(b) => {
                b.inc((cost * COST_UNIT).round() as u64);
                b.println(format!("validate: {label}: {seconds:.1} s"));
                self.show(&st);
            }
            None => eprintln!("validate: {label}: {seconds:.1} s"),
        }
    }
}
