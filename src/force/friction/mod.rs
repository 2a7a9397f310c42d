//! The frictional contact: LAMMPS's `pair_style granular ... tangential linear_history KT
//! XGT MU` (rolling and twisting off) and `fix wall/gran granular` for the flat base, in the
//! plane. Only a scene with mu > 0 comes here; a frictionless scene keeps the SIMD kernel.
//!
//! Per pair i < j (n from i to j, t = (−n_z, n_x), δ = r_i + r_j − |r_ij| > 0):
//! - f_n from the scene's normal law (dashpot and clip included): the same law, through
//!   `NormalLaw`, that the frictionless kernel calls (`normal`, the one call).
//! - Relative tangential velocity of i's contact point against j's, with full radii:
//!   v_t = (v_i − v_j)·t + r_i ω_i + r_j ω_j (LAMMPS's vtr = v_t − n × (r_i ω_i + r_j ω_j)).
//! - History ξ (the tangential displacement, a scalar along t in the plane). LAMMPS's 3D
//!   step first rotates ξ into the new tangent plane — projects off its normal part and
//!   rescales to its old magnitude — which in the plane takes ξ t_old to sign(t_old·t_new)
//!   |ξ| t_new = ξ t_new (the contact turns by far less than 90° in a step): the scalar is
//!   kept. (LAMMPS skips the rotation when |ξ·n| k_t ≤ 1e-10 F_scrit, leaving a normal part
//!   of at most that size: the only difference, ≤ 1e-10 of the Coulomb limit.) Then
//!   ξ += v_t dt.
//! - f_t = −k_t ξ − γ_t v_t, γ_t = gamma_t_ratio · eta (eta the normal dashpot, `damping
//!   velocity`). Coulomb: F_scrit = mu |f_n| (total normal force); if |f_t| > F_scrit the
//!   contact slides: ξ = −(F_scrit f_t/|f_t| + γ_t v_t)/k_t (so |k_t ξ + γ_t v_t| = F_scrit)
//!   and f_t is scaled to F_scrit (if ξ = 0, f_t = 0, as LAMMPS).
//! - Force on i: −f_n n + f_t t, on j the opposite. Torque on each: (r − δ/2) f_t, the lever
//!   to the middle of the overlap (LAMMPS's dist_to_contact).
//! - Bottom wall (n = (0, −1), t = (1, 0)): the same with v_t = v_x + r ω and lever r, the
//!   full radius: measured on LAMMPS 29 Sep 2021 (`fix wall/gran granular`, a disc spinning
//!   at 1 rad/s on the plane with δ = 1e-6 m: torque / f_t = 7.5e-4 m = r, not r − δ/2).
//! - Side walls are constraints in x (LAMMPS: `setforce 0 NULL NULL`), not springs: they
//!   carry no tangential force here either.
//!
//! The history lives with the pair (i, j) and with the particle for the wall; a contact that
//! opens loses it. The Verlet list is sorted by (i, j), so at a rebuild the old keys are
//! merged into the new order: the history does not depend on the list (a small and a large
//! skin give the same bits, `tests/it/friction.rs`). Evaluations before the first step
//! (dt = 0) do not advance the history, as LAMMPS's setup. Serial; the pair pass (`pass`)
//! runs on `--isa` with the same IEEE operations on every set, so the pile's bits do not
//! depend on `--isa` or `--threads`.

mod pass;

use crate::force::Isa;
use crate::integrate::rotation::{ContactModes, Spin};
use crate::model::law::{reff, reff_wall, ContactLaw, NormalLaw, Visit};
use crate::model::{ParticleInfo, Particles, Walls, WALL_BOTTOM};
use crate::neighbor::NeighborList;
use crate::observe::{self, Contact};

/// Constants of the tangential law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tangential {
    /// Coulomb coefficient.
    pub mu: f64,
    /// Tangential spring (N/m).
    pub kt: f64,
    /// Tangential dashpot (kg/s): gamma_t_ratio × the normal dashpot.
    pub gamma_t: f64,
}

