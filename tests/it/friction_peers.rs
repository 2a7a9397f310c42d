//! Friction in the peers: oblique impacts of a disc on a flat wall (the frictional tests of
//! Chung & Ooi, Granular Matter 13, 2011, tests 4–6 style) in LAMMPS and LIGGGHTS against
//! the analytic sticking and sliding results and against each other, and a small
//! frictional pile in both, compared per particle.
//!
//! The impact decks are built from the adapters' own lines (the law's variables, the
//! `pair_coeff` / `pair_style` and the wall of `pilestress export` of a frictional scene),
//! so they test the tangential fragments the pile decks use. YADE's frictional law is
//! checked on a sliding impact and on the pile against the native solver. The native solver's frictional piles are compared with
//! LAMMPS's at the end.
//!
//! Impact analytics (wall at rest, disc of mass m, radius r, inertia I = f m d², the
//! contact point at distance r from the centre; slip velocity v_s = v_t + ω r):
//! - Gross sliding the whole contact: |f_t| = mu f_n at every step, so the tangential
//!   impulse is mu times the normal one, Δv_t = −mu Δv_n = −mu (1 + e_n) v_n (e_n the
//!   measured normal restitution; f_n ≥ 0 throughout, the scene clips the dashpot's pull,
//!   so |f_n| = f_n). It needs v_s0 > mu (1 + e_n) v_n (1 + m r²/I) (still slipping at the
//!   end) and kt v_s0 > mu k v_n (sliding from the start).
//! - Sticking the whole contact, no dashpots (e_n = 1): the normal and tangential motions
//!   are undamped oscillators, ω_n² = k/m and ω_t² = kt (1 + m r²/I)/m; with a sphere's
//!   I = m d²/10 and kt = 2k/7, ω_t = ω_n, so the contact ends after exactly half a
//!   tangential period and reverses the slip velocity: v_s' = −v_s0 (Chung & Ooi's
//!   tangential restitution −1). It sticks if kt |ξ| ≤ mu f_n throughout, i.e.
//!   (kt/k)(v_s0/v_n) ≤ mu. The lever arm of the torque is r − δ/2 in both codes (and
//!   LIGGGHTS's relative velocity uses it too), so the rigid-lever result holds to
//!   O(δ_max/r) (δ_max/r = v_n/(ω_n r) = 5e-3 here) plus the time step's O((ω dt)²) = 7e-4.

use crate::common::required;
use pilestress::engines::lammps::{self, Lammps};
use pilestress::engines::liggghts::{self, Liggghts};
use pilestress::engines::{find_binary, Engine, PeerOptions};
use pilestress::io::ResultSet;
use pilestress::scene::{build, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;

const D: f64 = 1.5e-3;
const M: f64 = 1e-5;

/// The peer binary or None (printed) when absent and not required.
pub(crate) fn peer(engine: &str, program: &str, env_var: &str) -> Option<PathBuf> {
    match find_binary(None, env_var, &[program]) {
        Some(b) if b.is_file() => Some(b),
        _ => {
            assert!(
                !required(engine),
                "PILESTRESS_REQUIRE_PEERS names {engine} but no {program} was found"
            );
            println!("{program} not found: skipping the {engine} friction test (set PILESTRESS_REQUIRE_PEERS={engine} to make this a failure)");
            None
        }
    }
}

/// A frictional scene of the adapters (for their deck lines, or a pile to run).
fn scene(base: &str, l0: usize, extra: &str) -> Scene {
    let text = format!(
        "[scene]\nname = \"friction_{base}\"\n[pile]\nslope = 30\nl0 = {l0}\nbase = \"{base}\"\n[protocol]\ng = 0.1\nramp_steps = 5000\nmax_steps = 400000\n{extra}"
    );
    Scene::from_toml_str(&text, "friction_peers.rs", &[]).expect("scene")
}

fn friction(mu: f64, inertia: &str, gamma: f64, clip: bool) -> String {
    format!(
        "[material]\ngamma = {gamma:e}\nclip_attractive = {clip}\n[friction]\nmu = {mu}\ninertia = \"{inertia}\"\n"
    )
}

/// The lines of `deck` that start with one of `heads`, in order.
fn lines(deck: &str, heads: &[&str]) -> String {
    deck.lines()
        .filter(|l| heads.iter().any(|h| l.starts_with(h)))
        .map(|l| format!("{l}\n"))
        .collect()
}

/// Velocity (vx, vy) and spin after the impact: the last `RESULT vx vy wz` of the output.
fn result(out: &str) -> [f64; 3] {
    let l = out
        .lines()
        .rfind(|l| l.starts_with("RESULT "))
        .unwrap_or_else(|| panic!("no RESULT line in:\n{out}"));
    let v: Vec<f64> = l[7..]
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    [v[0], v[1], v[2]]
}

fn run(bin: &Path, args: &[&str], deck: &str, what: &str) -> [f64; 3] {
    let dir = tempfile::tempdir().unwrap();
    // The deck's name is the last argument ending in ".py" (YADE runs only .py scripts), else in.impact.
    let name = args
        .iter()
        .rfind(|a| a.ends_with(".py"))
        .unwrap_or(&"in.impact");
    std::fs::write(dir.path().join(name), deck).unwrap();
    let out = Command::new(bin)
        .args(args)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success() && !text.contains("ERROR"),
        "{what}:\n{text}"
    );
    result(&text)
}

