//! Polydisperse ensembles (fdis, fdis2, fdis3). Members (`members.rs`) run in the plan's
//! pool with every other run (`plan.rs`); member s uses `pile.polydispersity.seed = s`.

use super::members::{member_job, members, small, Rec};
use super::panels::big_bumpy30;
use super::stats::{
    fits, histogram, interval, ks, mean_of, mean_se, power_exponent, ratios, same_width, t_of,
};
use super::{csv_text, f, lock, Ctx, Job};
use crate::draw::network::{self, Crop, NetworkStyle};
use crate::draw::plot::{Chart, Series};
use crate::error::{Error, Result};
use crate::io::ResultSet;
use std::collections::BTreeMap;

/// (scene, label, tag, full ensemble size).
pub const ENSEMBLES: &[(&str, &str, &str, usize)] = &[
    ("fdis_bumpy30_L1_97_r_2_3000", "r = 2/3000", "r2_3000", 40),
    ("fdis_bumpy30_L1_97_r_2_300", "r = 2/300", "r2_300", 100),
    ("fdis_bumpy30_L1_97_r_1_30", "r = 1/30", "r1_30", 100),
];

fn size(ctx: &Ctx, full: usize) -> usize {
    if ctx.opts.quick {
        4
    } else {
        full
    }
}

/// The ensembles (scene, members) family `fam` reads.
pub fn ensembles_of(ctx: &Ctx, fam: &str) -> Vec<(&'static str, usize)> {
    let from = match fam {
        "fdis" => 0,
        "fdis3" => 1,
        _ => return Vec::new(),
    };
    ENSEMBLES[from..]
        .iter()
        .map(|(scene, _, _, full)| (*scene, size(ctx, *full)))
        .collect()
}

/// V(1) of the monodisperse pile of the same size, by index.
/// V by (row, index).
type VMap = BTreeMap<(usize, usize), f64>;

fn mono(ctx: &Ctx) -> Result<(std::sync::Arc<ResultSet>, VMap)> {
    let r = ctx.run(&big_bumpy30(ctx))?;
    let map = small(&r).iter().map(|x| ((x.row, x.index), x.v)).collect();
    Ok((r, map))
}

fn size_note(ctx: &Ctx, n: usize) -> String {
    if ctx.opts.quick {
        format!("quick: {n} runs, L1 = 19")
    } else {
        format!("{n} runs, L1 = 97")
    }
}

pub fn fdis(ctx: &Ctx) -> Result<()> {
    let (mono_res, v0) = mono(ctx)?;
    for (k, (scene, label, tag, full)) in ENSEMBLES.iter().enumerate() {
        let n = size(ctx, *full);
        let ms = members(ctx, scene, n)?;
        let one: Vec<Rec> = ms[0].iter().filter(|r| r.row == 1).cloned().collect();
        let note = size_note(ctx, n);
        fdis_profile(ctx, (k, label, n), &ms, &one, &v0)?;
        fdis_shape(ctx, (tag, &note), &ms, &one, &v0);
        fdis_fluct(ctx, (tag, &note), &ms, &v0);
    }
    fdis_disorder(ctx, &mono_res);
    let m = lock(&ctx.metrics).clone();
    let g = |k: &str| m.get(k).map(|x| x.value).unwrap_or(f64::NAN);
    ctx.metric_sized(
        "fdis_fluct_increasing",
        (g("fdis_fluct_r2_300") - g("fdis_fluct_r2_3000"))
            .min(g("fdis_fluct_r1_30") - g("fdis_fluct_r2_300")),
        format!(
            "min of successive differences of the rms fluctuation with r: {:.4}, {:.4}, {:.4}",
            g("fdis_fluct_r2_3000"),
            g("fdis_fluct_r2_300"),
            g("fdis_fluct_r1_30")
        ),
        ctx.opts.quick,
    );
    Ok(())
}

