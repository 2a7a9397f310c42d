//! The LAMMPS adapter: a self-contained deck (`in.pile` + `data.pile`) that runs the same
//! pile as the native solver, and the parsing of its dumps into the common schema.
//!
//! Mapping (see ../shared/notes/peers.md for the measured facts behind each line):
//! - pilestress id i is LAMMPS atom i + 1; our z is LAMMPS's y; `dimension 2`, periodic z.
//! - Masses are set per atom type with `set type T mass M` because `read_data` would use the
//!   sphere volume; types group particles by role (immobile, mobile, x-held) and diameter.
//! - Pairs: `pair_style granular`, `hooke k mu`, `damping velocity` (F_n = k δ − mu v_n),
//!   zero tangential force; `limit_damping` only if the scene clips attractive forces.
//! - Immobile particles are in no integrating fix; the flat base is a `wall/gran` plane with
//!   the same law; x-held particles have their x force zeroed (`setforce 0 NULL NULL`).
//! - Velocity Verlet (`fix nve`), gravity g·min(n/N, 1) at step n.
//! - The stopping rule runs inside one uninterrupted `run` through `fix halt`, so the
//!   trajectory is the same velocity-Verlet sequence as the native one (chunked runs would
//!   re-evaluate forces with full-step velocities at every chunk boundary). The three
//!   criteria are printed to `checks.txt` at every check; `held_since` is rebuilt from it.
//!   Differences to the native evaluation, all in the criterion values and not in the
//!   dynamics: the pair part of PE is Σ f_n²/(2k) (LAMMPS gives no overlap per contact;
//!   the dashpot part is ~mu v_n/(k δ) ≈ 1e-7 relative at the thresholds), and the
//!   residual and per-particle stress use the step's forces, which see the half-step
//!   velocity (native: full-step; the difference is γ dt/2 ≈ 1 % of the residual itself).
//! - After the halt a `run 0` re-evaluates forces at the final positions and full-step
//!   velocities (as the native observables do) and writes the final dumps at full precision.

use super::dump::{self, DumpKind, Frame};
use super::{Engine, PeerOptions, PeerState};
use crate::error::{Error, Result};
use crate::io::{Criterion, ResultSet};
use crate::model::ContactLaw;
use crate::observe::{self, Contact};
use crate::scene::build::{self, InitialState};
use crate::scene::{IntegratorKind, Scene};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Environment variable naming the `lmp` binary.
pub const ENV_VAR: &str = "PILESTRESS_LMP";
/// Names of the binary on PATH.
const BINARIES: &[&str] = &["lmp", "lmp_serial", "lmp_mpi"];
/// Files of the deck and of its output.
pub const INPUT: &str = "in.pile";
pub const DATA: &str = "data.pile";
pub const LOG: &str = "log.lammps";
const CHECKS: &str = "checks.txt";
const ATOMS_DUMP: &str = "final_atoms.dump";
const CONTACTS_DUMP: &str = "final_contacts.dump";
/// Lines of the log carried in error messages.
const TAIL: usize = 25;

pub struct Lammps;

/// Refuse what the deck cannot reproduce, before anything runs.
pub fn check_supported(scene: &Scene) -> Result<()> {
    let e = |message: String| Error::Engine {
        engine: "lammps".into(),
        message,
        log_tail: String::new(),
    };
    if scene.protocol.integrator != IntegratorKind::Verlet {
        return Err(e(format!(
            "engine lammps supports only protocol.integrator = verlet (fix nve), got {}",
            scene.protocol.integrator.name()
        )));
    }
    if scene.pile.polydispersity.is_some() {
        return Err(e(
            "engine lammps does not support pile.polydispersity (diameter growth) yet".into(),
        ));
    }
    Ok(())
}

/// Shortest round-trip decimal form of a float (what `{}` prints for f64), with an exponent
/// LAMMPS accepts.
pub(super) fn num(v: f64) -> String {
    format!("{v:e}")
}

/// Atom types: one per (role, diameter, mass) in order of first appearance; role 0 immobile,
/// 1 mobile, 2 held in x.
pub(super) fn atom_types(init: &InitialState) -> (Vec<usize>, Vec<(u8, f64, f64)>) {
    let mut kinds: Vec<(u8, f64, f64)> = Vec::new();
    let types = init
        .info
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let role = if p.fixed {
                0
            } else if p.x_fixed {
                2
            } else {
                1
            };
            let key = (role, init.diameter[i], init.mass[i]);
            match kinds.iter().position(|k| *k == key) {
                Some(t) => t + 1,
                None => {
                    kinds.push(key);
                    kinds.len()
                }
            }
        })
        .collect();
    (types, kinds)
}

