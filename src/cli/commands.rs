//! One function per subcommand (`peer` is `super::run_peer`): each takes its parsed
//! arguments, calls the library and prints what the user reads; the exit status is 0
//! success, 2 "ran but did not converge / did not agree" (errors are 1, in `main_exit`).

use super::args::*;
use super::{export_all, peer_run, print_summary, without_none};
use crate::compare;
use crate::engines;
use crate::error::{Error, Result};
use crate::io::{Kind, Out, ResultSet};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use std::time::Duration;

/// `pilestress run SCENE --out DIR`: the native solver to the static state.
pub fn run(a: RunArgs) -> Result<i32> {
    let sc = Scene::load(&a.scene, &a.set)?;
    let target = Out::new(&a.out, Kind::Result, a.force);
    target.check()?;
    let opts = RunOptions {
        allow_unstable: a.allow_unstable,
        progress: true,
        scene_file: a.scene.display().to_string(),
        isa: a.isa,
        threads: a.threads as usize,
        skip_path_spectrum: false,
    };
    let res = solver::run(&sc, &opts)?;
    res.write_out(&target)?;
    print_summary(&res, &a.out, false);
    Ok(if res.summary.converged { 0 } else { 2 })
}

/// `pilestress bench --out DIR`.
pub fn bench(a: BenchArgs) -> Result<i32> {
    let opts = crate::bench::BenchOptions {
        quick: a.quick,
        scenes: a.scenes,
        engines: without_none(a.engines),
        force: a.force,
    };
    let r = crate::bench::run(&opts, &a.out)?;
    print!("{}", crate::bench::summary_text(&r));
    println!("tables and charts in {}", a.out.display());
    Ok(0)
}

/// `pilestress figures --out DIR`.
pub fn figures(a: FiguresArgs) -> Result<i32> {
    let opts = crate::figures::FigureOptions {
        quick: a.quick,
        only: a.only,
        method: a.method,
        engine: a.engine,
        force: a.force,
    };
    let table = crate::figures::run(&opts, &a.out)?;
    print!("{table}");
    println!("figures, claims.md and claims.csv in {}", a.out.display());
    Ok(0)
}

/// `pilestress validate --report DIR`: runs, then one line per engine, analytic check and
/// scene.
pub fn validate(a: ValidateArgs) -> Result<i32> {
    let opts = crate::report::validate::ValidateOptions {
        engines: without_none(a.engines),
        scenes: a.scenes,
        pinned: a.pinned,
        quick: a.quick,
        report: a.report.clone(),
        claims: a.claims,
        force: a.force,
        time_limit: Duration::from_secs(a.timeout),
        jobs: a
            .jobs
            .map_or_else(crate::jobs::default_workers, |n| n as usize),
    };
    let v = crate::report::validate::run(&opts)?;
    for (e, ver) in &v.engines {
        println!("engine {e}: {ver}");
    }
    for s in &v.skipped {
        println!("skipped {s}");
    }
    for c in v.analytic.iter().filter(|c| !c.passed) {
        println!(
            "analytic check FAILED: {} = {:e} (expected {:e} ± {:e})",
            c.name, c.value, c.expected, c.tolerance
        );
    }
    println!(
        "{} analytic checks, {} passed",
        v.analytic.len(),
        v.analytic.iter().filter(|c| c.passed).count()
    );
    for s in &v.scenes {
        let verdicts: Vec<String> = s
            .pairs
            .iter()
            .map(|p| format!("{} vs {}: {} [{}]", p.a, p.b, p.verdict, p.protocol))
            .collect();
        println!(
            "{:<34} {}{}",
            s.scene,
            if verdicts.is_empty() {
                "native only".to_string()
            } else {
                verdicts.join("; ")
            },
            s.error
                .as_ref()
                .map(|e| format!("  ERROR: {}", e.lines().next().unwrap_or_default()))
                .unwrap_or_default()
        );
    }
    println!(
        "{}: {}",
        if v.passed { "PASSED" } else { "FAILED" },
        crate::report::validate::describe(&a.report)
    );
    Ok(if v.passed { 0 } else { 2 })
}