/// fdis-a/b/c: V(1) of one run, the mean over the runs (b, c: also over three neighbouring
/// particles) and the monodisperse pile's, as SVG and CSV.
fn fdis_profile(
    ctx: &Ctx,
    (k, label, n): (usize, &str, usize),
    ms: &[Vec<Rec>],
    one: &[Rec],
    v0: &VMap,
) -> Result<()> {
    let note = size_note(ctx, n);
    // Mean by index over runs; (b), (c) also over three neighbouring particles.
    let mut sum: BTreeMap<usize, (f64, f64, usize)> = BTreeMap::new();
    for m in ms {
        for r in m.iter().filter(|r| r.row == 1) {
            let e = sum.entry(r.index).or_insert((0.0, 0.0, 0));
            e.0 += r.x;
            e.1 += r.v;
            e.2 += 1;
        }
    }
    let raw: Vec<(usize, f64, f64)> = sum
        .iter()
        .map(|(i, (x, v, c))| (*i, x / *c as f64, v / *c as f64))
        .collect();
    let smooth = k > 0;
    let avg: Vec<(f64, f64)> = (0..raw.len())
        .map(|j| {
            if !smooth {
                return (raw[j].1, raw[j].2);
            }
            let lo = j.saturating_sub(1);
            let hi = (j + 1).min(raw.len() - 1);
            let v = raw[lo..=hi].iter().map(|r| r.2).sum::<f64>() / (hi - lo + 1) as f64;
            (raw[j].1, v)
        })
        .collect();
    let monov: Vec<(f64, f64)> = one
        .iter()
        .filter_map(|r| v0.get(&(1, r.index)).map(|v| (r.x, *v)))
        .collect();
    let panel = ["a", "b", "c"][k];
    let ch = Chart::new(
        &format!("fdis-{panel}: V(1), 30° bumpy, polydisperse {label} ({note})"),
        "X = x/l (dimensionless)",
        "V = S_zz (dimensionless)",
    )
    .with(Series {
        markers: false,
        ..Series::new("one run (seed 0)", one.iter().map(|r| (r.x, r.v)).collect())
    })
    .with(Series::new(
        if smooth {
            format!("mean over {n} runs and 3 particles")
        } else {
            format!("mean over {n} runs")
        },
        avg.clone(),
    ))
    .with(Series {
        markers: false,
        ..Series::new("monodisperse r = 0", monov.clone())
    });
    ctx.write(&format!("fdis-{panel}.svg"), ch.svg().as_bytes())?;
    let rows: Vec<Vec<String>> = raw
        .iter()
        .zip(&avg)
        .map(|((i, x, _), (_, a))| {
            let one_v = one
                .iter()
                .find(|r| r.index == *i)
                .map(|r| r.v)
                .unwrap_or(f64::NAN);
            let mv = v0.get(&(1, *i)).cloned().unwrap_or(f64::NAN);
            vec![i.to_string(), f(*x), f(one_v), f(*a), f(mv)]
        })
        .collect();
    ctx.write(
        &format!("fdis-{panel}.csv"),
        csv_text(&["index", "X", "V_one_run", "V_mean", "V_mono"], &rows).as_bytes(),
    )?;
    Ok(())
}

/// Hump or dip of the mean V(1) at the centre, per run.
fn fdis_shape(ctx: &Ctx, (tag, note): (&str, &str), ms: &[Vec<Rec>], one: &[Rec], v0: &VMap) {
    // Hump or dip: mean V(1) over the centre |X − 0.5| ≤ 0.06 against the annulus
    // 0.06 < |X − 0.5| ≤ 0.12. Both windows lie inside the plateau of the monodisperse
    // pile (it falls off beyond |X − 0.5| ≈ 0.13), so the ratio is 1 for a flat plateau;
    // computed per run, its standard error over the runs says whether the shape is
    // resolved (a max over a noisy shoulder, as first used, is biased upwards).
    let win = |m: &[Rec], inner: bool| {
        mean_of(m.iter().filter(|r| r.row == 1).filter_map(|r| {
            let d = (r.x - 0.5).abs();
            (if inner {
                d <= 0.06
            } else {
                d > 0.06 && d <= 0.12
            })
            .then_some(r.v)
        }))
    };
    let diffs: Vec<f64> = ms.iter().map(|m| win(m, true) - win(m, false)).collect();
    let ann = mean_of(ms.iter().map(|m| win(m, false)));
    let (dm, dse) = mean_se(&diffs);
    let mono_recs: Vec<Rec> = one
        .iter()
        .filter_map(|r| v0.get(&(1, r.index)).map(|v| Rec { v: *v, ..*r }))
        .collect();
    let mono_ratio = win(&mono_recs, true) / win(&mono_recs, false);
    ctx.metric_sized(
        &format!("fdis_centre_z_{tag}"),
        dm / dse,
        format!(
            "{note}; centre/annulus = {:.4} ± {:.4} (monodisperse {mono_ratio:.4}); z = (centre − annulus)/SE over runs",
            1.0 + dm / ann,
            dse / ann
        ),
        ctx.opts.quick,
    );
}

