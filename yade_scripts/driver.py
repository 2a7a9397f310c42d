# ---------------------------------------------------------------------------------------
# pilestress's YADE driver, the same for every scene: the scene lives in params.py and
# initial.csv of its deck folder (written by `pilestress export yade SCENE --out DECK`).
#
# Run:  yade -n -x driver.py OUTDIR [DECK]
# DECK defaults to the folder of this file (the bundle `export` writes); OUTDIR to
# DECK/yade_out. It writes particles.csv, contacts.csv, body_stress.csv and status.json
# into OUTDIR; `pilestress peer yade SCENE --out DIR` runs it and computes the stresses.
#
# Physics, chosen to be exactly pilestress's model (see pilestress src/engines/yade/):
# - Spheres in the x-z plane: blockedDOFs 'yXYZ' (no y motion, no rotation); outermost
#   row-0 particles of a flat base are also held in x ('xyXYZ'); row 0 of a bumpy base is
#   fixed. Masses are set directly (a disc of uniform areal density), not from density.
# - Contact law: LudingMat + Law2_ScGeom_LudingPhys_Basic is F_n = k1 delta + G0 v_n with
#   v_n the approach speed and no clipping. kp = k1 (1 + 1e-6) (the law requires kp > k1;
#   the plastic offset it implies is ~1e-17 delta here), kc = 0, PhiF = 1; ks > 0 with
#   frictionAngle = 0 makes the tangential force exactly zero. Equal materials: the
#   per-contact mixing 2 a1 a2 / (a1 + a2) returns the material values k and mu.
# - Hertz scenes (params.py defines KN instead of K): FrictMat + Ip2_FrictMat_FrictMat_MindlinPhys
#   + Law2_ScGeom_MindlinPhys_Mindlin. Its spring is exactly KN sqrt(R delta) delta: kno =
#   4/3 E* sqrt(R), R = r1 r2/(r1 + r2), E* = Y/2 for equal materials with poisson 0, so
#   young = 1.5 KN; frictionAngle = 0 zeroes the shear force, betas = 0 its dashpot. Its
#   dashpot is NOT pilestress's constant mu: c_n = 2 BETAN sqrt(m_bar k_n), k_n = 1.5 kno
#   sqrt(delta), grows as delta^(1/4); BETAN makes c_n = mu at the reference overlap. So a
#   Hertz run is compared on its static state only (which the dashpot does not change).
#   The floor (Python) has the exact law, KN sqrt(r pen) pen - mu v_z.
# - The flat bottom wall is applied here in Python (floor_forces), F = k pen - mu v_z, not
#   as a YADE Wall body: with a non-sphere partner the Luding law divides by a zero radius
#   (DeltPMax = 0) and loses its spring force.
# - NewtonIntegrator(damping=0) is leapfrog: v += dt F(x, v)/m; x += dt v. Gravity at
#   step n (counted from 1) is g min(n/N, 1), set before the step, as pilestress does.
# - The static test, every CHECK_EVERY steps once the ramp is over, is pilestress's:
#   KE/PE, the largest residual force over the weight, the largest stress change, with
#   contacts evaluated at the current positions and velocities (as pilestress does).
# - The contacts written at the end are YADE's own (geometry and forces from its
#   InteractionLoop), evaluated once more at the final state without integrating.
# ---------------------------------------------------------------------------------------
import atexit
import csv
import json
import math
import os
import shutil
import sys
import time

# YADE makes a folder /tmp/yade-XXXXXX for every run and leaves it behind in batch mode (one
# per run: hundreds after a test suite or a bench). This run's own is removed when the
# script exits, by any path (an error's sys.exit included); OUTDIR/yade_tmp_dir names it
# from the start, for pilestress to remove it after a run it had to kill (at its time
# limit), which never reaches the exit.
YADE_TMP = os.path.dirname(O.tmpFilename())
atexit.register(shutil.rmtree, YADE_TMP, ignore_errors=True)

T_START = time.time()
HERE = os.path.abspath(sys.argv[2]) if len(sys.argv) > 2 else os.path.dirname(os.path.abspath(sys.argv[0]))
OUT = os.path.abspath(sys.argv[1]) if len(sys.argv) > 1 else os.path.join(HERE, "yade_out")
os.makedirs(OUT, exist_ok=True)
with open(os.path.join(OUT, "yade_tmp_dir"), "w") as f:
    f.write(YADE_TMP + "\n")