/// The frictional state: rotation, the history of every pair and wall contact.
#[derive(Debug, Clone)]
pub struct Friction {
    pub law: Tangential,
    pub spin: Spin,
    /// Time step of the history update; 0 until the first step (setup evaluations).
    pub dt: f64,
    /// Pair keys in list order (sorted), their ξ and whether they slid at the last update.
    keys: Vec<(u32, u32)>,
    xi: Vec<f64>,
    slid: Vec<bool>,
    /// `NeighborList::builds` the keys belong to.
    built: u64,
    /// Bottom-wall history per particle.
    wall_xi: Vec<f64>,
    wall_slid: Vec<bool>,
    /// The pair pass's records and per-pair shares (kept: no allocation in the step).
    bufs: pass::Buffers,
}

/// One contact's result.
#[derive(Debug, Clone, Copy)]
struct Out {
    fnorm: f64,
    ft: f64,
    xi: f64,
    slid: bool,
}

/// The tangential step of one contact from its history `xi`, normal force `fnorm` and
/// relative tangential velocity `vt`; `dt` = 0 does not advance the history. (The AVX2 pass
/// does these operations lane-wise: `pass::avx2`.)
#[inline(always)]
fn tangential(law: Tangential, xi: f64, fnorm: f64, vt: f64, dt: f64) -> Out {
    let Tangential { mu, kt, gamma_t } = law;
    let mut xi = xi + vt * dt;
    let mut ft = -kt * xi - gamma_t * vt;
    let fscrit = mu * fnorm.abs();
    let a = ft.abs();
    let slid = a > fscrit;
    if slid {
        if xi != 0.0 {
            xi = -1.0 / kt * (fscrit * ft / a + gamma_t * vt);
            ft *= fscrit / a;
        } else {
            ft = 0.0;
        }
    }
    Out {
        fnorm,
        ft,
        xi,
        slid,
    }
}

/// The frictional state of a scene with mu > 0 and `n` particles (None: frictionless).
pub fn of_scene(scene: &crate::scene::Scene, n: usize) -> Option<Friction> {
    let f = &scene.friction;
    if f.is_off() {
        return None;
    }
    let mat = &scene.material;
    let law = Tangential {
        mu: f.mu,
        kt: f.kt(mat.k()),
        gamma_t: f.gamma_t_ratio * mat.mu(),
    };
    Some(Friction::new(law, n, f.inertia.factor()))
}

impl Friction {
    /// The constants that bound the time step, with the normal law's stiffness and the
    /// normal dashpot `eta` (kg/s).
    pub fn modes(&self, law: &ContactLaw, eta: f64) -> ContactModes {
        ContactModes {
            k: law.reference_stiffness(),
            eta,
            kt: self.law.kt,
            gamma_t: self.law.gamma_t,
            factor: 0.25 * self.spin.shape,
        }
    }

    pub fn new(law: Tangential, n: usize, inertia_factor: f64) -> Friction {
        Friction {
            law,
            spin: Spin::new(n, inertia_factor),
            dt: 0.0,
            keys: Vec::new(),
            xi: Vec::new(),
            slid: Vec::new(),
            built: u64::MAX,
            wall_xi: vec![0.0; n],
            wall_slid: vec![false; n],
            bufs: pass::Buffers::default(),
        }
    }

    /// Carry the pair history into the list's new order after a rebuild (both sorted).
    fn follow_rebuild(&mut self, nl: &NeighborList) {
        if self.built == nl.builds && self.keys.len() == nl.pi().len() {
            return;
        }
        let (mut xi, mut slid) = (Vec::with_capacity(nl.pi().len()), Vec::new());
        let mut old = 0;
        let mut keys = Vec::with_capacity(nl.pi().len());
        for (&i, &j) in nl.pi().iter().zip(nl.pj()) {
            while old < self.keys.len() && self.keys[old] < (i, j) {
                old += 1;
            }
            let hit = old < self.keys.len() && self.keys[old] == (i, j);
            xi.push(if hit { self.xi[old] } else { 0.0 });
            slid.push(hit && self.slid[old]);
            keys.push((i, j));
        }
        (self.keys, self.xi, self.slid, self.built) = (keys, xi, slid, nl.builds);
    }

