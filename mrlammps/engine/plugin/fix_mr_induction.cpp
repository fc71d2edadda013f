/* mrlammps fix mr/induction: mutual induction solved inside the run, on any number of
   MPI ranks (docs/model.md, "Magnetization laws"; field.mutual_induction).

     fix ID group mr/induction EVERY TOL CUTOFF HX HY HZ TABLE [inner F] [anderson M] [maxiter N]
                 [accept A] [accept_drift F] [keep yes]
       EVERY   refresh the moments on steps with step % EVERY == 0 (and at the first setup)
       TOL     stop when max_i |p_new - p_old| <= TOL p_scale, p_scale = |p|(|h0|)
       CUTOFF  the dipole cut-off (reduced lengths), as pair mr/dipole's
       HX HY HZ  the external field h0 in the reduced field unit (below)
       TABLE   file of the magnetization law |p|(|h|): a line "N n HMAX hmax" and n lines
               "|p| d|p|/dh" at h = k hmax / (n - 1), k = 0..n-1 (cubic Hermite between them,
               mrlammps.model.induction.law_table; |h| > hmax takes the last value, counted)
       inner F with the normal-force cap: pairs closer than F (r_i + r_j) see each other's
               field at F (r_i + r_j), as pair mr/dipole's forces (inner F)
       anderson M  depth of the Anderson acceleration of the iteration (default 5; 0: the plain
               iteration of solve_moments, step for step)
       maxiter N  (default 2000; with Anderson, a refresh not at TOL after N iterations goes on
               with N plain under-relaxed ones from there before it counts as stalled)
       accept A  a refresh that has not reached TOL in N iterations but whose last relative change
               is at most A is taken (the last targets, as a converged one), counted and its change
               kept (vector entries 9-10); above A the run stops. Default 0: every stall stops.
       accept_drift F  a stalled warm refresh is also taken when its last change is at most F
               times its first one (how far the moments had drifted since the last refresh: the
               error the steps before it ran with). Default 0. Not for the first solve of a run.
       keep yes  the atoms' moments (from a restart file) are already solved for this step:
               no solve at the first setup (a continued run, mrlammps continue)

   Units: moments p in the deck's reduced dipole units (p^2 = mu0 m^2 / (4 pi F_u d^4)),
   lengths in d; the reduced field h = H 4 pi d^3 / s with s = m / p, so that the field of
   the neighbours is h_i = h0 + sum_j (3 (p_j.n) n - p_j) / r^3. Each moment follows its
   local field, p_i = |p|(|h_i|) h_i / |h_i|, solved by the fixed-point iteration of
   mrlammps.model.induction.solve_moments (its stopping rule and answer; its very steps with
   anderson 0, else accelerated; warm-started from the current moments), with
   the moments of ghost atoms forwarded after every iteration and a half occasional
   neighbour list (the ghosts' field shares summed onto their owners), so that every rank iterates on its own atoms and the answer does not
   depend on the number of ranks beyond the summation order. The refresh happens in
   pre_force, after the step's communication and before the forces: pair mr/dipole is told
   to evaluate afresh (its reused forces of the old moments are dropped) and sees the
   ghosts' new moments. Without chunking the run at every refresh the moments follow the
   positions at the cost of a few dipole-field sums per refresh.

   Global vector of 10: iterations of the last refresh, its last relative change, number of
   refreshes, iterations in all, field values beyond the table (clamped), wall seconds in
   all refreshes, of which building the neighbour list and the pairs' geometry, the mean relative change of the
   first iteration of the refreshes after the first (how far the moments drift between two),
   the refreshes taken stalled (accept A) and the largest last change among them. Registered by mrlammps::register_induction(). */

#include "mrlammps_plugin.h"
#include "mr_threads.h"
#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "lammps.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <mpi.h>
#include <string>
#include <utility>
#include <vector>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

