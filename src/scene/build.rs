//! Pile builders: scene → initial state.
//!
//! Construction (the paper leaves the rows above a non-standard base open; this is ours):
//! - Every row M is centred on the pile axis with centre spacing `s_M`.
//!   Bumpy base: row 0 has spacing s_0 = d0 (1 + c); rows above have max(s_0, d0), so that for
//!   c > 0 every row sits exactly in the hollows of the one below (a stretched triangular
//!   lattice) and for c < 0 the rows above are close-packed at d0 on a squeezed base.
//!   Flat base: the box does not change with c (the paper: "we do not vary the box width, we
//!   just increase (or decrease) the diameters d_1 = d_L = (1 + c) d0 ... so that we change
//!   the effective width of the system"): the side walls stand at 0 and L0 d0, the two
//!   outermost row-0 particles of diameter (1 + c) d0 touch them, and the L0 − 2 inner ones
//!   are centred between them. For c ≤ 0 the inner ones are close-packed at d0, leaving a gap
//!   of |c| d0 next to each end particle; for c > 0 the row is 2 c d0 too long for the box and
//!   the excess is shared equally as an initial overlap of every row-0 contact (the only
//!   overlaps a built pile starts with, `InitialState::row0_preload`). Rows above are
//!   close-packed at d0.
//! - Row M ≥ 1 is put at the lowest common height at which none of its particles overlaps a
//!   particle of row M − 1 (exactly the hollows in a regular lattice: height d0·√3/2).
//! - Velocities are zero. Vacancies are removed before ids are assigned, so ids stay
//!   contiguous, row by row from the lower left, row 0 first.
//!
//! Every engine starts from these positions (the peers read them from the exported decks).

use super::{Base, LawKind, Scene};
use crate::error::{Error, Result};
use crate::model::{law, ContactLaw, ParticleInfo, Particles, Walls};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Geometry of the pile used to scale stresses: S = σ l / (m g).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    /// Width l of the lowest mobile row, edge to edge (m).
    pub l: f64,
    /// Left edge of the lowest mobile row (m): X = (x − x_left)/l.
    pub x_left: f64,
    /// Lowest mobile row (1 on a bumpy base, 0 on a flat one).
    pub lowest_mobile_row: usize,
    /// Reference diameter d0 (m) and mass m0 (kg).
    pub d0: f64,
    pub m0: f64,
}

/// Everything an engine needs to start a run.
#[derive(Debug, Clone)]
pub struct InitialState {
    pub info: Vec<ParticleInfo>,
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub diameter: Vec<f64>,
    pub mass: Vec<f64>,
    pub walls: Walls,
    pub geometry: Geometry,
    /// Final diameters of a polydisperse scene (grown after the first relaxation).
    pub target_diameter: Option<Vec<f64>>,
    /// Overlap (m) the construction gives every row-0 contact of a flat base whose end
    /// particles are too large for the box (boundary_c > 0); 0 otherwise.
    pub row0_preload: f64,
}

impl InitialState {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn n_fixed(&self) -> usize {
        self.info.iter().filter(|p| p.fixed).count()
    }

    /// The hot arrays of this state, at rest: the one place MD and the static solver get
    /// their `Particles` from.
    pub fn particles(&self) -> Particles {
        let n = self.len();
        let first_mobile = self.n_fixed();
        debug_assert!(self.info[..first_mobile].iter().all(|p| p.fixed));
        let mut p = Particles {
            x: self.x.clone(),
            z: self.z.clone(),
            vx: vec![0.0; n],
            vz: vec![0.0; n],
            fx: vec![0.0; n],
            fz: vec![0.0; n],
            radius: self.diameter.iter().map(|d| 0.5 * d).collect(),
            mass: self.mass.clone(),
            inv_mx: vec![0.0; n],
            inv_mz: vec![0.0; n],
            first_mobile,
        };
        p.set_inverse_masses(&self.info);
        p
    }