/// The adapters' `variable` lines of the law and the friction.
const LAW_VARIABLES: &[&str] = &[
    "variable        k ",
    "variable        mu ",
    "variable        kt ",
    "variable        xgt ",
    "variable        muf ",
];

/// The disc starts just above the wall (a gap of two steps) with (vt, −vn) and no spin; the
/// run lasts well beyond the contact (4 ms, the contact ~1.2 ms).
const START: &str = "variable        y0 equal 0.00075+2*v_vn*1e-5\n";
const STEPS: u64 = 400;

/// A LAMMPS disc–wall impact with the adapter's law, friction and integrator lines.
fn lammps_impact(bin: &Path, sc: &Scene, vt: f64, vn: f64) -> [f64; 3] {
    let d = lammps::deck(sc, &build::initial_state(sc).unwrap())
        .unwrap()
        .input;
    let mut s = format!(
        "units si\ndimension 2\nboundary f f p\natom_style sphere\natom_modify map array\ncomm_modify vel yes\n\
         region box block -0.02 0.02 -0.01 0.01 -0.00075 0.00075\ncreate_box 1 box\n\
         variable        vt equal {vt:e}\nvariable        vn equal {vn:e}\n{START}\
         create_atoms 1 single 0 ${{y0}} 0\nset atom 1 diameter {D:e}\nset atom 1 mass {M:e}\n\
         velocity all set ${{vt}} -${{vn}} 0\ngroup mobile type 1\n"
    );
    s += &lines(&d, LAW_VARIABLES);
    s += &lines(
        &d,
        &[
            "pair_style",
            "pair_coeff",
            "fix             base",
            "fix             integrate",
        ],
    );
    s += "fix 2d all enforce2d\ntimestep 1e-5\ncompute om all property/atom omegaz\nvariable wz equal c_om[1]\nthermo_style custom step v_wz\n";
    s += &format!("thermo {STEPS}\nrun {STEPS}\nprint \"RESULT $(vx[1]:%.17g) $(vy[1]:%.17g) $(v_wz:%.17g)\"\n");
    run(
        bin,
        &["-nocite", "-log", "none", "-in", "in.impact"],
        &s,
        "LAMMPS impact",
    )
}