/// Fluctuations of the runs about the monodisperse V.
fn fdis_fluct(ctx: &Ctx, (tag, note): (&str, &str), ms: &[Vec<Rec>], v0: &VMap) {
    // Fluctuations over every run and particle 10 ≤ i ≤ 87 (the ends, where V_mono → 0,
    // are left out as in fdis3), scaled by the monodisperse V.
    let (lo, hi) = (interval(v0, 1, 10, 87).1, interval(v0, 1, 10, 87).2);
    let devs: Vec<Vec<f64>> = ms
        .iter()
        .map(|m| {
            m.iter()
                .filter(|r| r.row == 1 && (lo..=hi).contains(&r.index))
                .filter_map(|r| v0.get(&(1, r.index)).map(|v| r.v / v - 1.0))
                .collect()
        })
        .collect();
    let all: Vec<f64> = devs.iter().flatten().cloned().collect();
    let rms = (all.iter().map(|d| d * d).sum::<f64>() / all.len().max(1) as f64).sqrt();
    ctx.metric_sized(
        &format!("fdis_fluct_{tag}"),
        rms,
        format!("{note}; rms of V_run/V_mono − 1 over row 1, 10 ≤ i ≤ 87, all runs"),
        ctx.opts.quick,
    );
    let mut maxes: Vec<f64> = devs
        .iter()
        .map(|d| d.iter().map(|x| x.abs()).fold(0.0, f64::max))
        .collect();
    maxes.sort_by(f64::total_cmp);
    let med = maxes.get(maxes.len() / 2).cloned().unwrap_or(f64::NAN);
    let top = maxes.last().cloned().unwrap_or(f64::NAN);
    let above = maxes.iter().filter(|x| **x > 1.0).count();
    ctx.metric_sized(
        &format!("fdis_maxdev_{tag}"),
        med,
        format!("{note}; median over runs of max |V_run/V_mono − 1| over 10 ≤ i ≤ 87; largest over all runs {top:.3}; {above} of {} runs exceed 1; rms {rms:.3}", maxes.len()),
        ctx.opts.quick,
    );
}

/// Disorder against elastic scale: the half-width r d0/2 of the size distribution over the
/// mean overlap of the row-0/row-1 contacts of the monodisperse pile. The static state
/// depends on r through this ratio (as c through ξ in fnet): ≪ 1, the sizes hardly open a
/// contact.
fn fdis_disorder(ctx: &Ctx, mono_res: &ResultSet) {
    let ov = mean_of(
        mono_res
            .contacts
            .iter()
            .filter(|c| c.j >= 0)
            .filter_map(|c| {
                let (a, b) = (
                    mono_res.particles[c.i].row,
                    mono_res.particles[c.j as usize].row,
                );
                (a.min(b) == 0 && a.max(b) == 1).then_some(c.overlap)
            }),
    );
    let d0 = mono_res.summary.d0;
    for (scene, _, tag, _) in ENSEMBLES {
        let r = crate::scene::Scene::from_toml_str(
            super::scene_text(scene).unwrap_or_default(),
            scene,
            &[],
        )
        .ok()
        .and_then(|s| s.pile.polydispersity.map(|p| p.r))
        .unwrap_or(f64::NAN);
        ctx.metric_sized(
            &format!("fdis_disorder_over_overlap_{tag}"),
            0.5 * r * d0 / ov,
            format!(
                "r d0/2 = {:.2e} d0 over the mean base overlap {:.2e} d0 of the monodisperse pile (g = {})",
                0.5 * r,
                ov / d0,
                mono_res.summary.g
            ),
            ctx.opts.quick,
        );
    }
}

