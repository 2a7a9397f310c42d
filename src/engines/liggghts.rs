//! The LIGGGHTS adapter: a self-contained deck (`in.pile` + `data.pile`) that runs the same
//! pile as the native solver in LIGGGHTS 3.x, and the parsing of its dumps (the LAMMPS-family
//! layout, shared with the LAMMPS adapter through `dump`).
//!
//! Mapping (measured on Debian's LIGGGHTS 3.8.0; see ../shared/notes/peers.md):
//! - pilestress id i is atom i + 1; our z is LIGGGHTS's y; true 2D (`dimension 2`, periodic z,
//!   `fix enforce2d`).
//! - Masses: `set type T mass M` per type, exactly the pilestress masses (the data file's
//!   density column is the 2D density m/(pi r^2) as well, so either way the mass is exact;
//!   the dumped mass is checked against the scene's).
//! - Pairs: `pair_style gran model hooke/stiffness tangential no_history absolute_damping on
//!   tangential_damping off` with `fix property/global` kn = k, gamman_abs = mu and zero
//!   kt, gammat_abs, coefficientFriction: F_n = k δ − mu v_n, unclipped (`limitForce on`
//!   only if the scene clips), no tangential force. Measured: a head-on collision of two
//!   mobile particles at dt = 1e-5 gives e = 0.196199, as LAMMPS and the native solver.
//! - Immobile particles are in no integrating fix and excluded from the neighbour list
//!   among themselves; the flat base is a `wall/gran` `yplane` with the same model; x-held
//!   particles have their x force zeroed (`setforce 0 NULL NULL`).
//! - Velocity Verlet (`fix nve/sphere`: frictionless, so the torque and the spin stay 0),
//!   gravity g·min(n/N, 1) at step n.
//! - Stopping rule: LIGGGHTS has no `fix halt`, so the deck runs the ramp in one `run`, then
//!   `run ... upto pre no post no` chunks of `static.check_every` steps in a label/if/jump
//!   loop. The criteria are printed to `checks.txt` at every check (`fix print`) and the
//!   decision is stored by a `fix ave/time` before the previous-stress store updates.
//!   Restarting a run could perturb the velocity-Verlet sequence (a setup re-evaluating
//!   dashpot forces with the full-step velocity, or a neighbour rebuild changing the
//!   summation order). Measured: with `pre no` the chunked run matches LAMMPS's single
//!   uninterrupted run (fix halt) of bumpy60_L1_20_smallg at step 386000 to 3e-16 of the
//!   largest stress, i.e. bit for bit up to output rounding; whereas replacing the chunks by
//!   one `run` with a full setup at the end of the ramp moves the state by 1e-10 (the pile's
//!   slow modes amplify any rounding change). On figt_bumpy60_L1_20_vacancy_R7 the two
//!   codes differ by 4.9e-11 at step 405000, the size of their distances to native there
//!   (LAMMPS 4.7e-11; LIGGGHTS 1.1e-10 at its own stop step 400000).
//!   The pair PE in KE/PE is the lower bound k (Σδ)(mean δ)/2 ≤ Σ k δ²/2 (LIGGGHTS 3.8's
//!   `compute reduce` has no sumsq and pair gran tallies no energy): a stricter criterion;
//!   the exact ratio at the final state is recorded in the result's notes.
//! - After the loop a `run 0` re-evaluates forces at the final positions and full-step
//!   velocities (as the native observables do) and writes the final dumps at full precision.

use super::dump::{self, DumpKind, Frame};
use super::lammps::{
    add_bottom_wall_contacts, apply_checks, atom_types, first_check, log_tail_of, num, read_checks,
    run_with_limit,
};
use super::{Engine, PeerOptions, PeerState};
use crate::error::{Error, Result};
use crate::io::ResultSet;
use crate::scene::build::{self, InitialState};
use crate::scene::{IntegratorKind, Scene};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Environment variable naming the `liggghts` binary.
pub const ENV_VAR: &str = "PILESTRESS_LIGGGHTS";
/// Names of the binary on PATH.
const BINARIES: &[&str] = &["liggghts", "lmp_auto"];
/// Files of the deck and of its output.
pub const INPUT: &str = "in.pile";
pub const DATA: &str = "data.pile";
const CHECKS: &str = "checks.txt";
const ATOMS_DUMP: &str = "final_atoms.dump";
const CONTACTS_DUMP: &str = "final_contacts.dump";
/// The run's screen output (LIGGGHTS runs with `-log none`: see `run_with_log`).
const SCREEN: &str = "screen.txt";

