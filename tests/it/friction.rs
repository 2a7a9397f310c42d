//! The frictional model (`force::friction`) against closed forms of the oblique impacts of
//! Chung & Ooi's benchmark (Granular Matter 13, 2011, tests 4 and 7: a particle on a wall,
//! two particles), a frictional pile's static balance, and determinism with the history
//! carried across neighbour rebuilds.
//!
//! The impacts have no normal dashpot (eta = 0, so e_n = 1 up to the integrator and the
//! normal force never pulls) and no gravity. With a normal impulse J_n = ∫ f_n dt:
//! - gross sliding (the contact slides at every step): f_t = −mu f_n sign(slip), so
//!   J_t = −mu J_n. On a wall, J_n = m (1 + e_n) v_n, hence Δv_t = −mu (1 + e_n) v_n and,
//!   with the lever r (LAMMPS's wall), Δω = r J_t / I = −mu (1 + e_n) v_n m r / I. The slip
//!   v_t + r ω then falls by mu (1 + e_n) v_n (1 + m r²/I) and stays positive while
//!   v_t / v_n > mu (1 + e_n)(1 + m r²/I) (= 6 mu for a disc, 7 mu for a sphere, e_n = 1);
//! - sticking: with a sphere's I = (2/5) m r² and kt = 2k/7 the tangential oscillator of the
//!   contact point (inverse mass 1/m + r²/I = 3.5/m) has the normal frequency √(k/m), so
//!   k_t ξ / (k δ) = (2/7) v_t / v_n stays constant and below mu when v_t / v_n < 3.5 mu:
//!   the contact never slides, and after the half period the slip is reversed exactly,
//!   v_s' = −v_s. The tangential impulse is then −2 v_t m/3.5, so Δv_t = −(4/7) v_t and
//!   r ω' = −(10/7) v_t.

use crate::common;
use pilestress::force::friction::{Friction, Tangential};
use pilestress::force::{ForceField, PileField};
use pilestress::integrate;
use pilestress::model::{ContactLaw, ParticleInfo, Particles, Walls};
use pilestress::scene::IntegratorKind;

const M: f64 = 1e-5;
const R: f64 = 0.75e-3;
const K: f64 = 66.7;

/// The end of an impact.
#[derive(Debug)]
struct Impact {
    /// Velocities and spins of the last particle (the one that came in), and the first.
    vx: f64,
    vz: f64,
    vx_first: f64,
    omega: f64,
    omega_first: f64,
    /// Every step in contact was at the Coulomb limit.
    slid_throughout: bool,
    /// Largest overlap (m).
    max_overlap: f64,
}

/// How a particle comes in: spring k, normal and tangential speed, spin.
struct Shot {
    k: f64,
    vn: f64,
    vt: f64,
    omega: f64,
}

/// A particle hitting the bottom wall at z = 0 (`wall`) or a resting particle at the
/// origin, from exact touch, at `n_steps` steps per normal contact time.
fn impact(wall: bool, factor: f64, mu: f64, shot: &Shot, n_steps: f64) -> Impact {
    let Shot { k, vn, vt, omega } = *shot;
    let n = if wall { 1 } else { 2 };
    let m_eff = if wall { M } else { 0.5 * M };
    let dt = std::f64::consts::PI * (m_eff / k).sqrt() / n_steps;
    let mut p = Particles {
        x: vec![0.0; n],
        z: vec![0.0; n],
        vx: vec![0.0; n],
        vz: vec![0.0; n],
        fx: vec![0.0; n],
        fz: vec![0.0; n],
        radius: vec![R; n],
        mass: vec![M; n],
        inv_mx: vec![1.0 / M; n],
        inv_mz: vec![1.0 / M; n],
        first_mobile: 0,
    };
    let last = n - 1;
    // The incoming particle moves along −n (towards the partner) and along +x or +z.
    if wall {
        (p.z[0], p.vz[0], p.vx[0]) = (R, -vn, vt);
    } else {
        (p.x[1], p.vx[1], p.vz[1]) = (2.0 * R, -vn, vt);
    }
    let walls = Walls {
        bottom: wall.then_some(0.0),
        ..Walls::default()
    };
    let law = ContactLaw::linear(k, 0.0, false);
    let t = Tangential {
        mu,
        kt: 2.0 / 7.0 * k,
        gamma_t: 0.0,
    };
    let mut field = PileField::new(law, walls, 0.2 * R).with_friction(Friction::new(t, n, factor));
    field.friction.as_mut().unwrap().spin.omega[last] = omega;
    field.compute_forces(&mut p);
    field.friction.as_mut().unwrap().dt = dt;
    let mut integ = integrate::make(IntegratorKind::Verlet, n);
    integ.init(&p, dt);
    let info: Vec<ParticleInfo> = (0..n)
        .map(|id| ParticleInfo {
            id,
            row: 0,
            index: id + 1,
            fixed: false,
            x_fixed: false,
        })
        .collect();
    let (mut touched, mut slid, mut max_overlap) = (false, true, 0.0f64);
    for _ in 0..(4.0 * n_steps) as usize {
        integ.step(&mut p, &mut field, dt);
        let c = field.contacts(&p, &info);
        if c.is_empty() && touched {
            break;
        }
        for c in &c {
            touched = true;
            slid &= c.sliding;
            max_overlap = max_overlap.max(c.overlap);
        }
    }
    assert!(touched);
    let spin = &field.friction.as_ref().unwrap().spin;
    Impact {
        vx: p.vx[last],
        vz: p.vz[last],
        vx_first: p.vx[0],
        omega: spin.omega[last],
        omega_first: spin.omega[0],
        slid_throughout: slid,
        max_overlap,
    }
}

