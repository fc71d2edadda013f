/* mrlammps LAMMPS plugin: overdamped integrator under shear, point-dipole pair
   with multibody correction, and a compute exposing its full 3x3 virial.

   Styles (LAMMPS reduced units, atom_style hybrid sphere dipole):
     fix ID group mr/overdamped XI XIR ROT [xz_rate v_NAME] [scale diameter] [inertia I]
                                                     ROT = overdamped | none | inertial
     pair_style mr/dipole CUTOFF [every K] [inner F] K = 1..100 (multiple time stepping)
     pair_coeff * * CM [CUTOFF]                      CM = 0 | 1
     compute ID all mr/dipole/virial                 global vector of 9
   and, registered from their own files: pair_style mr/contact and its history fix
   (pair_mr_contact.cpp), compute ID all mr/contacts PAIRSTYLE (compute_mr_contacts.cpp),
   fix ID all mr/induction ... (fix_mr_induction.cpp).

   Built by mrlammps/engine/plugin/build.py against the headers shipped in the PyPI wheel,
   which lacks lammpsplugin.h and version.h: the plugin ABI is declared here
   (layout of src/lammpsplugin.h, LAMMPS 22 Jul 2025) and the version string is
   taken from the running instance. */

#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "input.h"
#include "lammps.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"
#include "variable.h"

#include <cmath>
#include <cstring>
#include <string>
#include <vector>
#include <mpi.h>

#include "mrlammps_plugin.h"
#include "mr_threads.h"

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

/* ======================================================================
   fix mr/overdamped XI XIR ROT [xz_rate v_NAME] [scale diameter] [inertia I]

   ROT: overdamped, omega = omega_flow + torque / xi_r; none, omega = 0; inertial (needs
   inertia I, the moment of inertia of a sphere of diameter 1), I d omega/dt = torque with no
   rotational drag and no coupling to the flow's vorticity (what fix nve/sphere beside a
   translational fix viscous gives), by symplectic Euler: omega += dt torque / I each step
   before the atoms move, so the contact history of the next force evaluation integrates the
   new omega. With scale diameter sphere i has I d_i^5.

   scale diameter (polydisperse spheres): XI and XIR are the drags of a sphere
   of diameter 1 (the reduced length); sphere i of diameter d_i = 2 radius_i
   gets the Stokes drags xi_i = XI d_i and xi_r,i = XIR d_i^3 (3 pi eta d and
   pi eta d^3). Without it every sphere has XI and XIR.

   xz_rate v_NAME (oscillatory shear): the xz tilt rate d(xz)/dt is the
   equal-style variable NAME, evaluated at the start of every step and written
   into domain->h_rate[4] before the velocities are set. fix deform's variable
   and wiggle styles zero h_rate[4] in init() (every `run`) and set it only at
   the end of a step, so without this the first step of each run would see no
   flow; written here it also gives the ghost-velocity shift across the sliding
   boundary (comm, after initial_integrate) the rate of this step.
   ====================================================================== */

class FixMrOverdamped : public Fix {
 public:
  FixMrOverdamped(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    const char *usage = "Illegal fix mr/overdamped command: expected 'fix ID group "
                        "mr/overdamped XI XIR overdamped|none|inertial [xz_rate v_NAME] [scale diameter] "
                        "[inertia I]'";
    if (narg < 6 || (narg - 6) % 2 != 0) error->all(FLERR, usage);
    for (int iarg = 6; iarg < narg; iarg += 2) {
      if (strcmp(arg[iarg], "xz_rate") == 0) {
        if (strncmp(arg[iarg + 1], "v_", 2) != 0)
          error->all(FLERR, "Fix mr/overdamped xz_rate: expected v_NAME (got '{}')", arg[iarg + 1]);
        rate_name = &arg[iarg + 1][2];
      } else if (strcmp(arg[iarg], "scale") == 0) {
        if (strcmp(arg[iarg + 1], "diameter") != 0)
          error->all(FLERR, "Fix mr/overdamped scale: expected 'diameter' (got '{}')", arg[iarg + 1]);
        if (!atom->radius_flag)
          error->all(FLERR, "Fix mr/overdamped scale diameter needs atom attribute radius");
        scale_diameter = 1;
      } else if (strcmp(arg[iarg], "inertia") == 0) {
        inertia = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (!(inertia > 0.0))
          error->all(FLERR, "Fix mr/overdamped inertia: I must be > 0 (got {})", arg[iarg + 1]);
      } else
        error->all(FLERR, usage);
    }
    xi = utils::numeric(FLERR, arg[3], false, lmp);
    xir = utils::numeric(FLERR, arg[4], false, lmp);
    if (!(xi > 0.0)) error->all(FLERR, "Fix mr/overdamped: XI must be > 0 (got {})", arg[3]);
    if (!(xir > 0.0)) error->all(FLERR, "Fix mr/overdamped: XIR must be > 0 (got {})", arg[4]);
    if (strcmp(arg[5], "overdamped") == 0)
      rotate = 1;
    else if (strcmp(arg[5], "none") == 0)
      rotate = 0;
    else if (strcmp(arg[5], "inertial") == 0)
      rotate = 2;
    else
      error->all(FLERR, "Fix mr/overdamped: ROT must be 'overdamped', 'none' or 'inertial' (got '{}')",
                 arg[5]);
    if (rotate == 2 && !(inertia > 0.0))
      error->all(FLERR, "Fix mr/overdamped inertial: needs 'inertia I' (the moment of inertia of a sphere "
                        "of diameter 1)");
    if (rotate != 2 && inertia > 0.0)
      error->all(FLERR, "Fix mr/overdamped: 'inertia' is for ROT = inertial only");
    if (rotate && (!atom->omega_flag || !atom->torque_flag))
      error->all(FLERR, "Fix mr/overdamped rotation needs omega and torque (atom_style sphere)");
    time_integrate = 1;
  }