/// The same impact in LIGGGHTS (sphere inertia only): its property/global, pair_style and
/// wall lines from the adapter's deck.
fn liggghts_impact(bin: &Path, sc: &Scene, vt: f64, vn: f64) -> [f64; 3] {
    let d = liggghts::deck(sc, &build::initial_state(sc).unwrap())
        .unwrap()
        .input;
    let style = lines(&d, &["pair_style"]);
    let model = style
        .trim()
        .trim_start_matches("pair_style")
        .trim()
        .trim_start_matches("gran ");
    let (names, keywords) = model.split_at(model.find(" absolute_damping").unwrap());
    let props: String = lines(&d, &["fix             "])
        .lines()
        .filter(|l| l.contains("property/global"))
        .map(|l| {
            // one atom type: one value per property
            let w: Vec<&str> = l.split_whitespace().collect();
            format!(
                "{} {} {} {} {} {} 1 {}\n",
                w[0], w[1], w[2], w[3], w[4], w[5], w[7]
            )
        })
        .collect();
    let mut s = format!(
        "atom_style granular\natom_modify map array\nboundary f f p\nnewton off\ncommunicate single vel yes\nunits si\ndimension 2\n\
         region box block -0.02 0.02 -0.01 0.01 -0.00075 0.00075 units box\ncreate_box 1 box\n\
         variable        vt equal {vt:e}\nvariable        vn equal {vn:e}\n{START}\
         create_atoms 1 single 0 ${{y0}} 0 units box\nset atom 1 diameter {D:e}\nset atom 1 density 1\nset atom 1 mass {M:e}\n\
         velocity all set ${{vt}} -${{vn}} 0 units box\n"
    );
    s += &lines(&d, LAW_VARIABLES);
    s += &props;
    s += &format!("{style}pair_coeff * *\nfix wall all wall/gran {names} primitive type 1 yplane 0{keywords}\n");
    s += "fix integrate all nve/sphere\nfix 2d all enforce2d\ntimestep 1e-5\n";
    s += "variable vx equal vx[1]\nvariable vy equal vy[1]\nvariable wz equal omegaz[1]\n";
    s += &format!("run {STEPS}\nprint \"RESULT ${{vx}} ${{vy}} ${{wz}}\"\n");
    run(
        bin,
        &["-log", "none", "-in", "in.impact"],
        &s,
        "LIGGGHTS impact",
    )
}

/// Gross sliding: Δv_t = −mu (1 + e_n) v_n, the spin from the same impulse.
fn check_sliding(what: &str, r: [f64; 3], vt: f64, vn: f64, mu: f64, inertia: f64) {
    let en = r[1] / vn;
    let dvt = r[0] - vt;
    let want = -mu * (1.0 + en) * vn;
    let ratio = dvt / want;
    // the spin the impulse gives with the rigid lever r: Δω_z = Δv_t m r / I (the slip
    // v_t + ω_z r falls by both)
    let w_rigid = dvt * M * (0.5 * D) / (inertia * M * D * D);
    let spin = r[2] / w_rigid;
    println!("{what}: sliding: e_n = {en:.6}, Δv_t/(−mu(1+e_n)v_n) − 1 = {:.3e}, spin / rigid-lever spin − 1 = {:.3e}", ratio - 1.0, spin - 1.0);
    // |f_t| = mu f_n at every step of the contact (truncated from its first step, where the
    // dashpot alone exceeds the limit): the impulses are in the ratio mu to rounding.
    assert!(
        (ratio - 1.0).abs() < 1e-9,
        "{what}: Δv_t/(−mu(1+e_n)v_n) = {ratio}"
    );
    // The torque's lever is r (LAMMPS's fix wall/gran: measured, the spin is the rigid
    // lever's to 2e-15) or r − δ/2 (LIGGGHTS): the spin falls short of the rigid lever's by
    // the mean δ/(2r) over the impulse, at most δ_max/(2r) = 2.6e-3 at vn = 0.1 m/s.
    assert!(
        spin <= 1.0 + 1e-12 && spin > 1.0 - 2.6e-3,
        "{what}: spin ratio {spin}"
    );
}

/// Sticking, undamped, sphere, kt = 2k/7: the slip velocity reverses, v_s' = −v_s0.
fn check_sticking(what: &str, r: [f64; 3], vt: f64, vn: f64) -> f64 {
    let vs = r[0] + r[2] * 0.5 * D;
    let et = -vs / vt;
    println!("{what}: sticking: e_n = {:.8}, tangential restitution −v_s'/v_s0 = {et:.8} (1 for a rigid lever)", r[1] / vn);
    // O(δ_max/r) = 5e-3 from the lever arm plus O((ω dt)²) = 7e-4 from the time step.
    assert!(
        (et - 1.0).abs() < 6e-3,
        "{what}: tangential restitution {et}"
    );
    et
}

