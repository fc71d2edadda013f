/* mrlammps pair style mr/contact: Hertz normal contact with an optional normal-force
   cap, and a Mindlin tangential spring read either as LAMMPS's accumulated
   (Cundall-Strack) history or as the paper's literal per-step increment.

     pair_style mr/contact
     pair_coeff * * KN KT MU FCAP SPRING [mindlin uncapped|capped]
       KN     Hertz stiffness: F_n = KN a delta, a = sqrt(R_eff delta)   (as LAMMPS hertz)
       KT     Mindlin stiffness: k_t = KT a                              (as LAMMPS mindlin)
       MU     Coulomb coefficient: |F_t| <= MU |F_n|
       FCAP   cap on the normal force, |F_n| <= FCAP (0: no cap)
       SPRING accumulated | per-step
         accumulated: F_t = -k_t xi, xi += v_t dt kept in the contact plane, Coulomb clip
                      with truncation of xi: LAMMPS `granular hertz KN 0 tangential
                      mindlin KT 0 MU` (no damping), step for step
         per-step:    F_t = -k_t v_t dt clipped at MU |F_n|, no history (docs/model.md "Decisions where the paper is ambiguous",
                      the paper's literal reading: time-step dependent)
       mindlin capped (needs FCAP > 0): k_t = KT a min(1, FCAP / F_hertz), i.e. with
                      KT = 2/7 KN the paper's eq. 7 k_t = (2/7) |F_n| / delta read with the
                      capped F_n; uncapped (default): k_t = KT a from the Hertz force.

   Relative velocity, contact plane, torques (lever arm R - delta/2 on each sphere),
   the virial (ev_tally_xyz with del = x_i - x_j) and single() (svector = tangential
   force on atom i and its magnitude) follow pair granular, so that compute pair/local
   ... p1 p2 p3 and compute pressure NULL pair/hybrid mr/contact read it as they read
   granular.

   Contact history on any number of MPI ranks. The tangential displacement of each
   touching pair lives in per-neighbour slots aligned with this style's neighbour list
   between two reneighbourings (fast: no lookup in the pair loop). Whenever atoms may
   change rank or order (before every exchange, and at the end of every run) the fix
   MR_CONTACT_HISTORY, created by this style, copies the slots of touching pairs onto
   both atoms of each pair as (partner tag, displacement) lists; with newton on the lists
   of ghost atoms are summed onto their owners by a variable-size reverse communication.
   The lists travel with their atoms through Comm::exchange (pack/unpack_exchange) and
   atom sorting (copy_arrays); after the new neighbour list is built the slots are
   refilled from them by partner tag. This is the mechanism of LAMMPS's own fix
   NEIGH_HISTORY for pair granular; it is re-implemented here because the wheel ships
   no GRANULAR headers to build against. On one rank the pair loop, its arithmetic and
   its order are those of the single-rank store it replaces, so results do not change.

   compute mr/contacts reads the contacts of the last force evaluation from this style
   (extract "mr/contact:source": contact_records, built from the slots when read), so every contact is counted once over all ranks with
   exactly the tangential force the rank that computed it applied.
   The style is registered by mrlammps::register_contact(), called from
   lammpsplugin_init() in mrlammps_plugin.cpp. */

#include "mrlammps_plugin.h"
#include "mr_threads.h"
#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "lammps.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

#include <array>
#include <cmath>
#include <cstring>
#include <mpi.h>
#include <vector>

// The wheel ships no neigh_request.h: the one member function used here, by its exported
// symbol (LAMMPS_NS::NeighRequest::set_cutoff(double) in liblammps).
namespace LAMMPS_NS {
class NeighRequest {
 public:
  void set_cutoff(double);
};
}    // namespace LAMMPS_NS

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

constexpr const char *HISTORY_FIX_ID = "MR_CONTACT_HISTORY";
constexpr const char *HISTORY_FIX_STYLE = "mr/contact/history";

// per neighbour slot: tangential displacement in the frame of the list's atom i (3),
// the tangential force on i of the last evaluation (3)
constexpr int SLOT = 6;

struct Partner {
  tagint tag;      // the other atom
  double hist[3];  // tangential displacement of this atom relative to the other
};

