#include "pipeline/batch_slurm.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include "core/file_util.h"
#include "core/options.h"
#include "core/subprocess.h"
#include "core/timer.h"

namespace geoalign {

namespace fs = std::filesystem;

bool SlurmOptions::IsValid(std::string* error) const {
  if (cpus_per_task < 1 || cpus_per_task > 1024) {
    return *error = "--slurm-cpus must be in 1..1024", false;
  }
  if (poll_interval_s <= 0) return *error = "the poll interval must be positive", false;
  for (const std::string& a : extra_args) {
    if (a.rfind("--array", 0) == 0 || a.rfind("--dependency", 0) == 0 || a == "-a" || a == "-d") {
      return *error = "--slurm-args must not set " + a + " (batch sets it)", false;
    }
  }
  return true;
}

std::vector<std::string> SplitSlurmArgs(const std::string& args) {
  std::vector<std::string> out;
  std::istringstream in(args);
  for (std::string a; in >> a;) out.push_back(a);
  return out;
}

namespace {

// One record of `scontrol show job -o`: the fields batch uses.
struct SlurmRecord {
  std::string job_id, array_job_id, array_task_id, state, reason, time_limit, node_list;
};

// `scontrol show job -o` prints one line of KEY=VALUE words per job (per
// array task, pending ones merged as ArrayTaskId=3-5). The fields used here
// come before Command=, the one that may hold spaces.
std::vector<SlurmRecord> ParseScontrol(const std::vector<std::string>& lines) {
  std::vector<SlurmRecord> records;
  for (const std::string& line : lines) {
    if (line.rfind("JobId=", 0) != 0) continue;
    SlurmRecord r;
    std::istringstream in(line);
    for (std::string word; in >> word;) {
      const size_t eq = word.find('=');
      if (eq == std::string::npos) continue;
      const std::string key = word.substr(0, eq), value = word.substr(eq + 1);
      if (key == "Command") break;
      if (key == "JobId") r.job_id = value;
      if (key == "ArrayJobId") r.array_job_id = value;
      if (key == "ArrayTaskId") r.array_task_id = value;
      if (key == "JobState") r.state = value;
      if (key == "Reason") r.reason = value;
      if (key == "TimeLimit") r.time_limit = value;
      if (key == "NodeList") r.node_list = value;
    }
    records.push_back(r);
  }
  return records;
}

struct CommandOutput {
  bool ok = false;
  std::vector<std::string> lines;
  std::string error;  // the program's message when it failed
};

CommandOutput RunSlurmCommand(const std::vector<std::string>& argv) {
  SubprocessOptions so;
  so.argv = argv;
  CommandOutput out;
  so.on_line = [&out](const std::string& line) { out.lines.push_back(line); };
  const SubprocessResult r = RunSubprocess(so);
  out.ok = r.Succeeded();
  if (!r.started) {
    out.error = argv[0] + " could not be run (is Slurm installed?): " + r.error;
  } else if (!out.ok) {
    out.error = r.TailText().empty() ? argv[0] + " failed" : r.TailText();
  }
  return out;
}

std::vector<SlurmRecord> ScontrolJobs(const std::string& job_id) {
  const CommandOutput out = RunSlurmCommand({"scontrol", "show", "job", "-o", job_id});
  return out.ok ? ParseScontrol(out.lines) : std::vector<SlurmRecord>{};
}

bool IsActiveState(const std::string& state) {
  return state == "PENDING" || state == "RUNNING" || state == "CONFIGURING" ||
         state == "COMPLETING" || state == "SUSPENDED" || state == "REQUEUED" ||
         state == "RESIZING" || state == "SIGNALING" || state == "STAGE_OUT" ||
         state == "STOPPED" || state == "REQUEUE_HOLD" || state == "REQUEUE_FED";
}

// Why Slurm ended a task, when it killed it; empty for COMPLETED and FAILED
// (the task itself ended: its flight record says how).
std::string SlurmKillReason(const SlurmRecord& r) {
  const std::string task = "Slurm task " + r.array_job_id + "_" + r.array_task_id + " ";
  if (r.state == "TIMEOUT") return task + "killed at its time limit (" + r.time_limit + ")";
  if (r.state == "CANCELLED") return task + "cancelled (scancel)";
  if (r.state == "NODE_FAIL") {  // Reason NodeDown; the array is --no-requeue
    const bool named = !r.node_list.empty() && r.node_list != "(null)";
    const bool why = !r.reason.empty() && r.reason != "None";
    return task + "killed: its node failed" +
           (named || why ? " (" + (named ? "node " + r.node_list : "") +
                               (named && why ? ", " : "") + (why ? r.reason : "") + ")"
                         : "");
  }
  if (r.state == "OUT_OF_MEMORY") return task + "killed: out of memory (--slurm-mem)";
  if (r.state == "PREEMPTED") return task + "preempted";
  if (r.state == "BOOT_FAIL" || r.state == "DEADLINE") return task + "killed: " + r.state;
  return "";
}

// Array index -> record, pending ranges ("3-5", "3-5%2", "1,4") expanded.
std::map<int, SlurmRecord> TasksByIndex(const std::vector<SlurmRecord>& records) {
  std::map<int, SlurmRecord> by_index;
  for (const SlurmRecord& r : records) {
    std::string ids = r.array_task_id.substr(0, r.array_task_id.find('%'));
    std::istringstream in(ids);
    for (std::string part; std::getline(in, part, ',');) {
      const size_t dash = part.find('-');
      try {
        const int a = std::stoi(part.substr(0, dash));
        const int b = dash == std::string::npos ? a : std::stoi(part.substr(dash + 1));
        for (int i = a; i <= b; ++i) {
          by_index[i] = r;
          by_index[i].array_task_id = std::to_string(i);
        }
      } catch (const std::exception&) {
      }
    }
  }
  return by_index;
}

fs::path BatchDir(const fs::path& out_dir) { return out_dir / ".batch"; }
fs::path PlanPath(const fs::path& out_dir) { return BatchDir(out_dir) / "plan.json"; }

std::string Absolute(const fs::path& p) { return fs::absolute(p).lexically_normal().string(); }

// The plan of a submission: the batch options and every flight, with its
// array index (-1: done earlier, not submitted; -2: not runnable, its
// problem recorded in the plan).
Json MakePlan(const BatchOptions& options, const SlurmOptions& slurm,
              const std::vector<Flight>& flights, const fs::path& out_dir,
              std::vector<int>* task_of_flight) {
  Json plan;
  plan["engine"] = "slurm";
  plan["satellite"] = Absolute(options.satellite);
  plan["force"] = options.force;
  plan["run_args"] = options.run_args;
  plan["executable"] = options.executable.empty() ? slurm.task_program : options.executable;
  plan["cpus_per_task"] = slurm.cpus_per_task;
  plan["array_job_id"] = "";
  plan["summary_job_id"] = "";
  Json list = Json::array();
  int next_task = 0;
  for (const Flight& f : flights) {
    if (!f.problem.empty()) {
      task_of_flight->push_back(-2);
      list.push_back({{"name", f.name},
                      {"images", Absolute(f.images_dir)},
                      {"workspace", ""},
                      {"task", -2},
                      {"problem", f.problem}});
      continue;
    }
    const bool done = DoneEarlier(options, f, out_dir / f.name).has_value();
    task_of_flight->push_back(done ? -1 : next_task++);
    list.push_back({{"name", f.name},
                    {"images", Absolute(f.images_dir)},
                    {"workspace", Absolute(out_dir / f.name)},
                    {"task", task_of_flight->back()}});
  }
  plan["flights"] = std::move(list);
  return plan;
}

BatchOptions OptionsFromPlan(const Json& plan) {
  BatchOptions o;
  o.satellite = plan.at("satellite").get<std::string>();
  o.force = plan.value("force", false);
  o.run_args = plan.value("run_args", std::vector<std::string>{});
  o.executable = plan.at("executable").get<std::string>();
  return o;
}

Json ReadPlan(const fs::path& out_dir) {
  std::error_code ec;
  if (!fs::exists(PlanPath(out_dir), ec)) {
    throw BadInput(PlanPath(out_dir).string(), "no Slurm batch plan (was the batch submitted?)");
  }
  return ReadJsonFile(PlanPath(out_dir));
}

// sbatch --parsable prints "ID" or "ID;CLUSTER".
std::string Sbatch(const std::vector<std::string>& argv) {
  const CommandOutput out = RunSlurmCommand(argv);
  if (out.ok) {
    for (const std::string& line : out.lines) {
      std::string id = line.substr(0, line.find(';'));
      const auto digit = [](unsigned char c) { return std::isdigit(c) != 0; };
      if (!id.empty() && std::all_of(id.begin(), id.end(), digit)) return id;
    }
  }
  throw Error(ExitCode::kBadInput,
              "sbatch refused the batch: " + (out.error.empty() ? "no job id" : out.error));
}

// `defaults` come before --slurm-args, which may override them.
std::vector<std::string> CommonSbatchArgs(const SlurmOptions& slurm, const fs::path& out_dir,
                                          const std::string& name,
                                          const std::vector<std::string>& defaults = {}) {
  std::vector<std::string> a = {"sbatch", "--parsable", "--job-name=" + name,
                                "--chdir=" + Absolute(out_dir)};
  if (!slurm.partition.empty()) a.push_back("--partition=" + slurm.partition);
  a.insert(a.end(), defaults.begin(), defaults.end());
  a.insert(a.end(), slurm.extra_args.begin(), slurm.extra_args.end());
  return a;
}

void RefuseIfStillQueued(const fs::path& out_dir) {
  std::error_code ec;
  if (!fs::exists(PlanPath(out_dir), ec)) return;
  try {
    const std::string id = ReadJsonFile(PlanPath(out_dir)).value("summary_job_id", "");
    if (!id.empty() && IsActiveState(SlurmJobState(id))) {
      throw BadInput(out_dir.string(),
                     "a Slurm batch submitted earlier is still queued (summary "
                     "job " +
                         id + "); wait for it or scancel it");
    }
  } catch (const nlohmann::json::exception&) {
  }
}

}  // namespace

std::string SlurmJobState(const std::string& job_id) {
  const std::vector<SlurmRecord> records = ScontrolJobs(job_id);
  return records.empty() ? "" : records.front().state;
}

SlurmSubmission SubmitSlurmBatch(const BatchOptions& options, const SlurmOptions& slurm_in,
                                 const fs::path& survey_dir, const fs::path& out_dir) {
  ThrowIfInvalid(options, "batch options");
  ThrowIfInvalid(slurm_in, "Slurm options");
  SlurmOptions slurm = slurm_in;
  if (slurm.task_program.empty()) slurm.task_program = CurrentExecutablePath();
  const std::vector<Flight> flights = FindFlights(survey_dir);
  if (flights.empty()) {
    throw BadInput(survey_dir.string(), "no subfolder holds photos (.jpg/.jpeg/.png/.tif)");
  }
  RefuseIfStillQueued(out_dir);
  fs::create_directories(BatchDir(out_dir));
  std::vector<int> task_of_flight;
  Json plan = MakePlan(options, slurm, flights, out_dir, &task_of_flight);
  SlurmSubmission sub;
  sub.flights_submitted = static_cast<int>(
      std::count_if(task_of_flight.begin(), task_of_flight.end(), [](int t) { return t >= 0; }));
  sub.flights_skipped = static_cast<int>(flights.size()) - sub.flights_submitted;
  WriteJsonFileAtomic(PlanPath(out_dir), plan);
  if (sub.flights_submitted == 0) return sub;

  const fs::path script = BatchDir(out_dir) / "job.sh";
  WriteFileAtomic(script,
                  "#!/bin/sh\n# geoalign batch --engine slurm: runs its arguments\nexec \"$@\"\n");
  ::chmod(script.c_str(), 0755);
  const std::string out = Absolute(out_dir);
  // --no-requeue: a task whose node fails ends NODE_FAIL (failed, with the
  // reason) instead of Slurm's default of running it again later under the
  // same id; `--slurm-args=--requeue` restores that.
  std::vector<std::string> array =
      CommonSbatchArgs(slurm, out_dir, "geoalign-batch", {"--no-requeue"});
  array.push_back("--array=0-" + std::to_string(sub.flights_submitted - 1));
  array.push_back("--output=" + Absolute(BatchDir(out_dir)) + "/slurm-%A_%a.out");
  array.push_back("--cpus-per-task=" + std::to_string(slurm.cpus_per_task));
  if (!slurm.mem.empty()) array.push_back("--mem=" + slurm.mem);
  if (!slurm.time.empty()) array.push_back("--time=" + slurm.time);
  array.insert(array.end(),
               {Absolute(script), slurm.task_program, "batch", "--out", out, "--slurm-task"});
  sub.array_job_id = Sbatch(array);

  std::vector<std::string> summary = CommonSbatchArgs(slurm, out_dir, "geoalign-summary");
  summary.insert(summary.end(),
                 {"--dependency=afterany:" + sub.array_job_id, "--kill-on-invalid-dep=no",
                  "--output=" + Absolute(BatchDir(out_dir)) + "/slurm-%j.out", "--cpus-per-task=1",
                  "--mem=1G", Absolute(script), slurm.task_program, "batch", "--out", out,
                  "--summarize-only", "--slurm-array-job", sub.array_job_id});
  sub.summary_job_id = Sbatch(summary);
  plan["array_job_id"] = sub.array_job_id;
  plan["summary_job_id"] = sub.summary_job_id;
  WriteJsonFileAtomic(PlanPath(out_dir), plan);
  return sub;
}

int RunSlurmTask(const fs::path& out_dir) {
  const char* index_env = std::getenv("SLURM_ARRAY_TASK_ID");
  if (!index_env) throw UsageError("--slurm-task runs inside a Slurm array task only");
  const int index = std::atoi(index_env);
  const Json plan = ReadPlan(out_dir);
  const BatchOptions options = OptionsFromPlan(plan);
  const char* cpus = std::getenv("SLURM_CPUS_PER_TASK");
  const int threads = cpus ? std::max(1, std::atoi(cpus)) : plan.value("cpus_per_task", 1);
  const char* array = std::getenv("SLURM_ARRAY_JOB_ID");
  for (const Json& f : plan.at("flights")) {
    if (f.at("task").get<int>() != index) continue;
    const Flight flight{f.at("name").get<std::string>(), f.at("images").get<std::string>(), ""};
    FlightResult r = RunFlight(options, flight, f.at("workspace").get<std::string>(),
                               options.executable, threads, nullptr);
    r.job_id = std::string(array ? array : "?") + "_" + index_env;
    if (InterruptRequested()) {  // Slurm is stopping the task: never ok, even if run said so
      r.status = "failed";
      r.exit_code = 1;
      r.reason = "Slurm task " + r.job_id + " stopped by a signal (time limit, scancel or node)";
    }
    WriteFlightRecord(r, options.satellite);
    return r.exit_code;
  }
  throw BadInput(PlanPath(out_dir).string(), "no flight for array task " + std::string(index_env));
}

namespace {

// One submitted flight's result: Slurm's verdict on a killed task wins over
// the flight record; a record from another task (an earlier batch) is stale.
FlightResult SubmittedFlightResult(const Flight& flight, const fs::path& workspace,
                                   const std::string& task_id,
                                   const std::optional<SlurmRecord>& slurm) {
  std::optional<FlightResult> record = ReadFlightRecord(flight, workspace, nullptr);
  if (record && record->job_id != task_id) record.reset();
  FlightResult r = record.value_or(FlightResult{});
  r.flight = flight;
  r.workspace = workspace;
  r.job_id = task_id;
  const std::string state = slurm ? slurm->state : "";
  if (IsActiveState(state) && !record) {
    r.status = state == "PENDING" ? "pending" : "running";
    r.exit_code = 1;
    r.reason = "Slurm task " + task_id + " " + state;
  } else if (slurm && !SlurmKillReason(*slurm).empty()) {
    r.status = "failed";
    r.exit_code = 1;
    r.reason = SlurmKillReason(*slurm);
  } else if (!record) {
    r.status = "failed";
    r.exit_code = 1;
    r.reason = "Slurm task " + task_id + " ended without a flight record (state " +
               (state.empty() ? "no longer known to Slurm" : state) + "; see .batch/slurm-" +
               task_id + ".out)";
  }
  return r;
}

}  // namespace

BatchReport SummarizeSlurmBatch(const fs::path& out_dir, const std::string& array_job_id_in) {
  const Json plan = ReadPlan(out_dir);
  const std::string array_job_id =
      array_job_id_in.empty() ? plan.value("array_job_id", "") : array_job_id_in;
  BatchReport report;
  report.engine = "slurm";
  report.array_job_id = array_job_id;
  report.summary_job_id = plan.value("summary_job_id", "");
  report.satellite = plan.value("satellite", "");
  if (const char* me = std::getenv("SLURM_JOB_ID"); me && report.summary_job_id.empty()) {
    report.summary_job_id = me;
  }
  const std::map<int, SlurmRecord> tasks = array_job_id.empty()
                                               ? std::map<int, SlurmRecord>{}
                                               : TasksByIndex(ScontrolJobs(array_job_id));
  for (const Json& f : plan.at("flights")) {
    const Flight flight{f.at("name").get<std::string>(), f.at("images").get<std::string>(), ""};
    const fs::path workspace = f.at("workspace").get<std::string>();
    const int index = f.at("task").get<int>();
    if (index == -2) {  // not runnable (FindFlights' problem): failed, never submitted
      FlightResult r;
      r.flight = flight;
      r.exit_code = static_cast<int>(ExitCode::kBadInput);
      r.reason = f.value("problem", "");
      report.flights.push_back(r);
      continue;
    }
    if (index < 0) {
      std::optional<FlightResult> done = ReadFlightRecord(flight, workspace, nullptr);
      FlightResult r = done.value_or(FlightResult{});
      if (!done) r.reason = "its flight record from an earlier batch is gone";
      r.flight = flight;
      r.workspace = workspace;
      r.skipped = true;
      report.flights.push_back(r);
      continue;
    }
    const auto it = tasks.find(index);
    report.flights.push_back(SubmittedFlightResult(
        flight, workspace, array_job_id + "_" + std::to_string(index),
        it == tasks.end() ? std::nullopt : std::optional<SlurmRecord>(it->second)));
  }
  SetBatchExitCode(&report);
  for (const auto& f : report.flights) report.time_s = std::max(report.time_s, f.time_s);
  return report;
}

namespace {

// Polls until the summary job has left the queue, reporting the array's
// progress. Throws on an interrupt (the jobs keep running).
void WaitForSummaryJob(const SlurmSubmission& sub, double poll_s,
                       const ProgressCallback& progress) {
  const auto poll = std::chrono::milliseconds(static_cast<int>(poll_s * 1000));
  for (;;) {
    if (InterruptRequested()) {
      throw Error(ExitCode::kInternal, "interrupted while waiting; Slurm jobs " + sub.array_job_id +
                                           " and " + sub.summary_job_id +
                                           " keep running (scancel them to stop)");
    }
    const std::map<int, SlurmRecord> tasks = TasksByIndex(ScontrolJobs(sub.array_job_id));
    int64_t ended = 0, running = 0;
    for (const auto& [i, r] : tasks) {
      ended += !IsActiveState(r.state);
      running += r.state == "RUNNING";
    }
    if (tasks.empty()) ended = sub.flights_submitted;  // the records expired
    ReportProgress(progress, "slurm", ended, sub.flights_submitted,
                   "array " + sub.array_job_id + ": " + std::to_string(running) + " running");
    if (!IsActiveState(SlurmJobState(sub.summary_job_id))) return;
    std::this_thread::sleep_for(poll);
  }
}

}  // namespace

BatchReport RunSlurmBatch(const BatchOptions& options, const SlurmOptions& slurm,
                          const fs::path& survey_dir, const fs::path& out_dir,
                          const ProgressCallback& progress) {
  const Stopwatch watch;
  const SlurmSubmission sub = SubmitSlurmBatch(options, slurm, survey_dir, out_dir);
  if (sub.flights_submitted == 0 || !slurm.wait) {
    // Not written when jobs are queued: the summary job writes the summary.
    BatchReport report = SummarizeSlurmBatch(out_dir, sub.array_job_id);
    report.summary_job_id = sub.summary_job_id;
    if (sub.flights_submitted == 0) WriteBatchSummary(out_dir, report);
    return report;
  }
  WaitForSummaryJob(sub, slurm.poll_interval_s, progress);
  // The same summary the summary job wrote (made again here in case that job
  // failed or was cancelled), with the batch's wall time.
  BatchReport report = SummarizeSlurmBatch(out_dir, sub.array_job_id);
  report.time_s = watch.Seconds();
  WriteBatchSummary(out_dir, report);
  return report;
}

}  // namespace geoalign