    /// The first mobile particle of positions `x`, `z` that is out of this pile: more than
    /// `ESCAPE_MARGIN` d0 beside the start's x span, above its top or below the base. A
    /// collapse, not a static state of the pile: MD calls it a blow-up and the static solver
    /// a state it refuses (its FIRE continuation otherwise relaxes a spread-out heap).
    pub fn escaped(&self, x: &[f64], z: &[f64], first_mobile: usize) -> Option<Escape> {
        let (x0, x1) = self
            .x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let z1 = self.z.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let margin = ESCAPE_MARGIN * self.geometry.d0;
        (first_mobile..x.len().min(z.len())).find_map(|i| {
            let (xi, zi) = (x[i], z[i]);
            let whither = if zi < -margin {
                "fell below the base"
            } else if zi > z1 + margin {
                "was thrown above the pile"
            } else if xi < x0 - margin || xi > x1 + margin {
                "left the pile sideways"
            } else {
                return None;
            };
            Some(Escape {
                particle: i,
                what: format!(
                    "(row {} at the start) {whither}: x = {xi:.4e} m, z = {zi:.4e} m, while the start spans x in [{x0:.4e}, {x1:.4e}] m, z up to {z1:.4e} m.",
                    self.info[i].row
                ),
            })
        })
    }
}

/// How far (in d0) a particle may be out of the start's extent before the pile counts as
/// collapsed (`InitialState::escaped`).
pub const ESCAPE_MARGIN: f64 = 5.0;

/// A particle out of the pile (`InitialState::escaped`): which, and a sentence saying where.
#[derive(Debug, Clone)]
pub struct Escape {
    pub particle: usize,
    pub what: String,
}

/// The scene's contact law: the material's law (the paper's linear one with k and mu, or
/// Hertz with KN and mu), clipped if the material says so. Every engine and measure takes
/// the law from here.
///
/// A Hertz contact has no stiffness of its own, so the law carries two overlaps of this
/// scene (at the largest effective radius: the particle's own against a flat base, half
/// of it between two particles): `delta_ref` carries the weight of the tallest column
/// (rows · m_max g), the scale of the stiff contacts near the base; `delta_max` carries
/// twice the weight of the whole pile, which no contact of a pile settling under a slow
/// ramp reaches (a contact's vertical component is at most the weight it holds up, the side
/// walls' thrust is below the weight, and 2 leaves room for the ramp's overshoot). The
/// time-step check uses `delta_max` (`Hertz::stiffest_mode`), so it stays an upper bound;
/// ω grows only as f^(1/6), so the margin costs little in dt.
pub fn contact_law(scene: &Scene) -> ContactLaw {
    let mat = &scene.material;
    match mat.law {
        LawKind::Linear => ContactLaw::linear(mat.k(), mat.mu(), mat.clip_attractive),
        LawKind::Hertz => {
            // Validation refuses a Hertz scene without a positive hertz_kn.
            let kn = mat.hertz_kn.unwrap_or(f64::NAN);
            let pile = &scene.pile;
            let mut d_max: f64 = 1.0;
            let flat = pile.base == Base::Flat;
            if flat {
                d_max = d_max.max(1.0 + pile.boundary_c);
            }
            if let Some(poly) = &pile.polydispersity {
                d_max = d_max.max(1.0 + 0.5 * poly.r);
            }
            let r_max = 0.5 * d_max * mat.d0;
            let r_bound = if flat {
                law::reff_wall(r_max)
            } else {
                law::reff(r_max, r_max)
            };
            let w = mass_of(d_max * mat.d0, mat.d0, mat.mass) * scene.protocol.g;
            let f_ref = scene.rows() as f64 * w;
            let f_max = 2.0 * scene.particle_count() as f64 * w;
            let h = law::Hertz {
                kn,
                mu: mat.mu(),
                r_bound,
                delta_ref: law::Hertz::overlap_at(kn, r_bound, f_ref),
                delta_max: law::Hertz::overlap_at(kn, r_bound, f_max),
            };
            ContactLaw::hertz(h, mat.clip_attractive)
        }
    }
}

/// Mass rule: a disc of uniform areal density, m_i = m0 (d_i/d0)².
pub fn mass_of(d: f64, d0: f64, m0: f64) -> f64 {
    m0 * (d / d0) * (d / d0)
}