class FixMrInduction : public Fix {
 public:
  FixMrInduction(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    const char *usage = "Illegal fix mr/induction command: expected 'fix ID group mr/induction EVERY TOL "
                        "CUTOFF HX HY HZ TABLE [inner F] [anderson M] [maxiter N] [accept A] [accept_drift F] [keep yes|no]'";
    if (narg < 10 || (narg - 10) % 2 != 0) error->all(FLERR, usage);
    if (!atom->mu_flag) error->all(FLERR, "Fix mr/induction requires atom attribute mu (dipole)");
    if (!atom->radius_flag) error->all(FLERR, "Fix mr/induction requires atom attribute radius");
    every = utils::inumeric(FLERR, arg[3], false, lmp);
    tol = utils::numeric(FLERR, arg[4], false, lmp);
    cutoff = utils::numeric(FLERR, arg[5], false, lmp);
    for (int k = 0; k < 3; k++) h0[k] = utils::numeric(FLERR, arg[6 + k], false, lmp);
    if (every < 1) error->all(FLERR, "Fix mr/induction: EVERY must be >= 1 (got {})", arg[3]);
    if (!(tol > 0.0)) error->all(FLERR, "Fix mr/induction: TOL must be > 0 (got {})", arg[4]);
    if (!(cutoff > 0.0)) error->all(FLERR, "Fix mr/induction: CUTOFF must be > 0 (got {})", arg[5]);
    read_table(arg[9]);
    for (int iarg = 10; iarg < narg; iarg += 2) {
      if (strcmp(arg[iarg], "inner") == 0) {
        inner = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (!(inner > 0.0 && inner <= 1.0))
          error->all(FLERR, "Fix mr/induction: inner F must be in (0, 1] (got {})", arg[iarg + 1]);
      } else if (strcmp(arg[iarg], "anderson") == 0) {
        anderson = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
        if (anderson < 0 || anderson > 10) error->all(FLERR, "Fix mr/induction: anderson M must be 0..10");
      } else if (strcmp(arg[iarg], "keep") == 0) {
        // keep yes: the moments in the atoms (read from a restart file) are the solution of
        // this step's schedule; the first setup does not solve them again (a continued run
        // follows the run it continues: tests/test_continue.py)
        if (utils::logical(FLERR, arg[iarg + 1], false, lmp)) {
          solved = 1;
          last_step = update->ntimestep;
        }
      } else if (strcmp(arg[iarg], "accept") == 0) {
        accept = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (!(accept >= 0.0 && accept < 1.0)) error->all(FLERR, "Fix mr/induction: accept must be in [0, 1)");
      } else if (strcmp(arg[iarg], "accept_drift") == 0) {
        accept_drift = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (!(accept_drift >= 0.0 && accept_drift <= 1.0))
          error->all(FLERR, "Fix mr/induction: accept_drift must be in [0, 1]");
      } else if (strcmp(arg[iarg], "maxiter") == 0) {
        maxiter = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
        if (maxiter < 1) error->all(FLERR, "Fix mr/induction: maxiter must be >= 1");
      } else
        error->all(FLERR, usage);
    }
    comm_forward = 3;
    comm_reverse = 3;
    vector_flag = 1;
    size_vector = 10;
    global_freq = 1;
    extvector = 0;
    const double h0mag = sqrt(h0[0] * h0[0] + h0[1] * h0[1] + h0[2] * h0[2]);
    pscale = law(h0mag);
    if (!(pscale > 0.0)) error->all(FLERR, "Fix mr/induction: the moment in the external field is zero");
  }

  ~FixMrInduction() override
  {
    memory->destroy(target);
    memory->destroy(field);
  }

  int setmask() override { return PRE_FORCE; }

  void init() override
  {
    neighbor->add_request(this, NeighConst::REQ_OCCASIONAL);
    dipole_stored = nullptr;
    Pair *p = force->pair_match("mr/dipole", 0, 0);
    if (p) {
      int dim = 0;
      dipole_stored = (int *) p->extract("mr/dipole:stored", dim);
    }
  }

  void init_list(int, NeighList *ptr) override { list = ptr; }