/// The run fdis2 draws: member 0 of the r = 1/30 ensemble.
pub fn fdis2_job(ctx: &Ctx) -> Job {
    member_job(ctx, ENSEMBLES[2].0, 0)
}

pub fn fdis2(ctx: &Ctx) -> Result<()> {
    let label = ENSEMBLES[2].1;
    let r = ctx.run(&fdis2_job(ctx))?;
    let title = format!("fdis2-a: contact network, polydisperse {label}, seed 0 (width ∝ force)");
    let a = network::svg(
        &r,
        None,
        &NetworkStyle {
            width_px: 1200.0,
            title,
            ..Default::default()
        },
    );
    ctx.write("fdis2-a.svg", a.as_bytes())?;
    let zoom = Crop {
        x: (0.3, 0.55),
        z: (0.55, 1.0),
    };
    let b = network::svg(
        &r,
        None,
        &NetworkStyle {
            width_px: 1200.0,
            title: "fdis2-b: zoom into (a), width ∝ force".into(),
            crop: Some(zoom),
            ..Default::default()
        },
    );
    ctx.write("fdis2-b.svg", b.as_bytes())?;
    let c = network::svg(
        &r,
        None,
        &NetworkStyle {
            width_px: 1200.0,
            axes: true,
            title: "fdis2-c: principal axes, zoom as (b)".into(),
            crop: Some(zoom),
            ..Default::default()
        },
    );
    ctx.write("fdis2-c.svg", c.as_bytes())?;
    let rows = super::panels::contact_rows(&r);
    let csv = csv_text(&["i", "j", "xi", "zi", "xj", "zj", "fn_N"], &rows);
    ctx.write("fdis2-a.csv", csv.as_bytes())?;
    ctx.write("fdis2-b.csv", csv.as_bytes())?;
    let mut ax = Vec::new();
    for (s, p) in r.stress.iter().zip(&r.particles).filter(|(_, p)| !p.fixed) {
        ax.push(vec![
            s.id.to_string(),
            f(p.x),
            f(p.z),
            f(p.d),
            f(s.smax),
            f(s.smin),
            f(s.phi),
        ]);
    }
    ctx.write(
        "fdis2-c.csv",
        csv_text(&["id", "x_m", "z_m", "d_m", "smax", "smin", "phi_deg"], &ax).as_bytes(),
    )?;
    // Shielded particles: row-1/2 particles with no contact to a particle above them.
    let mut above = vec![false; r.particles.len()];
    for c in r.contacts.iter().filter(|c| c.j >= 0 && c.nz > 0.3) {
        above[c.i] = true;
    }
    let shielded = r
        .particles
        .iter()
        .filter(|p| !p.fixed && !above[p.id] && p.row + 1 < max_row(&r))
        .count();
    ctx.metric_sized("fdis2_below_arch", shielded as f64, "mobile particles below the top row without a contact to a particle above (seed 0, r = 1/30)", ctx.opts.quick);
    Ok(())
}

fn max_row(r: &ResultSet) -> usize {
    r.particles.iter().map(|p| p.row).max().unwrap_or(0)
}