  int setmask() override { return INITIAL_INTEGRATE; }

  void init() override
  {
    rate_var = -1;
    if (!rate_name.empty()) {
      rate_var = input->variable->find(rate_name.c_str());
      if (rate_var < 0)
        error->all(FLERR, "Fix mr/overdamped xz_rate: variable {} does not exist", rate_name);
      if (!input->variable->equalstyle(rate_var))
        error->all(FLERR, "Fix mr/overdamped xz_rate: variable {} is not equal-style", rate_name);
    }
    if (domain->deform_flag && !domain->deform_vremap)
      error->warning(FLERR, "Fix mr/overdamped adds the streaming velocity itself: "
                            "fix deform should use 'remap v', not 'remap x'");
  }

  /* Setup runs after the setup force evaluation at unchanged positions (every
     `run` chunk). We set v and omega there from those forces but do not move
     atoms. This never feeds the granular tangential history: granular does not
     update its history during setup, and initial_integrate of the next step
     recomputes exactly the same v/omega (same x, same f, same box) before the
     first force evaluation that does. Setting them here only makes the
     velocities seen by output at the setup step the ones that will move the
     atoms in the next step; the setup force evaluation itself saw the v/omega
     that moved the atoms into their current positions (as in a continuous run),
     because Fix::setup is called after it. */
  void setup(int) override
  {
    set_tilt_rate();
    set_velocities();
  }

  /* Explicit Euler: f (and torque) are from the force evaluation at the current
     positions; v and omega set here are the ones that move the atoms during this
     step, so the granular history (xi += v_rel dt, in the next force evaluation)
     integrates exactly the displacement the atoms made. */
  void initial_integrate(int) override
  {
    set_tilt_rate();
    set_velocities(1);
    // orientations (atom->mu) are deliberately never touched: moments stay on the field
  }

 private:
  double xi, xir;
  double inertia = 0.0;
  int rotate;
  int scale_diameter = 0;
  std::string rate_name;
  int rate_var = -1;

  void set_tilt_rate()
  {
    if (rate_var < 0) return;
    modify->clearstep_compute();
    domain->h_rate[4] = input->variable->compute_equal(rate_var);
    modify->addstep_compute(update->ntimestep + 1);
  }

  // per-atom loops on comm->nthreads OpenMP threads (each atom on its own: the same result
  // on any number of threads); a few hundred atoms per thread at least
  int threads(int n) const
  {
    int nt = comm->nthreads < 1 ? 1 : comm->nthreads;
    while (nt > 1 && n / nt < 256) nt--;
    return nt;
  }