  // the first setup solves the initial configuration; later setups (each `run`) refresh
  // only when the schedule says so and this step was not refreshed yet
  void setup_pre_force(int) override
  {
    if (!solved || (update->ntimestep % every == 0 && update->ntimestep != last_step)) refresh();
  }

  void pre_force(int) override
  {
    if (update->ntimestep % every == 0 && update->ntimestep != last_step) refresh();
  }

  double compute_vector(int n) override
  {
    switch (n) {
      case 0: return (double) last_iterations;
      case 1: return last_change;
      case 2: return (double) refreshes;
      case 3: return (double) total_iterations;
      case 4: return (double) clamped_all;
      case 5: return wall;
      case 6: return wall_list;
      case 7: return refreshes > 1 ? staleness_sum / (double) (refreshes - 1) : 0.0;
      case 8: return (double) stalled;
      case 9: return worst_stalled;
    }
    return 0.0;
  }

  int pack_forward_comm(int n, int *list_, double *buf, int, int *) override
  {
    double **mu = atom->mu;
    int m = 0;
    for (int i = 0; i < n; i++) {
      const int j = list_[i];
      buf[m++] = mu[j][0];
      buf[m++] = mu[j][1];
      buf[m++] = mu[j][2];
    }
    return m;
  }

  void unpack_forward_comm(int n, int first, double *buf) override
  {
    double **mu = atom->mu;
    int m = 0;
    for (int i = first; i < first + n; i++) {
      mu[i][0] = buf[m++];
      mu[i][1] = buf[m++];
      mu[i][2] = buf[m++];
      mu[i][3] = sqrt(mu[i][0] * mu[i][0] + mu[i][1] * mu[i][1] + mu[i][2] * mu[i][2]);
    }
  }

 private:
  int every = 10, maxiter = 2000;
  double accept = 0.0;           // the largest last change of a stalled refresh that is taken
  double accept_drift = 0.0;     // ... or this fraction of a warm refresh's first change (its drift)
  bigint stalled = 0;            // refreshes taken stalled (not at TOL in maxiter iterations)
  double worst_stalled = 0.0;    // the largest last change among them
  int anderson = 5;    // depth of the Anderson acceleration (0: solve_moments' plain iteration)
  std::vector<double> xprev, fprev;
  std::vector<int> pair_start, pair_j;    // this refresh's pairs within the cut-off (pair_geometry)
  std::vector<double> pair_g;             // their unit vectors and 1/r^3, 4 per pair
  std::vector<int> ranges;                // the threads' ranges of the i-loop
  mrlammps::ThreadBuffers buffers[1];     // threads 1..T-1: their shares of the fields
  std::vector<std::vector<double>> dxs, dfs;
  double tol = 1e-8, cutoff = 4.0, inner = 0.0, h0[3] = {0, 0, 0}, pscale = 0.0;
  std::vector<double> table, slope;
  double hmax = 0.0;
  NeighList *list = nullptr;
  int *dipole_stored = nullptr;
  int solved = 0;
  bigint last_step = -1;
  int last_iterations = 0;
  double last_change = 0.0, wall = 0.0, wall_list = 0.0, staleness_sum = 0.0;
  bigint refreshes = 0, total_iterations = 0, clamped_all = 0;
  bigint clamped = 0;
  int nmax = 0;
  double **target = nullptr, **field = nullptr;