/// Gross sliding on a wall, disc and sphere: Δv_t = −mu (1 + e_n) v_n and the spin of the
/// lever r, to round-off (the tangential and normal impulses are the same discrete sums).
#[test]
fn wall_impact_gross_sliding() {
    let (mu, vn, vt) = (0.5, 0.1, 1.0);
    let shot = Shot {
        k: K,
        vn,
        vt,
        omega: 0.0,
    };
    for (factor, name) in [(0.125, "disc"), (0.1, "sphere")] {
        let o = impact(true, factor, mu, &shot, 2000.0);
        assert!(o.slid_throughout, "{name}: the contact stuck at some step");
        let e = o.vz / vn;
        // No dashpot: e_n = 1 up to velocity Verlet's energy error ~(ω dt)² = 2.5e-6.
        assert!((e - 1.0).abs() < 1e-5, "{name}: e_n = {e}");
        let dvt = o.vx - vt;
        let expect = -mu * (1.0 + e) * vn;
        println!("wall {name}: Δv_t = {dvt:.15e}, closed form {expect:.15e}");
        assert!(
            (dvt / expect - 1.0).abs() < 1e-10,
            "{name}: Δv_t {dvt} vs {expect}"
        );
        let inertia = factor * M * 4.0 * R * R;
        let w = -mu * (1.0 + e) * vn * M * R / inertia;
        println!("wall {name}: ω = {:.15e}, closed form {w:.15e}", o.omega);
        assert!(
            (o.omega / w - 1.0).abs() < 1e-10,
            "{name}: ω {} vs {w}",
            o.omega
        );
    }
}

/// Sticking on a wall (sphere, kt = 2k/7, v_t/v_n = 1 < 3.5 mu): the slip reverses,
/// Δv_t = −(4/7) v_t, r ω = −(10/7) v_t. The error is the time step's: measured 7.3e-11 and
/// 1.8e-10 at 2000 steps per contact, 9.1e-12 and 2.3e-11 at 4000 (the contact starts at a
/// step and the time-reversible scheme ends it symmetrically); 1e-8 leaves a margin of 50,
/// while a contact that slid (Δv_t ≈ −2 mu v_n = −v_t) or a disc's inertia (slip −0.946 v_s)
/// miss by more than 1e-2.
#[test]
fn wall_impact_sticking_sphere() {
    let (mu, vn, vt) = (0.5, 0.1, 0.1);
    let shot = Shot {
        k: K,
        vn,
        vt,
        omega: 0.0,
    };
    for n in [4000.0, 2000.0] {
        let o = impact(true, 0.1, mu, &shot, n);
        let (dvt, rw) = ((o.vx - vt) / vt, R * o.omega / vt);
        println!(
            "wall sticking, {n} steps: Δv_t/v_t + 4/7 = {:.2e}, r ω/v_t + 10/7 = {:.2e}",
            dvt + 4.0 / 7.0,
            rw + 10.0 / 7.0
        );
    }
    let o = impact(true, 0.1, mu, &shot, 2000.0);
    let dvt = (o.vx - vt) / vt;
    let rw = R * o.omega / vt;
    assert!((dvt + 4.0 / 7.0).abs() < 1e-8, "Δv_t/v_t = {dvt}");
    assert!((rw + 10.0 / 7.0).abs() < 1e-8, "r ω / v_t = {rw}");
}

