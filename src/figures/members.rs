//! The members of the polydisperse ensembles: each member's row-1 and row-2 V values,
//! written atomically to `DIR/ensembles/<name>/<seed>.csv` as it finishes; a rerun reads
//! those instead of running again, so an interrupted ensemble resumes where it stopped.

use super::{csv_text, f, lock, row, Ctx, Job};
use crate::error::Result;
use crate::io::ResultSet;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Members run ahead by the plan, by (ensemble name, seed), until a family takes them.
pub type Planned = Mutex<BTreeMap<(String, usize), Result<Vec<Rec>>>>;

/// One particle of a member's small result.
#[derive(Debug, Clone, Copy)]
pub struct Rec {
    pub row: usize,
    pub index: usize,
    pub x: f64,
    pub v: f64,
}

pub fn member_job(ctx: &Ctx, scene: &str, seed: usize) -> Job {
    let mut o = vec![format!("pile.polydispersity.seed={seed}")];
    if ctx.opts.quick {
        o.push("pile.l0=22".into());
    }
    Job::new(scene, &o)
}

/// Row-1 and row-2 records of a result.
pub fn small(r: &ResultSet) -> Vec<Rec> {
    let mut out = Vec::new();
    for m in [1, 2] {
        for s in row(r, m) {
            out.push(Rec {
                row: m,
                index: r.particles[s.id].index,
                x: s.x_scaled,
                v: s.v,
            });
        }
    }
    out
}

fn to_csv(recs: &[Rec]) -> String {
    let rows: Vec<Vec<String>> = recs
        .iter()
        .map(|r| vec![r.row.to_string(), r.index.to_string(), f(r.x), f(r.v)])
        .collect();
    csv_text(&["row", "index", "X", "V"], &rows)
}

fn parse(text: &str) -> Option<Vec<Rec>> {
    let mut lines = text.lines();
    if lines.next()? != "row,index,X,V" {
        return None;
    }
    let mut out = Vec::new();
    for l in lines.filter(|l| !l.is_empty()) {
        let c: Vec<&str> = l.split(',').collect();
        if c.len() != 4 {
            return None;
        }
        out.push(Rec {
            row: c[0].parse().ok()?,
            index: c[1].parse().ok()?,
            x: c[2].parse().ok()?,
            v: c[3].parse().ok()?,
        });
    }
    (!out.is_empty()).then_some(out)
}

/// The members' directory name: quick members are smaller piles, kept apart so a full run
/// never reuses them.
fn ensemble_name(ctx: &Ctx, scene: &str) -> String {
    if ctx.opts.quick {
        format!("{scene}_quick")
    } else {
        scene.to_string()
    }
}

fn member_file(ctx: &Ctx, name: &str, seed: usize) -> Option<Vec<Rec>> {
    let p = ctx
        .out
        .join("ensembles")
        .join(name)
        .join(format!("{seed}.csv"));
    std::fs::read_to_string(p).ok().and_then(|t| parse(&t))
}

/// Run member `seed` and write its file.
fn run_member(ctx: &Ctx, scene: &str, name: &str, seed: usize) -> Result<Vec<Rec>> {
    let job = member_job(ctx, scene, seed);
    // Member 0 goes through the cache: fdis2 draws its network.
    let recs = if seed == 0 {
        small(&*ctx.run(&job)?)
    } else {
        small(&ctx.run_uncached(&job)?)
    };
    ctx.write(
        &format!("ensembles/{name}/{seed}.csv"),
        to_csv(&recs).as_bytes(),
    )?;
    Ok(recs)
}

/// The seeds of an ensemble with no member file yet: what the plan runs.
pub fn missing(ctx: &Ctx, scene: &str, n: usize) -> Vec<usize> {
    let name = ensemble_name(ctx, scene);
    (0..n)
        .filter(|&s| member_file(ctx, &name, s).is_none())
        .collect()
}

/// Run a member for the plan and keep its records for the first `members` that asks.
pub fn plan_member(ctx: &Ctx, scene: &str, seed: usize) {
    let name = ensemble_name(ctx, scene);
    let r = run_member(ctx, scene, &name, seed);
    lock(&ctx.members).insert((name, seed), r);
}

/// All members of one ensemble: the ones the plan ran in this invocation as they came out
/// of the solver, earlier ones read back from their files, missing ones run in parallel.
/// (A second family reading the same ensemble reads the files, as before the plan.)
pub fn members(ctx: &Ctx, scene: &str, n: usize) -> Result<Vec<Vec<Rec>>> {
    let name = ensemble_name(ctx, scene);
    let done: Vec<Option<Result<Vec<Rec>>>> = (0..n)
        .map(|s| {
            let planned = lock(&ctx.members).remove(&(name.clone(), s));
            planned.or_else(|| member_file(ctx, &name, s).map(Ok))
        })
        .collect();
    let results: Vec<Result<Vec<Rec>>> = done
        .into_par_iter()
        .enumerate()
        .map(|(seed, d)| d.unwrap_or_else(|| run_member(ctx, scene, &name, seed)))
        .collect();
    results.into_iter().collect()
}