pub fn fdis3(ctx: &Ctx) -> Result<()> {
    let (_, v0) = mono(ctx)?;
    let mut a = Chart::new(
        "fdis3-a: P(T) at small T, row 1, 10 ≤ i ≤ 87 (log-log)",
        "T = V(r)/V(0) − min T (dimensionless)",
        "P(T) (probability density, dimensionless)",
    )
    .log(true, true);
    let mut b = Chart::new(
        "fdis3-b: P(T) at large T (log-linear)",
        "T = V(r)/V(0) − min T (dimensionless)",
        "P(T) (probability density, dimensionless)",
    )
    .log(false, true);
    let mut rows = Vec::new();
    for (scene, label, tag, full) in &ENSEMBLES[1..] {
        let n = size(ctx, *full);
        let ms = members(ctx, scene, n)?;
        // T = V^(r)/V^(0) − min T, "the minimum of all T" over 10 ≤ i ≤ 87 of row 1 and all
        // runs: one offset for every interval (per-interval minima shift the smaller
        // intervals' distributions and made them differ spuriously).
        let main_r = ratios(&ms, &v0, interval(&v0, 1, 10, 87));
        let mid_r = ratios(&ms, &v0, interval(&v0, 1, 33, 67));
        let r2_r = ratios(&ms, &v0, interval(&v0, 2, 33, 67));
        let tmin = main_r
            .iter()
            .flatten()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let main = t_of(&main_r, None, tmin);
        if main.is_empty() {
            return Err(Error::Other(format!("fdis3: no T values for {scene}")));
        }
        let (expo, rate, expness) = fits(&main);
        let note = format!(
            "{}; {} values of T; min V(r)/V(0) = {tmin:.3}",
            size_note(ctx, n),
            main.len()
        );
        fit_metrics(ctx, (tag, &note), &main, (expo, rate, expness));
        shielded(ctx, (tag, &note), &ms, &v0);
        let (sr1, se1, w1) = same_width(&main_r, &mid_r);
        let (sr2, se2, w2) = same_width(&main_r, &r2_r);
        let (mid, r2t) = (t_of(&mid_r, None, tmin), t_of(&r2_r, None, tmin));
        let mean = |t: &[f64]| t.iter().sum::<f64>() / t.len().max(1) as f64;
        ctx.metric_sized(
            &format!("fdis3_ks_{tag}"),
            w1.max(w2),
            format!("{note}; std of T 10–87 over 33–67 = {sr1:.3} (SE of ln {se1:.3}), over row 2 130–164 = {sr2:.3} (SE of ln {se2:.3}), bootstrap over runs; mean T {:.3}, {:.3}, {:.3}; KS distances {:.3}, {:.3} (for information: the textbook critical value ignores the correlation within a pile)", mean(&main), mean(&mid), mean(&r2t), ks(&main, &mid), ks(&main, &r2t)),
            ctx.opts.quick,
        );
        let hl = histogram(&main, 16, true);
        let hlin = histogram(&main, 16, false);
        a = a.with(Series::new(
            label.to_string(),
            hl.iter().filter(|h| h.2 > 0).map(|h| (h.0, h.1)).collect(),
        ));
        b = b.with(Series::new(
            label.to_string(),
            hlin.iter()
                .filter(|h| h.2 > 0)
                .map(|h| (h.0, h.1))
                .collect(),
        ));
        if let Some((la, lb)) = fit_lines(&main, &hl, &hlin, expo, rate) {
            a = a.with(Series {
                markers: false,
                ..Series::new(format!("fit T^{expo:.2}, {label}"), la)
            });
            b = b.with(Series {
                markers: false,
                ..Series::new(format!("fit exp(−{rate:.2} T), {label}"), lb)
            });
        }
        for (kind, h) in [("log", &hl), ("linear", &hlin)] {
            for (c, p, cnt) in h.iter() {
                rows.push(vec![
                    label.to_string(),
                    kind.into(),
                    f(*c),
                    f(*p),
                    cnt.to_string(),
                ]);
            }
        }
    }
    let csv = csv_text(&["series", "bins", "T", "P", "count"], &rows);
    ctx.write("fdis3-a.svg", a.svg().as_bytes())?;
    ctx.write("fdis3-b.svg", b.svg().as_bytes())?;
    ctx.write("fdis3-a.csv", csv.as_bytes())?;
    ctx.write("fdis3-b.csv", csv.as_bytes())?;
    let m = lock(&ctx.metrics).clone();
    let g = |k: &str| m.get(k).map(|x| x.value).unwrap_or(f64::NAN);
    ctx.metric_sized(
        "fdis3_tail_heavier",
        g("fdis3_tail_rate_r2_300") - g("fdis3_tail_rate_r1_30"),
        format!(
            "λ(2/300) − λ(1/30) = {:.3} − {:.3}",
            g("fdis3_tail_rate_r2_300"),
            g("fdis3_tail_rate_r1_30")
        ),
        ctx.opts.quick,
    );
    Ok(())
}

/// A histogram bin: centre, probability density, count.
type Bin = (f64, f64, usize);
/// Points of a fitted line.
type Line = Vec<(f64, f64)>;