/// `pilestress compare A B`.
pub fn compare(a: CompareArgs) -> Result<i32> {
    compare::run_cli(&compare::CompareOptions {
        a: a.a,
        b: a.b,
        tolerance: a.tolerance,
        sensitivity: a.sensitivity,
        remeasure: a.remeasure,
        jitter: a.jitter,
        seeds: a.seed,
        json: a.json,
    })
}

/// `pilestress export ENGINE (SCENE | --all DIR) --out DIR`.
pub fn export(a: ExportArgs) -> Result<i32> {
    let eng = engines::by_name(&a.engine)?;
    match (a.scene, a.all) {
        (Some(scene), None) => {
            let sc = Scene::load(&scene, &a.set)?;
            let target = Out::new(&a.out, Kind::Deck, a.force);
            target.claim()?;
            let files = eng.export(&sc, &a.out)?;
            target.record_all()?;
            for f in files {
                println!("{}", f.display());
            }
        }
        (None, Some(dir)) => {
            let (done, skipped) = export_all(eng.as_ref(), &dir, &a.out, &a.set, a.force)?;
            println!("{} decks written into {}", done.len(), a.out.display());
            for (n, why) in skipped {
                println!("  skipped {n}: {why}");
            }
        }
        _ => {
            return Err(Error::Other(
                "export needs a SCENE file or --all DIR".into(),
            ))
        }
    }
    Ok(0)
}

/// `pilestress fields RESULT --out DIR`.
pub fn fields(a: FieldsArgs) -> Result<i32> {
    let o = crate::observe::fields::FieldOptions {
        kernel: a.kernel,
        width: a.width,
        spacing: a.spacing,
    };
    let f = crate::report::fields::run(&a.result, &a.out, &o, a.force)?;
    let g = &f.map.grid;
    println!(
        "fields of {}: {} kernel, W = {} d0 (cut-off {:.4e} m), H = {} d0, grid {} x {} from x = {:.6e} m, z = {:.6e} m",
        a.result.display(),
        a.kernel.name(),
        a.width,
        f.map.cutoff,
        a.spacing,
        g.nx,
        g.nz,
        g.x0,
        g.z0
    );
    println!(
        "  integral of sigma over the grid vs sum of sigma_i V_i: relative difference {:.2e}",
        f.integral_error
    );
    println!("  {} in {}", f.files.join(", "), a.out.display());
    Ok(0)
}

/// `pilestress pin ENGINE SCENES... --out DIR`: every scene is attempted; a failure is
/// reported and makes the exit status 1.
pub fn pin(a: PinArgs) -> Result<i32> {
    let eng = engines::by_name(&a.engine)?;
    let peer = &a.peer;
    let mut code = 0;
    for scene in &a.scenes {
        let run = || -> Result<ResultSet> {
            let sc = Scene::load(scene, &peer.set)?;
            // scene.name is checked at load to be a plain folder name.
            let dest = a.out.join(sc.display_name());
            let target = Out::new(&dest, Kind::Result, peer.force);
            target.check()?;
            // Each scene keeps its own work folder, so runs never share one.
            let keep = peer.keep.as_ref().map(|k| k.join(sc.display_name()));
            let (res, _) = peer_run(eng.as_ref(), &sc, scene, peer, keep.as_deref(), &dest)?;
            res.write_out(&target)?;
            Ok(res)
        };
        match run() {
            Ok(res) => {
                print_summary(&res, &a.out.join(&res.summary.scene), true);
                if !res.summary.converged && code == 0 {
                    code = 2;
                }
            }
            Err(e) => {
                eprintln!("error: {}: {e}", scene.display());
                code = 1;
            }
        }
    }
    Ok(code)
}