inline double dot3(const double *a, const double *b)
{
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline double len3(const double *a)
{
  return sqrt(dot3(a, a));
}
inline void cross3(const double *a, const double *b, double *c)
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

class FixMrContactHistory;

class PairMrContact : public Pair, public mrlammps::ContactSource {
 public:
  // --- the contact list: the pairs of LAMMPS's list (which may reach much further, e.g. a copy
  // of pair mr/dipole's 4 d list) that can touch before the next build, r < r_i + r_j + skin,
  // trimmed by the history fix after every build; and its per-neighbour slots (both valid
  // between two post_neighbor calls of the history fix)
  std::vector<int> sneigh;         // the contact list's j (atom indices), by i from first[i]
  std::vector<bigint> first;       // by local atom index: first slot of i (-1: not in the list)
  std::vector<int> count;          // by local atom index: its contact-list neighbours
  bigint slots_lastcall = -1;      // neighbor->lastcall (the step of its build) when the contact list was made
  std::vector<double> slotval;     // SLOT doubles per slot
  std::vector<char> touch;         // 1: the pair touched at the last evaluation
  int slots_valid = 0;
  int slots_inum = -1;
  // --- contacts of the last force evaluation (compute mr/contacts, contact_records)
  std::vector<mrlammps::ContactRecord> records;
  bigint records_step = -1;      // the step of the last force evaluation
  bigint records_filled = -1;    // the step `records` were built for
  // --- OpenMP threads (mr_threads.h)
  std::vector<int> ranges;
  std::vector<std::array<double, 6>> acc;
  mrlammps::ThreadBuffers buffers[2];    // forces, torques

  FixMrContactHistory *fix_history = nullptr;

  PairMrContact(LAMMPS *lmp) : Pair(lmp)
  {
    single_enable = 1;
    no_virial_fdotr_compute = 1;
    finitecutflag = 1;
    restartinfo = 0;
    writedata = 0;
    single_extra = 4;
    svector = new double[4];
    kn = kt = mu = fcap = nullptr;
    perstep = kcapped = nullptr;
    maxrad = 0.0;
  }

  ~PairMrContact() override;

  void compute(int eflag, int vflag) override
  {
    ev_init(eflag, vflag);
    const int inum = list->inum;
    const int *ilist = list->ilist;

    if (!slots_valid || inum != slots_inum || slots_lastcall != neighbor->lastcall)
      error->one(FLERR, "Pair mr/contact: contact history slots do not match the neighbour list "
                        "(fix {} missing or not called after the last list build)", HISTORY_FIX_ID);
    for (int ii = 0; ii < inum; ii++)
      if (first[ilist[ii]] < 0)
        error->one(FLERR, "Pair mr/contact: atom {} has no contact history slots", atom->tag[ilist[ii]]);
    const int *numneigh = count.data();
    // compute mr/contacts reads this evaluation's contacts from the slots (contact_records)
    records_step = update->ntimestep;
    records_filled = -1;

    double **f = atom->f;
    double **torque = atom->torque;
    const int nall = atom->nlocal + atom->nghost;
    const int peratom = vflag_atom || eflag_atom;
    const int nthreads = mrlammps::pair_thread_count(comm->nthreads, inum, peratom);
    mrlammps::balanced_ranges(ilist, numneigh, inum, nthreads, ranges);
    if ((int) acc.size() < nthreads) acc.resize(nthreads);
    for (int t = 0; t < nthreads; t++)
      for (int p = 0; p < 6; p++) acc[t][p] = 0.0;

    if (peratom) {
      contact_loop<1>(0, inum, f, torque, acc[0].data());
    } else if (nthreads == 1) {
      contact_loop<0>(0, inum, f, torque, acc[0].data());
    } else {
      double **const dest[2] = {f, torque};
      mrlammps::threaded_pair_loop<2>(nthreads, ranges, nall, dest, buffers,
                                      [&](int t, int from, int to, double ***rows) {
                                        contact_loop<0>(from, to, rows[0], rows[1], acc[t].data());
                                      });
    }
    if (!peratom && vflag_global)
      for (int t = 0; t < nthreads; t++)
        for (int p = 0; p < 6; p++) virial[p] += acc[t][p];
  }

  /* The contacts of the list's i-range [iifrom, iito): forces and torques into f and tq
     (rows of 3 over owned + ghost atoms; the atom arrays or a thread's buffers), the
     global virial into v (PERATOM: through ev_tally_xyz, global and per-atom). */
  template <int PERATOM>
  void contact_loop(int iifrom, int iito, double **f, double **tq, double *v)
  {
    const int history_update = update->setupflag == 0;
    const double dt = update->dt;
    double **x = atom->x;
    double **vel = atom->v;
    double **omega = atom->omega;
    const double *radius = atom->radius;
    const int *type = atom->type;
    const int nlocal = atom->nlocal;
    const int newton_pair = force->newton_pair;
    const int vglobal = vflag_global;
    const int *ilist = list->ilist;

    for (int ii = iifrom; ii < iito; ii++) {
      const int i = ilist[ii];
      const int itype = type[i];
      const double radi = radius[i];
      const double xi0 = x[i][0], xi1 = x[i][1], xi2 = x[i][2];
      const int *jlist = &sneigh[first[i]];
      const int jnum = count[i];
      double *ivals = &slotval[SLOT * first[i]];
      char *itouch = &touch[first[i]];

      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        const double radsum = radi + radius[j];
        double dx[3] = {xi0 - x[j][0], xi1 - x[j][1], xi2 - x[j][2]};
        const double rsq = dot3(dx, dx);
        double *hist = &ivals[SLOT * jj];
        if (rsq >= radsum * radsum) {
          // no contact: its history is dropped, as pair granular zeroes it
          if (itouch[jj]) {
            itouch[jj] = 0;
            for (int k = 0; k < SLOT; k++) hist[k] = 0.0;
          }
          continue;
        }
        itouch[jj] = 1;

        double forces[3], fs[3], torquesi[3], torquesj[3];
        const double r = sqrt(rsq);
        int capped = 0;
        contact(itype, type[j], dx, r, radi, radius[j], vel[i], vel[j], omega[i], omega[j], dt,
                history_update, hist, fs, forces, torquesi, torquesj, capped);
        hist[3] = fs[0];
        hist[4] = fs[1];
        hist[5] = fs[2];

        f[i][0] += forces[0];
        f[i][1] += forces[1];
        f[i][2] += forces[2];
        tq[i][0] += torquesi[0];
        tq[i][1] += torquesi[1];
        tq[i][2] += torquesi[2];
        if (newton_pair || j < nlocal) {
          f[j][0] -= forces[0];
          f[j][1] -= forces[1];
          f[j][2] -= forces[2];
          tq[j][0] += torquesj[0];
          tq[j][1] += torquesj[1];
          tq[j][2] += torquesj[2];
        }
        if (PERATOM) {
          ev_tally_xyz(i, j, nlocal, newton_pair, 0.0, 0.0, forces[0], forces[1], forces[2],
                       dx[0], dx[1], dx[2]);
        } else if (vglobal) {
          // ev_tally_xyz's global virial, inline
          const double w = newton_pair ? 1.0 : 0.5 * (1 + (j < nlocal));
          v[0] += w * dx[0] * forces[0];
          v[1] += w * dx[1] * forces[1];
          v[2] += w * dx[2] * forces[2];
          v[3] += w * dx[0] * forces[1];
          v[4] += w * dx[0] * forces[2];
          v[5] += w * dx[1] * forces[2];
        }
      }
    }
  }

  /* compute mr/contacts: the contacts of the last force evaluation (step `step`), in the
     order the pair loop visits them, built from the neighbour slots on first request (the
     positions have not changed since: the compute is read after the step's forces). */
  const std::vector<mrlammps::ContactRecord> &contact_records(bigint &step) override
  {
    step = records_step;
    if (records_filled == records_step) return records;
    records.clear();
    if (slots_valid && list) {
      double **x = atom->x;
      const double *radius = atom->radius;
      const int *type = atom->type;
      for (int ii = 0; ii < list->inum; ii++) {
        const int i = list->ilist[ii];
        if (first[i] < 0) continue;
        const int *jlist = &sneigh[first[i]];
        const int jnum = count[i];
        const double *ivals = &slotval[SLOT * first[i]];
        const char *itouch = &touch[first[i]];
        for (int jj = 0; jj < jnum; jj++) {
          if (!itouch[jj]) continue;
          const int j = jlist[jj] & NEIGHMASK;
          mrlammps::ContactRecord rec;
          rec.i = i;
          rec.j = j;
          for (int k = 0; k < 3; k++) {
            rec.del[k] = x[i][k] - x[j][k];
            rec.ft[k] = ivals[SLOT * jj + 3 + k];
          }
          rec.r = sqrt(dot3(rec.del, rec.del));
          const double radsum = radius[i] + radius[j];
          rec.overlap = radsum - rec.r;
          int clipped = 0;
          normal_force(type[i], type[j], rec.overlap, radius[i] * radius[j] / radsum, nullptr, &clipped);
          rec.capped = clipped;
          records.push_back(rec);
        }
      }
    }
    records_filled = records_step;
    return records;
  }

  void settings(int narg, char **) override
  {
    if (narg != 0) error->all(FLERR, "Illegal pair_style mr/contact command: no arguments");
  }

  void coeff(int narg, char **arg) override
  {
    if (narg != 7 && !(narg == 9 && strcmp(arg[7], "mindlin") == 0))
      error->all(FLERR, "Incorrect args for pair coefficients: pair_coeff I J KN KT MU FCAP "
                        "accumulated|per-step [mindlin uncapped|capped]");
    if (!allocated) allocate();
    int ilo, ihi, jlo, jhi;
    utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
    utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
    const double kn_one = utils::numeric(FLERR, arg[2], false, lmp);
    const double kt_one = utils::numeric(FLERR, arg[3], false, lmp);
    const double mu_one = utils::numeric(FLERR, arg[4], false, lmp);
    const double fcap_one = utils::numeric(FLERR, arg[5], false, lmp);
    int perstep_one;
    if (strcmp(arg[6], "accumulated") == 0)
      perstep_one = 0;
    else if (strcmp(arg[6], "per-step") == 0)
      perstep_one = 1;
    else
      error->all(FLERR, "Pair mr/contact: SPRING must be 'accumulated' or 'per-step' (got '{}')",
                 arg[6]);
    int kcapped_one = 0;
    if (narg == 9) {
      if (strcmp(arg[8], "capped") == 0)
        kcapped_one = 1;
      else if (strcmp(arg[8], "uncapped") != 0)
        error->all(FLERR, "Pair mr/contact: mindlin must be 'uncapped' or 'capped' (got '{}')",
                   arg[8]);
    }
    if (!(kn_one > 0.0) || kt_one < 0.0 || mu_one < 0.0 || fcap_one < 0.0)
      error->all(FLERR, "Pair mr/contact: need KN > 0, KT >= 0, MU >= 0, FCAP >= 0");
    if (mu_one > 0.0 && !(kt_one > 0.0))
      error->all(FLERR, "Pair mr/contact: MU > 0 needs KT > 0");
    if (kcapped_one && !(fcap_one > 0.0))
      error->all(FLERR, "Pair mr/contact: 'mindlin capped' needs a cap, FCAP > 0");
    int count_set = 0;
    for (int i = ilo; i <= ihi; i++)
      for (int j = MAX(jlo, i); j <= jhi; j++) {
        kn[i][j] = kn_one;
        kt[i][j] = kt_one;
        mu[i][j] = mu_one;
        fcap[i][j] = fcap_one;
        perstep[i][j] = perstep_one;
        kcapped[i][j] = kcapped_one;
        setflag[i][j] = 1;
        count_set++;
      }
    if (count_set == 0) error->all(FLERR, "Incorrect args for pair coefficients");
  }

  void init_style() override;

  double init_one(int i, int j) override
  {
    if (setflag[i][j] == 0)
      error->all(FLERR, "Pair mr/contact: no pair_coeff for types {} {} (no mixing)", i, j);
    kn[j][i] = kn[i][j];
    kt[j][i] = kt[i][j];
    mu[j][i] = mu[i][j];
    fcap[j][i] = fcap[i][j];
    perstep[j][i] = perstep[i][j];
    kcapped[j][i] = kcapped[i][j];
    // contacts only: the largest sum of radii (as pair granular without a cutoff)
    return maxrad > 0.0 ? 2.0 * maxrad : 1.0;
  }

  /* Normal force / r (fforce * del = normal force on i) and, in svector, the
     tangential force on atom i of the last force evaluation, as pair granular's
     single() returns them. The pair is looked up by tag in the neighbour slots of i,
     else (the list holds it the other way round) in those of j's owner, sign reversed.
     A contact computed on another rank (newton on, a ghost pair) is not found here and
     gives no tangential force: compute pair/local is exact on one rank only; compute
     mr/contacts reads the records instead, exact on any number of ranks. */
  double single(int i, int j, int itype, int jtype, double rsq, double, double,
                double &fforce) override
  {
    for (int k = 0; k < 4; k++) svector[k] = 0.0;
    fforce = 0.0;
    const double radsum = atom->radius[i] + atom->radius[j];
    if (rsq >= radsum * radsum) return 0.0;
    const double r = sqrt(rsq);
    const double reff = atom->radius[i] * atom->radius[j] / radsum;
    fforce = normal_force(itype, jtype, radsum - r, reff) / r;
    const tagint *tag = atom->tag;
    const double *fs = find_slot(i, tag[j], 1.0);
    double sgn = 1.0;
    if (!fs) {
      fs = find_slot(atom->map(tag[j]), tag[i], -1.0);
      sgn = -1.0;
    }
    if (fs) {
      for (int k = 0; k < 3; k++) svector[k] = sgn * fs[3 + k];
      svector[3] = len3(svector);
    }
    return 0.0;
  }

  void *extract(const char *str, int &dim) override
  {
    dim = 0;
    if (strcmp(str, "mr/contact:source") == 0)
      return (void *) static_cast<mrlammps::ContactSource *>(this);
    return nullptr;
  }

  double memory_usage() override
  {
    return Pair::memory_usage() + (double) slotval.size() * sizeof(double) +
        (double) touch.size() + (double) records.capacity() * sizeof(mrlammps::ContactRecord);
  }

 private:
  double **kn, **kt, **mu, **fcap;
  int **perstep, **kcapped;
  double maxrad;

  // the slot of the touching pair (a, partner tag) in a's neighbour slots, or nullptr
  const double *find_slot(int a, tagint partner, double) const
  {
    if (a < 0 || a >= atom->nlocal || !slots_valid || a >= (int) first.size() || first[a] < 0)
      return nullptr;
    const int *jlist = &sneigh[first[a]];
    const int jnum = count[a];
    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      if (atom->tag[j] == partner && touch[first[a] + jj]) return &slotval[SLOT * (first[a] + jj)];
    }
    return nullptr;
  }

  // |F_n| of the Hertz law and whether the cap clipped it
  double normal_force(int itype, int jtype, double delta, double reff, double *hertz = nullptr,
                      int *clipped = nullptr) const
  {
    // LAMMPS hertz: k * contact_radius * delta, contact_radius = sqrt(delta R_eff)
    const double contact_radius = sqrt(delta * reff);
    double fn = kn[itype][jtype] * contact_radius * delta;
    if (hertz) *hertz = fn;
    if (fcap[itype][jtype] > 0.0 && fn > fcap[itype][jtype]) {
      fn = fcap[itype][jtype];
      if (clipped) *clipped = 1;
    }
    return fn;
  }

  /* One contact, in pair granular's order of operations (GranularModel::calculate_forces
     with hertz, no damping, and GranSubModTangentialMindlin::calculate_forces).
     dx = x_i - x_j; hist = tangential displacement in the frame of atom i (updated);
     out: fs tangential force on i, forces total force on i, torques on i and j, and
     whether the cap clipped the normal force. */
  void contact(int itype, int jtype, const double *dx, double r, double radi, double radj,
               const double *vi, const double *vj, const double *omegai, const double *omegaj,
               double dt, int history_update, double *hist, double *fs, double *forces,
               double *torquesi, double *torquesj, int &capped) const
  {
    const double radsum = radi + radj;
    const double reff = radi * radj / radsum;
    const double rinv = 1.0 / r;
    const double delta = radsum - r;
    const double nx[3] = {dx[0] * rinv, dx[1] * rinv, dx[2] * rinv};

    // relative velocity of the contact point: translation, then rotation
    const double vr[3] = {vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]};
    const double vnnr = dot3(vr, nx);
    const double vt[3] = {vr[0] - vnnr * nx[0], vr[1] - vnnr * nx[1], vr[2] - vnnr * nx[2]};
    const double wr[3] = {radi * omegai[0] + radj * omegaj[0], radi * omegai[1] + radj * omegaj[1],
                          radi * omegai[2] + radj * omegaj[2]};
    double temp[3];
    cross3(wr, nx, temp);
    const double vtr[3] = {vt[0] - temp[0], vt[1] - temp[1], vt[2] - temp[2]};

    const double contact_radius = sqrt(delta * reff);
    double fhertz;
    const double fntot = normal_force(itype, jtype, delta, reff, &fhertz, &capped);
    const double fscrit = fabs(fntot) * mu[itype][jtype];
    double k_scaled = kt[itype][jtype] * contact_radius;
    // capped Mindlin stiffness: k_t = (2/7) |F_n| / delta with the capped F_n, i.e. the
    // Hertz-derived KT a scaled by F_cap / F_hertz above the cap (zero-force contacts: none)
    if (capped && kcapped[itype][jtype]) k_scaled *= fntot / fhertz;

    if (mu[itype][jtype] == 0.0) {
      fs[0] = fs[1] = fs[2] = 0.0;
      hist[0] = hist[1] = hist[2] = 0.0;
    } else if (perstep[itype][jtype]) {
      // the paper's literal reading: the spring acts on this step's increment only
      for (int k = 0; k < 3; k++) fs[k] = -k_scaled * dt * vtr[k];
      const double magfs = len3(fs);
      if (magfs > fscrit) {
        const double s = fscrit / magfs;
        for (int k = 0; k < 3; k++) fs[k] *= s;
      }
      hist[0] = hist[1] = hist[2] = 0.0;
    } else {
      const double EPSILON = 1e-10;
      if (history_update) {
        // keep the displacement in the contact plane, preserving its magnitude
        const double rsht = dot3(hist, nx);
        if (fabs(rsht) * k_scaled > EPSILON * fscrit) {
          const double shrmag = len3(hist);
          for (int k = 0; k < 3; k++) hist[k] -= rsht * nx[k];
          const double prjmag = len3(hist);
          const double s = prjmag > 0 ? shrmag / prjmag : 0.0;
          for (int k = 0; k < 3; k++) hist[k] *= s;
        }
        for (int k = 0; k < 3; k++) hist[k] += dt * vtr[k];
      }
      for (int k = 0; k < 3; k++) fs[k] = -k_scaled * hist[k];
      const double magfs = len3(fs);
      if (magfs > fscrit) {
        if (len3(hist) != 0.0) {
          const double s = fscrit / magfs;
          for (int k = 0; k < 3; k++) {
            fs[k] *= s;
            hist[k] = -fs[k] / k_scaled;
          }
        } else {
          fs[0] = fs[1] = fs[2] = 0.0;
        }
      }
    }

    for (int k = 0; k < 3; k++) forces[k] = fntot * nx[k] + fs[k];
    double t[3];
    cross3(nx, fs, t);
    const double li = radi - 0.5 * delta, lj = radj - 0.5 * delta;
    for (int k = 0; k < 3; k++) {
      torquesi[k] = -t[k] * li;
      torquesj[k] = -t[k] * lj;
    }
  }

  void allocate()
  {
    allocated = 1;
    const int np1 = atom->ntypes + 1;
    memory->create(setflag, np1, np1, "pair:setflag");
    for (int i = 1; i < np1; i++)
      for (int j = i; j < np1; j++) setflag[i][j] = 0;
    memory->create(cutsq, np1, np1, "pair:cutsq");
    memory->create(kn, np1, np1, "pair:kn");
    memory->create(kt, np1, np1, "pair:kt");
    memory->create(mu, np1, np1, "pair:mu");
    memory->create(fcap, np1, np1, "pair:fcap");
    memory->create(perstep, np1, np1, "pair:perstep");
    memory->create(kcapped, np1, np1, "pair:kcapped");
  }

  friend class FixMrContactHistory;
};