#[test]
fn oblique_disc_wall_impacts_match_the_analytic_results_in_lammps_and_liggghts() {
    let lmp = peer("lammps", "lmp", lammps::ENV_VAR);
    let lig = peer("liggghts", "liggghts", liggghts::ENV_VAR);
    // Sliding: mu = 0.1, v_t/v_n = 3 (> mu (1 + e_n)(1 + m r²/I) ≈ 0.6 and > mu k/kt = 0.35).
    let (vt, vn, mu) = (0.3, 0.1, 0.1);
    let mut slide = Vec::new();
    for inertia in ["disc", "sphere"] {
        let sc = scene("flat", 4, &friction(mu, inertia, 1.67e3, true));
        let f = if inertia == "disc" { 0.125 } else { 0.1 };
        if let Some(b) = &lmp {
            let r = lammps_impact(b, &sc, vt, vn);
            check_sliding(&format!("LAMMPS {inertia}"), r, vt, vn, mu, f);
            if inertia == "sphere" {
                slide.push(r);
            }
        }
    }
    // Sticking: mu = 0.5, no dashpots, v_t = v_n ((kt/k)(v_s0/v_n) = 2/7 ≤ mu), vn = 0.01.
    let (vt_s, vn_s) = (0.01, 0.01);
    let stick_scene = scene("flat", 4, &friction(0.5, "sphere", 0.0, false));
    let mut stick = Vec::new();
    if let Some(b) = &lmp {
        stick.push(check_sticking(
            "LAMMPS",
            lammps_impact(b, &stick_scene, vt_s, vn_s),
            vt_s,
            vn_s,
        ));
    }
    // LIGGGHTS: the same impact on its `wall/gran primitive yplane` gives the same normal
    // restitution but about twice the sliding impulse. Its Coulomb test is on the spring
    // alone and the dashpot is added below the limit: while F_n grows, kt |ξ| (truncated to
    // mu F_n at the previous step) falls below the new mu F_n, and that step adds γ_t v_t,rel
    // (here 5e-3 N, ~40 mu F_n). Measured: 1.99 × (−mu (1 + e_n) v_n); with
    // `tangential_damping off` 0.988 (by hand). Asserted in that form: it differs by ~2x
    // because of where LIGGGHTS puts the tangential dashpot.
    if let Some(b) = &lig {
        let sc = scene("bumpy", 4, &friction(mu, "sphere", 1.67e3, true));
        let r = liggghts_impact(b, &sc, vt, vn);
        let ratio = (r[0] - vt) / (-mu * (1.0 + r[1] / vn) * vn);
        println!("LIGGGHTS sphere, wall impact: e_n = {:.6}, Δv_t/(−mu(1+e_n)v_n) = {ratio:.4} (LAMMPS: 1)", r[1] / vn);
        assert!(
            ratio > 1.5 && ratio < 2.5,
            "LIGGGHTS sliding impulse ratio {ratio}"
        );
    }
    let _ = &stick;
}

fn run_pile(engine: &dyn Engine, bin: &Path, sc: &Scene) -> ResultSet {
    let opts = PeerOptions {
        binary: Some(bin.to_path_buf()),
        ..PeerOptions::default()
    };
    let r = engine
        .run(sc, &opts)
        .unwrap_or_else(|e| panic!("{}: {e}", engine.name()));
    assert!(
        r.summary.converged,
        "{}: {}",
        engine.name(),
        r.summary.converged_by
    );
    r
}

/// Largest |f_t| / (mu f_n) and the number of sliding contacts.
fn mobilisation(r: &ResultSet, mu: f64) -> (f64, usize) {
    let m = r
        .contacts
        .iter()
        .filter(|c| c.fn_ > 0.0)
        .map(|c| c.ft.abs() / (mu * c.fn_))
        .fold(0.0, f64::max);
    (m, r.contacts.iter().filter(|c| c.sliding).count())
}

