//! The native engine's step loop: gravity ramp, optional polydisperse growth, static
//! detection, and the result in the common schema.
//!
//! Gravity follows g_n = g min(n/N, 1) at step n (step 0, the set-up force evaluation, has
//! g = 0), which is what the LAMMPS deck's `(step<N)*step/N+(step>=N)` gives.
//!
//! Static detection (`run::detect`) is checked every `static.check_every` steps once the
//! ramp is over.

use crate::error::{Error, Result};
use crate::force::{ForceField, PileField};
use crate::integrate::{self, Integrator};
use crate::io::{ResultSet, RunEnd};
use crate::model::Particles;
use crate::observe::{self, Contact, ParticleRecord};
use crate::run::detect::Detector;
pub use crate::run::{run, RunOptions};
use crate::scene::build::{self, InitialState};
use crate::scene::Scene;
use std::io::IsTerminal;
use std::time::Instant;

/// Most steps `settle` runs fused between two looks at the state (its batch's length does
/// not change the bits, only the size of the gravity table).
const BATCH: u64 = 4096;

/// Largest overlap (in d0) before a run is declared blown up.
const BLOWUP_OVERLAP: f64 = 0.2;

/// A running pile: state, forces and integrator.
pub struct Pile {
    pub state: InitialState,
    pub p: Particles,
    pub field: PileField,
    pub integ: Box<dyn Integrator>,
    pub dt: f64,
    pub step: u64,
}

impl Pile {
    /// Set up a pile from its initial state; checks the time step.
    pub fn new(scene: &Scene, state: InitialState, allow_unstable: bool) -> Result<Pile> {
        let origin: &str = &scene.origin;
        let n = state.len();
        let mut p = state.particles();
        let first_mobile = p.first_mobile;
        let mat = &scene.material;
        let law = build::contact_law(scene);
        let dt = scene.protocol.dt;
        let kind = scene.protocol.integrator;
        let mut m_min = p.mass[first_mobile..]
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        if let Some(t) = &state.target_diameter {
            for (i, d) in t.iter().enumerate().skip(first_mobile) {
                m_min = m_min.min(build::mass_of(*d, mat.d0, mat.mass).min(p.mass[i]));
            }
        }
        let mode = match crate::force::friction::of_scene(scene, n) {
            Some(f) => integrate::rotation::stiffest_mode(&f.modes(&law, mat.mu()), m_min),
            None => law.stiffest_mode(m_min),
        };
        let omega = mode.0;
        if let Some(limit) = integrate::dt_beyond_limit(kind, mode, dt).filter(|_| !allow_unstable)
        {
            return Err(Error::UnstableDt {
                path: origin.to_string(),
                dt,
                limit,
                omega,
                integrator: kind.name().into(),
            });
        }
        let mut field = PileField::new(law, state.walls, scene.neighbor.skin * mat.d0);
        if let Some(f) = crate::force::friction::of_scene(scene, n) {
            field = field.with_friction(f);
        }
        field.g = 0.0;
        field.compute_forces(&mut p);
        // The set-up evaluation leaves the history as it is (LAMMPS's setup); steps advance it.
        if let Some(f) = &mut field.friction {
            f.dt = dt;
        }
        let mut integ = integrate::make(kind, n);
        integ.init(&p, dt);
        Ok(Pile {
            state,
            p,
            field,
            integ,
            dt,
            step: 0,
        })
    }

    /// Bytes held by the hot arrays, the integrator-independent part of the memory.
    pub fn memory_bytes(&self) -> usize {
        let p = &self.p;
        8 * (p.x.capacity()
            + p.z.capacity()
            + p.vx.capacity()
            + p.vz.capacity()
            + p.fx.capacity()
            + p.fz.capacity()
            + p.radius.capacity()
            + p.mass.capacity()
            + p.inv_mx.capacity()
            + p.inv_mz.capacity())
            + self.field.neighbors.memory_bytes()
            + self.field.pairs.memory_bytes()
    }

    /// One step at gravity `g`.
    #[inline]
    pub fn advance(&mut self, g: f64) {
        self.step += 1;
        self.field.g = g;
        self.integ.step(&mut self.p, &mut self.field, self.dt);
    }

    /// `gs.len()` steps, step s at gravity `gs[s]`, with no observation between them: the
    /// velocity-Verlet integrator of a frictionless pile fuses them (one pass over the
    /// particles per step instead of two, the same bits as as many `advance`).
    pub fn advance_steps(&mut self, gs: &[f64]) {
        let verlet = self.integ.kind() == crate::scene::IntegratorKind::Verlet;
        if verlet && self.field.verlet_steps(&mut self.p, self.dt, gs) {
            self.step += gs.len() as u64;
            return;
        }
        for &g in gs {
            self.advance(g);
        }
    }