/* ======================================================================
   fix MR_CONTACT_HISTORY all mr/contact/history  (created by pair mr/contact)

   Per-atom lists of (partner tag, tangential displacement) of touching pairs, filled
   from the pair's neighbour slots before atoms move between ranks or are reordered,
   carried by the atoms, and turned back into slots after the next list build.
   ====================================================================== */

class FixMrContactHistory : public Fix {
 public:
  PairMrContact *pair = nullptr;

  FixMrContactHistory(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg != 3) error->all(FLERR, "Illegal fix {} command (created by pair mr/contact)", HISTORY_FIX_STYLE);
    create_attribute = 1;    // atoms created later start without partners (set_arrays)
    maxexchange_dynamic = 1;    // the exchange size follows the largest partner count
    maxexchange = 1;
    newton = force->newton_pair;
    // the partners go into restart files (write_restart) and come back when this fix is
    // created again with the same ID after read_restart (Modify::add_fix -> unpack_restart):
    // a continued run keeps its springs (mrlammps continue)
    restart_peratom = 1;
    grow_arrays(atom->nmax);
    atom->add_callback(Atom::GROW);
    atom->add_callback(Atom::RESTART);
  }

  ~FixMrContactHistory() override
  {
    if (copymode) return;
    atom->delete_callback(id, Atom::GROW);
    atom->delete_callback(id, Atom::RESTART);
  }

  // restart: [size] [n] then n x (partner tag, 3 displacements), as pack_exchange after size
  int pack_restart(int i, double *buf) override
  {
    const int m = 1 + pack_exchange(i, &buf[1]);
    buf[0] = (double) m;
    return m;
  }

  void unpack_restart(int nlocal, int nth) override
  {
    double **extra = atom->extra;
    int m = 0;
    for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);    // other fixes' values first
    unpack_exchange(nlocal, &extra[nlocal][m + 1]);
  }

  int size_restart(int nlocal) override { return 2 + 4 * (int) partners[nlocal].size(); }

  int maxsize_restart() override
  {
    int most = 0, most_all = 0;
    for (int i = 0; i < atom->nlocal; i++) most = MAX(most, (int) partners[i].size());
    MPI_Allreduce(&most, &most_all, 1, MPI_INT, MPI_MAX, world);
    return 2 + 4 * most_all;
  }

  int setmask() override
  {
    return PRE_EXCHANGE | POST_NEIGHBOR | MIN_PRE_EXCHANGE | MIN_POST_NEIGHBOR;
  }

  void init() override
  {
    if (atom->tag_enable == 0) error->all(FLERR, "Pair mr/contact history requires atom IDs");
    if (force->newton_pair != newton)
      error->all(FLERR, "Pair mr/contact history: the newton setting changed since it was created");
  }

  void setup_post_neighbor() override { post_neighbor(); }
  void min_post_neighbor() override { post_neighbor(); }
  void min_pre_exchange() override { pre_exchange(); }
  // the slots may be out of date at the next run's setup (atoms added, moved between
  // ranks): keep their content on the atoms, as fix NEIGH_HISTORY does
  void post_run() override { pre_exchange(); }

  /* Slots -> per-atom lists. With newton on a pair with a ghost atom is computed on one
     rank only, so its displacement is put on the ghost too and summed onto the owner:
     whichever rank computes the pair after the atoms have moved finds it. With newton off
     both ranks computed the pair and keep their own copy on their owned atom. */
  void pre_exchange() override
  {
    if (!pair || !pair->slots_valid) return;
    const tagint *tag = atom->tag;
    NeighList *list = pair->list;
    const int inum = list->inum;
    const int *ilist = list->ilist;

    for (int i = 0; i < nall_neigh; i++) partners[i].clear();
    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const int *jlist = &pair->sneigh[pair->first[i]];
      const int jnum = pair->count[i];
      const double *ivals = &pair->slotval[SLOT * pair->first[i]];
      const char *itouch = &pair->touch[pair->first[i]];
      for (int jj = 0; jj < jnum; jj++) {
        if (!itouch[jj]) continue;
        const int j = jlist[jj] & NEIGHMASK;
        const double *h = &ivals[SLOT * jj];
        partners[i].push_back(Partner{tag[j], {h[0], h[1], h[2]}});
        if (newton || j < nlocal_neigh) partners[j].push_back(Partner{tag[i], {-h[0], -h[1], -h[2]}});
      }
    }
    if (newton) comm->reverse_comm_variable(this);

    int maxpartner = 0;
    for (int i = 0; i < nlocal_neigh; i++) maxpartner = MAX(maxpartner, (int) partners[i].size());
    maxexchange = 4 * maxpartner + 1;
    // atoms added since the list was built (none in mrlammps) have no partners
    for (int i = nlocal_neigh; i < atom->nlocal; i++) partners[i].clear();
  }

  /* Per-atom lists -> slots of the list just built (zero for pairs not touching before). */
  void post_neighbor() override
  {
    if (!pair) return;
    const tagint *tag = atom->tag;
    NeighList *list = pair->list;
    const int nlocal = atom->nlocal;
    nlocal_neigh = nlocal;
    nall_neigh = nlocal + atom->nghost;
    const int inum = list->inum;
    const int *ilist = list->ilist;
    const int *numneigh = list->numneigh;
    int **firstneigh = list->firstneigh;

    // the contact list: pairs closer than r_i + r_j + skin (any pair that touches before the
    // next build: each atom moves less than skin / 2 until then)
    double **x = atom->x;
    const double *radius = atom->radius;
    const double skin = neighbor->skin;
    pair->first.assign(nlocal, -1);
    pair->count.assign(nlocal, 0);
    pair->sneigh.clear();
    bigint total = 0;
    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const int *jfull = firstneigh[i];
      const int jfullnum = numneigh[i];
      pair->first[i] = total;
      for (int jj = 0; jj < jfullnum; jj++) {
        const int jraw = jfull[jj];
        const int j = jraw & NEIGHMASK;
        const double dx = x[i][0] - x[j][0], dy = x[i][1] - x[j][1], dz = x[i][2] - x[j][2];
        const double reach = radius[i] + radius[j] + skin;
        if (dx * dx + dy * dy + dz * dz < reach * reach) pair->sneigh.push_back(jraw);
      }
      pair->count[i] = (int) (pair->sneigh.size() - total);
      total = pair->sneigh.size();
    }
    pair->slots_lastcall = neighbor->lastcall;
    pair->slotval.assign(SLOT * total, 0.0);
    pair->touch.assign(total, 0);
    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const std::vector<Partner> &mine = partners[i];
      if (mine.empty()) continue;
      const int *jlist = &pair->sneigh[pair->first[i]];
      const int jnum = pair->count[i];
      double *ivals = &pair->slotval[SLOT * pair->first[i]];
      char *itouch = &pair->touch[pair->first[i]];
      for (int jj = 0; jj < jnum; jj++) {
        const tagint jtag = tag[jlist[jj] & NEIGHMASK];
        for (const Partner &p : mine)
          if (p.tag == jtag) {
            for (int k = 0; k < 3; k++) ivals[SLOT * jj + k] = p.hist[k];
            itouch[jj] = 1;
            break;
          }
      }
    }
    pair->slots_inum = inum;
    pair->slots_valid = 1;
  }

  void grow_arrays(int nmax) override { partners.resize(nmax); }
  void copy_arrays(int i, int j, int) override { partners[j] = partners[i]; }
  void set_arrays(int i) override { partners[i].clear(); }

  int pack_exchange(int i, double *buf) override
  {
    int m = 0;
    buf[m++] = (double) partners[i].size();
    for (const Partner &p : partners[i]) {
      buf[m++] = ubuf(p.tag).d;
      buf[m++] = p.hist[0];
      buf[m++] = p.hist[1];
      buf[m++] = p.hist[2];
    }
    return m;
  }

  int unpack_exchange(int nlocal, double *buf) override
  {
    int m = 0;
    const int n = (int) buf[m++];
    partners[nlocal].clear();
    for (int k = 0; k < n; k++) {
      Partner p;
      p.tag = (tagint) ubuf(buf[m++]).i;
      p.hist[0] = buf[m++];
      p.hist[1] = buf[m++];
      p.hist[2] = buf[m++];
      partners[nlocal].push_back(p);
    }
    return m;
  }

  // Comm::reverse_comm_variable: ghost lists appended to their owners' (newton on)
  int pack_reverse_comm_size(int n, int first) override
  {
    int m = 0;
    for (int i = first; i < first + n; i++) m += 1 + 4 * (int) partners[i].size();
    return m;
  }

  int pack_reverse_comm(int n, int first, double *buf) override
  {
    int m = 0;
    for (int i = first; i < first + n; i++) m += pack_exchange(i, &buf[m]);
    return m;
  }

  void unpack_reverse_comm(int n, int *list, double *buf) override
  {
    int m = 0;
    for (int k = 0; k < n; k++) {
      std::vector<Partner> &dest = partners[list[k]];
      const int np = (int) buf[m++];
      for (int q = 0; q < np; q++) {
        Partner p;
        p.tag = (tagint) ubuf(buf[m++]).i;
        p.hist[0] = buf[m++];
        p.hist[1] = buf[m++];
        p.hist[2] = buf[m++];
        dest.push_back(p);
      }
    }
  }

  double memory_usage() override
  {
    double bytes = (double) partners.capacity() * sizeof(std::vector<Partner>);
    for (const auto &p : partners) bytes += (double) p.capacity() * sizeof(Partner);
    return bytes;
  }

 private:
  std::vector<std::vector<Partner>> partners;    // by atom index (owned, and ghosts in pre_exchange)
  int newton = 1;
  int nlocal_neigh = 0, nall_neigh = 0;    // atom counts when the slots were built
};