/// The lattice before vacancies: x and diameter of every site, row by row, and the preload
/// of the flat base's row-0 contacts.
struct Lattice {
    row_x: Vec<Vec<f64>>,
    row_d: Vec<Vec<f64>>,
    preload: f64,
}

fn lattice(scene: &Scene) -> Lattice {
    let pile = &scene.pile;
    let d0 = scene.material.d0;
    let rows = scene.rows();
    // Per-row nominal x positions and diameters, before vacancies.
    let s0 = match pile.base {
        Base::Bumpy => d0 * (1.0 + pile.spacing_c),
        Base::Flat => d0,
    };
    let s_up = s0.max(d0);
    let l0 = pile.l0;
    // Box width (flat) or row-0 extent (bumpy). The flat c = 0 expression is the one used
    // before the box was fixed: the same value, rounded the same, so c = 0 piles keep every bit.
    let width0 = match pile.base {
        Base::Flat if pile.boundary_c == 0.0 => (l0 as f64 - 2.0) * d0 + 2.0 * d0,
        _ => l0 as f64 * s0,
    };
    let axis = 0.5 * width0;
    // Flat base, fixed box [0, L0 d0]: end particles of diameter db touch the walls; the
    // inner centre spacing s_in makes every row-0 contact overlap by `preload` when c > 0.
    let db = (1.0 + pile.boundary_c) * d0;
    let (s_in, preload) = if pile.base == Base::Flat && pile.boundary_c > 0.0 {
        // Centre distance between the end particles, (L0 - 1 - c) d0, against the sum of the
        // contact reaches, (L0 - 1 + c) d0, over the L0 - 1 contacts.
        let excess = 2.0 * pile.boundary_c * d0;
        let p = excess / (l0 as f64 - 1.0);
        (d0 - p, p)
    } else {
        (d0, 0.0)
    };

    let mut row_x: Vec<Vec<f64>> = Vec::with_capacity(rows);
    let mut row_d: Vec<Vec<f64>> = Vec::with_capacity(rows);
    for m in 0..rows {
        let len = scene.row_len(m);
        let s = match (m, pile.base) {
            (0, Base::Flat) => s_in,
            (0, Base::Bumpy) => s0,
            _ => s_up,
        };
        let mut xs: Vec<f64> = (0..len)
            .map(|j| axis + (j as f64 - 0.5 * (len as f64 - 1.0)) * s)
            .collect();
        let mut ds = vec![d0; len];
        if m == 0 && pile.base == Base::Flat {
            ds[0] = db;
            ds[len - 1] = db;
            // The outermost particles touch the walls of the fixed box [0, L0 d0]. At c = 0
            // that is touching their neighbours too, written so (as before the box was
            // fixed) to keep the c = 0 piles bit for bit.
            if pile.boundary_c == 0.0 {
                xs[0] = xs[1] - 0.5 * (d0 + db);
                xs[len - 1] = xs[len - 2] + 0.5 * (d0 + db);
            } else {
                xs[0] = 0.5 * db;
                xs[len - 1] = width0 - 0.5 * db;
            }
        }
        row_x.push(xs);
        row_d.push(ds);
    }

    Lattice {
        row_x,
        row_d,
        preload,
    }
}