/// The deck: input script and data file.
#[derive(Debug, Clone)]
pub struct Deck {
    pub input: String,
    pub data: String,
}

/// First check step at which the native detector runs: the first multiple of check_every
/// at or after the end of the ramp.
pub(super) fn first_check(scene: &Scene) -> u64 {
    let e = scene.stop.check_every;
    scene.protocol.ramp_steps.div_ceil(e) * e
}

/// Build the deck for a scene (positions after `build` and `jitter`).
pub fn deck(scene: &Scene, init: &InitialState) -> Result<Deck> {
    check_supported(scene)?;
    let d0 = init.geometry.d0;
    let (types, kinds) = atom_types(init);
    let dmax = init.diameter.iter().cloned().fold(0.0, f64::max);
    let xlo = init.x.iter().cloned().fold(f64::INFINITY, f64::min) - 5.0 * dmax;
    let xhi = init.x.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 5.0 * dmax;
    let ylo = -5.0 * dmax;
    let yhi = init.z.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 5.0 * dmax;

    let mut data = String::new();
    let name = scene.display_name();
    let _ = writeln!(
        data,
        "LAMMPS data file of pilestress scene {name}: ids = pilestress id + 1, y = pilestress z (density column unused: masses are set in {INPUT})"
    );
    let _ = writeln!(data);
    let _ = writeln!(data, "{} atoms", init.len());
    let _ = writeln!(data, "{} atom types", kinds.len());
    let _ = writeln!(data);
    let _ = writeln!(data, "{} {} xlo xhi", num(xlo), num(xhi));
    let _ = writeln!(data, "{} {} ylo yhi", num(ylo), num(yhi));
    let _ = writeln!(data, "{} {} zlo zhi", num(-0.5 * d0), num(0.5 * d0));
    let _ = writeln!(data);
    let _ = writeln!(data, "Atoms # sphere");
    let _ = writeln!(data);
    for (i, t) in types.iter().enumerate() {
        let _ = writeln!(
            data,
            "{} {} {} 1 {} {} 0",
            i + 1,
            t,
            num(init.diameter[i]),
            num(init.x[i]),
            num(init.z[i])
        );
    }

    let mat = &scene.material;
    let (k, mu) = (mat.k(), mat.mu());
    let pr = &scene.protocol;
    let st = &scene.stop;
    let every = st.check_every;
    let c0 = first_check(scene);
    let flat = init.walls.bottom.is_some();
    let zw = init.walls.bottom.unwrap_or(0.0);
    let has_fixed = init.info.iter().any(|p| p.fixed);
    let has_xheld = init.info.iter().any(|p| p.x_fixed);
    let type_list = |role: u8| -> String {
        kinds
            .iter()
            .enumerate()
            .filter(|(_, k)| k.0 == role)
            .map(|(t, _)| (t + 1).to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    let law = format!(
        "hooke ${{k}} ${{mu}} tangential linear_nohistory 0 0 damping velocity{}",
        if mat.clip_attractive {
            " limit_damping"
        } else {
            ""
        }
    );

    let mut s = String::new();
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    w!("# LAMMPS deck of pilestress scene {name}");
    if !scene.scene.description.is_empty() {
        w!("# {}", scene.scene.description);
    }
    w!(
        "# Generated by pilestress {} (`pilestress export lammps`); run by hand with",
        env!("CARGO_PKG_VERSION")
    );
    w!("#   lmp -in {INPUT}");
    w!("# It starts from the positions pilestress builds ({DATA}) and applies the native");
    w!("# solver's physics: F_n = k delta - mu v_n, no tangential force, velocity Verlet,");
    w!(
        "# gravity ramped over {} steps, and the same three-part stopping rule.",
        pr.ramp_steps
    );
    w!("# Output: {ATOMS_DUMP}, {CONTACTS_DUMP} (final state), {CHECKS} (criteria per check).");
    w!("");
    w!("units           si");
    w!("dimension       2");
    w!("boundary        f f p");
    w!("atom_style      sphere");
    w!("atom_modify     map array");
    w!("# the granular pair style needs ghost velocities");
    w!("comm_modify     vel yes");
    w!("read_data       {DATA}");
    w!("");
    w!("# Masses per type: read_data would use the sphere volume even in 2D.");
    for (t, kd) in kinds.iter().enumerate() {
        let role = ["immobile", "mobile", "held in x"][kd.0 as usize];
        w!(
            "set             type {} mass {}   # {role}, d = {} m",
            t + 1,
            num(kd.2),
            num(kd.1)
        );
    }
    if has_fixed {
        w!("group           immobile type {}", type_list(0));
    } else {
        w!("group           immobile empty");
    }
    w!("group           mobile subtract all immobile");
    if has_xheld {
        w!("group           xheld type {}", type_list(2));
    }
    w!("");
    w!(
        "# Contact law: spring k = {} N/m and dashpot mu = {} kg/s",
        num(k),
        num(mu)
    );
    w!("variable        k equal {}", num(k));
    w!("variable        mu equal {}", num(mu));
    w!("variable        g equal {}", num(pr.g));
    w!("pair_style      granular");
    w!("pair_coeff      * * {law}");
    w!("neighbor        {} bin", num(scene.neighbor.skin * d0));
    w!("neigh_modify    delay 0 every 1 check yes");
    if init.info.iter().any(|p| p.fixed) {
        w!("# Immobile particles never interact (a squeezed bumpy base overlaps itself).");
        w!("neigh_modify    exclude group immobile immobile");
    }
    w!("timestep        {}", num(pr.dt));
    w!("");
    w!("# Velocity Verlet on mobile particles; immobile ones are in no integrating fix.");
    w!("fix             integrate mobile nve");
    w!(
        "# Gravity g*min(step/N, 1), N = {} (no two-argument min() in LAMMPS variables).",
        pr.ramp_steps
    );
    w!(
        "variable        gnow equal v_g*((step<{n})*step/{n}+(step>={n}))",
        n = pr.ramp_steps.max(1)
    );
    w!("fix             gravity mobile gravity v_gnow vector 0 -1 0");
    if flat {
        w!(
            "# Flat base: a plane at y = {} with the same spring and dashpot (infinite mass).",
            num(zw)
        );
        w!(
            "fix             base all wall/gran granular {law} yplane {} NULL",
            num(zw)
        );
    }
    if has_xheld {
        w!("# The outermost row-0 particles are held in x by the side walls.");
        w!("fix             sidewalls xheld setforce 0.0 NULL NULL");
    }
    w!("fix             planar all enforce2d");
    w!("");
    w!("# ---- stopping rule, evaluated every {every} steps from step {c0} ----");
    w!("# (1) kinetic / elastic energy; pair PE as sum f_n^2/(2k) (no overlap per contact in LAMMPS)");
    w!("compute         ke mobile ke");
    w!("# (atom-style variables cannot read the radius directly)");
    w!("compute         rad all property/atom radius");
    w!("compute         pl all pair/local dist force fx fy fz cutoff radius");
    w!("compute         pp all property/local patom1 patom2 cutoff radius");
    w!("compute         fn2 all reduce sumsq c_pl[2]");
    if flat {
        w!(
            "variable        pen atom (c_rad-(y-{zw}))*(c_rad>(y-{zw}))",
            zw = num(zw)
        );
        w!("variable        pewall atom 0.5*v_k*v_pen^2");
        w!("compute         pew mobile reduce sum v_pewall");
        w!("variable        pe equal c_fn2/(2*v_k)+c_pew");
    } else {
        w!("variable        pe equal c_fn2/(2*v_k)");
    }
    w!("variable        kepe equal (v_pe>0)*c_ke/(v_pe+(v_pe<=0))+(v_pe<=0)*1e300");
    w!("# (2) largest net force (gravity included) over m g; x-held particles have fx = 0");
    w!("variable        fres atom sqrt(fx^2+fy^2)/(mass*v_g)");
    w!("compute         fres mobile reduce max v_fres");
    w!("variable        resid equal c_fres");
    w!("# (3) largest change of a stress component since the previous check / largest component.");
    w!("# Per-particle stress, compression positive, over the cell area V = (sqrt(3)/2) d^2:");
    w!("# -stress/atom (pair part) / V, plus the bottom-wall contact for a flat base.");
    w!("compute         S all stress/atom NULL pair");
    w!("variable        area atom 2*sqrt(3)*c_rad^2");
    w!("variable        sxx atom -c_S[1]/v_area");
    if flat {
        w!("variable        syy atom (-c_S[2]+(c_rad-0.5*v_pen)*(v_k*v_pen-v_mu*vy)*(v_pen>0))/v_area");
    } else {
        w!("variable        syy atom -c_S[2]/v_area");
    }
    w!("variable        sxy atom -c_S[4]/v_area");
    w!("# f_prev holds the values of the previous check (its fix runs after the halt test).");
    w!("variable        dxx atom abs(v_sxx-f_prev[1])");
    w!("variable        dyy atom abs(v_syy-f_prev[2])");
    w!("variable        dxy atom abs(v_sxy-f_prev[3])");
    w!("variable        axx atom abs(v_sxx)");
    w!("variable        ayy atom abs(v_syy)");
    w!("variable        axy atom abs(v_sxy)");
    w!("compute         dsig all reduce max v_dxx v_dyy v_dxy");
    w!("compute         asig all reduce max v_axx v_ayy v_axy");
    w!("# (no two-argument max() in LAMMPS variables: a*(a>=b)+b*(a<b))");
    w!("variable        d12 equal c_dsig[1]*(c_dsig[1]>=c_dsig[2])+c_dsig[2]*(c_dsig[1]<c_dsig[2])");
    w!("variable        dmax equal v_d12*(v_d12>=c_dsig[3])+c_dsig[3]*(v_d12<c_dsig[3])");
    w!("variable        a12 equal c_asig[1]*(c_asig[1]>=c_asig[2])+c_asig[2]*(c_asig[1]<c_asig[2])");
    w!("variable        amax equal v_a12*(v_a12>=c_asig[3])+c_asig[3]*(v_a12<c_asig[3])");
    w!("# the first check after the ramp has no previous stress (as in pilestress): infinite");
    w!(
        "variable        dsig equal (step>={c1})*(v_amax>0)*v_dmax/(v_amax+(v_amax<=0))+((step<{c1})+(v_amax<=0)>0)*1e300",
        c1 = c0 + every
    );
    w!(
        "variable        done equal (step>={c0})*(v_kepe<{})*(v_resid<{})*(v_dsig<{})",
        num(st.ke_over_pe),
        num(st.residual),
        num(st.stress_change)
    );
    w!("fix             checks all print {every} \"$(step) $(v_kepe:%.17g) $(v_resid:%.17g) $(v_dsig:%.17g)\" file {CHECKS} screen no title \"# step ke_over_pe residual stress_change\"");
    w!("fix             halt all halt {every} v_done > 0.5 error continue message yes");
    w!("fix             prev all store/state {every} v_sxx v_syy v_sxy");
    w!("");
    w!("thermo          {every}");
    w!("thermo_style    custom step v_gnow c_ke v_pe v_kepe v_resid v_dsig");
    w!("thermo_modify   norm no");
    w!("# at most protocol.max_steps = {} steps", pr.max_steps);
    w!("run             {} upto", pr.max_steps);
    w!("");
    w!("# ---- final state: forces at the final positions and full-step velocities ----");
    w!("dump            atoms all custom 1 {ATOMS_DUMP} id type x y vx vy fx fy radius mass c_S[1] c_S[2] c_S[4]");
    w!("dump_modify     atoms format float %.17g sort id");
    w!("dump            contacts all local 1 {CONTACTS_DUMP} c_pp[1] c_pp[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4]");
    w!("dump_modify     contacts format float %.17g");
    w!("unfix           halt");
    w!("unfix           checks");
    w!("unfix           prev");
    w!("thermo_style    custom step c_ke v_pe");
    w!("run             0 post no");
    Ok(Deck { input: s, data })
}

/// Initial state exactly as the native run builds it.
fn initial_state(scene: &Scene, origin: &str) -> Result<InitialState> {
    let init = build::initial_state(scene, origin)?;
    Ok(init)
}

fn engine_err(message: String, log_tail: String) -> Error {
    Error::Engine {
        engine: "lammps".into(),
        message,
        log_tail,
    }
}

/// Version line of the `lmp -h` banner, e.g. "LAMMPS 29 Sep 2021 - Update 2".
pub fn version_of(binary: &Path) -> Option<String> {
    let out = Command::new(binary)
        .arg("-h")
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| l.split_once("Simulator - ").map(|(_, v)| v.trim()))
        .map(|v| format!("LAMMPS {v}"))
}

/// One line of `checks.txt`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Check {
    pub(super) step: u64,
    pub(super) values: [f64; 3],
}