  /* v = u(x) + f / xi and omega = omega_flow + torque / xi_r (or 0 without rotation) for
     every atom of the group; move: then x += v dt (explicit Euler), in the same loop. */
  void set_velocities(int move = 0)
  {
    double **x = atom->x;
    double **v = atom->v;
    double **f = atom->f;
    double **omega = atom->omega;
    double **torque = atom->torque;
    const int *mask = atom->mask;
    const double *radius = atom->radius;
    const int nlocal = atom->nlocal;
    const double *h_rate = domain->h_rate;
    const double *h_ratelo = domain->h_ratelo;
    const double *h_inv = domain->h_inv;
    const double *boxlo = domain->boxlo;
    const double inv_xi = 1.0 / xi;
    const double inv_xir = 1.0 / xir;
    const double inv_inertia = inertia > 0.0 ? 1.0 / inertia : 0.0;
    const int scale = scale_diameter;
    const double dt = update->dt;
    // omega_flow = half the vorticity of u
    const double wx = -0.5 * h_rate[3] / domain->zprd;
    const double wy = 0.5 * h_rate[4] / domain->zprd;
    const double wz = -0.5 * h_rate[5] / domain->yprd;
    // 1: overdamped, 2: inertial (omega kept; advanced only when the atoms move), -1: zero
    const int spin = omega != nullptr ? (rotate == 1 ? 1 : (rotate == 2 ? 2 : -1)) : 0;

#if defined(_OPENMP)
#pragma omp parallel for num_threads(threads(nlocal)) schedule(static)
#endif
    for (int i = 0; i < nlocal; i++) {
      if (!(mask[i] & groupbit)) continue;
      // streaming velocity u = h_rate . lamda + h_ratelo, as fix nvt/sllod builds vstream:
      // it matches the velocity shift fix deform 'remap v' applies across periodic images;
      // lamda = h_inv (x - boxlo) as Domain::x2lamda computes it, operation for operation
      const double d0 = x[i][0] - boxlo[0], d1 = x[i][1] - boxlo[1], d2 = x[i][2] - boxlo[2];
      const double l0 = h_inv[0] * d0 + h_inv[5] * d1 + h_inv[4] * d2;
      const double l1 = h_inv[1] * d1 + h_inv[3] * d2;
      const double l2 = h_inv[2] * d2;
      const double ux = h_rate[0] * l0 + h_rate[5] * l1 + h_rate[4] * l2 + h_ratelo[0];
      const double uy = h_rate[1] * l1 + h_rate[3] * l2 + h_ratelo[1];
      const double uz = h_rate[2] * l2 + h_ratelo[2];
      // per-sphere Stokes drag xi d_i (scale diameter), else the common xi
      const double inv = scale ? inv_xi / (2.0 * radius[i]) : inv_xi;
      v[i][0] = ux + f[i][0] * inv;
      v[i][1] = uy + f[i][1] * inv;
      v[i][2] = uz + f[i][2] * inv;
      if (spin == 2) {
        if (move) {    // setup (move = 0) must not advance omega: it runs at every `run` chunk
          double invi = inv_inertia;
          if (scale) {    // I d_i^5
            const double di = 2.0 * radius[i];
            invi = inv_inertia / (di * di * di * di * di);
          }
          omega[i][0] += dt * torque[i][0] * invi;
          omega[i][1] += dt * torque[i][1] * invi;
          omega[i][2] += dt * torque[i][2] * invi;
        }
      } else if (spin > 0) {
        double invr = inv_xir;
        if (scale) {    // xi_r d_i^3
          const double di = 2.0 * radius[i];
          invr = inv_xir / (di * di * di);
        }
        omega[i][0] = wx + torque[i][0] * invr;
        omega[i][1] = wy + torque[i][1] * invr;
        omega[i][2] = wz + torque[i][2] * invr;
      } else if (spin < 0) {
        omega[i][0] = omega[i][1] = omega[i][2] = 0.0;
      }
      if (move) {
        x[i][0] += v[i][0] * dt;
        x[i][1] += v[i][1] * dt;
        x[i][2] += v[i][2] * dt;
      }
    }
  }
};

/* ======================================================================
   fix MR_DIPOLE_STORE all mr/dipole/store  (created by pair mr/dipole every K > 1)

   A per-atom array of 3 (the stored dipole force of pair mr/dipole's multiple time
   stepping), copied when LAMMPS reorders atoms and packed with the atom when it moves
   to another rank. No other hooks.
   ====================================================================== */

constexpr const char *STORE_FIX_ID = "MR_DIPOLE_STORE";

class FixMrDipoleStore : public Fix {
 public:
  double **fstore = nullptr;

  FixMrDipoleStore(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg != 3) error->all(FLERR, "Illegal fix mr/dipole/store command (created by pair mr/dipole)");
    create_attribute = 1;
    maxexchange = 3;
    grow_arrays(atom->nmax);
    atom->add_callback(Atom::GROW);
  }

  ~FixMrDipoleStore() override
  {
    if (copymode) return;
    atom->delete_callback(id, Atom::GROW);
    memory->destroy(fstore);
  }

  int setmask() override { return 0; }
  void grow_arrays(int nmax) override { memory->grow(fstore, nmax, 3, "mr/dipole/store:fstore"); }
  void copy_arrays(int i, int j, int) override
  {
    for (int k = 0; k < 3; k++) fstore[j][k] = fstore[i][k];
  }
  void set_arrays(int i) override { fstore[i][0] = fstore[i][1] = fstore[i][2] = 0.0; }
  int pack_exchange(int i, double *buf) override
  {
    for (int k = 0; k < 3; k++) buf[k] = fstore[i][k];
    return 3;
  }
  int unpack_exchange(int nlocal, double *buf) override
  {
    for (int k = 0; k < 3; k++) fstore[nlocal][k] = buf[k];
    return 3;
  }
  double memory_usage() override { return (double) atom->nmax * 3 * sizeof(double); }
};

