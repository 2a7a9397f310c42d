//! What the LAMMPS and LIGGGHTS adapters share. LIGGGHTS is a LAMMPS fork: the two read the
//! same data file, understand most of the same input commands and write the same dumps
//! (`dump`), so the scaffolding around a run is one piece of code here and each adapter
//! file says only what differs, as a `Dialect`: its names, its deck, how its binary is
//! started, how its contact dump is read, and the notes its results carry.
//!
//! Every `Dialect` is an `Engine` through the blanket implementation at the end, so adding a
//! third peer of the family is still one file.

use super::dump::{self, Frame};
use super::process::{self, Failure};
use super::{Engine, ExtraFiles, PeerOptions, PeerState};
use crate::error::{Error, Result};
use crate::io::{Criterion, ResultSet};
use crate::observe::Contact;
use crate::scene::build::{self, InitialState};
use crate::scene::{IntegratorKind, Scene};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Files of the deck and of its output (the same names in every peer of the family).
pub const INPUT: &str = "in.pile";
pub const DATA: &str = "data.pile";
pub(super) const CHECKS: &str = "checks.txt";
pub(super) const ATOMS_DUMP: &str = "final_atoms.dump";
pub(super) const CONTACTS_DUMP: &str = "final_contacts.dump";
/// The peer's screen output, written by `run_with_limit`.
pub(super) const SCREEN: &str = "screen.txt";
/// Lines of the log carried in error messages.
const TAIL: usize = 25;

/// Names and messages of one peer of the family.
pub(super) struct Identity {
    /// Engine name on the command line and in results ("lammps").
    pub engine: &'static str,
    /// The code's own name in prose ("LAMMPS").
    pub title: &'static str,
    /// Environment variable naming the binary.
    pub env_var: &'static str,
    /// Names of the binary on PATH; the first names the program in messages.
    pub binaries: &'static [&'static str],
    /// The command-line option that names the binary, for the not-found message.
    pub bin_flag: &'static str,
    /// The integrating fix of the mobile particles.
    pub integrate_fix: &'static str,
    /// The file the peer's log is read from (kept beside the result).
    pub log: &'static str,
    /// What that file is called in messages.
    pub log_name: &'static str,
    /// How the deck's comments name the input language ("LAMMPS variables").
    pub variables: &'static str,
}

/// A LAMMPS-family peer: what differs from the other members of the family.
pub(super) trait Dialect {
    const ID: Identity;
    /// The deck for a scene (positions after `build` and `jitter`).
    fn deck(scene: &Scene, init: &InitialState) -> Result<Deck>;
    /// Version from the binary's banner (Ok(None): no banner), the probe killed after
    /// `limit` (an error naming the probe and the limit).
    fn version_of(binary: &Path, limit: Duration) -> Result<Option<String>>;
    /// Refuse run options the peer cannot honour, before anything runs.
    fn check_options(_opts: &PeerOptions) -> Result<()> {
        Ok(())
    }
    /// The command that runs the deck in the work folder.
    fn command(binary: &Path, opts: &PeerOptions) -> Command;
    /// An error the peer reported in its log although it exited 0 (`log` names the file
    /// in the message): LAMMPS and LIGGGHTS print `ERROR: ...` or `ERROR on proc N: ...`.
    fn reported_error(log: &str, file: &str) -> Option<String> {
        reported_error(Self::ID.title, log, file)
    }
    /// Checks of the final atoms dump beyond its layout, before the contacts are read.
    fn check_atoms(_init: &InitialState, _atoms: &Frame, _arr: &dump::AtomArrays) -> Result<()> {
        Ok(())
    }
    /// The particle-pair contacts of the final contact dump.
    fn pair_contacts(
        init: &InitialState,
        arr: &dump::AtomArrays,
        contacts: &Frame,
    ) -> Result<Vec<Contact>>;
    /// Checks and notes on the parsed final state (the final atoms dump at hand).
    fn finish(st: &mut PeerState, atoms: &Frame, opts: &PeerOptions) -> Result<()>;
}

/// The deck: input script and data file.
#[derive(Debug, Clone)]
pub struct Deck {
    pub input: String,
    pub data: String,
}

