#include "app/commands.h"
#include "core/huge_pages.h"

// Started by anything but the launcher (a Slurm task: sbatch passes on none
// of our environment), geoalign-full execs itself once with malloc's tunables,
// as the launcher would have (core/huge_pages.h).
int main(int argc, char** argv) {
  geoalign::RestartWithMallocTunables(argv);
  return geoalign::GeoalignMain(argc, argv);
}