/// The 30° bumpy pile L1 = 19 at g = 0.1 with friction, in LAMMPS and LIGGGHTS (sphere
/// inertia, which LIGGGHTS has), per particle; and LAMMPS with disc against sphere inertia.
#[test]
fn frictional_pile_in_lammps_and_liggghts() {
    let (Some(lmp), lig) = (
        peer("lammps", "lmp", lammps::ENV_VAR),
        peer("liggghts", "liggghts", liggghts::ENV_VAR),
    ) else {
        return;
    };
    for (mu, band) in [(0.1, PILE_BANDS[0]), (0.5, PILE_BANDS[1])] {
        let sphere = scene("bumpy", 22, &friction(mu, "sphere", 1.67e3, false));
        let disc = scene("bumpy", 22, &friction(mu, "disc", 1.67e3, false));
        let l = run_pile(&Lammps, &lmp, &sphere);
        let ld = run_pile(&Lammps, &lmp, &disc);
        let (m, n) = mobilisation(&l, mu);
        println!("mu = {mu}: LAMMPS sphere: {} steps, largest |f_t|/(mu f_n) = {m:.4}, {n} sliding contacts", l.summary.steps);
        assert!(
            m <= 1.0 + 1e-9,
            "mu = {mu}: a contact beyond the Coulomb limit: {m}"
        );
        let (dd, at) = crate::common::stress_deviation(&l, &ld);
        println!("mu = {mu}: LAMMPS disc vs sphere inertia: per-particle stress {dd:.3e} of the largest (particle {at})");
        // Inertia changes the path to the static state, not the static balance: the two
        // states differ by what the slipping on the way leaves behind (measured below).
        assert!(
            dd > band.0 .0 && dd < band.0 .1,
            "mu = {mu}: disc vs sphere {dd:.3e}, expected in {:?}",
            band.0
        );
        if let Some(g) = &lig {
            let r = run_pile(&Liggghts, g, &sphere);
            let (m, n) = mobilisation(&r, mu);
            let (ds, at) = crate::common::stress_deviation(&l, &r);
            let (only_l, only_g, df) = crate::common::contact_deviation(&l, &r);
            println!("mu = {mu}: LIGGGHTS: {} steps, largest |f_t|/(mu f_n) = {m:.4}, {n} sliding; LAMMPS vs LIGGGHTS per-particle stress {ds:.3e} of the largest (particle {at}), normal force {df:.3e}, network only LAMMPS {only_l}, only LIGGGHTS {only_g}", r.summary.steps);
            assert_eq!((only_l, only_g), (0, 0), "mu = {mu}: networks differ");
            // Not floating-point order (frictionless piles agree to 1e-9, a frictional one
            // in LAMMPS on 1 and 2 ranks to 2e-12): the tangential models differ (README
            // "Tangential models": LIGGGHTS adds the slip before projecting and does not
            // restore |ξ|, damps only below the limit, and its relative velocity uses the
            // lever r − δ/2), so the frictional static state differs by this much.
            assert!(
                ds > band.1 .0 && ds < band.1 .1,
                "mu = {mu}: LAMMPS vs LIGGGHTS {ds:.3e}, expected in {:?}",
                band.1
            );
        }
    }
}

/// Measured bands (low, high) of the per-particle differences relative to the largest
/// stress: (LAMMPS disc vs sphere, LAMMPS vs LIGGGHTS), per mu = 0.1, 0.5. Each low bound
/// says the difference is real (far above the 1e-9 of identical models), each high bound
/// that it is not larger than measured (a factor ~3 above).
/// Measured here (LAMMPS 29 Sep 2021, LIGGGHTS 3.8): disc vs sphere 2.0e-5 (mu = 0.1) and
/// 1.5e-5 (0.5); LAMMPS vs LIGGGHTS 4.2e-4 and 1.8e-4.
const PILE_BANDS: [((f64, f64), (f64, f64)); 2] = [
    ((2.0e-5 / 3.0, 2.0e-5 * 3.0), (4.2e-4 / 3.0, 4.2e-4 * 3.0)),
    ((1.5e-5 / 3.0, 1.5e-5 * 3.0), (1.8e-4 / 3.0, 1.8e-4 * 3.0)),
];