pub(super) fn read_checks(path: &Path) -> Result<Vec<Check>> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for (n, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let toks: Vec<&str> = l.split_whitespace().collect();
        let bad = |m: &str| Error::Parse {
            path: path.to_path_buf(),
            line: n + 1,
            message: m.to_string(),
        };
        if toks.len() != 4 {
            return Err(bad("expected: step ke_over_pe residual stress_change"));
        }
        let step: u64 = toks[0].parse().map_err(|_| bad("step is not a number"))?;
        let mut values = [0.0f64; 3];
        for c in 0..3 {
            values[c] = toks[c + 1]
                .parse()
                .map_err(|_| bad("criterion value is not a number"))?;
            // LAMMPS prints NaN as "nan" or "-nan"; a NaN criterion means the run blew up.
            if values[c].is_nan() {
                return Err(bad("a criterion is NaN: the run blew up"));
            }
        }
        out.push(Check { step, values });
    }
    Ok(out)
}

/// The native detector's bookkeeping replayed over the checks LAMMPS printed.
pub(super) fn criteria(scene: &Scene, checks: &[Check], last_step: u64) -> (bool, Vec<Criterion>) {
    let st = &scene.stop;
    let thresholds = [st.ke_over_pe, st.residual, st.stress_change];
    let names = ["ke_over_pe", "residual", "stress_change"];
    let c0 = first_check(scene);
    let mut held: [Option<u64>; 3] = [None; 3];
    let mut last = [f64::NAN; 3];
    let mut all = false;
    for ch in checks
        .iter()
        .filter(|c| c.step >= c0 && c.step <= last_step)
    {
        last = ch.values;
        for c in 0..3 {
            if ch.values[c] < thresholds[c] {
                held[c].get_or_insert(ch.step);
            } else {
                held[c] = None;
            }
        }
        all = held.iter().all(|h| h.is_some());
    }
    let crit = (0..3)
        .map(|c| Criterion {
            name: names[c].into(),
            threshold: thresholds[c],
            value: if last[c] >= 1e299 {
                f64::INFINITY
            } else {
                last[c]
            },
            held: held[c].is_some(),
            held_since: held[c],
        })
        .collect();
    (all, crit)
}