/* ======================================================================
   pair_style mr/dipole CUTOFF [every K] [inner F] ; pair_coeff * * CM [CUTOFF]

   inner F (0 < F <= 1, with the normal-force cap only): pairs closer than F (r_i + r_j)
   interact with the force (and energy) at F (r_i + r_j), along their actual axis.

   every K (multiple time stepping): the dipole forces are evaluated on steps
   with ntimestep % K == 0, on every setup (each `run`), whenever energy or virial
   (global or per atom) is requested, i.e. on thermo and dump steps, and after fix
   mr/induction changed the moments; on the other steps the stored forces of the last
   evaluation are added again. Stored as the total force on each owned atom (ghost
   contributions summed onto their owners by this style's own reverse comm) in the
   per-atom array of a fix this style creates (MR_DIPOLE_STORE), which travels with its
   atom through reordering and from rank to rank (Comm::exchange), so the schedule and
   the trajectory do not depend on the number of MPI ranks. The global energy, the
   6-component virial and virial9 of the last evaluation are kept for compute
   mr/dipole/virial on the reused steps. K = 1 is the plain per-step evaluation, unchanged.
   ====================================================================== */

class PairMrDipole : public Pair {
 public:
  double virial9[9];    // full pair virial sum del_a F_b (del = xi - xj), row-major

  PairMrDipole(LAMMPS *lmp) : Pair(lmp)
  {
    // single() exists only so compute pair/local works on a hybrid/overlay that
    // contains this style; see single() below
    single_enable = 1;
    restartinfo = 0;
    writedata = 0;
    comm_reverse = 3;    // own reverse comm of the force buffer (every K > 1)
    cut_global = 0.0;
    cut = nullptr;
    cm = nullptr;
    for (double &w : virial9) w = 0.0;
  }

  ~PairMrDipole() override
  {
    if (allocated) {
      memory->destroy(setflag);
      memory->destroy(cutsq);
      memory->destroy(cut);
      memory->destroy(cm);
    }
    memory->destroy(fbuf);
    delete_store();
  }

  void compute(int eflag, int vflag) override
  {
    if (every == 1) {
      ev_init(eflag, vflag);
      for (double &w : virial9) w = 0.0;
      pair_forces(atom->f);
      // no torques: moments are held along the field by construction
      if (vflag_fdotr) virial_fdotr_compute();
      return;
    }

    const int nlocal = atom->nlocal;
    // Any energy or virial request (a thermo step: a sample; a dump step with stress/atom)
    // gets a fresh evaluation at the current positions, so that what a sample reports is
    // the same with or without a dump: compute stress/atom alone makes LAMMPS ask for
    // per-atom virials on every thermo step (Modify::addstep_compute), and a sample must
    // not depend on that. The engine ends a `run` on every sample, and the next run's setup
    // evaluates afresh at those positions anyway, so the trajectory does not change; a
    // standalone `lmp` run (one `run`, thermo every sample) evaluates there too, as the engine.
    const int requested = eflag || vflag;
    // (atoms added or deleted since the last evaluation: nothing stored for them)
    int fresh = !stored || update->setupflag || (update->ntimestep % every == 0) || requested ||
        atom->natoms != natoms_stored;

    double **f = atom->f;
    double **fstore = store->fstore;
    if (!fresh) {
      ev_init(eflag, vflag);
      for (int i = 0; i < nlocal; i++) {
        f[i][0] += fstore[i][0];
        f[i][1] += fstore[i][1];
        f[i][2] += fstore[i][2];
      }
      if (eflag_global) eng_vdwl = eng_store;
      if (vflag_global)
        for (int p = 0; p < 6; p++) virial[p] = virial_store[p];
      for (int p = 0; p < 9; p++) virial9[p] = virial9_store[p];
      return;
    }

    // Fresh evaluation: always tally the global energy and virial (a later step
    // that reuses these forces may be a thermo step that asks for them).
    ev_init(eflag | ENERGY_GLOBAL, vflag | VIRIAL_PAIR);
    for (double &w : virial9) w = 0.0;
    const int nall = nlocal + atom->nghost;
    if (atom->nmax > maxbuf) {
      maxbuf = atom->nmax;
      memory->destroy(fbuf);
      memory->create(fbuf, maxbuf, 3, "pair:mr/dipole:fbuf");
    }
    for (int i = 0; i < nall; i++) fbuf[i][0] = fbuf[i][1] = fbuf[i][2] = 0.0;
    pair_forces(fbuf);
    if (force->newton_pair) comm->reverse_comm(this);
    fstore = store->fstore;    // (the store may have grown with the atom arrays)
    for (int i = 0; i < nlocal; i++) {
      f[i][0] += fbuf[i][0];
      f[i][1] += fbuf[i][1];
      f[i][2] += fbuf[i][2];
      fstore[i][0] = fbuf[i][0];
      fstore[i][1] = fbuf[i][1];
      fstore[i][2] = fbuf[i][2];
    }
    natoms_stored = atom->natoms;
    stored = 1;
    eng_store = eng_vdwl;
    for (int p = 0; p < 6; p++) virial_store[p] = virial[p];
    for (int p = 0; p < 9; p++) virial9_store[p] = virial9[p];
  }

