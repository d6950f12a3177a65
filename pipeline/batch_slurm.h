#pragma once
// The Slurm engine of `batch`: one array task per flight (`sbatch --array`),
// each running the same `geoalign run` child the local engine runs, in the
// flight's workspace; then a summary job that depends on the array
// (`afterany`) and writes summary.json/summary.html. State comes from
// `scontrol` (accounting may be off on small clusters: no sacct). A task that
// Slurm killed (time limit, scancel, node failure, memory) is `failed` with
// the reason, never `ok`, whatever its flight record says.
//
// Files under OUT/.batch/: plan.json (the flights of this submission, each
// with its array index or -1 when done earlier), job.sh (the batch script:
// `exec "$@"`), slurm-*.out (the tasks' own stdout; each flight's log is
// OUT/NAME/run.log). OUT must be on a filesystem the nodes share.

#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/batch.h"

namespace geoalign {

struct SlurmOptions {
  std::string partition;  // --partition; empty = the cluster's default
  int cpus_per_task = 1;  // --cpus-per-task; each flight's run uses as many threads
  std::string mem;        // --mem per task (e.g. "4G"); empty = the cluster's default
  std::string time;       // --time per task (e.g. "30", "2:00:00"); empty = the partition's
  std::vector<std::string> extra_args;  // more sbatch flags, for the tasks and the summary job
  bool wait = true;                     // wait for the summary job (else return once submitted)
  double poll_interval_s = 2;           // how often the wait asks scontrol
  // The program the tasks and the summary job run (`PROGRAM batch --out OUT
  // --slurm-task`); empty = this process's executable.
  std::string task_program;

  bool IsValid(std::string* error) const;
};

struct SlurmSubmission {
  std::string array_job_id;    // empty when every flight was done earlier
  std::string summary_job_id;  // empty when nothing was submitted
  int flights_submitted = 0;
  int flights_skipped = 0;  // done by an earlier batch
};

// Splits --slurm-args on whitespace.
std::vector<std::string> SplitSlurmArgs(const std::string& args);

// Submits the flights of the survey that are not done yet. Throws Error
// (exit 3) naming sbatch's message when it refuses, or when a batch
// submitted earlier into OUT is still queued.
SlurmSubmission SubmitSlurmBatch(const BatchOptions& options, const SlurmOptions& slurm,
                                 const std::filesystem::path& survey_dir,
                                 const std::filesystem::path& out_dir);

// Inside array task SLURM_ARRAY_TASK_ID: runs that flight of OUT's plan,
// writes its record and returns its exit code.
int RunSlurmTask(const std::filesystem::path& out_dir);

// The batch's report from the plan, the flight records and Slurm's states of
// the tasks (array `array_job_id`, empty = the plan's); the caller writes it
// (WriteBatchSummary). Tasks still queued are "pending"/"running".
BatchReport SummarizeSlurmBatch(const std::filesystem::path& out_dir,
                                const std::string& array_job_id);

// Submits, then (slurm.wait) waits for the summary job and returns the
// summary. Without wait, the report holds the job ids and pending flights.
BatchReport RunSlurmBatch(const BatchOptions& options, const SlurmOptions& slurm,
                          const std::filesystem::path& survey_dir,
                          const std::filesystem::path& out_dir, const ProgressCallback& progress);

// A Slurm job's (or array task's) state from `scontrol show job -o`, e.g.
// "RUNNING", "TIMEOUT"; empty when Slurm no longer knows the job.
std::string SlurmJobState(const std::string& job_id);

}  // namespace geoalign