/// Disc on disc, gross sliding: a disc spinning at ω0 (slip r ω0 = 10 v_n) hits a resting
/// one head on. Each takes J_t = mu J_n with J_n = (m/2)(1 + e_n) v_n: the incoming one gains
/// Δv_t = mu J_n / m along +z, the other loses it, and both spins change by
/// Δω = −L J_t / I, L = r − δ/2 between r − δ_max/2 and r. The slip falls by 6 mu J_n / m
/// and stays positive. The contact normal turns while the discs move apart along z, by at
/// most θ = mu (1 + e_n) v_n t_c / (2r) (5.7e-6 at k = 6.67e9 N/m), which mixes a part θ of
/// J_n into the z velocities: the bound of the comparison of Δv_t, θ/mu.
#[test]
fn disc_disc_impact_gross_sliding() {
    let (mu, vn) = (0.5, 0.1);
    let shot = Shot {
        k: 6.67e9,
        vn,
        vt: 0.0,
        omega: 10.0 * vn / R,
    };
    let o = impact(false, 0.125, mu, &shot, 2000.0);
    assert!(o.slid_throughout);
    // The incoming disc came along −x at vn: after, it separates at e_n vn.
    let e = (o.vx - o.vx_first) / vn;
    assert!((e - 1.0).abs() < 1e-5, "e_n = {e}");
    let jn = 0.5 * M * (1.0 + e) * vn;
    let t_c = std::f64::consts::PI * (0.5 * M / shot.k).sqrt();
    let theta = mu * (1.0 + e) * vn * t_c / (2.0 * R);
    let expect = mu * jn / M;
    println!(
        "disc-disc: Δv_t = {:.15e}, closed form {expect:.15e} (bound θ/mu = {:.1e})",
        o.vz,
        theta / mu
    );
    assert!((o.vz / expect - 1.0).abs() < theta / mu + 1e-9);
    let inertia = 0.125 * M * 4.0 * R * R;
    let w = -R * mu * jn / inertia;
    let lever_span = 0.5 * o.max_overlap / R;
    for (name, dw) in [
        ("incoming", o.omega - shot.omega),
        ("resting", o.omega_first),
    ] {
        let ratio = dw / w;
        println!("disc-disc {name}: Δω / (−r J_t / I) = {ratio:.12} (lever span {lever_span:.2e})");
        assert!(
            ratio <= 1.0 + 1e-9 && ratio >= 1.0 - lever_span - 1e-9,
            "{name}: {ratio}"
        );
    }
}

/// A frictional pile (30° bumpy, L1 = 19, mu = 0.5) reaches a static state: the base
/// carries the weight, and the torques of the written tangential forces balance on every
/// particle. The run stops when every force and torque residual is below static.residual
/// = 1e-9 (in m g and m g r), and the files hold that state, so 1e-9 bounds both; the base
/// error is at most the sum of the residuals, 92 × 1e-9. Friction must be engaged: some
/// contact carries |f_t| above 0.1 f_n.
#[test]
fn frictional_pile_static_balance() {
    let r = common::run("fnet_bumpy30_L1_19_c_0", &["friction.mu=0.5"]);
    assert!(r.frictional);
    let inv = &r.summary.invariants;
    assert!(inv.base_error < 1e-7, "base error {}", inv.base_error);
    assert!(inv.virial_error < 1e-12, "virial {}", inv.virial_error);
    let ratio = r
        .contacts
        .iter()
        .filter(|c| c.fn_ > 0.0)
        .map(|c| c.ft.abs() / c.fn_)
        .fold(0.0, f64::max);
    assert!(
        ratio > 0.1,
        "largest |f_t|/f_n = {ratio}: friction not engaged"
    );
    let radius: Vec<f64> = r.particles.iter().map(|p| 0.5 * p.d).collect();
    let tau = pilestress::observe::torque_sums(&radius, &r.contacts);
    let g = r.summary.g;
    let worst = r
        .particles
        .iter()
        .filter(|p| !p.fixed)
        .map(|p| tau[p.id].abs() / (p.mass * g * 0.5 * p.d))
        .fold(0.0, f64::max);
    println!("pile: largest |Σ lever f_t| / (m g r) = {worst:.3e}, largest |f_t|/f_n = {ratio:.3}, base error {:.2e}", inv.base_error);
    assert!(worst < 1e-9, "torque residual {worst}");
    // The files carry ft and sliding and read back as written.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("r");
    r.write(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("contacts.csv")).unwrap();
    assert!(text.starts_with("i,j,nx,nz,overlap,fn,fx,fz,kind,ft,sliding\n"));
    let back = pilestress::io::ResultSet::read(&dir).unwrap();
    assert!(back.frictional);
    assert_eq!(back.contacts, r.contacts);
}