  int pack_reverse_comm(int n, int first, double *buf) override
  {
    int m = 0;
    for (int i = first; i < first + n; i++) {
      buf[m++] = fbuf[i][0];
      buf[m++] = fbuf[i][1];
      buf[m++] = fbuf[i][2];
    }
    return m;
  }

  void unpack_reverse_comm(int n, int *list, double *buf) override
  {
    int m = 0;
    for (int i = 0; i < n; i++) {
      const int j = list[i];
      fbuf[j][0] += buf[m++];
      fbuf[j][1] += buf[m++];
      fbuf[j][2] += buf[m++];
    }
  }

  void settings(int narg, char **arg) override
  {
    const char *usage = "Illegal pair_style mr/dipole command: expected CUTOFF [every K] [inner F]";
    if (narg < 1 || narg % 2 != 1) error->all(FLERR, usage);
    cut_global = utils::numeric(FLERR, arg[0], false, lmp);
    if (!(cut_global > 0.0)) error->all(FLERR, "Pair mr/dipole: CUTOFF must be > 0");
    every = 1;
    inner = 0.0;
    for (int iarg = 1; iarg < narg; iarg += 2) {
      if (strcmp(arg[iarg], "every") == 0) {
        every = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
        if (every < 1 || every > 100)
          error->all(FLERR, "Pair mr/dipole: every K must be 1..100 (got {})", arg[iarg + 1]);
      } else if (strcmp(arg[iarg], "inner") == 0) {
        inner = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (!(inner > 0.0 && inner <= 1.0))
          error->all(FLERR, "Pair mr/dipole: inner F must be in (0, 1] (got {})", arg[iarg + 1]);
      } else
        error->all(FLERR, usage);
    }
    // K > 1: the reused forces are added to owned atoms only, so F.r over ghosts would
    // miss them; the global virial is tallied per pair (and stored) instead
    no_virial_fdotr_compute = (every > 1) ? 1 : 0;
    stored = 0;
    if (allocated) {
      for (int i = 1; i <= atom->ntypes; i++)
        for (int j = i; j <= atom->ntypes; j++)
          if (setflag[i][j]) cut[i][j] = cut_global;
    }
  }

  void coeff(int narg, char **arg) override
  {
    if (narg < 3 || narg > 4)
      error->all(FLERR, "Incorrect args for pair coefficients: pair_coeff I J CM [CUTOFF]");
    if (!allocated) allocate();
    int ilo, ihi, jlo, jhi;
    utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
    utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
    const int cmflag = utils::inumeric(FLERR, arg[2], false, lmp);
    if (cmflag != 0 && cmflag != 1) error->all(FLERR, "Pair mr/dipole: CM must be 0 or 1");
    double cut_one = cut_global;
    if (narg == 4) cut_one = utils::numeric(FLERR, arg[3], false, lmp);
    if (!(cut_one > 0.0)) error->all(FLERR, "Pair mr/dipole: cutoff must be > 0");
    int count = 0;
    for (int i = ilo; i <= ihi; i++)
      for (int j = MAX(jlo, i); j <= jhi; j++) {
        cm[i][j] = cmflag;
        cut[i][j] = cut_one;
        setflag[i][j] = 1;
        count++;
      }
    if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients");
  }

  void init_style() override
  {
    if (!atom->mu_flag) error->all(FLERR, "Pair mr/dipole requires atom attribute mu (dipole)");
    if (!atom->radius_flag)
      error->all(FLERR, "Pair mr/dipole requires atom attribute radius (sphere)");
    neighbor->add_request(this);
    stored = 0;    // a new run starts with a fresh evaluation (setup does anyway)
    if (every > 1 && !store) {
      // the per-atom force store: created once, before Modify::init (as pair mr/contact's history)
      if (modify->get_fix_by_id(STORE_FIX_ID))
        error->all(FLERR, "Pair mr/dipole: fix ID {} is reserved", STORE_FIX_ID);
      store = dynamic_cast<FixMrDipoleStore *>(
          modify->add_fix(std::string(STORE_FIX_ID) + " all mr/dipole/store"));
      if (!store) error->all(FLERR, "Pair mr/dipole: could not create its force store");
    }
  }

  double init_one(int i, int j) override
  {
    if (setflag[i][j] == 0) {    // trivial mixing
      cut[i][j] = mix_distance(cut[i][i], cut[j][j]);
      cm[i][j] = (cm[i][i] != 0.0 || cm[j][j] != 0.0) ? 1.0 : 0.0;
    }
    cut[j][i] = cut[i][j];
    cm[j][i] = cm[i][j];
    return cut[i][j];
  }

