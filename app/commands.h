#pragma once
// The subcommand table (in the manner of COLMAP's colmap.cc). Each RunX is a
// thin function: parse, validate paths, call the library, return an exit
// code. Errors thrown as geoalign::Error are mapped by RunSubcommand().

#include <string>
#include <vector>

namespace geoalign {

// argv[0] is the subcommand's name.
using SubcommandFn = int (*)(int argc, char** argv);

struct Subcommand {
  const char* name;
  const char* summary;
  SubcommandFn run;
};

int RunSynth(int argc, char** argv);
int RunReconstruct(int argc, char** argv);
int RunRender(int argc, char** argv);
int RunRegister(int argc, char** argv);
int RunGeoref(int argc, char** argv);
int RunPipeline(int argc, char** argv);  // "run"
int RunLocate(int argc, char** argv);
int RunMerge(int argc, char** argv);
int RunBatch(int argc, char** argv);
int RunVersion(int argc, char** argv);

const std::vector<Subcommand>& Subcommands();

// Runs one subcommand (argv[0] its name), mapping what it throws to exit
// codes and `error: ...` lines on stderr (app/guarded.cc).
int RunGuarded(SubcommandFn run, int argc, char** argv);

// The whole CLI: `geoalign SUB ...`. Returns the process exit code; prints
// `error: ...` lines to stderr for failures.
int GeoalignMain(int argc, char** argv);

}  // namespace geoalign