    /// Contacts of the current state (positive overlap), side-wall reactions included.
    pub fn contacts(&self) -> Vec<Contact> {
        self.field.contacts(&self.p, &self.state.info)
    }

    /// Particle records of the current state with their contact-force sums.
    pub fn records(&self, contacts: &[Contact]) -> Vec<ParticleRecord> {
        let (fx, fz) = observe::contact_force_sums(self.p.len(), contacts);
        self.state
            .info
            .iter()
            .enumerate()
            .map(|(i, inf)| ParticleRecord {
                id: inf.id,
                row: inf.row,
                index: inf.index,
                x: self.p.x[i],
                z: self.p.z[i],
                d: 2.0 * self.p.radius[i],
                mass: self.p.mass[i],
                fixed: inf.fixed,
                x_fixed: inf.x_fixed,
                fx: fx[i],
                fz: fz[i],
            })
            .collect()
    }

    /// What a collapse says about its cause: the largest overlap and where, against the
    /// overlap the weight of the pile's height makes (H m g / k), and the base's part in it.
    fn collapse_cause(&self, contacts: &[Contact]) -> String {
        let d0 = self.state.geometry.d0;
        let m0 = self.state.geometry.m0;
        let rows = self.state.info.iter().map(|p| p.row).max().unwrap_or(0) + 1;
        let (g, k) = (self.field.g, self.field.law.reference_stiffness());
        let column = rows as f64 * m0 * g / k / d0;
        let worst = contacts
            .iter()
            .max_by(|a, b| a.overlap.total_cmp(&b.overlap))
            .map(|c| {
                let (x, z) = (self.p.x[c.i], self.p.z[c.i]);
                format!(
                    "The largest overlap is {:.3e} d0, between particle {} (row {}, x = {x:.4e} m, z = {z:.4e} m) and {}. ",
                    c.overlap / d0,
                    c.i,
                    self.state.info[c.i].row,
                    if c.j >= 0 { format!("particle {}", c.j) } else { "the bottom wall".into() }
                )
            })
            .unwrap_or_default();
        let bumpy = self.state.geometry.lowest_mobile_row > 0;
        let base = if bumpy {
            "On this bumpy base the lowest mobile row rests in the hollows of the immobile row: when the overlaps reach a few percent of d0 the edge particles are squeezed through between the base particles"
        } else {
            "On this flat base the side walls hold the two end particles of row 0 against the horizontal thrust: when the overlaps reach a few percent of d0 the end particles are squeezed out upwards"
        };
        format!(
            "{worst}The weight of the pile's {rows} rows compresses a contact near the base by about H m g / k = {column:.3e} d0 at g = {g:.4} m/s^2. {base}: g/k is too large for a pile of this height (lower protocol.g, or raise material.k_over_m). If the time step is the cause instead, a smaller protocol.dt removes it."
        )
    }