  /* The dipole force is not central (not along del), so it cannot be written
     as fforce * del as compute pair/local and the other single() users expect.
     single() exists only so that compute pair/local (for the contact sub-style)
     works on a pair_style hybrid/overlay containing this style: it returns zero
     energy and zero fforce, with no extra values (svector). */
  double single(int, int, int, int, double, double, double, double &fforce) override
  {
    fforce = 0.0;
    return 0.0;
  }

  void *extract(const char *str, int &dim) override
  {
    if (strcmp(str, "virial9") == 0) {
      dim = 1;
      return (void *) virial9;
    }
    if (strcmp(str, "cm") == 0) {
      dim = 2;
      return (void *) cm;
    }
    // fix mr/induction zeroes it after changing the moments: the next evaluation is fresh
    if (strcmp(str, "mr/dipole:stored") == 0) {
      dim = 0;
      return (void *) &stored;
    }
    return nullptr;
  }

 private:
  double cut_global;
  double **cut;
  double **cm;

  // every K (multiple time stepping)
  int every = 1;
  // inner F (with the normal-force cap): below F (r_i + r_j) the force is that at F (r_i + r_j)
  double inner = 0.0;
  int stored = 0;              // the store holds a valid evaluation
  bigint natoms_stored = -1;   // atoms at that evaluation
  int maxbuf = 0;
  double **fbuf = nullptr;     // this evaluation's forces, owned + ghost (nmax)
  FixMrDipoleStore *store = nullptr;    // total dipole force on each owned atom, carried with it

  void delete_store()
  {
    if (store && modify && modify->get_fix_by_id(STORE_FIX_ID)) modify->delete_fix(STORE_FIX_ID);
    store = nullptr;
  }
  double eng_store = 0.0, virial_store[6] = {0, 0, 0, 0, 0, 0}, virial9_store[9] = {0};

  /* The pair loop: forces into f (atom->f, or the private buffer), the global energy and
     virial (inline, or through ev_tally_xyz when per-atom values are asked for), virial9.
     On comm->nthreads OpenMP threads (mr_threads.h) unless per-atom values are asked for. */
  void pair_forces(double **f)
  {
    const int nlocal = atom->nlocal;
    const int nall = nlocal + atom->nghost;
    const int inum = list->inum;
    const int peratom = eflag_atom || vflag_atom;
    const int nthreads = mrlammps::pair_thread_count(comm->nthreads, inum, peratom);
    mrlammps::balanced_ranges(list->ilist, list->numneigh, inum, nthreads, ranges);
    if ((int) acc.size() < nthreads) acc.resize(nthreads);
    for (int t = 0; t < nthreads; t++) acc[t] = Tally();

    if (peratom) {
      pair_loop<1>(0, inum, f, acc[0]);
    } else if (nthreads == 1) {
      pair_loop<0>(0, inum, f, acc[0]);
    } else {
      double **const dest[1] = {f};
      mrlammps::threaded_pair_loop<1>(nthreads, ranges, nall, dest, buffers,
                                      [&](int t, int from, int to, double ***rows) {
                                        pair_loop<0>(from, to, rows[0], acc[t]);
                                      });
    }
    // the threads' sums in thread order
    for (int t = 0; t < nthreads; t++) {
      if (!peratom) {
        if (eflag_global) eng_vdwl += acc[t].eng;
        if (vflag_global)
          for (int p = 0; p < 6; p++) virial[p] += acc[t].v[p];
      }
      for (int p = 0; p < 9; p++) virial9[p] += acc[t].v9[p];
    }
  }

  struct Tally {
    double eng = 0.0;
    double v[6] = {0, 0, 0, 0, 0, 0};
    double v9[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  };
  std::vector<Tally> acc;
  std::vector<int> ranges;
  mrlammps::ThreadBuffers buffers[1];    // forces

  // c_m(r, theta) of docs/model.md for a pair at distance r (contact distance d) whose axis
  // makes |cos| = cz with the field
  static inline double multibody(double r, double d, double cz)
  {
    if (cz > 1.0) cz = 1.0;
    const double theta = acos(cz) * (180.0 / M_PI);
    const double s = 3.0 - 2.0 * r / d;
    return 1.0 + s * s * (0.6017 / (1.0 + exp((theta - 34.55) / 12.52)) - 0.2279);
  }

