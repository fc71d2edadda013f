/* mrlammps LAMMPS plugin: the plugin interface and the registration shared by its files.
   The LAMMPS wheel does not ship src/lammpsplugin.h; this is its layout (checked against
   src/PLUGIN/plugin.cpp of the LAMMPS version the wheel is built from). */

#ifndef MRLAMMPS_PLUGIN_H
#define MRLAMMPS_PLUGIN_H

#include "lmptype.h"

#include <vector>

extern "C" {
typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);
typedef struct {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;
} lammpsplugin_t;
typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);
void lammpsplugin_init(void *lmp, void *handle, void *regfunc);
}

namespace mrlammps {
// One contact of pair mr/contact's last force evaluation, as compute mr/contacts reads it
// (ContactSource below).
struct ContactRecord {
  int i, j;          // local / ghost atom indices (valid until the next reneighbouring)
  double del[3];     // x_i - x_j
  double ft[3];      // tangential force on i
  double r;          // centre distance
  double overlap;    // radius_i + radius_j - r
  int capped;        // 1: the normal force was clipped at the cap
};

// What compute mr/contacts reads from pair mr/contact (extract "mr/contact:source"): the
// contacts of the pair's last force evaluation, this rank's pairs only, and its step.
class ContactSource {
 public:
  virtual const std::vector<ContactRecord> &contact_records(LAMMPS_NS::bigint &step) = 0;

 protected:
  ~ContactSource() = default;    // never deleted through this interface
};

// Registers one style; exactly one of v1 (pair) / v2 (fix, compute) is set.
void register_style(void *lmp, void *handle, void *regfunc, const char *version, const char *style,
                    const char *name, const char *info, lammpsplugin_factory1 *v1,
                    lammpsplugin_factory2 *v2);
// Each further source file registers its styles (called from lammpsplugin_init).
void register_contact(void *lmp, void *handle, void *regfunc, const char *version);
void register_contacts_compute(void *lmp, void *handle, void *regfunc, const char *version);
void register_induction(void *lmp, void *handle, void *regfunc, const char *version);
}    // namespace mrlammps

#endif