/// Heights: of every row-0 site, and of each row above.
fn heights(scene: &Scene, row_x: &[Vec<f64>], row_d: &[Vec<f64>]) -> Result<(Vec<f64>, Vec<f64>)> {
    let (pile, d0, rows) = (&scene.pile, scene.material.d0, scene.rows());
    // Heights: row 0 on the wall (flat) or at d0/2 (bumpy); each row above at the lowest
    // common height free of overlaps with the row below.
    let mut row_z = vec![0.0; rows];
    row_z[0] = 0.5 * d0;
    let mut row0_z = vec![0.5 * d0; row_x[0].len()];
    if pile.base == Base::Flat {
        for (j, d) in row_d[0].iter().enumerate() {
            row0_z[j] = 0.5 * d;
        }
    }
    for m in 1..rows {
        let mut h = f64::NEG_INFINITY;
        for (xi, di) in row_x[m].iter().zip(&row_d[m]) {
            for (j, (xj, dj)) in row_x[m - 1].iter().zip(&row_d[m - 1]).enumerate() {
                let zj = if m == 1 { row0_z[j] } else { row_z[m - 1] };
                let reach = 0.5 * (di + dj);
                let dx = xi - xj;
                if dx.abs() < reach {
                    h = h.max(zj + (reach * reach - dx * dx).sqrt());
                }
            }
        }
        if !h.is_finite() {
            return Err(Error::InitialState {
                path: scene.origin.to_string(),
                message: format!("row {m} has no support in row {}", m - 1),
            });
        }
        row_z[m] = h;
    }
    Ok((row_z, row0_z))
}

/// The particles of the lattice minus the vacancies, with their ids, positions and masses.
type Sites = (Vec<ParticleInfo>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn sites(scene: &Scene, lat: &Lattice, row_z: &[f64], row0_z: &[f64]) -> Sites {
    let (pile, mat, rows) = (&scene.pile, &scene.material, scene.rows());
    let d0 = mat.d0;
    let (row_x, row_d) = (&lat.row_x, &lat.row_d);
    // Vacancies, then ids.
    let mut info = Vec::new();
    let (mut x, mut z, mut diameter, mut mass) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for m in 0..rows {
        let len = row_x[m].len();
        for j in 0..len {
            let from_right = len - j;
            if pile
                .vacancies
                .iter()
                .any(|v| v.row == m && v.from_right == from_right)
            {
                continue;
            }
            let fixed = m == 0 && pile.base == Base::Bumpy;
            let x_fixed = m == 0 && pile.base == Base::Flat && (j == 0 || j == len - 1);
            info.push(ParticleInfo {
                id: info.len(),
                row: m,
                index: j + 1,
                fixed,
                x_fixed,
            });
            x.push(row_x[m][j]);
            z.push(if m == 0 { row0_z[j] } else { row_z[m] });
            diameter.push(row_d[m][j]);
            mass.push(mass_of(row_d[m][j], d0, mat.mass));
        }
    }
    (info, x, z, diameter, mass)
}

/// Build the initial state of a validated scene: lattice, heights, sites, then the walls,
/// the length scale and the polydisperse target diameters.
pub fn build(scene: &Scene) -> Result<InitialState> {
    let origin: &str = &scene.origin;
    let mat = &scene.material;
    let pile = &scene.pile;
    let d0 = mat.d0;

    let lat = lattice(scene);
    let (row_z, row0_z) = heights(scene, &lat.row_x, &lat.row_d)?;
    let (info, x, z, diameter, mass) = sites(scene, &lat, &row_z, &row0_z);
    let (row_x, row_d, preload) = (&lat.row_x, &lat.row_d, lat.preload);
    let l0 = pile.l0;

    let lowest = match pile.base {
        Base::Bumpy => 1,
        Base::Flat => 0,
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, p) in info.iter().enumerate() {
        if p.row == lowest {
            lo = lo.min(x[i] - 0.5 * diameter[i]);
            hi = hi.max(x[i] + 0.5 * diameter[i]);
        }
    }
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return Err(Error::InitialState {
            path: origin.into(),
            message: format!("row {lowest} (the lowest mobile row) is empty"),
        });
    }
    let walls = match pile.base {
        Base::Bumpy => Walls::default(),
        Base::Flat => Walls {
            bottom: Some(0.0),
            left: Some(row_x[0][0] - 0.5 * row_d[0][0]),
            right: Some(row_x[0][l0 - 1] + 0.5 * row_d[0][l0 - 1]),
        },
    };
    let target_diameter = pile.polydispersity.as_ref().map(|poly| {
        let mut rng = ChaCha8Rng::seed_from_u64(poly.seed);
        info.iter()
            .map(|p| {
                let r: f64 = rng.gen_range(-0.5 * poly.r..=0.5 * poly.r);
                if p.fixed {
                    d0
                } else {
                    d0 * (1.0 + r)
                }
            })
            .collect()
    });
    let state = InitialState {
        info,
        x,
        z,
        diameter,
        mass,
        walls,
        geometry: Geometry {
            l: hi - lo,
            x_left: lo,
            lowest_mobile_row: lowest,
            d0,
            m0: mat.mass,
        },
        target_diameter,
        row0_preload: preload,
    };
    check_no_overlap(&state, origin)?;
    Ok(state)
}