/// Contacts of the mobile particles with a flat bottom wall, rebuilt from the dumped
/// positions and velocities as the native force loop computes them (the dumps of LAMMPS
/// and LIGGGHTS list particle pairs only).
pub(super) fn add_bottom_wall_contacts(
    scene: &Scene,
    init: &InitialState,
    arr: &dump::AtomArrays,
    contacts: &mut Vec<Contact>,
) {
    if let Some(zw) = init.walls.bottom {
        let law = ContactLaw {
            k: scene.material.k(),
            mu: scene.material.mu(),
            clip: scene.material.clip_attractive,
        };
        for i in 0..init.len() {
            if init.info[i].fixed {
                continue;
            }
            if let Some(c) =
                super::bottom_wall_contact(i, arr.z[i], arr.vz[i], 0.5 * arr.diameter[i], zw, &law)
            {
                contacts.push(c);
            }
        }
    }
}

/// Parse the final dumps into a peer state (contacts, wall contacts rebuilt).
fn parse_state(scene: &Scene, init: &InitialState, dir: &Path) -> Result<(PeerState, Frame)> {
    let n = init.len();
    let atoms = dump::read_last_frame(&dir.join(ATOMS_DUMP), DumpKind::Atoms)?;
    let arr = dump::atom_arrays(&atoms, n)?;
    let cont = dump::read_last_frame(&dir.join(CONTACTS_DUMP), DumpKind::Entries)?;
    let cc = cont.columns_of(&[
        "c_pp[1]", "c_pp[2]", "c_pl[1]", "c_pl[2]", "c_pl[3]", "c_pl[4]",
    ])?;
    let mut contacts = Vec::new();
    for r in &cont.rows {
        // LAMMPS gives the distance; the overlap follows from the diameters.
        let dist = r[cc[2]];
        let d = &arr.diameter;
        if let Some(c) = dump::pair_contact(
            &cont,
            (r[cc[0]], r[cc[1]]),
            (r[cc[4]], r[cc[5]]),
            r[cc[3]],
            |i, j| 0.5 * (d[i] + d[j]) - dist,
            &arr,
        )? {
            contacts.push(c);
        }
    }
    contacts.sort_by_key(|c| (c.i, c.j));
    // A pair owned by two MPI ranks (newton off) would be listed twice.
    contacts.dedup_by_key(|c| (c.i, c.j));
    add_bottom_wall_contacts(scene, init, &arr, &mut contacts);
    let dump::AtomArrays {
        x,
        z,
        diameter,
        mass,
        ..
    } = arr;
    let st = PeerState {
        x,
        z,
        diameter,
        mass,
        contacts,
        steps: atoms.timestep,
        converged: false,
        converged_by: String::new(),
        criteria: Vec::new(),
        ke_over_pe: f64::NAN,
        wall_seconds: 0.0,
        engine_version: String::new(),
        notes: Vec::new(),
    };
    Ok((st, atoms))
}