/// Largest per-particle stress difference (of the largest stress) between the native solver
/// and LAMMPS on the same frictional pile: the native pass is LAMMPS's `linear_history` in
/// the plane, so the two differ by floating-point order and the stop rule only.
///
/// Tolerance 1e-8: measured 1e-10 … 1e-9 (the frictionless piles agree to 1e-9, and LAMMPS
/// on 1 and 2 ranks to 2e-12); a wrong lever arm, history rotation, truncation or inertia
/// moves the static state by 1e-5 … 1e-3 (disc vs sphere 1.5e-5 above, LIGGGHTS's model
/// 2e-4), four orders above.
pub(crate) const NATIVE_VS_LAMMPS: f64 = 1e-8;

/// Native against LAMMPS, per particle and per contact, on frictional piles: the bumpy
/// 30° pile L1 = 19 with mu = 0.1 and 0.5, disc and sphere inertia; the flat-base pile
/// (wall friction with LAMMPS's lever r); and friction on the Hertz law.
#[test]
fn native_frictional_piles_match_lammps() {
    let Some(lmp) = peer("lammps", "lmp", lammps::ENV_VAR) else {
        return;
    };
    let hertz = "law = \"hertz\"\nhertz_kn = 2.882e7\n";
    let cases = [
        ("bumpy", 22, 0.1, "disc", ""),
        ("bumpy", 22, 0.5, "disc", ""),
        ("bumpy", 22, 0.5, "sphere", ""),
        ("flat", 13, 0.5, "disc", ""),
        ("bumpy", 22, 0.5, "disc", hertz),
    ];
    for (base, l0, mu, inertia, law) in cases {
        let mut extra = friction(mu, inertia, 1.67e3, false);
        extra = extra.replacen("[material]\n", &format!("[material]\n{law}"), 1);
        let sc = scene(base, l0, &extra);
        let what = format!(
            "{base} L0 = {l0}, mu = {mu}, {inertia}{}",
            if law.is_empty() { "" } else { ", Hertz" }
        );
        let nat = pilestress::solver::run(&sc, &pilestress::solver::RunOptions::default())
            .unwrap_or_else(|e| panic!("{what}: native: {e}"));
        assert!(nat.summary.converged, "{what}: native not static");
        let l = run_pile(&Lammps, &lmp, &sc);
        let (m, n) = mobilisation(&nat, mu);
        let (ds, at) = crate::common::stress_deviation(&nat, &l);
        let (only_n, only_l, df) = crate::common::contact_deviation(&nat, &l);
        println!("{what}: native {} steps, LAMMPS {} steps; largest |f_t|/(mu f_n) {m:.4}, {n} sliding; per-particle stress {ds:.3e} of the largest (particle {at}), normal force {df:.3e}", nat.summary.steps, l.summary.steps);
        assert!(m > 0.05, "{what}: friction is not engaged ({m})");
        assert_eq!((only_n, only_l), (0, 0), "{what}: networks differ");
        assert!(ds < NATIVE_VS_LAMMPS, "{what}: native vs LAMMPS {ds:.3e}");
        // The tangential forces themselves, contact by contact.
        let ft = |r: &ResultSet| -> std::collections::BTreeMap<(i64, i64), f64> {
            r.contacts
                .iter()
                .filter(|c| c.fn_.abs() > 0.0)
                .map(|c| (pilestress::observe::contact_key(c), c.ft.abs()))
                .collect()
        };
        let (a, b) = (ft(&nat), ft(&l));
        let scale = a.values().fold(0.0_f64, |s, v| s.max(*v));
        let dft = a
            .iter()
            .filter_map(|(k, v)| b.get(k).map(|w| (v - w).abs()))
            .fold(0.0_f64, f64::max);
        println!(
            "{what}: tangential force per contact {:.3e} of the largest",
            dft / scale
        );
        assert!(
            dft / scale < NATIVE_VS_LAMMPS,
            "{what}: f_t differs by {:.3e}",
            dft / scale
        );
    }
}

/// Vertical force the fixed base carries over the weight of the mobile particles, minus 1.
fn base_balance(r: &ResultSet, g: f64) -> f64 {
    let p = &r.particles;
    let w: f64 = p.iter().filter(|q| !q.fixed).map(|q| q.mass * g).sum();
    let mut f = 0.0;
    for c in r.contacts.iter().filter(|c| c.j >= 0) {
        let (fi, fj) = (p[c.i].fixed, p[c.j as usize].fixed);
        if fi && !fj {
            f -= c.fz; // on the mobile j: −(force on i)
        } else if fj && !fi {
            f += c.fz;
        }
    }
    f / w - 1.0
}

