/* mrlammps plugin: OpenMP threads inside one MPI rank (shared by the pair styles and fixes).

   The thread count is LAMMPS's comm->nthreads: `package omp N` (or `-pk omp N`) sets it,
   else LAMMPS takes OMP_NUM_THREADS at start-up (1 when it is unset). Without OpenMP at
   build time everything runs on one thread.

   A half neighbour list writes forces on both atoms of a pair, so threads that share the
   i-loop would race on atom j. Each thread therefore owns a private force buffer over all
   owned + ghost atoms; thread 0 writes straight into the destination array (so one thread
   is the plain serial loop), threads 1..T-1 into their buffers, and the buffers are added
   to the destination afterwards in thread order, atom by atom. The i-loop is cut into T
   contiguous ranges of about equal pair counts. For a given T the summation order is fixed,
   so results are deterministic; T threads and one thread differ only by the order in which
   the force contributions on an atom are summed (round-off). */

#ifndef MRLAMMPS_THREADS_H
#define MRLAMMPS_THREADS_H

#include <cstddef>
#include <vector>

#if defined(_OPENMP)
#include <omp.h>
#endif

namespace mrlammps {

inline int thread_id()
{
#if defined(_OPENMP)
  return omp_get_thread_num();
#else
  return 0;
#endif
}

// Threads for a pair loop over inum atoms: LAMMPS's thread count, at most one per atom; one
// thread when per-atom energies or virials are asked for (ev_tally_xyz writes them unguarded).
inline int pair_thread_count(int nthreads, int inum, int peratom)
{
  if (peratom || nthreads < 1) return 1;
  if (nthreads > inum) return inum > 0 ? inum : 1;
  return nthreads;
}

// The i-loop [0, inum) of a neighbour list cut into nthreads contiguous ranges of about
// equal work (1 + neighbours per i): bounds[t] .. bounds[t + 1] for thread t.
inline void balanced_ranges(const int *ilist, const int *numneigh, int inum, int nthreads,
                            std::vector<int> &bounds)
{
  bounds.assign(nthreads + 1, inum);
  bounds[0] = 0;
  if (nthreads <= 1) return;
  double total = 0.0;
  for (int ii = 0; ii < inum; ii++) total += 1.0 + numneigh[ilist[ii]];
  double acc = 0.0;
  int t = 1;
  for (int ii = 0; ii < inum && t < nthreads; ii++) {
    acc += 1.0 + numneigh[ilist[ii]];
    while (t < nthreads && acc >= total * t / nthreads) bounds[t++] = ii + 1;
  }
}

// Private per-thread buffers of `width` doubles per atom for threads 1..T-1 (thread 0
// writes into the destination itself).
class ThreadBuffers {
 public:
  // Make room for nthreads - 1 buffers of n atoms (not zeroed: each thread zeroes its own).
  void reserve(int nthreads, int n, int width)
  {
    nthr = nthreads;
    natoms = n;
    w = width;
    const std::size_t need = (std::size_t) (nthreads > 1 ? nthreads - 1 : 0) * (std::size_t) n * width;
    if (data.size() < need) data.resize(need);
  }
  // Thread t's buffer (t >= 1), as rows of `width` doubles.
  double *of(int t) { return data.data() + (std::size_t) (t - 1) * natoms * w; }
  void zero(int t)
  {
    double *b = of(t);
    const std::size_t len = (std::size_t) natoms * w;
    for (std::size_t k = 0; k < len; k++) b[k] = 0.0;
  }
  // dest[i][k] += sum over threads 1..T-1 of their buffers, for atoms [from, to).
  void add_to(double **dest, int from, int to)
  {
    for (int t = 1; t < nthr; t++) {
      const double *b = of(t);
      for (int i = from; i < to; i++)
        for (int k = 0; k < w; k++) dest[i][k] += b[(std::size_t) i * w + k];
    }
  }
  int threads() const { return nthr; }

 private:
  std::vector<double> data;
  int nthr = 1, natoms = 0, w = 3;
};

// The atoms [0, n) cut evenly into nthreads slices: thread t's [from, to).
inline void even_slice(int n, int nthreads, int t, int &from, int &to)
{
  const int chunk = (n + nthreads - 1) / nthreads;
  from = t * chunk;
  if (from > n) from = n;
  to = from + chunk;
  if (to > n) to = n;
}

// The i-loop of a pair style on nthreads threads. body(t, iifrom, iito, rows) runs thread t's
// range [ranges[t], ranges[t + 1]) of the list with rows[k] the destination of array k
// (NDEST arrays of rows of 3 over owned + ghost atoms: forces, torques): dest[k] itself for
// thread 0, thread t's zeroed private buffer bufs[k] otherwise. After all threads have run,
// the buffers are added to dest in thread order, each thread adding one slice of the atoms
// (the same sums, in the same order, for a given thread count).
template <int NDEST, class Body>
void threaded_pair_loop(int nthreads, const std::vector<int> &ranges, int nall, double **const (&dest)[NDEST],
                        ThreadBuffers (&bufs)[NDEST], Body &&body)
{
  for (int k = 0; k < NDEST; k++) bufs[k].reserve(nthreads, nall, 3);
#if defined(_OPENMP)
#pragma omp parallel num_threads(nthreads)
#endif
  {
    const int t = thread_id();
    double **rows[NDEST];
    std::vector<double *> own[NDEST];    // a buffer's row pointers (a small per-thread array)
    for (int k = 0; k < NDEST; k++) {
      if (t == 0) {
        rows[k] = dest[k];
        continue;
      }
      bufs[k].zero(t);
      own[k].resize(nall);
      double *b = bufs[k].of(t);
      for (int i = 0; i < nall; i++) own[k][i] = b + 3 * (std::size_t) i;
      rows[k] = own[k].data();
    }
    body(t, ranges[t], ranges[t + 1], rows);
#if defined(_OPENMP)
#pragma omp barrier
#endif
    int from, to;
    even_slice(nall, nthreads, t, from, to);
    for (int k = 0; k < NDEST; k++) bufs[k].add_to(dest[k], from, to);
  }
}

}    // namespace mrlammps

#endif