    /// History of pair (i, j), i < j (0 if it has none), `q` its guessed place: the list
    /// index when the pairs come in list order from the list the keys follow (the common
    /// case: one comparison), else a search.
    fn history_of(&self, q: usize, i: u32, j: u32) -> (f64, bool) {
        if self.keys.get(q) == Some(&(i, j)) {
            return (self.xi[q], self.slid[q]);
        }
        match self.keys.binary_search(&(i, j)) {
            Ok(q) => (self.xi[q], self.slid[q]),
            Err(_) => (0.0, false),
        }
    }

    /// Forces and torques of the current state into `p.fx`, `p.fz` and `spin.torque`,
    /// gravity `g` on the mobile particles, advancing the history by `dt`; the pair pass runs
    /// on `isa` (the same bits on every set, `pass`).
    pub fn forces(
        &mut self,
        p: &mut Particles,
        nl: &NeighborList,
        law: &ContactLaw,
        walls: &Walls,
        g: f64,
        isa: Isa,
    ) {
        self.follow_rebuild(nl);
        self.spin.omega.resize(p.len(), 0.0);
        self.spin.torque.resize(p.len(), 0.0);
        self.wall_xi.resize(p.len(), 0.0);
        self.wall_slid.resize(p.len(), false);
        law.visit(Pass {
            fr: self,
            p,
            nl,
            walls,
            g,
            isa,
        });
    }

    /// Contacts of the current state with their tangential forces, from the stored history
    /// without advancing it (as LAMMPS's final `run 0`): observation never changes the run.
    /// `sliding` says whether the contact was at the Coulomb limit at the last update.
    pub fn contacts(
        &self,
        p: &Particles,
        nl: &NeighborList,
        law: &ContactLaw,
        walls: &Walls,
        info: &[ParticleInfo],
    ) -> Vec<Contact> {
        law.visit(Observe {
            fr: self,
            p,
            nl,
            walls,
            info,
        })
    }
}

/// A pair's geometry: n from i to j, overlap, normal and tangential relative velocities.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    nx: f64,
    nz: f64,
    delta: f64,
    vn: f64,
    vt: f64,
}

/// Geometry of pair (i, j), None when it does not touch: the normal part is
/// `observe::pair_touch`'s, the tangential one adds the surfaces' rotation.
#[inline]
fn pair_geometry(p: &Particles, omega: &[f64], i: usize, j: usize) -> Option<Geometry> {
    let t = observe::pair_touch(p, i, j)?;
    // (v_i − v_j)·t with t = (−n_z, n_x), plus the surfaces' rotation.
    let vt = t.dvx * t.nz - t.dvz * t.nx + (p.radius[i] * omega[i] + p.radius[j] * omega[j]);
    Some(Geometry {
        nx: t.nx,
        nz: t.nz,
        delta: t.delta,
        vn: t.vn,
        vt,
    })
}

/// Bottom-wall geometry of particle i (n = (0, −1), t = (1, 0)), None when it does not touch.
#[inline]
fn wall_geometry(p: &Particles, omega: &[f64], i: usize, zw: f64) -> Option<Geometry> {
    let pen = p.radius[i] - (p.z[i] - zw);
    (pen > 0.0).then(|| Geometry {
        nx: 0.0,
        nz: -1.0,
        delta: pen,
        vn: p.vz[i],
        vt: p.vx[i] + p.radius[i] * omega[i],
    })
}