  void read_table(const char *path)
  {
    int n = 0;
    std::vector<double> values, slopes;
    if (comm->me == 0) {
      FILE *fp = fopen(path, "r");
      if (!fp) error->one(FLERR, "Fix mr/induction: cannot open table {}", path);
      char line[512];
      while (fgets(line, sizeof(line), fp)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        if (n == 0) {
          if (sscanf(line, "N %d HMAX %lf", &n, &hmax) != 2 || n < 2 || !(hmax > 0.0))
            error->one(FLERR, "Fix mr/induction: table {} must start with 'N n HMAX hmax'", path);
          continue;
        }
        double v, dv;
        if (sscanf(line, "%lf %lf", &v, &dv) != 2)
          error->one(FLERR, "Fix mr/induction: table {}: expected '|p| d|p|/dh' lines", path);
        values.push_back(v);
        slopes.push_back(dv);
      }
      fclose(fp);
      if ((int) values.size() != n)
        error->one(FLERR, "Fix mr/induction: table {} has {} values, not N = {}", path, values.size(), n);
    }
    MPI_Bcast(&n, 1, MPI_INT, 0, world);
    MPI_Bcast(&hmax, 1, MPI_DOUBLE, 0, world);
    values.resize(n);
    slopes.resize(n);
    MPI_Bcast(values.data(), n, MPI_DOUBLE, 0, world);
    MPI_Bcast(slopes.data(), n, MPI_DOUBLE, 0, world);
    table = values;
    slope = slopes;
  }

  // |p|(|h|): cubic Hermite between the table's points (values and slopes), as
  // mrlammps.model.induction.hermite; beyond hmax the last value (counted)
  double law(double h)
  {
    const int n = (int) table.size();
    if (h >= hmax) {
      if (h > hmax) clamped++;
      return table[n - 1];
    }
    const double step = hmax / (n - 1);
    const double x = h / step;
    int k = (int) x;
    if (k >= n - 1) k = n - 2;
    const double t = x - k, t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * table[k] + (t3 - 2 * t2 + t) * step * slope[k] +
        (-2 * t3 + 3 * t2) * table[k + 1] + (t3 - t2) * step * slope[k + 1];
  }