def fail(message, code=3):
    """Stop with a message pilestress shows to the user."""
    sys.stderr.write("pilestress-yade: error: " + message + "\n")
    sys.stderr.flush()
    sys.exit(code)


# --- the scene: its parameters (K, MU, DT, ...) and its pile ----------------------------
PARAMS = os.path.join(HERE, "params.py")
if not os.path.isfile(PARAMS):
    fail("no params.py in %s: name the deck folder of a scene (yade -n -x driver.py OUTDIR DECK)" % HERE)
with open(PARAMS) as f:
    exec(compile(f.read(), PARAMS, "exec"))
with open(os.path.join(HERE, "initial.csv"), newline="") as f:
    rows = list(csv.DictReader(f))
N = len(rows)
FIXED = [r["fixed"] == "1" for r in rows]
XHELD = [r["x_fixed"] == "1" for r in rows]
TARGET_D = [float(r["target_d"]) if r["target_d"] else None for r in rows]
MOBILE = [i for i in range(N) if not FIXED[i]]
R = [0.5 * float(r["d"]) for r in rows]  # current radii (they change during growth)

HERTZ = "KN" in globals()
# Frictional scenes (params.py defines MU_F, KT, INERTIA_F): the Luding law with frictionAngle =
# atan(MU_F) and ks = KT, spheres rotating about y with I = INERTIA_F m d^2.
FRICTION = "MU_F" in globals()


def normal_force(pen, vn, reff):
    """pilestress's normal law (positive repels), vn the normal approach velocity < 0."""
    if HERTZ:
        return KN * math.sqrt(reff * pen) * pen - MU * vn
    return K * pen - MU * vn


def elastic_energy(pen, reff):
    if HERTZ:
        return 0.4 * KN * math.sqrt(reff * pen) * pen * pen
    return 0.5 * K * pen * pen


EPS_KP = 1e-6
if HERTZ:
    mat = O.materials.append(
        FrictMat(young=1.5 * KN, poisson=0.0, frictionAngle=0.0, density=1.0, label="pile"))
else:
    mat = O.materials.append(
        LudingMat(k1=K, kp=K * (1.0 + EPS_KP), kc=0.0, ks=KT if FRICTION else K, PhiF=1.0, G0=MU,
                  frictionAngle=math.atan(MU_F) if FRICTION else 0.0, density=1.0, label="pile"))
for i, r in enumerate(rows):
    b = sphere((float(r["x"]), 0.0, float(r["z"])), R[i], material=mat, fixed=FIXED[i])
    bid = O.bodies.append(b)
    if bid != i:
        fail("body id %d for particle %d" % (bid, i))
    b.state.mass = float(r["mass"])
    if not FIXED[i]:
        if FRICTION:
            b.state.blockedDOFs = "xyXZ" if XHELD[i] else "yXZ"
            b.state.inertia = Vector3(1.0, 1.0, 1.0) * (INERTIA_F * b.state.mass * 4.0 * R[i] * R[i])
        else:
            b.state.blockedDOFs = "xyXYZ" if XHELD[i] else "yXYZ"
    b.state.vel = Vector3(0.0, 0.0, 0.0)

newton = NewtonIntegrator(damping=0.0, gravity=(0.0, 0.0, 0.0))
collider = InsertionSortCollider([Bo1_Sphere_Aabb()])
if GROW_STEPS:
    # Growing radii are not displacements: enlarge the bounding boxes so that every pair
    # that can touch after growth is already a potential interaction.
    collider.verletDist = 0.25 * D0
if HERTZ:
    laws = ([Ip2_FrictMat_FrictMat_MindlinPhys(betan=BETAN, betas=0.0)],
            [Law2_ScGeom_MindlinPhys_Mindlin()])
else:
    laws = ([Ip2_LudingMat_LudingMat_LudingPhys()], [Law2_ScGeom_LudingPhys_Basic()])
engines = [
    ForceResetter(),
    collider,
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], laws[0], laws[1]),
]
FLOOR_REFRESH = 100
floor_ids = []
floor_calls = 0