  /* Pairs of the list's i-range [iifrom, iito): forces into f (rows of 3 over owned +
     ghost atoms), sums into t. PERATOM: through ev_tally_xyz (global and per-atom). */
  template <int PERATOM> void pair_loop(int iifrom, int iito, double **f, Tally &t)
  {
    double **x = atom->x;
    double **mu = atom->mu;
    const double *radius = atom->radius;
    const int *type = atom->type;
    const int nlocal = atom->nlocal;
    const int newton_pair = force->newton_pair;
    const double qqrd2e = force->qqrd2e;
    const int eglobal = eflag_global, vglobal = vflag_global;

    const int *ilist = list->ilist;
    const int *numneigh = list->numneigh;
    int **firstneigh = list->firstneigh;
    double v9[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    double eng = 0.0;

    for (int ii = iifrom; ii < iito; ii++) {
      const int i = ilist[ii];
      const int itype = type[i];
      const double xtmp = x[i][0], ytmp = x[i][1], ztmp = x[i][2];
      const double mix = mu[i][0], miy = mu[i][1], miz = mu[i][2];
      const double radi = radius[i];
      const double *cutsqi = cutsq[itype];
      const double *cmi = cm[itype];
      const int *jlist = firstneigh[i];
      const int jnum = numneigh[i];
      double fxi = 0.0, fyi = 0.0, fzi = 0.0;

      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        const int jtype = type[j];
        // del = x_i - x_j (LAMMPS convention); n = unit vector from i to j = -del/r
        const double delx = xtmp - x[j][0];
        const double dely = ytmp - x[j][1];
        const double delz = ztmp - x[j][2];
        const double rsq = delx * delx + dely * dely + delz * delz;
        if (rsq >= cutsqi[jtype] || rsq == 0.0) continue;

        const double r = sqrt(rsq);
        const double rinv = 1.0 / r;
        const double nx = -delx * rinv, ny = -dely * rinv, nz = -delz * rinv;
        const double mjx = mu[j][0], mjy = mu[j][1], mjz = mu[j][2];
        const double mimj = mix * mjx + miy * mjy + miz * mjz;
        const double min = mix * nx + miy * ny + miz * nz;
        const double mjn = mjx * nx + mjy * ny + mjz * nz;
        const double d = radi + radius[j];

        double c = 1.0;
        const int withcm = cmi[jtype] != 0.0;
        if (withcm && r <= 1.5 * d) c = multibody(r, d, fabs(nz));

        // inner F: spheres pushed into each other through the capped contact (r < F d)
        // feel the force at F d along their actual axis: the point-dipole law (and c_m,
        // fitted for r >= d) means nothing inside a sphere, and followed to r -> 0 a pair's
        // own head-to-tail attraction would outgrow any cap and collapse it
        double rinv_m = rinv;
        if (inner > 0.0) {
          const double rmin = inner * d;
          if (r < rmin) {
            rinv_m = 1.0 / rmin;
            if (withcm) c = multibody(rmin, d, fabs(nz));
          }
        }
        const double r2inv_m = rinv_m * rinv_m;
        const double pre = 3.0 * qqrd2e * r2inv_m * r2inv_m * c;
        const double a = -mimj + 5.0 * min * mjn;
        const double fx = pre * (a * nx - min * mjx - mjn * mix);
        const double fy = pre * (a * ny - min * mjy - mjn * miy);
        const double fz = pre * (a * nz - min * mjz - mjn * miz);

        fxi += fx;
        fyi += fy;
        fzi += fz;
        const int jlocal = j < nlocal;
        if (newton_pair || jlocal) {
          f[j][0] -= fx;
          f[j][1] -= fy;
          f[j][2] -= fz;
        }

        // full non-symmetric virial, weighted as ev_tally_xyz weights the global one
        const double wgt = newton_pair ? 1.0 : 0.5 * (1 + jlocal);
        const double wx = wgt * delx, wy = wgt * dely, wz = wgt * delz;
        v9[0] += wx * fx;
        v9[1] += wx * fy;
        v9[2] += wx * fz;
        v9[3] += wy * fx;
        v9[4] += wy * fy;
        v9[5] += wy * fz;
        v9[6] += wz * fx;
        v9[7] += wz * fy;
        v9[8] += wz * fz;

        if (PERATOM) {
          double evdwl = 0.0;
          if (eflag_either) evdwl = qqrd2e * (mimj - 3.0 * min * mjn) * r2inv_m * rinv_m;
          ev_tally_xyz(i, j, nlocal, newton_pair, evdwl, 0.0, fx, fy, fz, delx, dely, delz);
        } else if (eglobal) {
          eng += wgt * qqrd2e * (mimj - 3.0 * min * mjn) * r2inv_m * rinv_m;
        }
      }
      f[i][0] += fxi;
      f[i][1] += fyi;
      f[i][2] += fzi;
    }
    t.eng += eng;
    // ev_tally_xyz's global virial v = (xx, yy, zz, xy, xz, yz) of del_a F_b, with the same
    // weights: the matching entries of virial9, product for product
    if (!PERATOM && vglobal) {
      t.v[0] += v9[0];
      t.v[1] += v9[4];
      t.v[2] += v9[8];
      t.v[3] += v9[1];
      t.v[4] += v9[2];
      t.v[5] += v9[5];
    }
    for (int p = 0; p < 9; p++) t.v9[p] += v9[p];
  }

