/* mrlammps compute mr/contacts: the contact diagnostics of a run, summed over all MPI
   ranks.

     compute ID group mr/contacts PAIRSTYLE
       PAIRSTYLE  the contact pair style (granular or mr/contact), alone or a sub-style
                  of pair_style hybrid/overlay; its single() must put the tangential
                  force on atom i in svector[0..2] (both do: single_extra >= 3)

   Global vector of 13 (extensive sums, not divided by the volume):
     [0..8]  sum over contacts of del_a Ft_b, row-major (a, b = x, y, z), del = x_i - x_j,
             Ft the tangential force on i: the tangential contact virial, full 3x3
     [9]     number of contacts (pairs with r < radius_i + radius_j)
     [10]    largest overlap radius_i + radius_j - r (0 without contacts)
     [11]    number of contacts whose normal force is at the cap (pair mr/contact; else 0)
     [12]    99th percentile of the overlaps over all contacts (nearest rank; 0 without
             contacts): the overlap distribution's upper tail without its single extreme
   Local array (this rank's contacts only), the columns of
   `compute pair/local dist dx dy dz p1 p2 p3 cutoff radius`: r, del, Ft on i.
   Per-atom array of 9 (for dumps): half of each contact's del_a Ft_b given to each of its
   two atoms, row-major as the global vector (column 3 = xz, 7 = zx), ghost halves summed
   onto their owners by reverse communication: over the atoms it adds up to [0..8].

   With pair mr/contact the contacts are those of its last force evaluation, read from
   the pair (extract "mr/contact:source", mrlammps::ContactSource): the pairs and tangential forces the ranks that
   computed them applied, so nothing depends on which rank holds a contact's history.
   With pair granular pairs are visited as compute pair/local visits them
   (src/compute_pair_local.cpp): an occasional half neighbour list built on demand with
   the pair's size flag, and its single(). Either way each pair is counted once over all
   ranks with newton on; with newton off the pairs with a ghost atom are kept on one rank
   by the same tag parity rule. The global values are reduced with MPI_Allreduce (SUM,
   MAX) and the percentile from all ranks' overlaps, so they do not depend on the rank
   count beyond the summation order.

   Registered by mrlammps::register_contacts_compute(), called from lammpsplugin_init()
   in mrlammps_plugin.cpp. */

#include "mrlammps_plugin.h"
#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "error.h"
#include "force.h"
#include "lammps.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

#include <cmath>
#include <cstring>
#include <mpi.h>
#include <algorithm>
#include <string>
#include <vector>

using namespace LAMMPS_NS;

namespace {

constexpr int NVECTOR = 13;

class ComputeMrContacts : public Compute {
 public:
  ComputeMrContacts(LAMMPS *lmp, int narg, char **arg) : Compute(lmp, narg, arg)
  {
    if (narg != 4)
      error->all(FLERR, "Illegal compute mr/contacts command: expected 'compute ID group "
                        "mr/contacts PAIRSTYLE'");
    if (!atom->radius_flag) error->all(FLERR, "Compute mr/contacts requires atom attribute radius");
    pstyle = arg[3];
    vector_flag = 1;
    size_vector = NVECTOR;
    extvector = 0;    // raw sums (see mr/dipole/virial): thermo must not divide by N
    local_flag = 1;
    size_local_cols = 7;
    peratom_flag = 1;
    size_peratom_cols = 9;
    comm_reverse = 9;
    size_local_rows = 0;
    timeflag = 0;
    vector = new double[NVECTOR];
    for (int k = 0; k < NVECTOR; k++) vector[k] = 0.0;
    nmax = 0;
    rows = nullptr;
  }

  ~ComputeMrContacts() override
  {
    delete[] vector;
    memory->destroy(rows);
    memory->destroy(overlaps);
    memory->destroy(pairi);
    memory->destroy(pairj);
    memory->destroy(capflags);
    memory->destroy(peratom);
  }

  void init() override
  {
    pair = force->pair_match(pstyle, 1, 0);
    if (!pair)
      error->all(FLERR, "Compute mr/contacts: pair style {} not found (alone or in hybrid/overlay)",
                 pstyle);
    if (!pair->single_enable || pair->single_extra < 3)
      error->all(FLERR, "Compute mr/contacts: pair style {} has no single() with the tangential "
                        "force in svector[0..2]", pstyle);
    int dim = 0;
    source = (mrlammps::ContactSource *) pair->extract("mr/contact:source", dim);
    // the pair's size flag, so that the list can be a copy of the pair's list (as compute
    // pair/local does for granular styles: their single() looks j up in that list)
    if (!source) neighbor->add_request(this, NeighConst::REQ_SIZE | NeighConst::REQ_OCCASIONAL);
  }

  void init_list(int, NeighList *ptr) override { list = ptr; }