/// Same bytes twice; and the same state with a rebuild-heavy skin (1e-3 d0) as with a wide
/// one (1 d0): the history follows its pair through every rebuild, and the frictional pass
/// sums the touching pairs in (i, j) order whatever else the list holds, so the results
/// agree bit for bit (a lost history would change the state at the 1e-3 level).
#[test]
fn frictional_determinism_and_skin() {
    let set = [
        "friction.mu=0.5",
        "protocol.max_steps=14000",
        "static.ke_over_pe=1e-300",
    ];
    let files = |skin: &str| {
        let mut s: Vec<&str> = set.to_vec();
        s.push(skin);
        let sc = common::load("fnet_bumpy30_L1_19_c_0", &s);
        let r = pilestress::solver::run(&sc, &Default::default()).unwrap();
        (r.summary.neighbor_builds, r.contacts, r.particles)
    };
    let (b1, c1, p1) = files("neighbor.skin=0.001");
    let (_, c1b, p1b) = files("neighbor.skin=0.001");
    assert_eq!((&c1, &p1), (&c1b, &p1b), "two runs differ");
    let (b2, c2, p2) = files("neighbor.skin=1.0");
    println!("neighbour builds: skin 1e-3 d0 {b1}, skin 1 d0 {b2}");
    assert!(
        b1 > 10 * b2.max(1),
        "skin 1e-3 should rebuild often: {b1} vs {b2}"
    );
    assert_eq!(c1, c2, "contacts depend on the skin");
    assert_eq!(p1, p2, "particles depend on the skin");
}

/// The frictional pair pass runs on AVX2 and AVX-512 where the CPU has them and scalar
/// otherwise (`--isa`); every lane does the scalar step's IEEE operations in its order, so
/// the results must be the same bits, compared through `{:?}` (which tells −0.0 from 0.0
/// and writes every f64 so that it reads back exactly). The cases: the bumpy pile mid-ramp
/// with a small mu (contacts at the Coulomb limit, so the sliding lanes are selected), the
/// flat base (wall friction) with the clipped law, and friction on the Hertz law (the
/// pairs' effective radii), each short (3000 steps of under 100 particles).
#[test]
fn every_instruction_set_gives_the_same_frictional_bits() {
    use pilestress::force::Isa;
    use pilestress::run::RunOptions;
    // Short runs (2000 ramp steps, 3000 in all): in motion, contacts at the Coulomb limit
    // (measured: 8 and 4 sliding at the end of the first two cases).
    let cases: [(&str, &[&str]); 3] = [
        ("fric_bumpy30_L1_19_mu_0_1", &["friction.mu=0.02"]),
        (
            "fig2b_flat30_L0_22",
            &["friction.mu=0.2", "material.clip_attractive=true"],
        ),
        ("hertz_bumpy60_L1_8_smallg", &["friction.mu=0.3"]),
    ];
    let isas = Isa::available();
    if isas.len() < 2 {
        eprintln!("note: this CPU runs only {isas:?}; nothing to compare across");
    }
    let mut sliding = 0;
    for (scene, set) in cases {
        let mut set = set.to_vec();
        set.extend(["protocol.ramp_steps=2000", "protocol.max_steps=3000"]);
        let sc = common::load(scene, &set);
        let mut runs = Vec::new();
        for &isa in &isas {
            let opts = RunOptions {
                isa: Some(isa),
                ..Default::default()
            };
            let r = pilestress::run::run(&sc, &opts).unwrap();
            sliding += r.contacts.iter().filter(|c| c.sliding).count();
            runs.push(format!("{:?}", (&r.contacts, &r.particles, &r.omega)));
        }
        for (isa, r) in isas.iter().zip(&runs).skip(1) {
            assert!(r == &runs[0], "{scene}: {} differs from scalar", isa.name());
        }
    }
    println!("sliding contacts at the end, all cases and sets: {sliding}");
    assert!(
        sliding > 0,
        "no contact slides: the sliding lanes were not compared"
    );
}