  void allocate()
  {
    allocated = 1;
    const int np1 = atom->ntypes + 1;
    memory->create(setflag, np1, np1, "pair:setflag");
    for (int i = 1; i < np1; i++)
      for (int j = i; j < np1; j++) setflag[i][j] = 0;
    memory->create(cutsq, np1, np1, "pair:cutsq");
    memory->create(cut, np1, np1, "pair:cut");
    memory->create(cm, np1, np1, "pair:cm");
    for (int i = 0; i < np1; i++)
      for (int j = 0; j < np1; j++) cm[i][j] = 0.0;
  }
};

/* ======================================================================
   compute ID group mr/dipole/virial : global vector of 9
   ====================================================================== */

class ComputeMrDipoleVirial : public Compute {
 public:
  ComputeMrDipoleVirial(LAMMPS *lmp, int narg, char **arg) : Compute(lmp, narg, arg)
  {
    if (narg != 3) error->all(FLERR, "Illegal compute mr/dipole/virial command: no arguments");
    vector_flag = 1;
    size_vector = 9;
    // The values are the extensive sum over pairs (the caller divides by the
    // volume), but we flag them intensive so that thermo with 'thermo_modify
    // norm yes' (the lj default) prints the raw sum instead of sum/N.
    extvector = 0;
    // Values are copied from the last force evaluation of mr/dipole, which runs
    // every step regardless of vflag, so no virial tally needs to be requested.
    timeflag = 0;
    vector = new double[9];
    for (int k = 0; k < 9; k++) vector[k] = 0.0;
  }

  ~ComputeMrDipoleVirial() override { delete[] vector; }

  void init() override
  {
    pair = dynamic_cast<PairMrDipole *>(force->pair_match("mr/dipole", 0, 0));
    if (!pair)
      error->all(FLERR, "Compute mr/dipole/virial requires pair style mr/dipole "
                        "(alone or inside hybrid/overlay)");
  }

  void compute_vector() override
  {
    invoked_vector = update->ntimestep;
    if (!pair) init();
    MPI_Allreduce(pair->virial9, vector, 9, MPI_DOUBLE, MPI_SUM, world);
  }

 private:
  PairMrDipole *pair = nullptr;
};

/* ====================================================================== */

Pair *pair_creator(LAMMPS *lmp)
{
  return new PairMrDipole(lmp);
}
Fix *fix_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new FixMrOverdamped(lmp, narg, arg);
}
Compute *compute_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new ComputeMrDipoleVirial(lmp, narg, arg);
}
Fix *store_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new FixMrDipoleStore(lmp, narg, arg);
}

// LAMMPS keeps a copy of the struct (not of the strings) for the whole process,
// so the version string must outlive the instance that loaded the plugin.
char version_buf[64];

}    // namespace

void mrlammps::register_style(void *lmp, void *handle, void *regfunc, const char *version,
                              const char *style, const char *name, const char *info,
                              lammpsplugin_factory1 *v1, lammpsplugin_factory2 *v2)
{
  lammpsplugin_t plugin;
  memset(&plugin, 0, sizeof(plugin));
  plugin.version = version;
  plugin.author = "mrlammps";
  plugin.handle = handle;
  plugin.style = style;
  plugin.name = name;
  plugin.info = info;
  if (v1)
    plugin.creator.v1 = v1;
  else
    plugin.creator.v2 = v2;
  (*(lammpsplugin_regfunc) regfunc)(&plugin, lmp);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  // LAMMPS keeps the struct's pointers for the whole process: a static copy of the version.
  strncpy(version_buf, ((LAMMPS *) lmp)->version, sizeof(version_buf) - 1);
  version_buf[sizeof(version_buf) - 1] = '\0';
  mrlammps::register_style(lmp, handle, regfunc, version_buf, "fix", "mr/overdamped",
                           "mrlammps fix mr/overdamped (overdamped integrator under shear)", nullptr,
                           (lammpsplugin_factory2 *) &fix_creator);
  mrlammps::register_style(lmp, handle, regfunc, version_buf, "pair", "mr/dipole",
                           "mrlammps pair mr/dipole (point dipoles with multibody correction)",
                           (lammpsplugin_factory1 *) &pair_creator, nullptr);
  mrlammps::register_style(lmp, handle, regfunc, version_buf, "fix", "mr/dipole/store",
                           "mrlammps fix mr/dipole/store (pair mr/dipole's stored forces, carried by the atoms)",
                           nullptr, (lammpsplugin_factory2 *) &store_creator);
  mrlammps::register_style(lmp, handle, regfunc, version_buf, "compute", "mr/dipole/virial",
                           "mrlammps compute mr/dipole/virial (full 3x3 mr/dipole virial)", nullptr,
                           (lammpsplugin_factory2 *) &compute_creator);
  mrlammps::register_contact(lmp, handle, regfunc, version_buf);            // pair_mr_contact.cpp
  mrlammps::register_contacts_compute(lmp, handle, regfunc, version_buf);   // compute_mr_contacts.cpp
  mrlammps::register_induction(lmp, handle, regfunc, version_buf);          // fix_mr_induction.cpp
}