    /// Blow-up diagnosis: non-finite numbers or an overlap beyond BLOWUP_OVERLAP·d0.
    fn check_sane(&self, contacts: &[Contact]) -> Result<()> {
        for i in 0..self.p.len() {
            if !(self.p.x[i].is_finite()
                && self.p.z[i].is_finite()
                && self.p.vx[i].is_finite()
                && self.p.vz[i].is_finite())
            {
                return Err(Error::BlowUp {
                    step: self.step,
                    particle: i,
                    what: "has a non-finite position or velocity".into(),
                });
            }
        }
        if let Some(e) = self
            .state
            .escaped(&self.p.x, &self.p.z, self.p.first_mobile)
        {
            return Err(Error::BlowUp {
                step: self.step,
                particle: e.particle,
                what: format!("{} {}", e.what, self.collapse_cause(contacts)),
            });
        }
        let d0 = self.state.geometry.d0;
        if let Some(c) = contacts
            .iter()
            .max_by(|a, b| a.overlap.total_cmp(&b.overlap))
        {
            if c.overlap > BLOWUP_OVERLAP * d0 {
                return Err(Error::BlowUp {
                    step: self.step,
                    particle: c.i,
                    what: format!(
                        "overlaps {} by {:.3e} d0 (limit {BLOWUP_OVERLAP} d0). {}",
                        if c.j >= 0 {
                            format!("particle {}", c.j)
                        } else {
                            "a wall".into()
                        },
                        c.overlap / d0,
                        self.collapse_cause(contacts)
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Run a scene with MD to its static state (`run::run` chooses MD or static).
pub fn run_md(scene: &Scene, opts: &RunOptions) -> Result<ResultSet> {
    let t0 = Instant::now();
    let state = build::initial_state(scene)?;
    let mut pile = Pile::new(scene, state, opts.allow_unstable)?;
    pile.field.pairs.set_threads(opts.threads);
    if let Some(isa) = opts.isa {
        if !pile.field.pairs.set_isa(isa) {
            return Err(Error::Other(format!(
                "--isa {}: this CPU cannot run it (available: {})",
                isa.name(),
                crate::force::Isa::available()
                    .iter()
                    .map(|i| i.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let pr = &scene.protocol;
    let every = scene.stop.check_every;
    let bar = progress_bar(opts.progress);
    let mut det = Detector::new(scene);
    let mut notes = Vec::new();

    // Phase 1: ramp gravity and relax.
    let mut converged = settle(
        &mut pile,
        &mut det,
        pr.g,
        pr.ramp_steps,
        pr.max_steps,
        every,
        &bar,
    )?;
    // Phase 2 (polydisperse scenes): grow the diameters from the relaxed pile, relax again.
    if let (Some(poly), Some(target)) = (
        &scene.pile.polydispersity,
        pile.state.target_diameter.clone(),
    ) {
        if converged {
            notes.push(format!(
                "monodisperse pile static at step {}; diameters grown over {} steps",
                pile.step, poly.ramp_steps
            ));
            let d0 = scene.material.d0;
            let m0 = scene.material.mass;
            let start = pile.step;
            for s in 1..=poly.ramp_steps {
                let frac = s as f64 / poly.ramp_steps as f64;
                for (i, t) in target.iter().enumerate().skip(pile.p.first_mobile) {
                    let d = d0 + (t - d0) * frac;
                    pile.p.radius[i] = 0.5 * d;
                    pile.p.mass[i] = build::mass_of(d, d0, m0);
                }
                pile.p.set_inverse_masses(&pile.state.info);
                pile.integ.masses_changed(&pile.p);
                pile.advance(pr.g);
                if s.is_multiple_of(every) {
                    let c = pile.contacts();
                    pile.check_sane(&c)?;
                }
            }
            det.reset();
            let end_ramp = pile.step - start;
            let _ = end_ramp;
            converged = settle(&mut pile, &mut det, pr.g, 0, pr.max_steps, every, &bar)?;
        }
    }
    bar.finish_and_clear();

    let contacts = pile.contacts();
    let records = pile.records(&contacts);
    let criteria = det.criteria();
    let converged_by = crate::io::converged_by(&criteria, converged, pr.max_steps);
    let ke_over_pe = criteria[0].value;
    let end = RunEnd::native(
        pile.step,
        converged,
        converged_by,
        criteria,
        ke_over_pe,
        t0.elapsed().as_secs_f64(),
        notes,
    );
    let geo = pile.state.geometry;
    let mut res = ResultSet::assemble(scene, &opts.scene_file, &geo, records, contacts, end);
    res.summary.neighbor_builds = pile.field.neighbors.builds;
    res.summary.force_evaluations = pile.field.evaluations;
    res.threads = pile.field.pairs.steps_by_threads();
    // The spin column of a frictional result (a frictionless one has none and keeps its bytes).
    if let Some(f) = &pile.field.friction {
        res.omega = f.spin.omega.clone();
    }
    Ok(res)
}

/// Ramp gravity over `ramp` steps from the current step, then step until static or until
/// the global step count reaches `max_steps`. Returns whether the state is static.
fn settle(
    pile: &mut Pile,
    det: &mut Detector,
    g: f64,
    ramp: u64,
    max_steps: u64,
    every: u64,
    bar: &indicatif::ProgressBar,
) -> Result<bool> {
    let start = pile.step;
    let mut gs = Vec::new();
    while pile.step < max_steps {
        // The steps up to the next check (or the last step) run as one batch, of at most
        // BATCH steps (the gravities are stored: a check every 10⁹ steps needs no 8 GB).
        let end = (pile.step / every + 1).saturating_mul(every).min(max_steps);
        let end = end.min(pile.step + BATCH);
        gs.clear();
        gs.extend((pile.step + 1..=end).map(|s| {
            let n = s - start;
            if n >= ramp {
                g
            } else {
                g * n as f64 / ramp as f64
            }
        }));
        pile.advance_steps(&gs);
        if pile.step.is_multiple_of(every) {
            let n = pile.step - start;
            let contacts = pile.contacts();
            pile.check_sane(&contacts)?;
            if n >= ramp && det.check(&pile.p, &pile.field, pile.step, &contacts, g) {
                return Ok(true);
            }
            if let Some(m) = det.last {
                bar.set_message(format!(
                    "step {}  KE/PE {:.2e}  residual {:.2e}  dσ {:.2e}",
                    pile.step, m.ke_over_pe, m.residual, m.stress_change
                ));
            } else {
                bar.set_message(format!("step {}  ramping gravity", pile.step));
            }
            bar.tick();
        }
    }
    Ok(false)
}

fn progress_bar(enabled: bool) -> indicatif::ProgressBar {
    if enabled && std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                .expect("static template"),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}
