//! `pilestress figures --quick`: every figure file exists and parses, the claims that can be
//! judged at the quick size hold (or fail) with the measured numbers, and the ensembles resume.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pilestress"))
}

const PANELS: &[&str] = &[
    "fig1a", "fig1b", "fnet-a", "fnet-b", "fnet-c", "fnet-d", "fphi-a", "fphi-b", "figt-a",
    "figt-b", "figt-c", "figt-d", "fig2a", "fig2b", "fig2c", "fig2d", "fig3-a", "fig3-b", "fdis-a",
    "fdis-b", "fdis-c", "fdis2-a", "fdis2-b", "fdis2-c", "fdis3-a", "fdis3-b",
];

fn check_svg(p: &Path) {
    let s = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let t = s.trim();
    assert!(
        t.starts_with("<svg"),
        "{}: not an SVG document",
        p.display()
    );
    assert!(t.ends_with("</svg>"), "{}: SVG not closed", p.display());
    assert!(
        t.contains("<line") || t.contains("<path") || t.contains("<polyline"),
        "{}: nothing drawn",
        p.display()
    );
    assert_eq!(
        t.matches("<svg").count(),
        t.matches("</svg>").count(),
        "{}: unbalanced <svg>",
        p.display()
    );
}

fn check_csv(p: &Path) -> usize {
    let mut r = csv::Reader::from_path(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(!r.headers().expect("header").is_empty(), "{}", p.display());
    let mut n = 0;
    for x in r.records() {
        x.unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        n += 1;
    }
    assert!(n > 0, "{}: no rows", p.display());
    n
}

/// claims.csv: id → (measured, holds).
fn claims(dir: &Path) -> BTreeMap<String, (f64, String)> {
    let mut r = csv::Reader::from_path(dir.join("claims.csv")).expect("claims.csv");
    r.records()
        .map(|x| {
            let x = x.expect("claims row");
            (
                x[0].to_string(),
                (x[3].parse().unwrap_or(f64::NAN), x[5].to_string()),
            )
        })
        .collect()
}

#[test]
fn figures_quick() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("figs");
    let o = bin()
        .args(["figures", "--quick", "--out"])
        .arg(&out)
        .output()
        .expect("run pilestress");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "figures failed: {}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("v1_60_ours"), "claims table not printed");
    for p in PANELS {
        check_svg(&out.join(format!("{p}.svg")));
        check_csv(&out.join(format!("{p}.csv")));
    }
    check_svg(&out.join("fig1a-g981.svg"));
    for p in ["fnet-class", "fig2-class", "ffric-a", "ffric-b", "ffric-c"] {
        check_svg(&out.join(format!("{p}.svg")));
        check_csv(&out.join(format!("{p}.csv")));
    }
    assert!(std::fs::read_to_string(out.join("claims.md"))
        .expect("claims.md")
        .contains("| v1_60_ours |"));
    let n_claims = check_csv(&out.join("claims.csv"));
    assert!(n_claims >= 40, "only {n_claims} claims");

    let c = claims(&out);
    let get = |id: &str| {
        c.get(id)
            .unwrap_or_else(|| panic!("claim {id} missing"))
            .clone()
    };
    // The friction family (ours): both claims carry a static-state number (NaN if not static).
    for id in ["ffric_flat_dip", "ffric_bumpy_no_dip"] {
        let (m, holds) = get(id);
        assert!(
            m.is_finite() && holds != "not measured",
            "{id}: {m} {holds}"
        );
    }
    // Every claim is evaluated; quick-size ones say so instead of passing.
    for (id, (_, holds)) in &c {
        assert!(
            ["yes", "no", "not measured at this size"].contains(&holds.as_str()),
            "{id}: holds = {holds}"
        );
    }
    // V(1) = L1/(L1+1) for L1 = 20 at g = 0.01: overlap/d0 ~ 1e-5 and the residual bound
    // 1e-9 m g put the error at ~1e-5; 1e-4 leaves room and still separates 20/21 from 1.
    let (v, h) = get("v1_60_ours");
    assert!((v - 20.0 / 21.0).abs() < 1e-4, "V(1) = {v}");
    assert_eq!(h, "yes");
    let (v, _) = get("v1_60_paper");
    assert!((v - 1.0).abs() < 1e-4, "V from below = {v}");
    let (v, _) = get("fz_row1");
    assert!((v - 1.0).abs() < 1e-4, "f_z ratio = {v}");
    // The 60° pile buckles at g = 9.81: the paper's constant V does not hold there.
    let (v, h) = get("v1_60_g981_const");
    assert!(v > 0.05 && h == "no", "buckling spread {v} ({h})");
    // The c < 0 dip (c = -1/150) and H larger for negative c.
    let (v, h) = get("fnet_dip_m1_150");
    assert!(v > 0.05 && h == "yes", "dip {v}");
    assert_eq!(get("fnet_h_negative_c").1, "yes");
    assert_eq!(get("fnet_diamond_only_1_15").1, "yes");
    // c = -1/750: no dip at the reference g = 9.81, a deep one at g = 1 (xi = |c| d0 k/(m g)
    // 13.3 against 1.36); measured 0.000 and 0.757, so 0.01 and 0.3 separate them widely.
    let (v, h) = get("fnet_dip_m1_750");
    assert!(v < 0.01 && h == "no", "dip(-1/750, g = 9.81) = {v}");
    let (v, h) = get("fnet_dip_m1_750_g1");
    assert!(v > 0.3 && h == "yes", "dip(-1/750, g = 1) = {v}");
    assert_eq!(get("fnet_dip_deepens_g1").1, "yes");
    assert_eq!(get("fnet_xi_collapse").1, "yes");
    // Fig. 3 in the fixed box (g = 1): the c = 0 dip (0.09) is gone at c = 1/300 and 1/150
    // (measured ~1e-12), c = 1/15 has no static state.
    let (v, h) = get("fig3_dip_c0");
    assert!(v > 0.05 && h == "yes", "flat c = 0 dip {v}");
    assert_eq!(get("fig3_dip_vanishes_p1").1, "yes");
    assert_eq!(get("fig3_dip_vanishes_p2").1, "yes");
    assert_eq!(get("fig3_static_p1_15").1, "no");
    // Sec. III constants: only k/m (not k/m_ij) gives the quoted t_c and ε.
    let (t, h) = get("tc_k_over_m");
    assert!((t - 0.96717e-3).abs() < 1e-7 && h == "yes", "t_c = {t}");
    let (e, _) = get("eps_k_over_m");
    assert!((e - 0.19886).abs() < 1e-4, "eps = {e}");
    assert_eq!(get("tc_k_over_mij_literal").1, "no");
    assert_eq!(get("eps_k_over_mij_literal").1, "no");
    // figt (same piles at quick size, g = 0.01): asymmetry about the vacancy 0.048, 0.202,
    // 0.293 for R = 7, 5, 3; the left line of R = 3 is no local minimum (5 of 6 lines).
    let (v, h) = get("figt_asym_R7");
    assert!(v < 0.1 && h == "yes", "asym R = 7 {v}");
    let (v, h) = get("figt_asym_growing");
    assert!(v > 0.05 && h == "yes", "asymmetry growth {v}");
    let (v, h) = get("figt_minima_lines");
    assert!((v - 5.0 / 6.0).abs() < 1e-3 && h == "no", "line minima {v}");
    // FPA for c = -1/750: none at g = 9.81 (std 6.8 degrees), fixed at g = 1 (0.05).
    let (v, h) = get("fpa_m1_750");
    assert!(v > 4.0 && h == "no", "std phi(-1/750, 9.81) {v}");
    let (v, h) = get("fpa_m1_750_g1");
    assert!(v < 1.0 && h == "yes", "std phi(-1/750, 1) {v}");
    // The flat 60-degree L0 = 20 pile has a 2.5 % dip at g = 0.1.
    let (v, h) = get("flat60_no_dip_20");
    assert!(v > 0.01 && h == "no", "flat60 L0 = 20 dip {v}");
    // Network structure (src/figures/structure.rs): c = 0 mixes z = 4 and z = 6 (0.33 of the
    // interior each at least), c = -1/150 leans outwards by ~60 degrees (threshold 30).
    let (v, h) = get("fnet_coord_4_6_c0");
    assert!(v > 0.1 && h == "yes", "c = 0 coordination mix {v}");
    let (v, h) = get("fnet_tilted_m1_150");
    assert!(v > 30.0 && h == "yes", "outward lean {v}");
    // The vacancy closes contacts farther than its neighbours (3.5 d0 for R = 7).
    let (v, h) = get("figt_contacts_local_R7");
    assert!(v > 1.55 && h == "no", "farthest changed contact {v}");
    assert_eq!(get("fig2d_end_tilted").1, "not measured at this size");
    // g/k: S unchanged (rounding) when g and k scale together, changed when g alone does.
    let (v, h) = get("gk_only");
    assert!(v < 1e-8 && h == "yes", "g/k scaling {v}");
    assert_eq!(get("gk_control").1, "yes");
    assert_eq!(get("n_formulas").1, "yes");
    let (v, _) = get("n30_100");
    assert_eq!(v, 1717.0);
    // Full-size statistics are not judged on the quick ensembles.
    assert_eq!(get("fdis3_intervals_1_30").1, "not measured at this size");
    assert_eq!(get("fdis_dip").1, "not measured at this size");
    assert_eq!(get("fdis3_power_1_30").1, "not measured at this size");

    // Ensembles are resumable: 4 members each, and a rerun does not rewrite them.
    let ens = out.join("ensembles/fdis_bumpy30_L1_97_r_1_30_quick");
    let files: Vec<_> = (0..4).map(|s| ens.join(format!("{s}.csv"))).collect();
    let stamps: Vec<_> = files
        .iter()
        .map(|f| {
            std::fs::metadata(f)
                .and_then(|m| m.modified())
                .expect("member file")
        })
        .collect();
    for f in &files {
        check_csv(f);
    }
    let o = bin()
        .args(["figures", "--quick", "--only", "fdis", "--out"])
        .arg(&out)
        .output()
        .expect("rerun");
    assert!(o.status.success());
    for (f, t) in files.iter().zip(&stamps) {
        let now = std::fs::metadata(f)
            .and_then(|m| m.modified())
            .expect("member");
        assert_eq!(&now, t, "{} was recomputed", f.display());
    }
}

