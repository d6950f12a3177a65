#include <cstdio>
#include <filesystem>

#include "app/cli.h"
#include "app/commands.h"
#include "core/subprocess.h"
#include "pipeline/batch.h"
#include "pipeline/batch_slurm.h"

namespace geoalign {

namespace {

struct BatchFlags {
  std::string survey, out, engine = "local", slurm_args;
  bool slurm_task = false, summarize_only = false;
  std::string array_job_id;
  std::string index_cache;  // default OUT/.index-cache, shared by the flights
  bool no_index_cache = false;
};

void AddBatchFlags(CLI::App* app, BatchFlags* f, BatchOptions* o, SlurmOptions* s) {
  app->add_option("--survey", f->survey, "Survey folder (one subfolder of photos per flight)");
  app->add_option("--satellite", o->satellite, "Georeferenced raster");
  app->add_option("--out", f->out, "Output folder (a workspace per flight)");
  app->add_option("--engine", f->engine, "Where the flights run: local or slurm")
      ->check(CLI::IsMember({"local", "slurm"}))
      ->capture_default_str();
  app->add_option("--jobs", o->jobs, "Flights run side by side (local engine)")
      ->capture_default_str();
  app->add_flag("--force", o->force, "Rerun flights already done, and every stage of them");
  app->add_option("--slurm-partition", s->partition, "sbatch --partition");
  app->add_option("--slurm-cpus", s->cpus_per_task, "sbatch --cpus-per-task (threads per flight)")
      ->capture_default_str();
  app->add_option("--slurm-mem", s->mem, "sbatch --mem per flight (e.g. 8G)");
  app->add_option("--slurm-time", s->time, "sbatch --time per flight (e.g. 30, 2:00:00)");
  app->add_option("--slurm-args", f->slurm_args, "More sbatch flags, e.g. \"--account=A --qos=Q\"");
  app->add_flag(
      "--no-wait", [s](int64_t) { s->wait = false; }, "Slurm: print the job ids and return");
  // The Slurm jobs' own commands.
  app->add_flag("--slurm-task", f->slurm_task)->group("");
  app->add_flag("--summarize-only", f->summarize_only,
                "Write the summary of a Slurm batch in --out from its flights' records");
  app->add_option("--slurm-array-job", f->array_job_id)->group("");
  app->add_option("--index-cache", f->index_cache,
                  "Folder where the satellite's prepared index is kept, shared by the flights "
                  "(default: OUT/.index-cache)");
  app->add_flag("--no-index-cache", f->no_index_cache, "Each flight prepares the satellite itself");
}

void RequireFlag(const std::string& value, const char* flag) {
  if (value.empty()) throw UsageError(std::string(flag) + " is required");
}

}  // namespace

int RunBatch(int argc, char** argv) {
  CLI::App app("Run the pipeline on every flight folder of a survey", "batch");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  BatchFlags f;
  BatchOptions options;
  SlurmOptions slurm;
  AddBatchFlags(&app, &f, &options, &slurm);
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireFlag(f.out, "--out");
  CliSession session(common);
  InstallInterruptHandlers();
  if (f.slurm_task) return RunSlurmTask(f.out);
  BatchReport report;
  if (f.summarize_only) {
    report = SummarizeSlurmBatch(f.out, f.array_job_id);
    WriteBatchSummary(f.out, report);
  } else {
    RequireFlag(f.survey, "--survey");
    RequireFlag(options.satellite, "--satellite");
    RequireDirectory(f.survey, "--survey");
    RequireReadableFile(options.satellite, "--satellite");
    options.threads = common.threads;
    // One index of the satellite for every flight and task (each `run` reads
    // it, the first to need an entry writes it).
    if (f.no_index_cache) {
      options.run_args.push_back("--no-index-cache");
    } else {
      const std::string dir = f.index_cache.empty()
                                  ? (std::filesystem::absolute(f.out) / ".index-cache").string()
                                  : std::filesystem::absolute(f.index_cache).string();
      options.run_args.insert(options.run_args.end(), {"--index-cache", dir});
    }
    slurm.extra_args = SplitSlurmArgs(f.slurm_args);
    report = f.engine == "slurm"
                 ? RunSlurmBatch(options, slurm, f.survey, f.out, session.progress())
                 : RunBatch(options, f.survey, f.out, session.progress());
  }
  int ok = 0, queued = 0;
  for (const auto& fl : report.flights) {
    ok += fl.status == "ok";
    queued += fl.status == "pending" || fl.status == "running";
  }
  if (queued > 0 && f.summarize_only) {
    std::printf("%d of %zu flights still queued in Slurm; summary: %s/summary.html\n", queued,
                report.flights.size(), f.out.c_str());
    return 0;
  }
  if (queued > 0) {
    std::printf(
        "submitted %d flights: Slurm array job %s, summary job %s; summary: %s/summary.html "
        "when job %s ends\n",
        queued, report.array_job_id.c_str(), report.summary_job_id.c_str(), f.out.c_str(),
        report.summary_job_id.c_str());
    return 0;
  }
  std::printf("%d of %zu flights georeferenced; summary: %s/summary.html\n", ok,
              report.flights.size(), f.out.c_str());
  return static_cast<int>(report.exit_code);
}

}  // namespace geoalign