PairMrContact::~PairMrContact()
{
  delete[] svector;
  svector = nullptr;
  // the history fix goes with its pair (as pair granular deletes fix NEIGH_HISTORY);
  // Modify is still alive here (LAMMPS deletes force before modify)
  if (fix_history && modify && modify->get_fix_by_id(HISTORY_FIX_ID)) {
    fix_history->pair = nullptr;
    modify->delete_fix(HISTORY_FIX_ID);
  }
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(kn);
    memory->destroy(kt);
    memory->destroy(mu);
    memory->destroy(fcap);
    memory->destroy(perstep);
    memory->destroy(kcapped);
  }
}

void PairMrContact::init_style()
{
  if (!atom->radius_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Pair mr/contact requires atom attributes radius, omega, torque");
  if (comm->ghost_velocity == 0)
    error->all(FLERR, "Pair mr/contact requires ghost atoms store velocity (comm_modify vel yes)");
  if (atom->map_style == Atom::MAP_NONE)
    error->all(FLERR, "Pair mr/contact requires an atom map (atom_modify map array)");
  double onerad = 0.0;
  for (int i = 0; i < atom->nlocal; i++) onerad = MAX(onerad, atom->radius[i]);
  MPI_Allreduce(&onerad, &maxrad, 1, MPI_DOUBLE, MPI_MAX, world);
  // A plain half list to the largest contact distance 2 maxrad (+ skin), no second binning for
  // a size list. This LAMMPS (2025.7.22) drops the custom cut-off of the shortest trimmed list
  // of a hybrid pair, so beside van der Waals' 1.5 d table the request gets a copy of pair
  // mr/dipole's 4 d list (the log's "copy from (1)"): the history fix trims it to the touching
  // candidates after every build (the slots above), and the pair loop walks those only. Forcing
  // LAMMPS's own trim (a second, shorter occasional request absorbs the loss) was measured at
  // 0.99-1.00x (bench/README.md): not done. Without atoms yet: the size list.
  if (maxrad > 0.0)
    neighbor->add_request(this)->set_cutoff(2.0 * maxrad);
  else
    neighbor->add_request(this, NeighConst::REQ_SIZE);

  // the history fix: created once, before the first run (init_style runs before
  // Modify::init, so it is set up with the others)
  if (!fix_history) {
    Fix *existing = modify->get_fix_by_id(HISTORY_FIX_ID);
    if (existing) error->all(FLERR, "Pair mr/contact: fix ID {} is reserved", HISTORY_FIX_ID);
    fix_history = dynamic_cast<FixMrContactHistory *>(
        modify->add_fix(std::string(HISTORY_FIX_ID) + " all " + HISTORY_FIX_STYLE));
    if (!fix_history) error->all(FLERR, "Pair mr/contact: could not create its history fix");
    fix_history->pair = this;
  }
}

Pair *contact_creator(LAMMPS *lmp)
{
  return new PairMrContact(lmp);
}

Fix *history_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new FixMrContactHistory(lmp, narg, arg);
}

}    // namespace

void mrlammps::register_contact(void *lmp, void *handle, void *regfunc, const char *version)
{
  mrlammps::register_style(lmp, handle, regfunc, version, "pair", "mr/contact",
                           "mrlammps pair mr/contact (Hertz with cap, accumulated or per-step Mindlin spring)",
                           (lammpsplugin_factory1 *) &contact_creator, nullptr);
  mrlammps::register_style(lmp, handle, regfunc, version, "fix", HISTORY_FIX_STYLE,
                           "mrlammps fix mr/contact/history (contact history of pair mr/contact across ranks)",
                           nullptr, (lammpsplugin_factory2 *) &history_creator);
}