/// The fitted lines over the fit ranges: the power law T^expo over the 2–25 % quantiles (on
/// the log histogram `hl`), the exponential exp(−rate T) over 50–98 % (on `hlin`).
fn fit_lines(main: &[f64], hl: &[Bin], hlin: &[Bin], expo: f64, rate: f64) -> Option<(Line, Line)> {
    if !(expo.is_finite() && rate.is_finite()) || main.is_empty() {
        return None;
    }
    // The first non-empty bin from `t` on: where a fitted line is anchored.
    let first_bin = |h: &[Bin], t: f64| {
        h.iter()
            .filter(|h| h.2 > 0)
            .map(|h| (h.0, h.1))
            .find(|h| h.0 >= t)
            .unwrap_or((t, 1.0))
    };
    let nn = main.len();
    let tq = |a: f64| main[((a * nn as f64) as usize).min(nn - 1)].max(1e-12);
    let (t1, t2) = (tq(0.02), tq(0.25));
    let pref = first_bin(hl, t1);
    let power: Vec<(f64, f64)> = (0..=10)
        .map(|k| {
            let t = t1 * (t2 / t1).powf(k as f64 / 10.0);
            (t, pref.1 * (t / pref.0).powf(expo))
        })
        .collect();
    let (u1, u2) = (tq(0.5), tq(0.98));
    let p1 = first_bin(hlin, u1);
    let line: Vec<(f64, f64)> = (0..=10)
        .map(|k| {
            let t = u1 + (u2 - u1) * k as f64 / 10.0;
            (t, p1.1 * (-rate * (t - p1.0)).exp())
        })
        .collect();
    Some((power, line))
}

/// The fits of P(T): power at small T, exponential rate of the tail, and how exponential.
fn fit_metrics(ctx: &Ctx, (tag, note): (&str, &str), main: &[f64], fits: (f64, f64, f64)) {
    let (expo, rate, expness) = fits;
    let others = [(0.001, 0.01), (0.01, 0.05), (0.05, 0.3)]
        .iter()
        .map(|(a, b)| {
            format!(
                "{:.1}–{:.0} %: {:.2}",
                a * 100.0,
                b * 100.0,
                power_exponent(main, *a, *b)
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    ctx.metric_sized(
        &format!("fdis3_power_{tag}"),
        expo,
        format!("{note}; CDF fit, 2–25 % quantiles (T from {:.3} to {:.3}); other quantile ranges: {others}", main[(0.02 * main.len() as f64) as usize], main[(0.25 * main.len() as f64) as usize]),
        ctx.opts.quick,
    );
    ctx.metric_sized(
        &format!("fdis3_tail_rate_{tag}"),
        rate,
        format!("{note}; survival fit, 50–98 % quantiles"),
        ctx.opts.quick,
    );
    ctx.metric_sized(
        &format!("fdis3_exp_tail_{tag}"),
        expness,
        format!("{note}; R²(ln S vs T) − R²(ln S vs (T − mean)²) over the 50–98 % quantiles"),
        ctx.opts.quick,
    );
}

/// Shielded particles (the paper: min T comes from particles that feel only their own
/// weight, "this occurs frequently, even inside the pile"): V below twice the V of a row-1
/// end particle of the monodisperse pile, which carries only its own weight.
fn shielded(ctx: &Ctx, (tag, note): (&str, &str), ms: &[Vec<Rec>], v0: &VMap) {
    let own = v0.get(&(1, 1)).cloned().unwrap_or(f64::NAN);
    let (lo, hi) = (interval(v0, 1, 10, 87).1, interval(v0, 1, 10, 87).2);
    let sel: Vec<f64> = ms
        .iter()
        .flat_map(|m| m.iter())
        .filter(|r| r.row == 1 && (lo..=hi).contains(&r.index))
        .map(|r| r.v)
        .collect();
    let shielded = sel.iter().filter(|v| **v < 2.0 * own).count();
    ctx.metric_sized(
        &format!("fdis3_shielded_{tag}"),
        shielded as f64 / sel.len().max(1) as f64,
        format!(
            "{note}; {shielded} of {} row-1 values (10 ≤ i ≤ 87) below 2 V_own = {:.4} (V_own: a row-1 end particle of the monodisperse pile)",
            sel.len(),
            2.0 * own
        ),
        ctx.opts.quick,
    );
}
