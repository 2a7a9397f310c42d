//! The runs of one `figures` invocation, planned: every run the selected families need goes
//! into one pool (`jobs::run`, one worker per core, the costliest first), so that the long
//! runs of one family overlap the ensembles of another instead of each family waiting for
//! its slowest run while a core idles. The families then draw from the run cache. Results
//! do not depend on the plan: each run is deterministic and cached under its key, and an
//! ensemble member's records reach the family as they would have without the plan
//! (`members::members`).

use super::{
    claims, ensemble, ffric, fig1, fig2, fig3, figt, fnet, members, panels, structure, Ctx, Job,
};
use crate::jobs::{self, Progress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::BTreeSet;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Instant;

/// The cached runs family `fam` asks for (ensemble members apart).
fn family_jobs(ctx: &Ctx, fam: &str) -> Vec<Job> {
    match fam {
        "fig1" => fig1::jobs(ctx),
        "fnet" | "fphi" => fnet::jobs(ctx),
        "figt" => figt::jobs(),
        "fig2" => fig2::jobs(ctx),
        "fig3" => fig3::jobs(),
        "fdis" | "fdis3" => vec![panels::big_bumpy30(ctx)],
        "fdis2" => vec![ensemble::fdis2_job(ctx)],
        "ffric" => ffric::jobs(ctx),
        "consts" => {
            let mut j = structure::g_over_k_jobs(ctx).unwrap_or_default();
            j.extend(claims::HERTZ.iter().map(|(_, s)| Job::new(s, &[])));
            j
        }
        _ => Vec::new(),
    }
}

/// A rough cost (seconds of one run on a 2-core Xeon, measured in a full figures run) that
/// only orders the pool and scales the progress bar: results never depend on it.
fn cost(job: &Job) -> f64 {
    let has = |p: &str| job.overrides.iter().any(|o| o.starts_with(p));
    let g = job
        .overrides
        .iter()
        .find_map(|o| o.strip_prefix("protocol.g="))
        .and_then(|v| v.parse::<f64>().ok());
    if has("friction.mu") {
        // MD of the L1 = 97 / L0 = 100 piles: 15–22 s.
        20.0
    } else if job.scene == "fig2a_flat60_L0_40" {
        // From g ≈ 0.26 the pile collapses: the static path halves its stages down to the
        // collapse and stops there, and MD blows up: ~6 s in all (AMD EPYC; it was 3–46 s of
        // FIRE on the spread-out heap).
        match g {
            Some(g) if g >= 0.3 => 6.0,
            _ => 0.5,
        }
    } else if job.scene.contains("L1_97") || job.scene.contains("L0_100") {
        1.0
    } else {
        0.1
    }
}

/// Run every run the families need; returns the wall seconds taken.
pub fn prefetch(ctx: &Ctx, families: &[&str]) -> f64 {
    let t = Instant::now();
    let mut seen = BTreeSet::new();
    let mut tasks: Vec<jobs::Job<()>> = Vec::new();
    for fam in families {
        for job in family_jobs(ctx, fam) {
            if seen.insert(job.key.clone()) {
                tasks.push(jobs::Job {
                    label: job.key.clone(),
                    cost: cost(&job),
                    work: Box::new(move || {
                        // A failure is cached; the family reports it when it asks.
                        let _ = ctx.run(&job);
                    }),
                });
            }
        }
    }
    if families.contains(&"consts") {
        // The Hertz reruns need the linear pile first (their KN is matched to it).
        for (_, scene) in claims::HERTZ {
            tasks.push(jobs::Job {
                label: format!("{scene} with the Hertz law"),
                // 60°: 4.8 s static; 30°: MD, under a second.
                cost: 5.0,
                work: Box::new(move || {
                    if let Ok(lin) = ctx.run(&Job::new(scene, &[])) {
                        if let Ok((job, _, _)) = claims::hertz_job(scene, &lin) {
                            let _ = ctx.run(&job);
                        }
                    }
                }),
            });
        }
    }
    let mut ensembles = BTreeSet::new();
    for fam in families {
        ensembles.extend(ensemble::ensembles_of(ctx, fam));
    }
    for (scene, n) in ensembles {
        for seed in members::missing(ctx, scene, n) {
            tasks.push(jobs::Job {
                label: format!("{scene} seed {seed}"),
                // Static, 1717 particles: 0.5–2 s.
                cost: 1.0,
                work: Box::new(move || members::plan_member(ctx, scene, seed)),
            });
        }
    }
    let n = tasks.len();
    let progress = RunProgress::new(&tasks.iter().map(|t| t.cost).collect::<Vec<_>>());
    jobs::run(tasks, jobs::default_workers(), &progress);
    progress.finish();
    let s = t.elapsed().as_secs_f64();
    eprintln!("figures: {n} runs in {s:.1} s");
    s
}

/// Progress of the planned runs on stderr: on a terminal a bar over their estimated cost
/// with the runs under way; otherwise (a log) one line per finished run.
struct RunProgress {
    bar: Option<ProgressBar>,
    state: Mutex<(Vec<String>, usize, usize)>,
}

impl RunProgress {
    fn new(costs: &[f64]) -> RunProgress {
        let total: f64 = costs.iter().sum();
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::with_draw_target(
                Some((total * 1e3).ceil() as u64),
                ProgressDrawTarget::stderr(),
            );
            b.set_style(
                ProgressStyle::with_template(
                    "figures [{elapsed_precise}] {wide_bar} about {eta} left\n  {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        });
        RunProgress {
            bar,
            state: Mutex::new((Vec::new(), 0, costs.len())),
        }
    }

    fn show(&self, (running, done, total): &(Vec<String>, usize, usize)) {
        if let Some(b) = &self.bar {
            b.set_message(format!(
                "{done}/{total} runs done; running: {}",
                running.join(", ")
            ));
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for RunProgress {
    fn started(&self, label: &str) {
        let mut st = super::lock(&self.state);
        st.0.push(label.to_string());
        self.show(&st);
    }

    fn finished(&self, label: &str, seconds: f64, cost: f64) {
        let mut st = super::lock(&self.state);
        if let Some(k) = st.0.iter().position(|l| l == label) {
            st.0.remove(k);
        }
        st.1 += 1;
        let line = format!("figures: run {}/{} {label}: {seconds:.1} s", st.1, st.2);
        match &self.bar {
            Some(b) => {
                b.inc((cost * 1e3).round() as u64);
                self.show(&st);
            }
            None => eprintln!("{line}"),
        }
    }
}