/// The state every engine starts from: the built pile, jittered by `protocol.jitter`
/// (seeded by `protocol.seed`), checked again for overlaps.
pub fn initial_state(scene: &Scene) -> Result<InitialState> {
    let origin: &str = &scene.origin;
    let mut state = build(scene)?;
    if scene.protocol.jitter > 0.0 {
        jitter(&mut state, scene.protocol.jitter, scene.protocol.seed);
        check_no_overlap(&state, origin)?;
    }
    Ok(state)
}

/// Largest overlap tolerated at the start, in d0: the lattice construction leaves touching
/// pairs within a few ulps of d0, and a well-posedness jitter of 1e-12 m makes overlaps of
/// about 2e-9 d0; 1e-6 d0 (a force of 1e-3 m g at the paper's k/m) is still "no overlap",
/// while anything above it is a real one.
pub const START_OVERLAP_TOL: f64 = 1e-6;

/// Reject a start where two particles (not both immobile) or a particle and the bottom
/// wall overlap.
pub fn check_no_overlap(s: &InitialState, origin: &str) -> Result<()> {
    let d0 = s.geometry.d0;
    // Rows are the only places particles can meet at the start: check neighbours within
    // two rows by a cell sort on x.
    let mut order: Vec<usize> = (0..s.len()).collect();
    order.sort_by(|&a, &b| s.x[a].total_cmp(&s.x[b]));
    let dmax = s.diameter.iter().cloned().fold(0.0, f64::max);
    for (oi, &i) in order.iter().enumerate() {
        for &j in &order[oi + 1..] {
            if s.x[j] - s.x[i] > dmax {
                break;
            }
            // Immobile particles never interact: a squeezed bumpy base (c < 0) overlaps itself.
            if s.info[i].fixed && s.info[j].fixed {
                continue;
            }
            let reach = 0.5 * (s.diameter[i] + s.diameter[j]);
            let r = ((s.x[j] - s.x[i]).powi(2) + (s.z[j] - s.z[i]).powi(2)).sqrt();
            // The built-in preload of a flat row 0 squeezed into its box is no error.
            let allowed = if s.info[i].row == 0 && s.info[j].row == 0 {
                s.row0_preload
            } else {
                0.0
            };
            if reach - r - allowed > START_OVERLAP_TOL * d0 {
                return Err(Error::InitialState {
                    path: origin.into(),
                    message: format!(
                        "particles {} and {} overlap by {:.3e} m ({:.3e} d0) at the start",
                        s.info[i].id.min(s.info[j].id),
                        s.info[i].id.max(s.info[j].id),
                        reach - r,
                        (reach - r) / d0
                    ),
                });
            }
        }
        if let Some(zw) = s.walls.bottom {
            let pen = 0.5 * s.diameter[i] - (s.z[i] - zw);
            if pen > START_OVERLAP_TOL * d0 {
                return Err(Error::InitialState {
                    path: origin.into(),
                    message: format!(
                        "particle {} penetrates the bottom wall by {:.3e} m at the start",
                        s.info[i].id, pen
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Displace every mobile particle by a uniform random amount in [−a, a] per axis (x-held
/// particles only in z). Used by the well-posedness check.
pub fn jitter(state: &mut InitialState, amplitude: f64, seed: u64) {
    if amplitude == 0.0 {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in 0..state.len() {
        if state.info[i].fixed {
            continue;
        }
        let dx: f64 = rng.gen_range(-amplitude..=amplitude);
        let dz: f64 = rng.gen_range(-amplitude..=amplitude);
        if !state.info[i].x_fixed {
            state.x[i] += dx;
        }
        state.z[i] += dz;
    }
}
