//! `pilestress bench --quick` writes its tables and charts (from any directory), and the
//! measured stability limits agree with theory.

use crate::common;

use std::process::Command;

#[test]
fn quick_bench_measures_stability_limits_as_theory_says() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    // Run where there is no reference/ folder: an installed pilestress reads the reference
    // scenes embedded in it, and says so.
    let o = Command::new(common::bin())
        .current_dir(tmp.path())
        .args([
            "bench",
            "--quick",
            "--out",
            out.to_str().unwrap(),
            "--engines",
            "native",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The machine is named in the printed table and in bench.json: CPU model and the
    // instruction sets, the default among them.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.starts_with("machine: "), "{stdout}");
    // Progress on stderr, one line per phase and per timed run, never in the table.
    let stderr = String::from_utf8_lossy(&o.stderr);
    for line in [
        "bench: stability limits",
        "bench: time to static, native static, L0 = 25 (117 particles): ",
        "bench: peers, fig1a_bumpy60_L1_20, native (scalar), round 1/3: ",
    ] {
        assert!(stderr.contains(line), "{line:?} not in {stderr}");
    }
    assert!(!stdout.contains("bench: "), "{stdout}");
    assert!(
        stdout.contains("reference scenes: reference/scenes (embedded in pilestress"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    let m = &json["machine"];
    assert!(!m["cpu_model"].as_str().unwrap().is_empty(), "{m}");
    let isas: Vec<&str> = m["isa_available"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(isas[0], "scalar", "{m}");
    assert_eq!(m["isa_default"].as_str(), isas.last().copied(), "{m}");
    for f in [
        "stability.csv",
        "accuracy_collision.csv",
        "observed_order.csv",
        "accuracy_pile.csv",
        "accuracy_pareto.csv",
        "accuracy_pile_pareto.svg",
        "scaling.csv",
        "time_to_static.csv",
        "time_to_static.svg",
        "stability.svg",
        "accuracy_collision_eps_vs_evals.svg",
        "bench.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let rows: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("stability.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    let get = |name: &str, col: &str| -> f64 {
        rows.iter().find(|r| r["integrator"] == name).unwrap()[col]
            .parse()
            .unwrap()
    };
    // Velocity Verlet and leapfrog are stable for ω0·dt < 2 on the undamped oscillator.
    // Verlet's bisection lands within 1e-6 of 2. Leapfrog at exactly 2 grows only linearly
    // (a double eigenvalue −1), so a 20 000-step run declares it unstable a little below:
    // 1 % covers that; a wrong scheme (e.g. symplectic Euler with the force at the wrong
    // time, limit √2... or explicit Euler, unstable at any dt) is far outside.
    for name in ["verlet", "leapfrog"] {
        let w = get(name, "undamped");
        assert!((w - 2.0).abs() / 2.0 < 0.01, "{name}: undamped limit {w}");
        assert!((get(name, "undamped_theory") - 2.0).abs() < 1e-12);
        // Damping lowers the limit, and run enforces the damped one.
        assert!(
            get(name, "damped") < w && (get(name, "enforced") - get(name, "damped")).abs() < 1e-9
        );
        // The pile survives at least up to the enforced limit (the limit is conservative).
        assert!(
            get(name, "pile") >= 0.98 * get(name, "enforced"),
            "{name}: pile limit below the enforced one"
        );
    }
    // Gear5 (six values) is much less stable than Verlet. Its theory limit (spectral radius
    // of the 6×6 step map ≤ 1) is 0.312972; the 10⁶-step measurement lands within 1e-5 of
    // it, and the spectral radius there is 1 to 1e-9. The 20 000-step measurement stops
    // where the radius is 1 + 4.6e-4 (0.5555), far above.
    let gear = get("gear5", "undamped");
    let theory = get("gear5", "undamped_theory");
    assert!((theory - 0.312_972).abs() < 1e-5, "gear5 theory {theory}");
    assert!(
        (gear - theory).abs() < 1e-5,
        "gear5 measured {gear} theory {theory}"
    );
    assert!((get("gear5", "radius_at_undamped") - 1.0).abs() < 1e-9);
    let short = get("gear5", "undamped_20k");
    assert!(
        short > 0.5 && short < 0.6,
        "gear5 20 000-step limit {short}"
    );
    assert!((get("gear5", "radius_at_undamped_20k") - 1.0 - 4.6e-4).abs() < 0.2e-4);

    // Speed against accuracy: a row per integrator and for the quasi-static solver, and the
    // error of the static stresses falls as the tolerance tightens (at every dt).
    let pareto: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("accuracy_pareto.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    let num =
        |r: &std::collections::HashMap<String, String>, k: &str| -> f64 { r[k].parse().unwrap() };
    for m in ["verlet", "leapfrog", "gear5", "static"] {
        let rows: Vec<_> = pareto.iter().filter(|r| r["method"] == m).collect();
        assert!(!rows.is_empty(), "no {m} row in accuracy_pareto.csv");
        assert!(
            rows.iter().all(|r| r["converged"] == "true"),
            "{m}: not converged"
        );
        let tight = rows.iter().map(|r| num(r, "tolerance")).fold(1.0, f64::min);
        let worst_tight = rows
            .iter()
            .filter(|r| num(r, "tolerance") == tight)
            .map(|r| num(r, "stress_error"))
            .fold(0.0, f64::max);
        assert!(
            worst_tight < 1e-8,
            "{m}: error {worst_tight} at tolerance {tight}"
        );
    }
    let mut dts: Vec<String> = pareto
        .iter()
        .filter(|r| r["method"] != "static")
        .map(|r| format!("{} {}", r["method"], r["dt"]))
        .collect();
    dts.dedup();
    for key in dts {
        let mut rows: Vec<(f64, f64)> = pareto
            .iter()
            .filter(|r| format!("{} {}", r["method"], r["dt"]) == key)
            .map(|r| (num(r, "tolerance"), num(r, "stress_error")))
            .collect();
        rows.sort_by(|a, b| b.0.total_cmp(&a.0)); // loose first
        assert!(rows.len() >= 3, "{key}: {rows:?}");
        for w in rows.windows(2) {
            // Each tightening by 10³ buys at least a factor 30 (loose 1e-3 errors are ~1e-3).
            assert!(
                w[1].1 < w[0].1 / 30.0,
                "{key}: error does not fall with the tolerance: {rows:?}"
            );
        }
    }
    assert!(
        pareto.iter().any(|r| r["pareto"] == "true"),
        "no point marked on the Pareto front"
    );
    let orders: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("observed_order.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    // The force jumps at contact onset: every scheme is (about) first order in y_max.
    for r in orders.iter().filter(|r| r["measure"] == "y_max") {
        let p: f64 = r["observed_order"].parse().unwrap();
        assert!(
            (0.7..1.5).contains(&p),
            "{}: observed order {p}",
            r["integrator"]
        );
    }
    check_peers(&out, &stdout);
}

/// The peers table of the quick bench: one native row per instruction set plus the
/// two-thread row, medians of three paired rounds, and the two-thread run's bits.
fn check_peers(out: &std::path::Path, stdout: &str) {
    // Native runs once per instruction set of its pair kernel, and on two threads; the results
    // are bit-identical, so every row stops at the same step, and each has a real (positive,
    // finite) cost.
    let peers: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("peers.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    let isas = pilestress::force::Isa::available();
    let native: Vec<_> = peers
        .iter()
        .filter(|r| r["engine"].starts_with("native ("))
        .collect();
    // Plus the default set on two threads on a machine of two cores or more.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(
        native.len(),
        isas.len() + usize::from(cores > 1),
        "one native row per instruction set, and the two-thread row"
    );
    for r in &native {
        assert_eq!(r["steps"], native[0]["steps"], "{}", r["engine"]);
        for k in ["ns_per_atom_step", "ns_per_atom_step_cpu"] {
            let v: f64 = r[k].parse().unwrap();
            assert!(v.is_finite() && v > 0.0, "{} {k} = {v}", r["engine"]);
        }
    }
    assert!(
        native[0]["engine"].contains(pilestress::force::Isa::detect().name()),
        "the default instruction set comes first"
    );
    // Every native row is the median of paired rounds (three runs each), its ratio to the
    // default is 1 for the default itself (each run paired with itself), and a run on two
    // threads is checked bit for bit against one thread: the check must say identical.
    for r in &native {
        assert_eq!(r["runs"], "3", "{}", r["engine"]);
        let (lo, mid, hi): (f64, f64, f64) = (
            r["wall_min"].parse().unwrap(),
            r["wall_seconds"].parse().unwrap(),
            r["wall_max"].parse().unwrap(),
        );
        assert!(lo <= mid && mid <= hi, "{}: {lo} {mid} {hi}", r["engine"]);
    }
    assert_eq!(native[0]["ratio_to_native"], "1.0");
    for r in native.iter().filter(|r| r["engine"].contains("threads")) {
        assert_eq!(r["identical_to_one_thread"], "true", "{}", r["engine"]);
    }
    assert!(
        stdout.contains("output bit-identical") || cores == 1,
        "{stdout}"
    );
}