/// The force evaluation for the concrete law.
struct Pass<'a> {
    fr: &'a mut Friction,
    p: &'a mut Particles,
    nl: &'a NeighborList,
    walls: &'a Walls,
    g: f64,
    isa: Isa,
}

impl Visit for Pass<'_> {
    type Out = ();
    fn visit<L: NormalLaw>(self, law: L) {
        let Pass {
            fr,
            p,
            nl,
            walls,
            g,
            isa,
        } = self;
        let n = p.len();
        let first = p.first_mobile;
        let dt = fr.dt;
        let k = pass::Consts { law: fr.law, dt };
        let Friction {
            bufs,
            spin,
            xi,
            slid,
            ..
        } = &mut *fr;
        bufs.prepare(p, &spin.omega, nl.pi().len());
        bufs.pass1(isa, &law, k, nl, xi, slid);
        bufs.gather(nl, p, &mut spin.torque, g);
        let Some(zw) = walls.bottom else { return };
        for i in first..n {
            let Some(c) = wall_geometry(p, &fr.spin.omega, i, zw) else {
                (fr.wall_xi[i], fr.wall_slid[i]) = (0.0, false);
                continue;
            };
            let fnorm = law.force(c.delta, c.vn, reff_wall(p.radius[i]));
            let o = tangential(fr.law, fr.wall_xi[i], fnorm, c.vt, dt);
            (fr.wall_xi[i], fr.wall_slid[i]) = (o.xi, o.slid);
            p.fx[i] += o.ft;
            p.fz[i] += o.fnorm;
            fr.spin.torque[i] += p.radius[i] * o.ft;
        }
    }
}

/// The observation for the concrete law.
struct Observe<'a> {
    fr: &'a Friction,
    p: &'a Particles,
    nl: &'a NeighborList,
    walls: &'a Walls,
    info: &'a [ParticleInfo],
}

impl Visit for Observe<'_> {
    type Out = Vec<Contact>;
    fn visit<L: NormalLaw>(self, law: L) -> Vec<Contact> {
        let Observe {
            fr,
            p,
            nl,
            walls,
            info,
        } = self;
        let omega = &fr.spin.omega;
        let mut out = Vec::new();
        let contact = |i: usize, j: i64, c: &Geometry, o: &Out, slid: bool| Contact {
            i,
            j,
            nx: c.nx,
            nz: c.nz,
            overlap: c.delta,
            fn_: o.fnorm,
            fx: -o.fnorm * c.nx - o.ft * c.nz,
            fz: -o.fnorm * c.nz + o.ft * c.nx,
            ft: o.ft,
            sliding: slid,
        };
        let mut q = 0;
        let mut pair = |i: usize, j: usize| {
            q += 1;
            if let Some(c) = pair_geometry(p, omega, i, j) {
                let (xi, slid) = fr.history_of(q - 1, i as u32, j as u32);
                let fnorm = law.force(c.delta, c.vn, reff(p.radius[i], p.radius[j]));
                let o = tangential(fr.law, xi, fnorm, c.vt, 0.0);
                out.push(contact(i, j as i64, &c, &o, slid));
            }
        };
        observe::candidate_pairs(p, nl, &mut pair);
        if let Some(zw) = walls.bottom {
            for i in p.first_mobile..p.len() {
                if let Some(c) = wall_geometry(p, omega, i, zw) {
                    let fnorm = law.force(c.delta, c.vn, reff_wall(p.radius[i]));
                    let o = tangential(fr.law, fr.wall_xi[i], fnorm, c.vt, 0.0);
                    let mut w = contact(i, WALL_BOTTOM, &c, &o, fr.wall_slid[i]);
                    // n = (0, −1): the normal force on i is +f_n along z, f_t along x.
                    (w.fx, w.fz) = (o.ft, o.fnorm);
                    out.push(w);
                }
            }
        }
        observe::add_side_wall_reactions(&mut out, info, p.len(), walls);
        out
    }
}