/// LAMMPS's `stress/atom` (pair part) against the same moment computed from the dumped
/// contacts: (largest difference in LAMMPS's own convention, largest difference to
/// pilestress's σ·V, particle of the latter), both relative to the largest component.
///
/// LAMMPS splits each contact at half the branch vector: stress/atom = Σ (dist/2) n ⊗ f_i
/// (f_i the force on i, n from i to j; compression negative). pilestress uses
/// q = (r_i − δ/2) n, the same for equal discs, so the second number is rounding except at
/// particles touching a disc of another diameter (flat-base boundary particles).
fn stress_atom_discrepancy(atoms: &Frame, st: &PeerState) -> Result<(f64, f64, usize)> {
    let cols = atoms.columns_of(&["id", "c_S[1]", "c_S[2]", "c_S[4]"])?;
    let n = st.x.len();
    let pairs: Vec<Contact> = st.contacts.iter().filter(|c| c.j >= 0).cloned().collect();
    let radius: Vec<f64> = st.diameter.iter().map(|d| 0.5 * d).collect();
    let ours = observe::moment_sums(&radius, &pairs);
    let mut half = vec![[0.0f64; 3]; n];
    for c in &pairs {
        let j = c.j as usize;
        let h = 0.5 * (radius[c.i] + radius[j] - c.overlap);
        let t = [
            h * c.nx * c.fx,
            h * c.nz * c.fz,
            0.5 * h * (c.nx * c.fz + c.nz * c.fx),
        ];
        for k in 0..3 {
            half[c.i][k] += t[k];
            half[j][k] += t[k];
        }
    }
    let (mut worst_half, mut worst_ours, mut at) = (0.0f64, 0.0f64, 0);
    let mut scale: f64 = 0.0;
    for r in &atoms.rows {
        for c in 1..4 {
            scale = scale.max(r[cols[c]].abs());
        }
    }
    for r in &atoms.rows {
        let i = dump::as_index(r[cols[0]], atoms, "atom id")?.saturating_sub(1);
        if i >= n {
            continue;
        }
        let m = &ours[i];
        let o = [m[0], m[1], 0.5 * (m[2] + m[3])];
        for c in 0..3 {
            let l = r[cols[c + 1]];
            worst_half = worst_half.max((half[i][c] - l).abs());
            let d = (o[c] - l).abs();
            if d > worst_ours {
                worst_ours = d;
                at = i;
            }
        }
    }
    let s = if scale > 0.0 { scale } else { 1.0 };
    Ok((worst_half / s, worst_ours / s, at))
}