pub(super) fn engine_err(engine: &str, message: String, log_tail: String) -> Error {
    Error::Engine {
        engine: engine.into(),
        message,
        log_tail,
    }
}

/// The first line of `log` that reports an error (`ERROR...`), as a message naming the
/// peer, the file and the line.
pub(crate) fn reported_error(title: &str, log: &str, file: &str) -> Option<String> {
    log.lines()
        .enumerate()
        .find(|(_, l)| {
            let t = l.trim_start();
            t.starts_with("ERROR") || t.starts_with("<ERROR>")
        })
        .map(|(n, l)| {
            format!(
                "{title} reported an error although it exited 0 ({file}: line {}): {}",
                n + 1,
                l.trim()
            )
        })
}

/// Refuse what the deck cannot reproduce, before anything runs.
pub(super) fn check_supported(id: &Identity, scene: &Scene) -> Result<()> {
    let e = |message: String| engine_err(id.engine, message, String::new());
    if scene.protocol.integrator != IntegratorKind::Verlet {
        return Err(e(format!(
            "engine {} supports only protocol.integrator = verlet (fix {}), got {}",
            id.engine,
            id.integrate_fix,
            scene.protocol.integrator.name()
        )));
    }
    if scene.pile.polydispersity.is_some() {
        return Err(e(format!(
            "engine {} does not support pile.polydispersity (diameter growth) yet",
            id.engine
        )));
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

/// The atom types of `role`, space-separated (for `group ... type`).
pub(super) fn type_list(kinds: &[(u8, f64, f64)], role: u8) -> String {
    kinds
        .iter()
        .enumerate()
        .filter(|(_, k)| k.0 == role)
        .map(|(t, _)| (t + 1).to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// First check step at which the native detector runs: the first multiple of check_every
/// at or after the end of the ramp.
pub(super) fn first_check(scene: &Scene) -> u64 {
    let e = scene.stop.check_every;
    scene.protocol.ramp_steps.div_ceil(e) * e
}

macro_rules! w { ($s:expr, $($t:tt)*) => { let _ = writeln!($s, $($t)*); } }

/// The data file: a box five largest diameters wider than the pile, then one `Atoms` line
/// `id type diameter density x y 0` per particle. `title` is the first line; `section` the
/// `Atoms` header; `density` the density column of particle i.
pub(super) fn data_file(
    init: &InitialState,
    title: &str,
    section: &str,
    density: impl Fn(usize) -> String,
) -> String {
    let d0 = init.geometry.d0;
    let (types, kinds) = atom_types(init);
    let dmax = init.diameter.iter().cloned().fold(0.0, f64::max);
    let xlo = init.x.iter().cloned().fold(f64::INFINITY, f64::min) - 5.0 * dmax;
    let xhi = init.x.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 5.0 * dmax;
    let ylo = -5.0 * dmax;
    let yhi = init.z.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 5.0 * dmax;
    let mut data = String::new();
    w!(data, "{title}");
    w!(data, "");
    w!(data, "{} atoms", init.len());
    w!(data, "{} atom types", kinds.len());
    w!(data, "");
    w!(data, "{} {} xlo xhi", num(xlo), num(xhi));
    w!(data, "{} {} ylo yhi", num(ylo), num(yhi));
    w!(data, "{} {} zlo zhi", num(-0.5 * d0), num(0.5 * d0));
    w!(data, "");
    w!(data, "{section}");
    w!(data, "");
    for (i, t) in types.iter().enumerate() {
        w!(
            data,
            "{} {} {} {} {} {} 0",
            i + 1,
            t,
            num(init.diameter[i]),
            density(i),
            num(init.x[i]),
            num(init.z[i])
        );
    }
    data
}

/// The head of the input script: what it is and how to run it by hand (`by_hand`), then
/// units, dimension and atom style, the commands `ghost` that give ghosts velocities, and
/// `read_data`.
pub(super) fn preamble(
    s: &mut String,
    id: &Identity,
    scene: &Scene,
    by_hand: &str,
    ghost: &[&str],
) {
    w!(
        s,
        "# {} deck of pilestress scene {}",
        id.title,
        scene.display_name()
    );
    if !scene.scene.description.is_empty() {
        w!(s, "# {}", scene.scene.description);
    }
    w!(
        s,
        "# Generated by pilestress {} (`pilestress export {}`); run by hand with",
        env!("CARGO_PKG_VERSION"),
        id.engine
    );
    w!(s, "#   {by_hand}");
    w!(
        s,
        "# It starts from the positions pilestress builds ({DATA}) and applies the native"
    );
    w!(
        s,
        "# solver's physics: F_n = k delta - mu v_n, no tangential force, velocity Verlet,"
    );
    w!(
        s,
        "# gravity ramped over {} steps, and the same three-part stopping rule.",
        scene.protocol.ramp_steps
    );
    w!(
        s,
        "# Output: {ATOMS_DUMP}, {CONTACTS_DUMP} (final state), {CHECKS} (criteria per check)."
    );
    w!(s, "");
    w!(s, "units           si");
    w!(s, "dimension       2");
    w!(s, "boundary        f f p");
    w!(s, "atom_style      sphere");
    w!(s, "atom_modify     map array");
    w!(s, "# the granular pair style needs ghost velocities");
    for l in ghost {
        w!(s, "{l}");
    }
    w!(s, "read_data       {DATA}");
    w!(s, "");
}

/// `set type T mass M` for every atom type (read_data's masses are not the pilestress ones).
pub(super) fn set_masses(s: &mut String, kinds: &[(u8, f64, f64)]) {
    for (t, kd) in kinds.iter().enumerate() {
        let role = ["immobile", "mobile", "held in x"][kd.0 as usize];
        w!(
            s,
            "set             type {} mass {}   # {role}, d = {} m",
            t + 1,
            num(kd.2),
            num(kd.1)
        );
    }
}

/// The variables of the contact law (its deck's, e.g. k and mu) and g of gravity.
pub(super) fn law_variables(s: &mut String, scene: &Scene) {
    for (name, v) in crate::scene::build::contact_law(&scene.material)
        .deck()
        .variables
    {
        w!(s, "variable        {name} equal {}", num(v));
    }
    w!(s, "variable        g equal {}", num(scene.protocol.g));
}

/// Neighbour list (immobile pairs excluded), time step, the integrating fix and gravity
/// g·min(n/N, 1).
pub(super) fn neighbors_integration_gravity(
    s: &mut String,
    id: &Identity,
    scene: &Scene,
    init: &InitialState,
) {
    let pr = &scene.protocol;
    w!(
        s,
        "neighbor        {} bin",
        num(scene.neighbor.skin * init.geometry.d0)
    );
    w!(s, "neigh_modify    delay 0 every 1 check yes");
    if init.info.iter().any(|p| p.fixed) {
        w!(
            s,
            "# Immobile particles never interact (a squeezed bumpy base overlaps itself)."
        );
        w!(s, "neigh_modify    exclude group immobile immobile");
    }
    w!(s, "timestep        {}", num(pr.dt));
    w!(s, "");
    w!(
        s,
        "# Velocity Verlet on mobile particles; immobile ones are in no integrating fix."
    );
    w!(s, "fix             integrate mobile {}", id.integrate_fix);
    w!(
        s,
        "# Gravity g*min(step/N, 1), N = {} (no two-argument min() in {}).",
        pr.ramp_steps,
        id.variables
    );
    w!(
        s,
        "variable        gnow equal v_g*((step<{n})*step/{n}+(step>={n}))",
        n = pr.ramp_steps.max(1)
    );
    w!(
        s,
        "fix             gravity mobile gravity v_gnow vector 0 -1 0"
    );
}

/// Side walls holding the x-held particles, the 2D constraint, and the stopping rule's
/// heading.
pub(super) fn side_walls_and_rule_heading(
    s: &mut String,
    init: &InitialState,
    every: u64,
    c0: u64,
) {
    if init.info.iter().any(|p| p.x_fixed) {
        w!(
            s,
            "# The outermost row-0 particles are held in x by the side walls."
        );
        w!(s, "fix             sidewalls xheld setforce 0.0 NULL NULL");
    }
    w!(s, "fix             planar all enforce2d");
    w!(s, "");
    w!(
        s,
        "# ---- stopping rule, evaluated every {every} steps from step {c0} ----"
    );
}

/// The flat base's penetration per atom and its elastic energy (variables pen, pewall and
/// compute pew).
pub(super) fn wall_energy(s: &mut String, zw: f64) {
    w!(
        s,
        "variable        pen atom (c_rad-(y-{zw}))*(c_rad>(y-{zw}))",
        zw = num(zw)
    );
    w!(s, "variable        pewall atom 0.5*v_k*v_pen^2");
    w!(s, "compute         pew mobile reduce sum v_pewall");
}

/// Criteria (2) and the per-particle stress of (3): the largest net force over m g, and
/// sxx, syy, sxy from `compute S` (`stress` is its comment line and command).
pub(super) fn residual_and_stress(s: &mut String, flat: bool, stress: [&str; 2]) {
    w!(
        s,
        "variable        kepe equal (v_pe>0)*c_ke/(v_pe+(v_pe<=0))+(v_pe<=0)*1e300"
    );
    w!(
        s,
        "# (2) largest net force (gravity included) over m g; x-held particles have fx = 0"
    );
    w!(s, "variable        fres atom sqrt(fx^2+fy^2)/(mass*v_g)");
    w!(s, "compute         fres mobile reduce max v_fres");
    w!(s, "variable        resid equal c_fres");
    w!(
        s,
        "# (3) largest change of a stress component since the previous check / largest component."
    );
    w!(
        s,
        "# Per-particle stress, compression positive, over the cell area V = (sqrt(3)/2) d^2:"
    );
    w!(s, "{}", stress[0]);
    w!(s, "{}", stress[1]);
    w!(s, "variable        area atom 2*sqrt(3)*c_rad^2");
    w!(s, "variable        sxx atom -c_S[1]/v_area");
    if flat {
        w!(s, "variable        syy atom (-c_S[2]+(c_rad-0.5*v_pen)*(v_k*v_pen-v_mu*vy)*(v_pen>0))/v_area");
    } else {
        w!(s, "variable        syy atom -c_S[2]/v_area");
    }
    w!(s, "variable        sxy atom -c_S[4]/v_area");
}

/// Criterion (3) against the previous check's stress `f_prev` (`prev` says when its fix
/// runs), and `done`: all three criteria below their thresholds.
pub(super) fn stress_change_and_decision(
    s: &mut String,
    id: &Identity,
    scene: &Scene,
    every: u64,
    prev: &str,
) {
    let st = &scene.stop;
    let c0 = first_check(scene);
    w!(
        s,
        "# f_prev holds the values of the previous check (its fix runs after {prev})."
    );
    w!(s, "variable        dxx atom abs(v_sxx-f_prev[1])");
    w!(s, "variable        dyy atom abs(v_syy-f_prev[2])");
    w!(s, "variable        dxy atom abs(v_sxy-f_prev[3])");
    w!(s, "variable        axx atom abs(v_sxx)");
    w!(s, "variable        ayy atom abs(v_syy)");
    w!(s, "variable        axy atom abs(v_sxy)");
    w!(s, "compute         dsig all reduce max v_dxx v_dyy v_dxy");
    w!(s, "compute         asig all reduce max v_axx v_ayy v_axy");
    w!(
        s,
        "# (no two-argument max() in {}: a*(a>=b)+b*(a<b))",
        id.variables
    );
    w!(s, "variable        d12 equal c_dsig[1]*(c_dsig[1]>=c_dsig[2])+c_dsig[2]*(c_dsig[1]<c_dsig[2])");
    w!(
        s,
        "variable        dmax equal v_d12*(v_d12>=c_dsig[3])+c_dsig[3]*(v_d12<c_dsig[3])"
    );
    w!(s, "variable        a12 equal c_asig[1]*(c_asig[1]>=c_asig[2])+c_asig[2]*(c_asig[1]<c_asig[2])");
    w!(
        s,
        "variable        amax equal v_a12*(v_a12>=c_asig[3])+c_asig[3]*(v_a12<c_asig[3])"
    );
    w!(
        s,
        "# the first check after the ramp has no previous stress (as in pilestress): infinite"
    );
    w!(
        s,
        "variable        dsig equal (step>={c1})*(v_amax>0)*v_dmax/(v_amax+(v_amax<=0))+((step<{c1})+(v_amax<=0)>0)*1e300",
        c1 = c0 + every
    );
    w!(
        s,
        "variable        done equal (step>={c0})*(v_kepe<{})*(v_resid<{})*(v_dsig<{})",
        num(st.ke_over_pe),
        num(st.residual),
        num(st.stress_change)
    );
}

/// Run `cmd` in `dir` through `process::run_with_limit` (own process group, time limit);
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
    cmd.current_dir(dir);
    match process::run_with_limit(&mut cmd, limit, &dir.join(SCREEN), prog) {
        Ok(o) => Ok((o.status, o.wall_seconds)),
        Err(Failure::Start { source, .. }) => Err(engine_err(
            engine,
            format!("cannot start {:?}: {source}", cmd.get_program()),
            String::new(),
        )),
        Err(f @ Failure::TimedOut { .. }) => {
            Err(engine_err(engine, f.to_string(), log_tail_of(dir, logs)))
        }
        Err(f) => Err(engine_err(engine, f.to_string(), String::new())),
    }
}

/// Tail of the first non-empty of `logs`, else of the screen output.
pub(super) fn log_tail_of(dir: &Path, logs: &[&str]) -> String {
    let files: Vec<&str> = logs.iter().copied().chain([SCREEN]).collect();
    process::tail_of_files(dir, &files, TAIL)
}

/// One line of `checks.txt`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Check {
    pub(super) step: u64,
    pub(super) values: [f64; 3],
}

pub(super) fn read_checks(path: &Path) -> Result<Vec<Check>> {
    let text = crate::io::read_text(path)?;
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
            // The deck writes 1e300 for "no value yet", so an infinity is an overflow too.
            if !values[c].is_finite() {
                return Err(bad("a criterion is NaN or infinite: the run blew up"));
            }
        }
        out.push(Check { step, values });
    }
    Ok(out)
}