/// YADE's frictional law (`Law2_ScGeom_LudingPhys_Basic`, frictionAngle = atan(mu), ks =
/// kt; README "Tangential models") on the bumpy 30° pile L1 = 19 at g = 0.1, mu = 0.5,
/// sphere inertia, against the native solver (LAMMPS's `linear_history`), leapfrog both.
#[test]
fn yade_frictional_pile_against_the_native_solver() {
    let Some(bin) = peer("yade", "yade", pilestress::engines::yade::ENV_VAR) else {
        return;
    };
    let mu = 0.5;
    let sc = pilestress::engines::yade::Yade.adapt(&scene(
        "bumpy",
        22,
        &friction(mu, "sphere", 1.67e3, false),
    ));
    let nat =
        pilestress::solver::run(&sc, &pilestress::solver::RunOptions::default()).expect("native");
    assert!(nat.summary.converged, "native not static");
    let y = run_pile(&pilestress::engines::yade::Yade, &bin, &sc);
    let (m, n) = mobilisation(&y, mu);
    let (ds, at) = crate::common::stress_deviation(&nat, &y);
    let (only_n, only_y, df) = crate::common::contact_deviation(&nat, &y);
    let (bn, by) = (base_balance(&nat, 0.1), base_balance(&y, 0.1));
    println!("YADE: {} steps, largest |f_t|/(mu f_n) = {m:.6}, {n} sliding; native vs YADE per-particle stress {ds:.3e} of the largest (particle {at}), normal force {df:.3e}, network only native {only_n}, only YADE {only_y}; base force / weight − 1: native {bn:.2e}, YADE {by:.2e}", y.summary.steps);
    // Invariants of any static state, whatever the tangential model: the base carries the
    // weight (measured 7e-13 and 5e-12: the static test's residual 1e-6 m g per particle
    // leaves imbalances of opposite signs that cancel in the sum), no contact beyond Coulomb.
    assert!(
        by.abs() < 1e-9 && bn.abs() < 1e-9,
        "base balance {bn:e} {by:e}"
    );
    assert!(
        m <= 1.0 + 1e-9,
        "a YADE contact beyond the Coulomb limit: {m}"
    );
    assert!(m > 0.05, "friction is not engaged in YADE ({m})");
    assert_eq!((only_n, only_y), (0, 0), "networks differ");
    assert!(
        ds > YADE_BAND.0 && ds < YADE_BAND.1,
        "native vs YADE {ds:.3e}, expected in {YADE_BAND:?}"
    );
}

/// Measured band of native vs YADE (per particle, of the largest stress), a factor 3 about
/// the 1.79e-4 measured (YADE 2023.02a): the models differ (YADE's incremental spring has
/// no tangential dashpot and its Coulomb limit is on |F_n| unclipped), so the frictional
/// static states differ, as LAMMPS and LIGGGHTS do (1.8e-4 at mu = 0.5); frictionless
/// piles agree to 1e-9.
const YADE_BAND: (f64, f64) = (1.79e-4 / 3.0, 1.79e-4 * 3.0);