/// Run `cmd` with a time limit in its own process group (mpirun's ranks die with it);
/// screen output goes to `screen.txt`. `prog` names the program in messages and `logs`
/// are the files whose tail an error carries (the first non-empty one, then the screen).
pub(super) fn run_with_limit(
    mut cmd: Command,
    limit: Duration,
    dir: &Path,
    engine: &str,
    prog: &str,
    logs: &[&str],
) -> Result<(std::process::ExitStatus, f64)> {
    use std::os::unix::process::CommandExt;
    let eerr = |message: String, log_tail: String| Error::Engine {
        engine: engine.into(),
        message,
        log_tail,
    };
    let screen = std::fs::File::create(dir.join("screen.txt")).map_err(|source| Error::Write {
        path: dir.join("screen.txt"),
        source,
    })?;
    let screen2 = screen.try_clone().map_err(|source| Error::Write {
        path: dir.join("screen.txt"),
        source,
    })?;
    cmd.current_dir(dir)
        .stdin(Stdio::null())
        .stdout(screen)
        .stderr(screen2)
        .process_group(0);
    let t0 = Instant::now();
    let mut child = cmd.spawn().map_err(|e| {
        eerr(
            format!("cannot start {:?}: {e}", cmd.get_program()),
            String::new(),
        )
    })?;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return Ok((status, t0.elapsed().as_secs_f64())),
            Ok(None) => {}
            Err(e) => {
                return Err(eerr(
                    format!("waiting for {prog} failed: {e}"),
                    String::new(),
                ))
            }
        }
        if t0.elapsed() > limit {
            // Kill the whole group we created (pgid = child pid), then reap the child.
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", child.id())])
                .stderr(Stdio::null())
                .status();
            let _ = child.kill();
            let _ = child.wait();
            return Err(eerr(
                format!(
                    "{prog} ran past the time limit of {:.0} s and was killed (raise --timeout)",
                    limit.as_secs_f64()
                ),
                log_tail_of(dir, logs),
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Tail of the first non-empty of `logs`, else of the screen output.
pub(super) fn log_tail_of(dir: &Path, logs: &[&str]) -> String {
    for f in logs.iter().copied().chain(["screen.txt"]) {
        if let Ok(t) = std::fs::read_to_string(dir.join(f)) {
            if !t.trim().is_empty() {
                return super::tail_lines(&t, TAIL);
            }
        }
    }
    String::new()
}

/// Tail of the LAMMPS log, or of the screen output if there is no log.
fn log_tail(dir: &Path) -> String {
    log_tail_of(dir, &[LOG])
}

/// Fill the stopping-rule fields of a peer state from the checks the peer printed (the
/// native detector's bookkeeping replayed).
pub(super) fn apply_checks(scene: &Scene, checks: &[Check], st: &mut PeerState) {
    let (converged, crit) = criteria(scene, checks, st.steps);
    st.converged = converged;
    st.converged_by = crate::io::converged_by(&crit, converged, scene.protocol.max_steps);
    st.ke_over_pe = crit.first().map(|c| c.value).unwrap_or(f64::NAN);
    st.criteria = crit;
}

impl Lammps {
    /// Run and return the result with the LAMMPS log (kept beside the result as `lammps.log`).
    pub fn run_with_log(
        &self,
        scene: &Scene,
        origin: &str,
        opts: &PeerOptions,
    ) -> Result<(ResultSet, Vec<u8>)> {
        check_supported(scene)?;
        let init = initial_state(scene, origin)?;
        let binary = super::find_binary(opts.binary.as_deref(), ENV_VAR, BINARIES).ok_or_else(|| {
            engine_err(
                format!("the LAMMPS binary was not found: pass --lmp PATH, set ${ENV_VAR}, or install LAMMPS (Debian: apt-get install lammps) so that `lmp` is on PATH"),
                String::new(),
            )
        })?;
        if !binary.is_file() {
            return Err(engine_err(
                format!("the LAMMPS binary {} does not exist", binary.display()),
                String::new(),
            ));
        }
        let tmp;
        let dir: PathBuf = match &opts.work_dir {
            Some(d) => {
                std::fs::create_dir_all(d).map_err(|source| Error::Write {
                    path: d.clone(),
                    source,
                })?;
                d.clone()
            }
            None => {
                tmp = tempfile::Builder::new()
                    .prefix("pilestress-lammps-")
                    .tempdir()
                    .map_err(|source| Error::Write {
                        path: std::env::temp_dir(),
                        source,
                    })?;
                tmp.path().to_path_buf()
            }
        };
        for f in [LOG, CHECKS, ATOMS_DUMP, CONTACTS_DUMP] {
            let _ = std::fs::remove_file(dir.join(f));
        }
        self.export_init(scene, &init, &dir)?;
        let mut cmd = match opts.mpi {
            Some(np) if np > 1 => {
                let mut c = Command::new("mpirun");
                c.args(["--allow-run-as-root", "-np", &np.to_string()])
                    .arg(&binary);
                c
            }
            _ => Command::new(&binary),
        };
        cmd.args(["-nocite", "-in", INPUT, "-log", LOG]);
        let (status, wall) = run_with_limit(cmd, opts.time_limit, &dir, "lammps", "lmp", &[LOG])?;
        let log = std::fs::read(dir.join(LOG)).unwrap_or_default();
        let tail = || log_tail(&dir);
        if !status.success() {
            return Err(engine_err(
                format!(
                    "lmp exited with {} (see the log in {})",
                    status,
                    if opts.work_dir.is_some() {
                        dir.display().to_string()
                    } else {
                        "the kept work dir: rerun with --keep DIR".into()
                    }
                ),
                tail(),
            ));
        }
        let wrap = |e: Error| engine_err(format!("cannot read the LAMMPS output: {e}"), tail());
        let (mut st, atoms) = parse_state(scene, &init, &dir).map_err(wrap)?;
        let checks = read_checks(&dir.join(CHECKS)).map_err(wrap)?;
        apply_checks(scene, &checks, &mut st);
        st.wall_seconds = wall;
        st.engine_version =
            version_of(&binary).unwrap_or_else(|| "LAMMPS (unknown version)".into());
        let (same, ours, at) = stress_atom_discrepancy(&atoms, &st).map_err(wrap)?;
        st.notes.push(format!(
            "cross-check: LAMMPS stress/atom (pair part) vs the dumped contacts: largest difference {same:.3e} of the largest component in LAMMPS's convention (half branch vector), {ours:.3e} against pilestress's sigma*V (particle {at}; differs where discs of unequal diameter touch)"
        ));
        st.notes.push(
            "criteria evaluated inside LAMMPS: pair PE as sum f_n^2/(2k), residual and stress from the step's forces (half-step velocity)".into(),
        );
        if let Some(np) = opts.mpi {
            st.notes.push(format!("run under mpirun -np {np}"));
        }
        let res = super::assemble("lammps", scene, &init, st, &opts.scene_file);
        Ok((res, log))
    }

    fn export_init(&self, scene: &Scene, init: &InitialState, dir: &Path) -> Result<Vec<PathBuf>> {
        let d = deck(scene, init)?;
        let files = [(INPUT, d.input), (DATA, d.data)];
        let mut out = Vec::new();
        for (name, text) in files {
            let p = dir.join(name);
            crate::io::write_file_atomic(&p, text.as_bytes())?;
            out.push(p);
        }
        Ok(out)
    }
}

impl Engine for Lammps {
    fn supports(&self, scene: &Scene) -> Result<()> {
        check_supported(scene)
    }
    fn name(&self) -> &'static str {
        "lammps"
    }
    fn version(&self, binary: Option<&Path>) -> Option<String> {
        let b = super::find_binary(binary, ENV_VAR, BINARIES)?;
        version_of(&b)
    }
    fn export(&self, scene: &Scene, origin: &str, dir: &Path) -> Result<Vec<PathBuf>> {
        check_supported(scene)?;
        let init = initial_state(scene, origin)?;
        self.export_init(scene, &init, dir)
    }
    fn run(&self, scene: &Scene, origin: &str, opts: &PeerOptions) -> Result<ResultSet> {
        self.run_with_log(scene, origin, opts).map(|(r, _)| r)
    }
    fn run_keep(
        &self,
        scene: &Scene,
        origin: &str,
        opts: &PeerOptions,
    ) -> Result<(ResultSet, super::ExtraFiles)> {
        let (r, log) = self.run_with_log(scene, origin, opts)?;
        Ok((r, vec![("lammps.log".into(), log)]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene::from_toml_str(
            "[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n[protocol]\nramp_steps = 1500\nmax_steps = 10000\n",
            "t",
            &[],
        )
        .unwrap()
    }

    #[test]
    fn criteria_replay_the_native_bookkeeping() {
        let sc = scene();
        let ch = |step, a, b, c| Check {
            step,
            values: [a, b, c],
        };
        // The check at 1000 is inside the ramp and ignored; KE/PE holds from 2000, the
        // residual fails at 3000 and holds again from 4000.
        let checks = [
            ch(1000, 1e-20, 1e-12, 1e-12),
            ch(2000, 1e-20, 1e-12, 1e300),
            ch(3000, 1e-20, 1e-6, 1e-12),
            ch(4000, 1e-20, 1e-12, 1e-12),
        ];
        let (done, c) = criteria(&sc, &checks, 4000);
        assert!(done);
        assert_eq!(c[0].held_since, Some(2000));
        assert_eq!(c[1].held_since, Some(4000));
        assert_eq!(c[2].held_since, Some(3000));
        let (done, c) = criteria(&sc, &checks, 2000);
        assert!(!done);
        assert_eq!(c[2].value, f64::INFINITY);
        assert_eq!(first_check(&sc), 2000);
    }

    #[test]
    fn deck_refuses_other_integrators_and_sets_masses_per_type() {
        let mut sc = scene();
        let init = initial_state(&sc, "t").unwrap();
        let d = deck(&sc, &init).unwrap();
        assert!(d.input.contains("set             type 1 mass 1e-5"));
        assert!(d.data.contains("6 atoms"));
        sc.protocol.integrator = IntegratorKind::Gear5;
        let e = deck(&sc, &init).unwrap_err().to_string();
        assert!(
            e.contains("supports only protocol.integrator = verlet"),
            "{e}"
        );
    }
}