/// The native detector's bookkeeping replayed over the checks the peer printed.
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

/// Fill the stopping-rule fields of a peer state from the checks the peer printed (the
/// native detector's bookkeeping replayed).
fn apply_checks(scene: &Scene, checks: &[Check], st: &mut PeerState) {
    let (converged, crit) = criteria(scene, checks, st.steps);
    st.converged = converged;
    st.converged_by = crate::io::converged_by(&crit, converged, scene.protocol.max_steps);
    st.ke_over_pe = crit.first().map(|c| c.value).unwrap_or(f64::NAN);
    st.criteria = crit;
}

/// Contacts of the mobile particles with a flat bottom wall, rebuilt from the dumped
/// positions and velocities as the native force loop computes them (the dumps of LAMMPS
/// and LIGGGHTS list particle pairs only).
fn add_bottom_wall_contacts(
    scene: &Scene,
    init: &InitialState,
    arr: &dump::AtomArrays,
    contacts: &mut Vec<Contact>,
) {
    if let Some(zw) = init.walls.bottom {
        let law = crate::scene::build::contact_law(&scene.material);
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

/// Parse the final dumps into a peer state: the dialect's pair contacts, each pair once
/// (a pair listed twice is an error: `dump::check_unique_pairs`), the contact dump of the
/// atom dump's step, and the bottom wall contacts rebuilt from the positions.
pub(super) fn parse_state<D: Dialect>(
    scene: &Scene,
    init: &InitialState,
    dir: &Path,
) -> Result<(PeerState, Frame)> {
    let atoms = dump::read_last_frame(&dir.join(ATOMS_DUMP), dump::DumpKind::Atoms)?;
    let arr = dump::atom_arrays(&atoms, init.len())?;
    D::check_atoms(init, &atoms, &arr)?;
    let cont = dump::read_last_frame(&dir.join(CONTACTS_DUMP), dump::DumpKind::Entries)?;
    dump::check_same_step(&atoms, &cont)?;
    let mut contacts = D::pair_contacts(init, &arr, &cont)?;
    contacts.sort_by_key(|c| (c.i, c.j));
    if let Some(w) = contacts
        .windows(2)
        .find(|w| (w[0].i, w[0].j) == (w[1].i, w[1].j))
    {
        return Err(Error::Data {
            path: cont.path.clone(),
            message: format!(
                "contact ({}, {}) is listed twice: duplicate contact",
                w[0].i + 1,
                w[0].j + 1
            ),
        });
    }
    if let Some(c) = contacts.iter().find(|c| {
        ![c.nx, c.nz, c.overlap, c.fn_, c.fx, c.fz]
            .iter()
            .all(|v| v.is_finite())
    }) {
        return Err(Error::Data {
            path: cont.path.clone(),
            message: format!("contact ({}, {}) has a non-finite value", c.i + 1, c.j + 1),
        });
    }
    add_bottom_wall_contacts(scene, init, &arr, &mut contacts);
    if let Some(c) = contacts
        .iter()
        .find(|c| !(c.fn_.is_finite() && c.overlap.is_finite()))
    {
        return Err(atoms.row_error(
            0,
            format!(
                "the bottom wall contact of atom {} is not finite (position or velocity out of range)",
                c.i + 1
            ),
        ));
    }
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

/// The final state of a run from the files the deck wrote in `dir` (final dumps and
/// checks), with every check a run makes on them.
pub(super) fn parse_dir<D: Dialect>(
    scene: &Scene,
    init: &InitialState,
    dir: &Path,
) -> Result<PeerState> {
    let (mut st, atoms) = parse_state::<D>(scene, init, dir)?;
    let checks = read_checks(&dir.join(CHECKS))?;
    apply_checks(scene, &checks, &mut st);
    D::finish(&mut st, &atoms, &PeerOptions::default())?;
    Ok(st)
}

/// Write the deck of `scene` into `dir`.
fn export_init<D: Dialect>(scene: &Scene, init: &InitialState, dir: &Path) -> Result<Vec<PathBuf>> {
    let d = D::deck(scene, init)?;
    let mut out = Vec::new();
    for (name, text) in [(INPUT, d.input), (DATA, d.data)] {
        let p = dir.join(name);
        crate::io::write_file_atomic(&p, text.as_bytes())?;
        out.push(p);
    }
    Ok(out)
}

/// Run a scene in the peer and return the result with the peer's log.
fn run_with_log<D: Dialect>(scene: &Scene, opts: &PeerOptions) -> Result<(ResultSet, Vec<u8>)> {
    let id = &D::ID;
    let err = |message: String, log_tail: String| engine_err(id.engine, message, log_tail);
    check_supported(id, scene)?;
    D::check_options(opts)?;
    let init = build::initial_state(scene)?;
    let binary = super::checked_binary(opts.binary.as_deref(), id.env_var, id.binaries)
        .map_err(|m| err(format!("the {} binary {m}", id.title), String::new()))?
        .ok_or_else(|| {
            err(
                format!(
                    "the {t} binary was not found: pass {} PATH, set ${}, or install {t} (Debian: apt-get install {}) so that `{}` is on PATH",
                    id.bin_flag, id.env_var, id.engine, id.binaries[0], t = id.title
                ),
                String::new(),
            )
        })?;
    // Declared first, dropped last: the folder is removed before it is unregistered.
    let _registered;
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
                .prefix(&format!("pilestress-{}-", id.engine))
                .tempdir()
                .map_err(|source| Error::Write {
                    path: std::env::temp_dir(),
                    source,
                })?;
            _registered = crate::interrupt::register_temp(tmp.path());
            tmp.path().to_path_buf()
        }
    };
    // A temporary work folder is gone when the error is read: name only its files, and
    // say how to keep them.
    let kept = opts.work_dir.is_some();
    let place = |what: &str| -> String {
        if kept {
            format!("see {what} in {}", dir.display())
        } else {
            super::KEEP_HINT.to_string()
        }
    };
    let scrub = |text: String| -> String {
        if kept {
            text
        } else {
            text.replace(&format!("{}/", dir.display()), "")
                .replace(&dir.display().to_string(), "the work folder")
        }
    };
    for f in [id.log, CHECKS, ATOMS_DUMP, CONTACTS_DUMP] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    export_init::<D>(scene, &init, &dir).map_err(|e| err(scrub(e.to_string()), String::new()))?;
    let cmd = D::command(&binary, opts);
    let prog = id.binaries[0];
    let (status, wall) = run_with_limit(cmd, opts.time_limit, &dir, id.engine, prog, &[id.log])
        .map_err(|e| match e {
            Error::Engine {
                engine,
                message,
                log_tail,
            } => Error::Engine {
                engine,
                message: if kept {
                    message
                } else {
                    format!("{}; {}", scrub(message), super::KEEP_HINT)
                },
                log_tail,
            },
            e => e,
        })?;
    let log = std::fs::read(dir.join(id.log)).unwrap_or_default();
    let tail = || log_tail_of(&dir, &[id.log]);
    if !status.success() {
        return Err(err(
            format!("{prog} exited with {status} ({})", place(id.log_name)),
            tail(),
        ));
    }
    for (file, text) in [
        (id.log, log.clone()),
        (SCREEN, std::fs::read(dir.join(SCREEN)).unwrap_or_default()),
    ] {
        if let Some(message) = D::reported_error(&String::from_utf8_lossy(&text), file) {
            return Err(err(format!("{message} ({})", place(file)), tail()));
        }
    }
    let wrap = |e: Error| {
        let m = scrub(format!("cannot read the {} output: {e}", id.title));
        err(
            if kept {
                m
            } else {
                format!("{m}; {}", super::KEEP_HINT)
            },
            tail(),
        )
    };
    let (mut st, atoms) = parse_state::<D>(scene, &init, &dir).map_err(wrap)?;
    let checks = read_checks(&dir.join(CHECKS)).map_err(wrap)?;
    apply_checks(scene, &checks, &mut st);
    st.wall_seconds = wall;
    st.engine_version = D::version_of(&binary, opts.time_limit)
        .ok()
        .flatten()
        .unwrap_or_else(|| format!("{} (unknown version)", id.title));
    D::finish(&mut st, &atoms, opts).map_err(wrap)?;
    let res = super::assemble(id.engine, scene, &init, st, &opts.scene_file);
    Ok((res, log))
}

/// Every peer of the family is an engine: the same deck export and run, its own dialect.
impl<D: Dialect> Engine for D {
    fn supports(&self, scene: &Scene) -> Result<()> {
        check_supported(&D::ID, scene)
    }
    fn name(&self) -> &'static str {
        D::ID.engine
    }
    fn probe_version(&self, binary: Option<&Path>, limit: Duration) -> Result<Option<String>> {
        let id = &D::ID;
        match super::checked_binary(binary, id.env_var, id.binaries) {
            Ok(Some(b)) => D::version_of(&b, limit),
            Ok(None) => Ok(None),
            Err(m) => Err(engine_err(
                id.engine,
                format!("the {} binary {m}", id.title),
                String::new(),
            )),
        }
    }
    fn export(&self, scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>> {
        check_supported(&D::ID, scene)?;
        let init = build::initial_state(scene)?;
        export_init::<D>(scene, &init, dir)
    }
    fn run(&self, scene: &Scene, opts: &PeerOptions) -> Result<ResultSet> {
        run_with_log::<D>(scene, opts).map(|(r, _)| r)
    }
    /// The peer's log is kept beside the result as `<engine>.log`.
    fn run_keep(&self, scene: &Scene, opts: &PeerOptions) -> Result<(ResultSet, ExtraFiles)> {
        let (r, log) = run_with_log::<D>(scene, opts)?;
        Ok((r, vec![(format!("{}.log", D::ID.engine), log)]))
    }
}

/// The 6-particle 60° pile the unit tests of the LAMMPS-family adapters write decks for.
#[cfg(test)]
pub(crate) fn tiny_scene() -> Scene {
    Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n[protocol]\nramp_steps = 1500\nmax_steps = 10000\n",
        "t",
        &[],
    )
    .unwrap()
}

#[cfg(test)]
mod tests {
    use super::tiny_scene as scene;
    use super::*;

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
}