#[test]
fn figures_rejects_unknown_figure() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = bin()
        .args(["figures", "--only", "fig9", "--out"])
        .arg(tmp.path())
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown figure"));
    let o = bin()
        .args(["figures", "--method", "foo", "--out"])
        .arg(tmp.path())
        .output()
        .expect("run");
    assert!(!o.status.success());
}

/// V per (series, particle id) of a figure CSV.
fn v_by_particle(p: &Path) -> BTreeMap<(String, String), f64> {
    let mut r = csv::Reader::from_path(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let h = r.headers().expect("header").clone();
    let (s, i, v) = (
        h.iter().position(|x| x == "series").expect("series"),
        h.iter().position(|x| x == "id").expect("id"),
        h.iter().position(|x| x == "V").expect("V"),
    );
    r.records()
        .map(|x| {
            let x = x.expect("row");
            (
                (x[s].to_string(), x[i].to_string()),
                x[v].parse().expect("V"),
            )
        })
        .collect()
}

/// `--engine lammps --only fig1 --quick` draws the same V(1) as the native solver (both by
/// MD, same start and ramp). Skipped without `lmp`, a failure then if PILESTRESS_REQUIRE_PEERS
/// names lammps. Tolerance 1e-6 on V (~1): measured 2.3e-9 (the CSV's 10 digits and the two
/// stopping rules, 5e-13..5e-8 relative in tests/it/lammps.rs); a physics mismatch (mass, ramp,
/// dashpot) shows at 1e-4 or more.
#[test]
fn figures_lammps_fig1_matches_native() {
    let required = crate::common::required("lammps");
    if pilestress::engines::find_binary(None, pilestress::engines::lammps::ENV_VAR, &["lmp"])
        .is_none()
    {
        assert!(
            !required,
            "PILESTRESS_REQUIRE_PEERS names lammps but no lmp was found"
        );
        println!("lmp not found: skipping figures --engine lammps");
        return;
    }
    let tmp = tempfile::tempdir().expect("tempdir");
    for (engine, dir) in [("native", "n"), ("lammps", "l")] {
        let o = bin()
            .args(["figures", "--quick", "--only", "fig1", "--method", "md"])
            .args(["--engine", engine, "--out"])
            .arg(tmp.path().join(dir))
            .output()
            .expect("run pilestress");
        assert!(
            o.status.success(),
            "{engine}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let skipped = std::fs::read_to_string(tmp.path().join("l/skipped.csv")).expect("skipped.csv");
    assert_eq!(skipped.lines().count(), 1, "lammps skipped runs: {skipped}");
    for f in ["fig1a.csv", "fig1b.csv"] {
        let a = v_by_particle(&tmp.path().join("n").join(f));
        let b = v_by_particle(&tmp.path().join("l").join(f));
        assert!(
            a.len() >= 39 && a.len() == b.len(),
            "{f}: {} vs {}",
            a.len(),
            b.len()
        );
        for (k, va) in &a {
            let vb = b
                .get(k)
                .unwrap_or_else(|| panic!("{f}: {k:?} missing in lammps"));
            assert!(
                (va - vb).abs() < 1e-6,
                "{f} {k:?}: native {va}, lammps {vb}"
            );
        }
    }
}

#[test]
fn figures_rejects_unknown_engine() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = bin()
        .args(["figures", "--engine", "nosuch", "--out"])
        .arg(tmp.path())
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown engine"));
}