/// Columns of `compute pair/gran/local pos id force delta` (fixed by LIGGGHTS's code):
/// x1 y1 z1 x2 y2 z2 id1 id2 periodic-flag fx fy fz delta, force on id1 from id2.
const PAIR_COLUMNS: usize = 13;

pub struct Liggghts;

fn engine_err(message: String, log_tail: String) -> Error {
    Error::Engine {
        engine: "liggghts".into(),
        message,
        log_tail,
    }
}

/// Refuse what the deck cannot reproduce, before anything runs.
pub fn check_supported(scene: &Scene) -> Result<()> {
    if scene.protocol.integrator != IntegratorKind::Verlet {
        return Err(engine_err(
            format!(
                "engine liggghts supports only protocol.integrator = verlet (fix nve/sphere), got {}",
                scene.protocol.integrator.name()
            ),
            String::new(),
        ));
    }
    if scene.pile.polydispersity.is_some() {
        return Err(engine_err(
            "engine liggghts does not support pile.polydispersity (diameter growth) yet".into(),
            String::new(),
        ));
    }
    Ok(())
}

/// The deck: input script and data file.
#[derive(Debug, Clone)]
pub struct Deck {
    pub input: String,
    pub data: String,
}

/// Build the deck for a scene (positions after `build` and `jitter`).
pub fn deck(scene: &Scene, init: &InitialState) -> Result<Deck> {
    check_supported(scene)?;
    let d0 = init.geometry.d0;
    let (types, kinds) = atom_types(init);
    let nt = kinds.len();
    let dmax = init.diameter.iter().cloned().fold(0.0, f64::max);
    let xlo = init.x.iter().cloned().fold(f64::INFINITY, f64::min) - 5.0 * dmax;
    let xhi = init.x.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 5.0 * dmax;
    let ylo = -5.0 * dmax;
    let yhi = init.z.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 5.0 * dmax;
    let name = scene.display_name();

    let mut data = String::new();
    let _ = writeln!(
        data,
        "LIGGGHTS data file of pilestress scene {name}: ids = pilestress id + 1, y = pilestress z, density = 2D density m/(pi r^2) (masses are also set in {INPUT})"
    );
    let _ = writeln!(data);
    let _ = writeln!(data, "{} atoms", init.len());
    let _ = writeln!(data, "{nt} atom types");
    let _ = writeln!(data);
    let _ = writeln!(data, "{} {} xlo xhi", num(xlo), num(xhi));
    let _ = writeln!(data, "{} {} ylo yhi", num(ylo), num(yhi));
    let _ = writeln!(data, "{} {} zlo zhi", num(-0.5 * d0), num(0.5 * d0));
    let _ = writeln!(data);
    let _ = writeln!(data, "Atoms");
    let _ = writeln!(data);
    for (i, t) in types.iter().enumerate() {
        let r = 0.5 * init.diameter[i];
        let rho = init.mass[i] / (std::f64::consts::PI * r * r);
        let _ = writeln!(
            data,
            "{} {} {} {} {} {} 0",
            i + 1,
            t,
            num(init.diameter[i]),
            num(rho),
            num(init.x[i]),
            num(init.z[i])
        );
    }

    let mat = &scene.material;
    let (k, mu) = (mat.k(), mat.mu());
    let pr = &scene.protocol;
    let st = &scene.stop;
    let every = st.check_every.max(1);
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
    // Model keywords follow the model names in pair_style, but come after the wall style
    // and its arguments in fix wall/gran (the LIGGGHTS 3.8 parser insists on that order).
    let model_names = "model hooke/stiffness tangential no_history";
    let model_keywords = format!(
        "absolute_damping on tangential_damping off limitForce {}",
        if mat.clip_attractive { "on" } else { "off" }
    );
    let model = format!("{model_names} {model_keywords}");
    let pair_values = |v: &str| vec![v; nt * nt].join(" ");

    let mut s = String::new();
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    w!("# LIGGGHTS deck of pilestress scene {name}");
    if !scene.scene.description.is_empty() {
        w!("# {}", scene.scene.description);
    }
    w!(
        "# Generated by pilestress {} (`pilestress export liggghts`); run by hand with",
        env!("CARGO_PKG_VERSION")
    );
    w!("#   stdbuf -o0 -e0 liggghts -in {INPUT} -log none");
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
    w!("communicate     single vel yes");
    w!("newton          off");
    w!("read_data       {DATA}");
    w!("");
    w!("# Masses per type, exactly the pilestress masses.");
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
        w!("group           mobile subtract all immobile");
    } else {
        // LIGGGHTS 3.8 has no `group ID empty`: without immobile particles every type is mobile.
        let all: Vec<String> = (1..=kinds.len()).map(|t| t.to_string()).collect();
        w!("group           mobile type {}", all.join(" "));
    }
    if has_xheld {
        w!("group           xheld type {}", type_list(2));
    }
    w!("");
    w!(
        "# Contact law: spring k = {} N/m and dashpot mu = {} kg/s for every type pair",
        num(k),
        num(mu)
    );
    w!("variable        k equal {}", num(k));
    w!("variable        mu equal {}", num(mu));
    w!("variable        g equal {}", num(pr.g));
    w!(
        "fix             kn all property/global kn peratomtypepair {nt} {}",
        pair_values(&num(k))
    );
    w!(
        "fix             kt all property/global kt peratomtypepair {nt} {}",
        pair_values("0")
    );
    w!(
        "fix             gn all property/global gamman_abs peratomtypepair {nt} {}",
        pair_values(&num(mu))
    );
    w!(
        "fix             gt all property/global gammat_abs peratomtypepair {nt} {}",
        pair_values("0")
    );
    w!(
        "fix             cf all property/global coefficientFriction peratomtypepair {nt} {}",
        pair_values("0")
    );
    w!("pair_style      gran {model}");
    w!("pair_coeff      * *");
    w!("neighbor        {} bin", num(scene.neighbor.skin * d0));
    w!("neigh_modify    delay 0 every 1 check yes");
    if has_fixed {
        w!("# Immobile particles never interact (a squeezed bumpy base overlaps itself).");
        w!("neigh_modify    exclude group immobile immobile");
    }
    w!("timestep        {}", num(pr.dt));
    w!("");
    w!("# Velocity Verlet on mobile particles; immobile ones are in no integrating fix.");
    w!("fix             integrate mobile nve/sphere");
    w!(
        "# Gravity g*min(step/N, 1), N = {} (no two-argument min() in variables).",
        pr.ramp_steps
    );
    w!(
        "variable        gnow equal v_g*((step<{n})*step/{n}+(step>={n}))",
        n = pr.ramp_steps.max(1)
    );
    w!("fix             gravity mobile gravity v_gnow vector 0 -1 0");
    if flat {
        w!(
            "# Flat base: a plane at y = {} with the same model (the wall has material type 1;",
            num(zw)
        );
        w!("# all type pairs share the constants).");
        w!(
            "fix             base all wall/gran {model_names} primitive type 1 yplane {} {model_keywords}",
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
    w!("# Contacts (defined before the first run): x1 y1 z1 x2 y2 z2 id1 id2 periodic fx fy fz delta");
    w!("compute         pg all pair/gran/local pos id force delta");
    w!("# (1) kinetic / elastic energy. compute reduce has no sumsq in LIGGGHTS 3.8 and pair gran");
    w!("# tallies no energy, so the pair PE is the lower bound k (sum delta)(mean delta)/2 <= sum k delta^2/2");
    w!("# (Cauchy-Schwarz): KE/PE is overestimated, the criterion is stricter, never looser.");
    w!("compute         ke mobile ke");
    w!("compute         rad all property/atom radius");
    w!("compute         dsum all reduce sum c_pg[13]");
    w!("compute         dave all reduce ave c_pg[13]");
    if flat {
        w!(
            "variable        pen atom (c_rad-(y-{zw}))*(c_rad>(y-{zw}))",
            zw = num(zw)
        );
        w!("variable        pewall atom 0.5*v_k*v_pen^2");
        w!("compute         pew mobile reduce sum v_pewall");
        w!("variable        pe equal 0.5*v_k*c_dsum*c_dave+c_pew");
    } else {
        w!("variable        pe equal 0.5*v_k*c_dsum*c_dave");
    }
    w!("variable        kepe equal (v_pe>0)*c_ke/(v_pe+(v_pe<=0))+(v_pe<=0)*1e300");
    w!("# (2) largest net force (gravity included) over m g; x-held particles have fx = 0");
    w!("variable        fres atom sqrt(fx^2+fy^2)/(mass*v_g)");
    w!("compute         fres mobile reduce max v_fres");
    w!("variable        resid equal c_fres");
    w!("# (3) largest change of a stress component since the previous check / largest component.");
    w!("# Per-particle stress, compression positive, over the cell area V = (sqrt(3)/2) d^2:");
    w!("# -stress/atom (pair part; LIGGGHTS order xx yy zz xy xz yz) / V, plus the wall contact.");
    w!("compute         S all stress/atom pair");
    w!("variable        area atom 2*sqrt(3)*c_rad^2");
    w!("variable        sxx atom -c_S[1]/v_area");
    if flat {
        w!("variable        syy atom (-c_S[2]+(c_rad-0.5*v_pen)*(v_k*v_pen-v_mu*vy)*(v_pen>0))/v_area");
    } else {
        w!("variable        syy atom -c_S[2]/v_area");
    }
    w!("variable        sxy atom -c_S[4]/v_area");
    w!("# f_prev holds the values of the previous check (its fix runs after the print and the decision).");
    w!("variable        dxx atom abs(v_sxx-f_prev[1])");
    w!("variable        dyy atom abs(v_syy-f_prev[2])");
    w!("variable        dxy atom abs(v_sxy-f_prev[3])");
    w!("variable        axx atom abs(v_sxx)");
    w!("variable        ayy atom abs(v_syy)");
    w!("variable        axy atom abs(v_sxy)");
    w!("compute         dsig all reduce max v_dxx v_dyy v_dxy");
    w!("compute         asig all reduce max v_axx v_ayy v_axy");
    w!("# (no two-argument max() in variables: a*(a>=b)+b*(a<b))");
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
    w!("# Initialise LIGGGHTS's compute bookkeeping at step 0 (fix store/state cannot be");
    w!("# created before the first run); forces at rest, so the dynamics is untouched.");
    w!("thermo_style    custom step");
    w!("run             0 post no");
    w!("fix             checks all print {every} \"${{step_}} ${{kepe}} ${{resid}} ${{dsig}}\" file {CHECKS} screen no title \"# step ke_over_pe residual stress_change\"");
    w!("variable        step_ equal step");
    w!("# the decision of the last check, read between runs");
    w!("fix             decide all ave/time {every} 1 {every} v_done");
    w!("fix             prev all store/state {every} v_sxx v_syy v_sxy");
    w!("thermo          {every}");
    w!("thermo_style    custom step v_gnow c_ke v_pe v_kepe v_resid v_dsig");
    w!("thermo_modify   norm no");
    let first = c0.min(pr.max_steps);
    w!("# the ramp in one run, up to the first check (step {first})");
    w!("run             {first}");
    w!("# then runs of {every} steps until the rule holds or protocol.max_steps = {} (no fix halt in LIGGGHTS)", pr.max_steps);
    w!(
        "variable        nextstep equal (step+{every}<{m})*(step+{every})+(step+{every}>={m})*{m}",
        m = pr.max_steps
    );
    w!("variable        decided equal f_decide");
    w!("label           checkloop");
    w!(
        "if              \"${{step_}} >= {} || ${{decided}} > 0.5\" then \"jump SELF finish\"",
        pr.max_steps
    );
    w!("run             ${{nextstep}} upto pre no post no");
    w!("jump            SELF checkloop");
    w!("label           finish");
    w!("");
    w!("# ---- final state: forces at the final positions and full-step velocities ----");
    w!("dump            atoms all custom 1 {ATOMS_DUMP} id type x y vx vy fx fy radius mass c_S[1] c_S[2] c_S[4]");
    w!("dump_modify     atoms sort id format \"%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\"");
    let cols: Vec<String> = (1..=PAIR_COLUMNS).map(|c| format!("c_pg[{c}]")).collect();
    w!(
        "dump            contacts all local 1 {CONTACTS_DUMP} {}",
        cols.join(" ")
    );
    w!(
        "dump_modify     contacts format \"{}\"",
        vec!["%.17g"; PAIR_COLUMNS].join(" ")
    );
    w!("unfix           checks");
    w!("unfix           decide");
    w!("unfix           prev");
    w!("thermo_style    custom step c_ke v_pe");
    w!("run             0 post no");
    Ok(Deck { input: s, data })
}

/// Version from the `liggghts -h` banner, e.g. "LIGGGHTS-PUBLIC 3.8.0" (with `-log none`:
/// plain `-h` writes log.liggghts into the current folder).
pub fn version_of(binary: &Path) -> Option<String> {
    let out = Command::new(binary)
        .args(["-log", "none", "-h"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| {
            let l = l.trim();
            l.strip_prefix("LIGGGHTS (Version ")
                .map(|v| v.split([',', ')']).next().unwrap_or(v).trim().to_string())
        })
        .map(|v| {
            if v.starts_with("LIGGGHTS") {
                v
            } else {
                format!("LIGGGHTS {v}")
            }
        })
}

/// Parse the final dumps into a peer state (wall contacts rebuilt from positions).
fn parse_state(scene: &Scene, init: &InitialState, dir: &Path) -> Result<(PeerState, Frame)> {
    let n = init.len();
    let atoms = dump::read_last_frame(&dir.join(ATOMS_DUMP), DumpKind::Atoms)?;
    let arr = dump::atom_arrays(&atoms, n)?;
    // The masses must be the pilestress masses (a wrong density or `set` would show here).
    for i in 0..n {
        let (a, b) = (arr.mass[i], init.mass[i]);
        if (a - b).abs() > 1e-12 * b.abs() {
            return Err(Error::Data {
                path: atoms.path.clone(),
                message: format!("atom {} has mass {a} where the scene has {b}", i + 1),
            });
        }
    }
    let cont = dump::read_last_frame(&dir.join(CONTACTS_DUMP), DumpKind::Entries)?;
    let names: Vec<String> = (1..=PAIR_COLUMNS).map(|c| format!("c_pg[{c}]")).collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let cc = cont.columns_of(&refs)?;
    let mut contacts = Vec::new();
    for r in &cont.rows {
        // Columns 7, 8: ids; 10, 11: force on id1 (x, y); 13: overlap delta.
        let (fx, fy) = (r[cc[9]], r[cc[10]]);
        let delta = r[cc[12]];
        let a = dump::as_index(r[cc[6]], &cont, "contact atom id")?;
        let b = dump::as_index(r[cc[7]], &cont, "contact atom id")?;
        if a == 0 || b == 0 || a > n || b > n {
            return Err(Error::Data {
                path: cont.path.clone(),
                message: format!("contact ({a}, {b}) names atoms outside 1..{n}"),
            });
        }
        // Signed normal force (> 0 repulsive): the force on id1 along id2 → id1.
        let (dx, dz) = (arr.x[a - 1] - arr.x[b - 1], arr.z[a - 1] - arr.z[b - 1]);
        let rr = (dx * dx + dz * dz).sqrt();
        let fn_ = if rr > 0.0 {
            (fx * dx + fy * dz) / rr
        } else {
            0.0
        };
        if let Some(c) = dump::pair_contact(
            &cont,
            (r[cc[6]], r[cc[7]]),
            (fx, fy),
            fn_,
            |_, _| delta,
            &arr,
        )? {
            contacts.push(c);
        }
    }
    contacts.sort_by_key(|c| (c.i, c.j));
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

impl Liggghts {
    /// Run and return the result with the screen output (kept beside the result as
    /// `liggghts.log`).
    pub fn run_with_log(
        &self,
        scene: &Scene,
        origin: &str,
        opts: &PeerOptions,
    ) -> Result<(ResultSet, Vec<u8>)> {
        check_supported(scene)?;
        if opts.mpi.is_some_and(|n| n > 1) {
            return Err(engine_err(
                "engine liggghts runs on one process only (--mpi is for lammps)".into(),
                String::new(),
            ));
        }
        let init = build::initial_state(scene, origin)?;
        let binary = super::find_binary(opts.binary.as_deref(), ENV_VAR, BINARIES).ok_or_else(|| {
            engine_err(
                format!("the LIGGGHTS binary was not found: pass --bin PATH, set ${ENV_VAR}, or install LIGGGHTS (Debian: apt-get install liggghts) so that `liggghts` is on PATH"),
                String::new(),
            )
        })?;
        if !binary.is_file() {
            return Err(engine_err(
                format!("the LIGGGHTS binary {} does not exist", binary.display()),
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
                    .prefix("pilestress-liggghts-")
                    .tempdir()
                    .map_err(|source| Error::Write {
                        path: std::env::temp_dir(),
                        source,
                    })?;
                tmp.path().to_path_buf()
            }
        };
        for f in [SCREEN, CHECKS, ATOMS_DUMP, CONTACTS_DUMP] {
            let _ = std::fs::remove_file(dir.join(f));
        }
        self.export_init(scene, &init, &dir)?;
        // Unbuffered, and no log file: some fatal errors abort through MPI and would lose
        // buffered output, so the screen (kept in screen.txt) is the log.
        let mut cmd = if Path::new("/usr/bin/stdbuf").is_file() {
            let mut c = Command::new("/usr/bin/stdbuf");
            c.args(["-o0", "-e0"]).arg(&binary);
            c
        } else {
            Command::new(&binary)
        };
        cmd.args(["-in", INPUT, "-log", "none"]);
        let (status, wall) =
            run_with_limit(cmd, opts.time_limit, &dir, "liggghts", "liggghts", &[])?;
        let log = std::fs::read(dir.join(SCREEN)).unwrap_or_default();
        let tail = || log_tail_of(&dir, &[]);
        if !status.success() {
            return Err(engine_err(
                format!(
                    "liggghts exited with {} (see the screen output in {})",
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
        // LIGGGHTS can report an ERROR and still exit 0 on some paths.
        let screen = String::from_utf8_lossy(&log);
        if let Some(l) = screen.lines().find(|l| l.trim_start().starts_with("ERROR")) {
            return Err(engine_err(
                format!("liggghts reported an error: {}", l.trim()),
                tail(),
            ));
        }
        let wrap = |e: Error| engine_err(format!("cannot read the LIGGGHTS output: {e}"), tail());
        let (mut st, _atoms) = parse_state(scene, &init, &dir).map_err(wrap)?;
        let checks = read_checks(&dir.join(CHECKS)).map_err(wrap)?;
        apply_checks(scene, &checks, &mut st);
        st.wall_seconds = wall;
        st.engine_version =
            version_of(&binary).unwrap_or_else(|| "LIGGGHTS (unknown version)".into());
        // How much stricter the in-deck KE/PE was: its PE bound against the exact pair PE.
        let deltas: Vec<f64> = st
            .contacts
            .iter()
            .filter(|c| c.j >= 0)
            .map(|c| c.overlap)
            .collect();
        if !deltas.is_empty() {
            let sum: f64 = deltas.iter().sum();
            let sq: f64 = deltas.iter().map(|d| d * d).sum();
            let bound = sum * sum / deltas.len() as f64;
            st.notes.push(format!(
                "KE/PE in LIGGGHTS used the pair-PE lower bound k (sum delta)(mean delta)/2 = {:.4} of the exact k sum delta^2/2 at the final state",
                bound / sq
            ));
        }
        st.notes.push(
            "criteria evaluated inside LIGGGHTS: residual and stress from the step's forces (half-step velocity); checks between `run ... pre no post no` chunks of static.check_every steps (no fix halt in LIGGGHTS)".into(),
        );
        let res = super::assemble("liggghts", scene, &init, st, &opts.scene_file);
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

impl Engine for Liggghts {
    fn supports(&self, scene: &Scene) -> Result<()> {
        check_supported(scene)
    }
    fn name(&self) -> &'static str {
        "liggghts"
    }
    fn version(&self, binary: Option<&Path>) -> Option<String> {
        let b = super::find_binary(binary, ENV_VAR, BINARIES)?;
        version_of(&b)
    }
    fn export(&self, scene: &Scene, origin: &str, dir: &Path) -> Result<Vec<PathBuf>> {
        check_supported(scene)?;
        let init = build::initial_state(scene, origin)?;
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
        Ok((r, vec![("liggghts.log".into(), log)]))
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
    fn deck_has_exact_masses_frictionless_law_and_check_loop() {
        let mut sc = scene();
        let init = build::initial_state(&sc, "t").unwrap();
        let d = deck(&sc, &init).unwrap();
        assert!(d.input.contains("set             type 1 mass 1e-5"));
        assert!(d
            .input
            .contains("absolute_damping on tangential_damping off limitForce off"));
        assert!(d
            .input
            .contains("kt all property/global kt peratomtypepair 2 0 0 0 0"));
        assert!(d
            .input
            .contains("neigh_modify    exclude group immobile immobile"));
        // The ramp ends at 1500; the first check is at 2000, then chunks of 1000 steps.
        assert!(d.input.contains("run             2000\n"));
        assert!(d
            .input
            .contains("run             ${nextstep} upto pre no post no"));
        assert!(d.data.contains("6 atoms"));
        sc.protocol.integrator = IntegratorKind::Gear5;
        let e = deck(&sc, &init).unwrap_err().to_string();
        assert!(
            e.contains("supports only protocol.integrator = verlet"),
            "{e}"
        );
    }
}