  /* The pairs of one refresh, once: the positions do not change while the moments are
     iterated, so each pair within the cut-off keeps its partner, unit vector and 1/r^3
     (with inner F applied) for every iteration of the refresh. Computed with the same
     operations in the same order as before, so the fields are the same to the bit; an
     iteration is then multiply-adds over this table only (no square root, division or
     cut-off test per pair and iteration). */
  void pair_geometry()
  {
    double **x = atom->x;
    const double *radius = atom->radius;
    const double cutsq = cutoff * cutoff;
    pair_start.assign(list->inum + 1, 0);
    pair_j.clear();
    pair_g.clear();
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const int *jlist = list->firstneigh[i];
      const int jnum = list->numneigh[i];
      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        const double dx = x[j][0] - x[i][0], dy = x[j][1] - x[i][1], dz = x[j][2] - x[i][2];
        const double rsq = dx * dx + dy * dy + dz * dz;
        if (rsq >= cutsq || rsq == 0.0) continue;
        const double r = sqrt(rsq);
        const double nx = dx / r, ny = dy / r, nz = dz / r;
        double rm = r;
        if (inner > 0.0) {
          const double rmin = inner * (radius[i] + radius[j]);
          if (r < rmin) rm = rmin;
        }
        pair_j.push_back(j);
        pair_g.insert(pair_g.end(), {nx, ny, nz, 1.0 / (rm * rm * rm)});
      }
      pair_start[ii + 1] = (int) pair_j.size();
    }
  }

  // h_i = h0 + sum_j T_ij p_j for every owned atom (ghost moments current), over the half
  // list's pairs within the cut-off (pair_geometry): T is symmetric, so each pair adds to
  // both atoms; with newton on the ghosts' shares are summed onto their owners by a reverse
  // communication. On comm->nthreads OpenMP threads (mr_threads.h: private buffers added in
  // thread order; one thread is the serial loop, to the bit).
  void local_fields()
  {
    double **mu = atom->mu;
    const int nlocal = atom->nlocal;
    const int nall = nlocal + atom->nghost;
    const int newton_pair = force->newton_pair;
    const int *ilist = list->ilist;
    for (int i = 0; i < nall; i++) field[i][0] = field[i][1] = field[i][2] = 0.0;
    const int nthreads = mrlammps::pair_thread_count(comm->nthreads, list->inum, 0);
    mrlammps::balanced_ranges(ilist, list->numneigh, list->inum, nthreads, ranges);
    double **const dest[1] = {field};
    mrlammps::threaded_pair_loop<1>(nthreads, ranges, nall, dest, buffers,
                                    [&](int, int iifrom, int iito, double **rows[1]) {
      double **h = rows[0];
      for (int ii = iifrom; ii < iito; ii++) {
        const int i = ilist[ii];
        const double pix = mu[i][0], piy = mu[i][1], piz = mu[i][2];
        double hx = 0.0, hy = 0.0, hz = 0.0;
        for (int q = pair_start[ii]; q < pair_start[ii + 1]; q++) {
          const int j = pair_j[q];
          const double *g = &pair_g[4 * (size_t) q];
          const double nx = g[0], ny = g[1], nz = g[2], r3inv = g[3];
          const double pjn = mu[j][0] * nx + mu[j][1] * ny + mu[j][2] * nz;
          hx += (3.0 * pjn * nx - mu[j][0]) * r3inv;
          hy += (3.0 * pjn * ny - mu[j][1]) * r3inv;
          hz += (3.0 * pjn * nz - mu[j][2]) * r3inv;
          if (newton_pair || j < nlocal) {
            const double pin = pix * nx + piy * ny + piz * nz;
            h[j][0] += (3.0 * pin * nx - pix) * r3inv;
            h[j][1] += (3.0 * pin * ny - piy) * r3inv;
            h[j][2] += (3.0 * pin * nz - piz) * r3inv;
          }
        }
        h[i][0] += hx;
        h[i][1] += hy;
        h[i][2] += hz;
      }
    });
    if (newton_pair) comm->reverse_comm(this);
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      field[i][0] += h0[0];
      field[i][1] += h0[1];
      field[i][2] += h0[2];
    }
  }

  int pack_reverse_comm(int n, int first, double *buf) override
  {
    int m = 0;
    for (int i = first; i < first + n; i++) {
      buf[m++] = field[i][0];
      buf[m++] = field[i][1];
      buf[m++] = field[i][2];
    }
    return m;
  }

  void unpack_reverse_comm(int n, int *list_, double *buf) override
  {
    int m = 0;
    for (int i = 0; i < n; i++) {
      const int j = list_[i];
      field[j][0] += buf[m++];
      field[j][1] += buf[m++];
      field[j][2] += buf[m++];
    }
  }

  // target_i = |p|(|h_i|) h_i / |h_i|; returns max_i |target_i - p_i| / p_scale over all ranks
  double targets()
  {
    double **mu = atom->mu;
    double change = 0.0;
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      const double hmag = sqrt(field[i][0] * field[i][0] + field[i][1] * field[i][1] +
                               field[i][2] * field[i][2]);
      const double mag = law(hmag);
      const double s = mag / (hmag > 0.0 ? hmag : 1.0);
      double d2 = 0.0;
      for (int k = 0; k < 3; k++) {
        target[i][k] = s * field[i][k];
        const double dk = target[i][k] - mu[i][k];
        d2 += dk * dk;
      }
      change = MAX(change, sqrt(d2) / pscale);
    }
    double all;
    MPI_Allreduce(&change, &all, 1, MPI_DOUBLE, MPI_MAX, world);
    return all;
  }

  /* One Anderson-accelerated step (type II, depth `anderson`): with f = G(x) - x the
     residual of the fixed-point map, x+ = x + f - sum_a gamma_a (dx_a + df_a), gamma the
     least-squares fit of f by the last differences df_a (global sums over all ranks). The
     fixed point, and the stopping rule, are those of the plain iteration: only the path to
     it is shorter. A residual that grows restarts the history with a half step. */
  void anderson_step(int it, double change, double &previous, int &stored, int &head)
  {
    double **mu = atom->mu;
    const int nown = list->inum;
    const size_t len = 3 * (size_t) nown;
    std::vector<double> x(len), f(len);
    for (int ii = 0; ii < nown; ii++) {
      const int i = list->ilist[ii];
      for (int k = 0; k < 3; k++) {
        x[3 * ii + k] = mu[i][k];
        f[3 * ii + k] = target[i][k] - mu[i][k];
      }
    }
    double beta = 1.0;
    if (it > 1 && change > 2.0 * previous) {
      stored = 0;    // diverging: forget the history, take a half plain step
      beta = 0.5;
    } else if (it > 1) {
      std::vector<double> &dx = dxs[head], &df = dfs[head];
      for (size_t q = 0; q < len; q++) {
        dx[q] = x[q] - xprev[q];
        df[q] = f[q] - fprev[q];
      }
      head = (head + 1) % anderson;
      stored = MIN(stored + 1, anderson);
    }
    previous = change;
    xprev = x;
    fprev = f;
    std::vector<double> step(f);
    if (stored > 0 && beta == 1.0) {
      const int m = stored;
      std::vector<double> local(m * m + m, 0.0), gram(m * m + m);
      for (int a = 0; a < m; a++) {
        const std::vector<double> &dfa = dfs[(head - 1 - a + anderson) % anderson];
        for (int b = 0; b <= a; b++) {
          const std::vector<double> &dfb = dfs[(head - 1 - b + anderson) % anderson];
          double sum = 0.0;
          for (size_t q = 0; q < len; q++) sum += dfa[q] * dfb[q];
          local[a * m + b] = sum;
        }
        double sum = 0.0;
        for (size_t q = 0; q < len; q++) sum += dfa[q] * f[q];
        local[m * m + a] = sum;
      }
      MPI_Allreduce(local.data(), gram.data(), m * m + m, MPI_DOUBLE, MPI_SUM, world);
      std::vector<double> g(m * m), rhs(gram.begin() + m * m, gram.end());
      double trace = 0.0;
      for (int a = 0; a < m; a++) {
        for (int b = 0; b <= a; b++) g[a * m + b] = g[b * m + a] = gram[a * m + b];
        trace += g[a * m + a];
      }
      for (int a = 0; a < m; a++) g[a * m + a] += 1e-12 * trace / m + 1e-300;
      // Gaussian elimination with partial pivoting (m <= 10), the same on every rank
      std::vector<double> gamma(rhs);
      for (int c = 0; c < m; c++) {
        int piv = c;
        for (int r = c + 1; r < m; r++)
          if (fabs(g[r * m + c]) > fabs(g[piv * m + c])) piv = r;
        if (piv != c) {
          for (int k = 0; k < m; k++) std::swap(g[c * m + k], g[piv * m + k]);
          std::swap(gamma[c], gamma[piv]);
        }
        for (int r = c + 1; r < m; r++) {
          const double fac = g[r * m + c] / g[c * m + c];
          for (int k = c; k < m; k++) g[r * m + k] -= fac * g[c * m + k];
          gamma[r] -= fac * gamma[c];
        }
      }
      for (int c = m - 1; c >= 0; c--) {
        for (int k = c + 1; k < m; k++) gamma[c] -= g[c * m + k] * gamma[k];
        gamma[c] /= g[c * m + c];
      }
      for (int a = 0; a < m; a++) {
        const int slot = (head - 1 - a + anderson) % anderson;
        const std::vector<double> &dxa = dxs[slot], &dfa = dfs[slot];
        for (size_t q = 0; q < len; q++) step[q] -= gamma[a] * (dxa[q] + dfa[q]);
      }
    } else {
      for (size_t q = 0; q < len; q++) step[q] *= beta;
    }
    for (int ii = 0; ii < nown; ii++) {
      const int i = list->ilist[ii];
      for (int k = 0; k < 3; k++) mu[i][k] = x[3 * ii + k] + step[3 * ii + k];
    }
  }

  void refresh()
  {
    const double t0 = MPI_Wtime();
    if (!list) error->all(FLERR, "Fix mr/induction: no neighbour list");
    if (atom->nmax > nmax) {
      nmax = atom->nmax;
      memory->destroy(target);
      memory->destroy(field);
      memory->create(target, nmax, 3, "mr/induction:target");
      memory->create(field, nmax, 3, "mr/induction:field");
    }
    const double tl = MPI_Wtime();
    neighbor->build_one(list);
    pair_geometry();
    wall_list += MPI_Wtime() - tl;
    double **mu = atom->mu;
    clamped = 0;
    comm->forward_comm(this);    // the ghosts' moments as the owners hold them now
    const int nown = list->inum;
    const size_t len = 3 * (size_t) nown;
    if (anderson > 0) {
      xprev.assign(len, 0.0);
      fprev.assign(len, 0.0);
      dxs.assign(anderson, std::vector<double>(len));
      dfs.assign(anderson, std::vector<double>(len));
    }
    int stored = 0, head = 0;    // Anderson history: ring of the last `anderson` differences
    double w = 1.0, previous = INFINITY, change = 0.0, drift = 0.0;
    int it = 1, limit = maxiter;
    bool damped = anderson == 0;    // the plain (under-relaxed) iteration: from the start, or after a stall
    for (;; it++) {
      local_fields();
      change = targets();
      // the first change of a warm refresh: how far the moments had drifted from the
      // solution since the last one (what solving tighter than that buys nothing against)
      if (it == 1 && solved) {
        staleness_sum += change;
        drift = change;
      }
      if (change <= tol) break;
      if (it >= limit && !damped) {
        // Anderson stalled (it can cycle between near-solutions where spheres sit deep in each
        // other): go on from its last iterate with the plain iteration, under-relaxed, for as many
        // iterations again, before a stall is judged
        damped = true;
        limit += maxiter;
        w = 0.5;
        previous = INFINITY;
      } else if (it >= limit) {
        // stalled below what the schedule tolerates anyway (a fixed floor, or a fraction of the
        // error the steps since the last refresh ran with): take it
        const double allowed = MAX(accept, accept_drift * drift);
        if (change <= allowed) {
          stalled++;
          worst_stalled = MAX(worst_stalled, change);
          break;
        }
        error->all(FLERR, "mutual induction did not converge in {} iterations (relative change {:.3g}, "
                          "tolerance {:g}, accepted up to {:g}{})", it, change, tol, allowed,
                   anderson > 0 ? "; " + std::to_string(maxiter) + " accelerated, then " + std::to_string(maxiter) +
                                      " under-relaxed" : std::string());
      }
      if (damped) {
        // solve_moments' iteration, step for step
        if (change > previous) w = MAX(w * 0.5, 1e-3);    // growing residual: under-relax
        previous = change;
        for (int ii = 0; ii < nown; ii++) {
          const int i = list->ilist[ii];
          for (int k = 0; k < 3; k++) mu[i][k] += w * (target[i][k] - mu[i][k]);
        }
      } else {
        anderson_step(it, change, previous, stored, head);
      }
      comm->forward_comm(this);
    }
    // the converged moments are the last targets (as solve_moments returns them)
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      for (int k = 0; k < 3; k++) mu[i][k] = target[i][k];
      mu[i][3] = sqrt(mu[i][0] * mu[i][0] + mu[i][1] * mu[i][1] + mu[i][2] * mu[i][2]);
    }
    comm->forward_comm(this);
    if (dipole_stored) *dipole_stored = 0;    // pair mr/dipole: no reuse of the old moments' forces
    bigint c = clamped, call = 0;
    MPI_Allreduce(&c, &call, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    clamped_all += call;
    solved = 1;
    last_step = update->ntimestep;
    last_iterations = it;
    last_change = change;
    refreshes++;
    total_iterations += it;
    wall += MPI_Wtime() - t0;
  }
};

Fix *induction_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new FixMrInduction(lmp, narg, arg);
}

}    // namespace

void mrlammps::register_induction(void *lmp, void *handle, void *regfunc, const char *version)
{
  mrlammps::register_style(lmp, handle, regfunc, version, "fix", "mr/induction",
                           "mrlammps fix mr/induction (mutual induction solved in the run, any rank count)",
                           nullptr, (lammpsplugin_factory2 *) &induction_creator);
}