def refresh_floor():
    """Particles that can reach the floor before the next refresh."""
    global floor_ids
    horizon = FLOOR_REFRESH * DT
    ids = []
    for i in MOBILE:
        s = O.bodies[i].state
        gap = s.pos[2] - R[i] - FLOOR_Z
        if gap < 0.5 * D0 + 2.0 * abs(s.vel[2]) * horizon:
            ids.append(i)
    floor_ids = ids


def floor_forces():
    """The flat bottom wall: spring k and dashpot mu on the penetration, as pilestress."""
    global floor_calls
    if floor_calls % FLOOR_REFRESH == 0:
        refresh_floor()
    floor_calls += 1
    for i in floor_ids:
        s = O.bodies[i].state
        pen = R[i] - (s.pos[2] - FLOOR_Z)
        if pen > 0.0:
            O.forces.addF(i, Vector3(0.0, 0.0, normal_force(pen, s.vel[2], R[i])))


if FLOOR_Z is not None:
    engines.append(PyRunner(command="floor_forces()", iterPeriod=1, initRun=True))
engines.append(newton)
O.engines = engines
O.dt = DT


# --- observation -----------------------------------------------------------------------
def current_contacts():
    """Contacts at the current positions and velocities, computed here with pilestress's
    law from YADE's state (pairs: every potential interaction, which the collider keeps
    for all pairs that can touch). Used by the static test; rows as in contacts.csv.
    With friction the tangential forces live in YADE's history: its own forces of the last
    step are read instead."""
    if FRICTION:
        return yade_forces() + floor_contacts()
    out = []
    for I in O.interactions.all(False):
        i, j = I.id1, I.id2
        if FIXED[i] and FIXED[j]:
            continue  # immobile neighbours carry no force in pilestress
        a, b = O.bodies[i].state, O.bodies[j].state
        dx = b.pos[0] - a.pos[0]
        dz = b.pos[2] - a.pos[2]
        reach = R[i] + R[j]
        r2 = dx * dx + dz * dz
        if r2 >= reach * reach:
            continue
        r = math.sqrt(r2)
        nx, nz = dx / r, dz / r
        vn = (b.vel[0] - a.vel[0]) * nx + (b.vel[2] - a.vel[2]) * nz
        f = normal_force(reach - r, vn, R[i] * R[j] / reach)
        out.append((i, j, nx, 0.0, nz, reach - r, -f * nx, 0.0, -f * nz))
    return out + floor_contacts()


def floor_contacts():
    out = []
    if FLOOR_Z is not None:
        for i in MOBILE:
            s = O.bodies[i].state
            pen = R[i] - (s.pos[2] - FLOOR_Z)
            if pen > 0.0:
                out.append((i, -1, 0.0, 0.0, -1.0, pen, 0.0, 0.0, normal_force(pen, s.vel[2], R[i])))
    return out


def yade_contacts():
    """YADE's own contacts at the final state: one force evaluation without integration,
    then its geometry and forces (f on id1 = -normalForce, normal id1 -> id2).
    Only at the very end: measured on 2023.02a, a step with the NewtonIntegrator dead in
    the middle of a run leaves the pile in a persistent oscillation (KE/PE ~ 5e-6 after
    5e6 steps, where the same run without it decays to KE ~ 1e-30 J)."""
    before = [(tuple(O.bodies[i].state.pos), tuple(O.bodies[i].state.vel)) for i in range(N)]
    newton.dead = True
    O.step()
    newton.dead = False
    after = [(tuple(O.bodies[i].state.pos), tuple(O.bodies[i].state.vel)) for i in range(N)]
    if before != after:
        notes.append("the final force evaluation changed positions or velocities")
    return yade_forces() + floor_contacts()


def yade_forces():
    """YADE's contact forces of the last step (f on id1 = -(normal + shear force), normal
    id1 -> id2), without the floor."""
    out = []
    for I in O.interactions:
        if not I.isReal or (FIXED[I.id1] and FIXED[I.id2]):
            continue  # (touching immobile neighbours: not a contact in pilestress)
        pen = I.geom.penetrationDepth
        if not pen > 0.0:
            continue
        n = I.geom.normal
        F = I.phys.normalForce  # force on id2
        if FRICTION:
            F = F + I.phys.shearForce
        out.append((I.id1, I.id2, n[0], n[1], n[2], pen, -F[0], -F[1], -F[2]))
    return out