  void compute_vector() override
  {
    invoked_vector = update->ntimestep;
    ensure_pairs();
    double sums[11], mx = 0.0;
    for (int k = 0; k < 11; k++) sums[k] = 0.0;
    for (int m = 0; m < ncount; m++) {
      const double *row = rows[m];
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) sums[3 * a + b] += row[1 + a] * row[4 + b];
      sums[9] += 1.0;
      sums[10] += capflags[m];
      if (overlaps[m] > mx) mx = overlaps[m];
    }
    MPI_Allreduce(sums, vector, 10, MPI_DOUBLE, MPI_SUM, world);
    MPI_Allreduce(&mx, &vector[10], 1, MPI_DOUBLE, MPI_MAX, world);
    MPI_Allreduce(&sums[10], &vector[11], 1, MPI_DOUBLE, MPI_SUM, world);
    vector[12] = overlap_percentile(0.99);
  }

  void compute_local() override
  {
    invoked_local = update->ntimestep;
    ensure_pairs();
    size_local_rows = ncount;
    array_local = rows;
  }

  void compute_peratom() override
  {
    invoked_peratom = update->ntimestep;
    if (atom->nmax > nmax_atom) {
      nmax_atom = atom->nmax;
      memory->destroy(peratom);
      memory->create(peratom, nmax_atom, 9, "mr/contacts:peratom");
    }
    array_atom = peratom;
    ensure_pairs();
    const int nall = atom->nlocal + atom->nghost;
    for (int i = 0; i < nall; i++)
      for (int k = 0; k < 9; k++) peratom[i][k] = 0.0;
    for (int m = 0; m < ncount; m++) {
      const double *row = rows[m];
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
          const double half = 0.5 * row[1 + a] * row[4 + b];
          peratom[pairi[m]][3 * a + b] += half;
          peratom[pairj[m]][3 * a + b] += half;
        }
    }
    comm->reverse_comm(this);
  }

  int pack_reverse_comm(int n, int first, double *buf) override
  {
    int m = 0;
    for (int i = first; i < first + n; i++)
      for (int k = 0; k < 9; k++) buf[m++] = peratom[i][k];
    return m;
  }

  void unpack_reverse_comm(int n, int *list, double *buf) override
  {
    int m = 0;
    for (int i = 0; i < n; i++)
      for (int k = 0; k < 9; k++) peratom[list[i]][k] += buf[m++];
  }

  double memory_usage() override { return (double) nmax * 8 * sizeof(double); }

 private:
  std::string pstyle;
  Pair *pair = nullptr;
  NeighList *list = nullptr;
  int nmax, ncount = 0;
  double **rows;
  double *overlaps = nullptr;
  int *pairi = nullptr, *pairj = nullptr;    // the two atoms (local or ghost) of each row
  int *capflags = nullptr;                   // 1: the row's normal force is at the cap
  mrlammps::ContactSource *source = nullptr;    // pair mr/contact
  const std::vector<mrlammps::ContactRecord> *records = nullptr;    // its contacts, this read

  /* The q-quantile (nearest rank) of the overlaps of all contacts on all ranks: every rank
     gathers every overlap (a few per sphere), so the value is the rank-count independent
     order statistic. */
  double overlap_percentile(double q)
  {
    int nme = ncount, nprocs = comm->nprocs;
    std::vector<int> counts(nprocs), displs(nprocs);
    MPI_Allgather(&nme, 1, MPI_INT, counts.data(), 1, MPI_INT, world);
    int total = 0;
    for (int p = 0; p < nprocs; p++) {
      displs[p] = total;
      total += counts[p];
    }
    if (total == 0) return 0.0;
    std::vector<double> all(total);
    MPI_Allgatherv(overlaps, nme, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE,
                   world);
    int k = (int) ceil(q * total) - 1;
    k = MAX(0, MIN(total - 1, k));
    std::nth_element(all.begin(), all.begin() + k, all.end());
    return all[k];
  }
  int nmax_atom = 0;
  double **peratom = nullptr;

  // the contacts at the current positions (recomputed at every read)
  void ensure_pairs()
  {
    if (source) {
      bigint step = -1;
      records = &source->contact_records(step);
      if (step != update->ntimestep)
        error->all(FLERR, "Compute mr/contacts: pair mr/contact last evaluated forces at step {}, "
                          "not at the current step {} (use 'run 0' first)", step,
                   update->ntimestep);
    } else {
      if (!list)
        error->all(FLERR, "Compute mr/contacts is read before the first run (use 'run 0' first)");
      neighbor->build_one(list);
    }
    const int n = pairs(0);
    if (n > nmax) {
      nmax = n + n / 2 + 16;
      memory->destroy(rows);
      memory->destroy(overlaps);
      memory->destroy(pairi);
      memory->destroy(pairj);
      memory->destroy(capflags);
      memory->create(capflags, nmax, "mr/contacts:capflags");
      memory->create(rows, nmax, 7, "mr/contacts:rows");
      memory->create(overlaps, nmax, "mr/contacts:overlaps");
      memory->create(pairi, nmax, "mr/contacts:pairi");
      memory->create(pairj, nmax, "mr/contacts:pairj");
    }
    ncount = pairs(1);
    array_local = rows;
  }

  // newton off: a pair with a ghost j is on two ranks; keep it on one (as pair/local)
  static bool other_rank_keeps(tagint itag, tagint jtag, const double *xi, const double *xj)
  {
    if (itag > jtag) return (itag + jtag) % 2 == 0;
    if (itag < jtag) return (itag + jtag) % 2 == 1;
    if (xj[2] < xi[2]) return true;
    if (xj[2] == xi[2]) {
      if (xj[1] < xi[1]) return true;
      if (xj[1] == xi[1] && xj[0] < xi[0]) return true;
    }
    return false;
  }

  int pairs(int fill)
  {
    if (source) return record_pairs(fill);
    double **x = atom->x;
    const double *radius = atom->radius;
    const tagint *tag = atom->tag;
    const int *type = atom->type;
    const int *mask = atom->mask;
    const int nlocal = atom->nlocal;
    const int newton_pair = force->newton_pair;
    const double *special_lj = force->special_lj;
    const double *special_coul = force->special_coul;

    int m = 0;
    for (int ii = 0; ii < list->inum; ii++) {
      const int i = list->ilist[ii];
      if (!(mask[i] & groupbit)) continue;
      const double xtmp = x[i][0], ytmp = x[i][1], ztmp = x[i][2];
      const tagint itag = tag[i];
      const int *jlist = list->firstneigh[i];
      const int jnum = list->numneigh[i];
      for (int jj = 0; jj < jnum; jj++) {
        int j = jlist[jj];
        const double factor_lj = special_lj[sbmask(j)];
        const double factor_coul = special_coul[sbmask(j)];
        j &= NEIGHMASK;
        if (!(mask[j] & groupbit)) continue;
        if (newton_pair == 0 && j >= nlocal && other_rank_keeps(itag, tag[j], x[i], x[j])) continue;
        const double delx = xtmp - x[j][0], dely = ytmp - x[j][1], delz = ztmp - x[j][2];
        const double rsq = delx * delx + dely * dely + delz * delz;
        const double radsum = radius[i] + radius[j];
        if (rsq >= radsum * radsum) continue;
        if (fill) {
          double fforce;
          pair->single(i, j, type[i], type[j], rsq, factor_coul, factor_lj, fforce);
          const double r = sqrt(rsq);
          double *row = rows[m];
          row[0] = r;
          row[1] = delx;
          row[2] = dely;
          row[3] = delz;
          row[4] = pair->svector[0];
          row[5] = pair->svector[1];
          row[6] = pair->svector[2];
          overlaps[m] = radsum - r;
          pairi[m] = i;
          pairj[m] = j;
          capflags[m] = 0;    // granular has no cap
        }
        m++;
      }
    }
    return m;
  }

  // the contacts pair mr/contact evaluated at this step, in the rows' layout
  int record_pairs(int fill)
  {
    double **x = atom->x;
    const tagint *tag = atom->tag;
    const int *mask = atom->mask;
    const int nlocal = atom->nlocal;
    const int newton_pair = force->newton_pair;
    int m = 0;
    for (const mrlammps::ContactRecord &c : *records) {
      const int i = c.i, j = c.j;
      if (!(mask[i] & groupbit) || !(mask[j] & groupbit)) continue;
      if (newton_pair == 0 && j >= nlocal && other_rank_keeps(tag[i], tag[j], x[i], x[j])) continue;
      if (fill) {
        double *row = rows[m];
        row[0] = c.r;
        for (int k = 0; k < 3; k++) {
          row[1 + k] = c.del[k];
          row[4 + k] = c.ft[k];
        }
        overlaps[m] = c.overlap;
        pairi[m] = i;
        pairj[m] = j;
        capflags[m] = c.capped;
      }
      m++;
    }
    return m;
  }
};

Compute *contacts_creator(LAMMPS *lmp, int narg, char **arg)
{
  return new ComputeMrContacts(lmp, narg, arg);
}


}    // namespace

void mrlammps::register_contacts_compute(void *lmp, void *handle, void *regfunc, const char *version)
{
  mrlammps::register_style(lmp, handle, regfunc, version, "compute", "mr/contacts",
                           "mrlammps compute mr/contacts (tangential contact virial, contact count, largest "
                "overlap over all ranks)",
                           nullptr, (lammpsplugin_factory2 *) &contacts_creator);
}