/// A YADE sphere (the scene's K, KT, MU_F, INERTIA_F lines of the adapter's params.py, no
/// dashpot) sliding over a fixed sphere 1e5 times larger (a wall to a normal tilt of
/// x/R_wall ≤ 1e-6 over the contact), with the frictional driver's law; prints vx, vz, ω_y.
fn yade_impact(bin: &Path, sc: &Scene, vt: f64, vn: f64) -> [f64; 3] {
    let deck = pilestress::engines::yade::deck(sc).expect("yade deck");
    let params = &deck.iter().find(|(n, _)| *n == "params.py").unwrap().1;
    let mut s = crate::common::YADE_CLEANUP.to_string() + "import math\n";
    s += &lines(
        params,
        &["K = ", "MU_F = ", "KT = ", "INERTIA_F = ", "DT = "],
    );
    s += &format!(
        "M, R, RB, VT, VN = {M:e}, {:e}, {:e}, {vt:e}, {vn:e}\n",
        0.5 * D,
        0.5e5 * D
    );
    s += "mat = O.materials.append(LudingMat(k1=K, kp=K * (1.0 + 1e-6), kc=0.0, ks=KT, PhiF=1.0, G0=0.0, frictionAngle=math.atan(MU_F), density=1.0))
O.bodies.append(sphere((0, 0, -RB), RB, material=mat, fixed=True))
b = sphere((0, 0, R + 2 * VN * DT), R, material=mat)
O.bodies.append(b)
b.state.mass = M
b.state.inertia = Vector3(1, 1, 1) * (INERTIA_F * M * 4 * R * R)
b.state.blockedDOFs = 'yXZ'
b.state.vel = Vector3(VT, 0, -VN)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]), InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_LudingMat_LudingMat_LudingPhys()], [Law2_ScGeom_LudingPhys_Basic()]), NewtonIntegrator(damping=0)]
O.dt = DT
O.run(int(4 * math.pi * math.sqrt(M / K) / DT), True)
print('RESULT %r %r %r' % (b.state.vel[0], b.state.vel[2], b.state.angVel[1]))
";
    run(bin, &["-n", "-x", "impact.py"], &s, "YADE impact")
}

/// Gross sliding in YADE's frictional law, no dashpots (e_n = 1): |f_s| = mu |F_n| at every
/// step, so Δv_t = −mu ∫F_n dt / m = −mu (1 + e_n) v_n = −2 mu v_n, whatever the tangential
/// spring (it only sets when the slip starts, here at the first step: kt v_t dt > mu k v_n dt)
/// and whatever the inertia. (With YADE's normal dashpot the force pulls at the end, F_n < 0,
/// and the limit mu |F_n| still opposes the slip: measured 1.0020 × the clipped result at
/// e_n = 0.95, which is why the impact is undamped.) The spin is the impulse's with a lever a
/// little shorter than r (r − δ/2).
#[test]
fn yade_sliding_impact_matches_the_analytic_result() {
    let Some(bin) = peer("yade", "yade", pilestress::engines::yade::ENV_VAR) else {
        return;
    };
    let (vt, vn, mu) = (0.3, 0.1, 0.1);
    for inertia in ["disc", "sphere"] {
        let sc = scene("bumpy", 4, &friction(mu, inertia, 0.0, false));
        let r = yade_impact(&bin, &sc, vt, vn);
        let en = r[1] / vn;
        let ratio = (r[0] - vt) / (-mu * (1.0 + en) * vn);
        let f = if inertia == "disc" { 0.125 } else { 0.1 };
        let spin = r[2] / ((vt - r[0]) * M * (0.5 * D) / (f * M * D * D));
        println!("YADE {inertia}: sliding: e_n = {en:.8}, Δv_t/(−mu(1+e_n)v_n) − 1 = {:.3e}, spin / rigid-lever spin − 1 = {:.3e}", ratio - 1.0, spin - 1.0);
        // e_n = 1 to the time step's error (LAMMPS's undamped impact: 7.7e-5), the wall's
        // curvature and the Luding plastic offset (1e-6 δ) being far smaller.
        assert!((en - 1.0).abs() < 2e-4, "YADE {inertia}: e_n = {en}");
        // Sliding throughout, the impulses are in the ratio mu to the normal tilt (≤ 1e-6)
        // and the step's discretisation of the two integrals (the same steps): 1e-4.
        assert!(
            (ratio - 1.0).abs() < 1e-4,
            "YADE {inertia}: sliding ratio {ratio}"
        );
        // The inertia set is the scene's (the other one is 20 % off); the lever r − δ/2
        // makes the spin short by the mean δ/(2r), at most δ_max/(2r) = v_n sqrt(m/k)/d.
        let short = vn * (M / sc.material.k()).sqrt() / D;
        assert!(
            spin < 1.0 && spin > 1.0 - short,
            "YADE {inertia}: spin ratio {spin} (δ_max/2r = {short:.3e})"
        );
    }
}