def with_side_walls(contacts):
    """2D contacts (i, j, nx, nz, overlap, fx, fz) plus the side-wall reactions that hold
    x-held particles (pilestress observe::add_side_wall_reactions)."""
    c2 = [(c[0], c[1], c[2], c[4], c[5], c[6], c[8]) for c in contacts]
    if any(XHELD):
        sfx = [0.0] * N
        for (i, j, nx, nz, ov, fx, fz) in c2:
            sfx[i] += fx
            if j >= 0:
                sfx[j] -= fx
        for p in range(N):
            if XHELD[p]:
                left = int(rows[p]["index"]) == 1
                c2.append((p, -2 if left else -3, -1.0 if left else 1.0, 0.0, 0.0, -sfx[p], 0.0))
    return c2


def sigma(c2):
    """Per-particle stress (xx, zz, xz), compression positive (pilestress observe::sigma)."""
    m = [[0.0, 0.0, 0.0, 0.0] for _ in range(N)]
    for (i, j, nx, nz, ov, fx, fz) in c2:
        q = R[i] - 0.5 * ov
        qx, qz = q * nx, q * nz
        a = m[i]
        a[0] += qx * fx
        a[1] += qz * fz
        a[2] += qx * fz
        a[3] += qz * fx
        if j >= 0:
            q = R[j] - 0.5 * ov
            qx, qz = q * nx, q * nz
            a = m[j]
            a[0] += qx * fx
            a[1] += qz * fz
            a[2] += qx * fz
            a[3] += qz * fx
    out = []
    for i in range(N):
        v = 0.5 * math.sqrt(3.0) * (2.0 * R[i]) * (2.0 * R[i])
        a = m[i]
        out.append((-a[0] / v, -a[1] / v, -0.5 * (a[2] + a[3]) / v))
    return out


def sane(contacts, step):
    for i in range(N):
        s = O.bodies[i].state
        if not all(math.isfinite(v) for v in (s.pos[0], s.pos[2], s.vel[0], s.vel[2])):
            fail("the simulation blew up at step %d: particle %d has a non-finite position or velocity" % (step, i), 4)
    worst = max(contacts, key=lambda c: c[5], default=None)
    if worst is not None and worst[5] > 0.2 * D0:
        fail("the simulation blew up at step %d: particle %d overlaps by %.3e d0 (limit 0.2 d0)"
             % (step, worst[0], worst[5] / D0), 4)


class Detector:
    """pilestress solver.rs Detector: three criteria, each with the step since which it held."""
    NAMES = ("ke_over_pe", "residual", "stress_change")

    def __init__(self):
        self.thresholds = (KE_OVER_PE, RESIDUAL, STRESS_CHANGE)
        self.reset()
        self.last = None

    def reset(self):
        self.held_since = [None, None, None]
        self.prev = None

    def check(self, contacts, step):
        c2 = with_side_walls(contacts)
        pe = sum(elastic_energy(c[4], R[c[0]] if c[1] < 0 else R[c[0]] * R[c[1]] / (R[c[0]] + R[c[1]]))
                 for c in c2)
        ke = 0.0
        for i in MOBILE:
            s = O.bodies[i].state
            ke += 0.5 * s.mass * (s.vel[0] * s.vel[0] + s.vel[2] * s.vel[2])
            if FRICTION:
                # the rotation counts, as in the native and LAMMPS criteria: 1/2 I w_y^2
                ke += 0.5 * s.inertia[1] * s.angVel[1] * s.angVel[1]
        fx = [0.0] * N
        fz = [0.0] * N
        for (i, j, nx, nz, ov, cfx, cfz) in c2:
            fx[i] += cfx
            fz[i] += cfz
            if j >= 0:
                fx[j] -= cfx
                fz[j] -= cfz
        residual = 0.0
        for i in MOBILE:
            w = O.bodies[i].state.mass * G
            rz = fz[i] - w
            residual = max(residual, math.sqrt(fx[i] * fx[i] + rz * rz) / w)
        sig = sigma(c2)
        scale = max((abs(v) for s in sig for v in s), default=0.0)
        if self.prev is not None and len(self.prev) == len(sig) and scale > 0.0:
            change = max(abs(a[k] - b[k]) for a, b in zip(sig, self.prev) for k in range(3)) / scale
        else:
            change = math.inf
        self.prev = sig
        values = (ke / pe if pe > 0.0 else math.inf, residual, change)
        self.last = values
        for k in range(3):
            if values[k] < self.thresholds[k]:
                if self.held_since[k] is None:
                    self.held_since[k] = step
            else:
                self.held_since[k] = None
        return all(h is not None for h in self.held_since)

    def criteria(self):
        values = self.last or (math.nan, math.nan, math.nan)
        return [{"name": self.NAMES[k], "threshold": repr(self.thresholds[k]), "value": repr(values[k]),
                 "held": self.held_since[k] is not None, "held_since": self.held_since[k]} for k in range(3)]


# --- the protocol ----------------------------------------------------------------------
step = 0
det = Detector()
notes = []


def settle(ramp):
    """Ramp gravity over `ramp` steps from here, then run until static or MAX_STEPS."""
    global step
    start = step
    while step < MAX_STEPS:
        n = step + 1 - start
        if n < ramp:
            newton.gravity = (0.0, 0.0, -G * n / ramp)
            O.step()
            step += 1
        else:
            newton.gravity = (0.0, 0.0, -G)
            nxt = min((step // CHECK_EVERY + 1) * CHECK_EVERY, MAX_STEPS)
            O.run(nxt - step, True)
            step = nxt
        if step % CHECK_EVERY == 0:
            c = current_contacts()
            sane(c, step)
            if step - start >= ramp and det.check(c, step):
                return True
            if step % (100 * CHECK_EVERY) == 0:
                m = det.last
                print("pilestress-yade: step %d%s" % (step, "" if m is None else
                      "  KE/PE %.2e  residual %.2e  dsigma %.2e" % m), flush=True)
    return False


converged = settle(RAMP)
if GROW_STEPS and converged:
    notes.append("monodisperse pile static at step %d; diameters grown over %d steps" % (step, GROW_STEPS))
    for s in range(1, GROW_STEPS + 1):
        frac = s / GROW_STEPS
        for i in MOBILE:
            d = D0 + (TARGET_D[i] - D0) * frac
            R[i] = 0.5 * d
            O.bodies[i].shape.radius = R[i]
            O.bodies[i].state.mass = M0 * (d / D0) * (d / D0)
        newton.gravity = (0.0, 0.0, -G)
        O.step()
        step += 1
        if s % CHECK_EVERY == 0:
            sane(current_contacts(), step)
    det.reset()
    converged = settle(0)

contacts = yade_contacts()


# --- output ----------------------------------------------------------------------------
def write_atomic(name, text):
    path = os.path.join(OUT, name)
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


os.makedirs(OUT, exist_ok=True)
lines = ["id,x,y,z,vx,vy,vz,mass,d" + (",wy" if FRICTION else "")]
for i in range(N):
    s = O.bodies[i].state
    spin = (s.angVel[1],) if FRICTION else ()
    lines.append(",".join([str(i)] + [repr(float(v)) for v in
                 (s.pos[0], s.pos[1], s.pos[2], s.vel[0], s.vel[1], s.vel[2], s.mass, 2.0 * O.bodies[i].shape.radius) + spin]))
write_atomic("particles.csv", "\n".join(lines) + "\n")
lines = ["id1,id2,nx,ny,nz,pen,fx,fy,fz"]
for c in contacts:
    lines.append(",".join([str(c[0]), str(c[1])] + [repr(float(v)) for v in c[2:]]))
write_atomic("contacts.csv", "\n".join(lines) + "\n")
# Cross-check: YADE's own per-particle stress, sum f (x) l over its interactions divided
# by the 3D volume 4/3 pi r^3 (it knows nothing of the Python floor or the side walls).
lines = ["id,r,xx,xz,zx,zz"]
for i, t in enumerate(bodyStressTensors()):
    lines.append(",".join([str(i)] + [repr(float(v)) for v in (R[i], t[0, 0], t[0, 2], t[2, 0], t[2, 2])]))
write_atomic("body_stress.csv", "\n".join(lines) + "\n")
status = {
    "scene": SCENE,
    "yade_version": str(yade.config.version),
    "steps": step,
    "converged": bool(converged),
    "criteria": det.criteria(),
    "wall_seconds": repr(time.time() - T_START),
    "notes": notes,
}
write_atomic("status.json", json.dumps(status, indent=1) + "\n")
print("pilestress-yade: %s: %d steps, %s" % (SCENE, step, "static" if converged else "NOT CONVERGED"))
