#include "pipeline/batch.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <mutex>
#include <thread>

#include "core/file_util.h"
#include "core/options.h"
#include "core/subprocess.h"
#include "core/timer.h"

namespace geoalign {

namespace fs = std::filesystem;

bool BatchOptions::IsValid(std::string* error) const {
  if (satellite.empty()) return *error = "satellite raster is required", false;
  if (jobs < 1 || jobs > 64) return *error = "--jobs must be in 1..64", false;
  if (threads < 0) return *error = "--threads must be >= 0", false;
  return true;
}

bool IsPhotoFileName(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".tif" || ext == ".tiff";
}

namespace {

// Whether `dir` holds a photo; an entry that cannot be read (a link loop) is
// not one. *problem says why `dir` itself cannot be listed.
bool HoldsPhotos(const fs::path& dir, std::string* problem) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
    std::error_code entry_ec;
    if (it->is_regular_file(entry_ec) && IsPhotoFileName(it->path())) return true;
  }
  if (ec) *problem = "cannot list the folder (" + ec.message() + ")";
  return false;
}

// The batch's own outputs in OUT (a flight named like one cannot have its workspace there).
bool IsBatchOutputName(const std::string& name) {
  return name == "summary.json" || name == "summary.html" || name == "summary-satellite.jpg" ||
         name == "summary-satellite.json";
}

}  // namespace

std::string StatusForExitCode(int code) {
  if (code == 0) return "ok";
  if (code == static_cast<int>(ExitCode::kNoAnswer)) return "rejected";
  return "failed";
}

ExitCode ExitCodeFromInt(int code) {
  switch (code) {
    case 0:
      return ExitCode::kOk;
    case 2:
      return ExitCode::kUsage;
    case 3:
      return ExitCode::kBadInput;
    case 4:
      return ExitCode::kNoAnswer;
    case 130:  // the flight's run was interrupted (SIGINT), or stopped (SIGTERM)
      return ExitCode::kInterrupted;
    case 143:
      return ExitCode::kTerminated;
    default:
      return ExitCode::kInternal;
  }
}

namespace {

Json FiguresFromReport(const fs::path& workspace) {
  const fs::path report = workspace / "outputs" / "report.json";
  std::error_code ec;
  if (!fs::exists(report, ec)) return Json::object();
  try {
    const Json r = ReadJsonFile(report);
    return r.value("summary", Json::object());
  } catch (const std::exception&) {
    return Json::object();
  }
}

}  // namespace

std::vector<Flight> FindFlights(const fs::path& survey_dir) {
  std::vector<Flight> flights;
  std::error_code ec;
  fs::directory_iterator it(survey_dir, ec);
  for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
    const fs::path& path = it->path();
    const std::string name = path.filename().string();
    if (name.empty() || name[0] == '.') continue;
    // Each entry's own error (a link loop, a dangling link) is that entry's,
    // never the whole survey's.
    std::error_code entry_ec;
    const bool is_dir = fs::is_directory(path, entry_ec);
    if (entry_ec && entry_ec != std::errc::no_such_file_or_directory) {
      flights.push_back(
          {name, path, path.string() + ": cannot be read (" + entry_ec.message() + ")"});
      continue;
    }
    if (!is_dir) continue;  // a file, or a dangling link
    std::string problem, nested_problem;
    if (HoldsPhotos(path, &problem)) {
      flights.push_back({name, path, ""});
    } else if (!problem.empty()) {
      flights.push_back({name, path, path.string() + ": " + problem});
    } else if (fs::is_directory(path / "images", entry_ec) &&
               HoldsPhotos(path / "images", &nested_problem)) {
      flights.push_back({name, path / "images", ""});
    } else if (!nested_problem.empty()) {
      flights.push_back(
          {name, path / "images", (path / "images").string() + ": " + nested_problem});
    }
  }
  for (Flight& f : flights) {
    if (f.problem.empty() && IsBatchOutputName(f.name)) {
      f.problem = "the flight folder '" + f.name +
                  "' has the name of one of the batch's own outputs (OUT/" + f.name +
                  "): rename it to run it";
    }
  }
  if (ec) throw BadInput(survey_dir.string(), "cannot list folder: " + ec.message());
  std::sort(flights.begin(), flights.end(),
            [](const Flight& a, const Flight& b) { return a.name < b.name; });
  return flights;
}

int ThreadsPerFlight(int threads, int jobs) {
  const int cores =
      threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  return std::max(1, cores / std::max(1, jobs));
}

namespace {

// The flight's last `error: ` line, else the tail of its output.
std::string FailureReason(const SubprocessResult& r, const std::string& last_error) {
  if (!r.started) return "could not start geoalign run: " + r.error;
  if (r.term_signal != 0) {
    return r.interrupted ? "interrupted" : "killed by signal " + std::to_string(r.term_signal);
  }
  return last_error.empty() ? r.TailText() : last_error;
}

}  // namespace

FlightResult RunFlight(const BatchOptions& options, const Flight& flight, const fs::path& workspace,
                       const std::string& executable, int threads,
                       const std::function<void(const std::string&)>& on_progress) {
  FlightResult result;
  result.flight = flight;
  result.workspace = workspace;
  const Stopwatch watch;
  fs::create_directories(workspace);
  SubprocessOptions so;
  so.argv = {executable,
             "run",
             "--images",
             flight.images_dir.string(),
             "--satellite",
             options.satellite,
             "--out",
             workspace.string(),
             "--json-progress",
             "--threads",
             std::to_string(std::max(0, threads))};
  if (options.force) so.argv.push_back("--force");
  so.argv.insert(so.argv.end(), options.run_args.begin(), options.run_args.end());
  so.log_path = (workspace / "run.log").string();
  std::string last_error;
  so.on_line = [&](const std::string& line) {
    if (line.rfind("error: ", 0) == 0) last_error = line.substr(7);
    if (!on_progress || line.empty() || line[0] != '{') return;
    try {
      const Json j = Json::parse(line);
      on_progress(j.value("stage", "") + " " + std::to_string(j.value("done", 0)) + "/" +
                  std::to_string(j.value("total", 0)));
    } catch (const std::exception&) {
    }
  };
  const SubprocessResult r = RunSubprocess(so);
  result.time_s = watch.Seconds();
  result.exit_code = r.started && r.term_signal == 0 ? r.exit_code : 1;
  result.reason = r.Succeeded() ? "" : FailureReason(r, last_error);
  result.status = StatusForExitCode(result.exit_code);
  result.figures = FiguresFromReport(workspace);
  return result;
}

namespace {

const char kFlightRecord[] = "batch-flight.json";

std::string AbsolutePath(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path), ec);
  return ec ? path : p.string();
}

}  // namespace

void WriteFlightRecord(const FlightResult& result, const std::string& satellite) {
  Json j;
  j["name"] = result.flight.name;
  j["status"] = result.status;
  j["exit_code"] = result.exit_code;
  j["reason"] = result.reason;
  j["time_s"] = result.time_s;
  j["job_id"] = result.job_id;
  j["satellite"] = AbsolutePath(satellite);
  fs::create_directories(result.workspace);
  WriteJsonFileAtomic(result.workspace / kFlightRecord, j);
}

std::optional<FlightResult> ReadFlightRecord(const Flight& flight, const fs::path& workspace,
                                             std::string* satellite) {
  std::error_code ec;
  if (!fs::exists(workspace / kFlightRecord, ec)) return std::nullopt;
  try {
    const Json j = ReadJsonFile(workspace / kFlightRecord);
    FlightResult r;
    r.flight = flight;
    r.workspace = workspace;
    r.status = j.at("status").get<std::string>();
    r.exit_code = j.at("exit_code").get<int>();
    r.reason = j.value("reason", "");
    r.time_s = j.value("time_s", 0.0);
    r.job_id = j.value("job_id", "");
    r.figures = FiguresFromReport(workspace);
    if (satellite) *satellite = j.value("satellite", "");
    return r;
  } catch (const std::exception&) {
    return std::nullopt;  // a torn or foreign file: the flight runs again
  }
}

std::optional<FlightResult> DoneEarlier(const BatchOptions& options, const Flight& flight,
                                        const fs::path& workspace) {
  if (options.force) return std::nullopt;
  std::string satellite;
  std::optional<FlightResult> r = ReadFlightRecord(flight, workspace, &satellite);
  if (!r || (r->status != "ok" && r->status != "rejected")) return std::nullopt;
  if (satellite != AbsolutePath(options.satellite)) return std::nullopt;
  r->skipped = true;
  return r;
}

void SetBatchExitCode(BatchReport* report) {
  report->exit_code = ExitCode::kOk;
  for (const auto& f : report->flights) {
    report->exit_code = MoreSevere(report->exit_code, ExitCodeFromInt(f.exit_code));
  }
}

namespace {

// What the batch's workers share; `mu` guards `report` and `finished`.
struct BatchRun {
  BatchRun(const BatchOptions& o, const std::vector<Flight>& f, const fs::path& out,
           const ProgressCallback& p)
      : options(o), flights(f), out_dir(out), progress(p) {}
  const BatchOptions& options;
  const std::vector<Flight>& flights;
  const fs::path& out_dir;
  const ProgressCallback& progress;
  std::string exe;
  int threads_per_flight = 1;
  BatchReport report;
  std::mutex mu;
  std::atomic<size_t> next{0};
  int finished = 0;

  int64_t Total() const { return static_cast<int64_t>(flights.size()); }
  void WriteSummary() { WriteBatchSummary(out_dir, report); }  // under mu
};

// Takes flights until none is left (or an interrupt), recording each.
void BatchWorker(BatchRun* run) {
  for (;;) {
    const size_t i = run->next.fetch_add(1);
    if (i >= run->flights.size() || InterruptRequested()) return;
    // Counted as finished up front: done earlier, or not runnable.
    if (run->report.flights[i].skipped || !run->flights[i].problem.empty()) continue;
    const Flight& flight = run->flights[i];
    FlightResult result =
        RunFlight(run->options, flight, run->report.flights[i].workspace, run->exe,
                  run->threads_per_flight, [run, &flight](const std::string& what) {
                    ReportProgress(run->progress, "batch", run->finished, run->Total(),
                                   flight.name + ": " + what);
                  });
    WriteFlightRecord(result, run->options.satellite);
    std::lock_guard<std::mutex> lock(run->mu);
    run->report.flights[i] = result;
    ++run->finished;
    run->WriteSummary();
    ReportProgress(run->progress, "batch", run->finished, run->Total(),
                   flight.name + ": " + result.status);
  }
}

// Flights that never ran are failed; the batch's code is the most serious.
void FinishBatch(BatchReport* report) {
  for (auto& f : report->flights) {
    if (f.status == "pending") {
      f.status = "failed";
      f.exit_code = 1;
      f.reason = "interrupted before it ran";
    }
  }
  SetBatchExitCode(report);
}

}  // namespace

BatchReport RunBatch(const BatchOptions& options, const fs::path& survey_dir,
                     const fs::path& out_dir, const ProgressCallback& progress) {
  ThrowIfInvalid(options, "batch options");
  const Stopwatch watch;
  const std::vector<Flight> flights = FindFlights(survey_dir);
  if (flights.empty()) {
    throw BadInput(survey_dir.string(), "no subfolder holds photos (.jpg/.jpeg/.png/.tif)");
  }
  BatchRun run{options, flights, out_dir, progress};
  run.exe = options.executable.empty() ? CurrentExecutablePath() : options.executable;
  fs::create_directories(out_dir);
  run.report.satellite = options.satellite;
  run.report.flights.resize(flights.size());
  for (size_t i = 0; i < flights.size(); ++i) {
    FlightResult& f = run.report.flights[i];
    f.flight = flights[i];
    f.workspace = out_dir / flights[i].name;
    if (!flights[i].problem.empty()) {  // recorded, never run (nor its workspace made)
      f.status = "failed";
      f.exit_code = static_cast<int>(ExitCode::kBadInput);
      f.reason = flights[i].problem;
      f.workspace.clear();
      ++run.finished;
      continue;
    }
    if (auto done = DoneEarlier(options, flights[i], f.workspace)) {
      f = *done;
      ++run.finished;
      continue;
    }
    f.status = "pending";
    f.reason = "not run yet";
  }
  {
    std::lock_guard<std::mutex> lock(run.mu);
    run.WriteSummary();
  }
  ReportProgress(progress, "batch", run.finished, run.Total());
  const int to_run = static_cast<int>(flights.size()) - run.finished;
  const int jobs = std::max(1, std::min<int>(options.jobs, to_run));
  // One flight at a time keeps `run`'s own --threads (0 = all cores): the
  // stages' fingerprints hold the thread count, so a workspace made by `run`
  // resumes under a one-job batch.
  run.threads_per_flight = jobs == 1 ? options.threads : ThreadsPerFlight(options.threads, jobs);
  std::vector<std::thread> threads;
  for (int t = 1; t < jobs; ++t) threads.emplace_back(BatchWorker, &run);
  BatchWorker(&run);
  for (auto& t : threads) t.join();
  FinishBatch(&run.report);
  run.report.time_s = watch.Seconds();
  run.WriteSummary();
  return std::move(run.report);
}

Json BatchSummaryJson(const BatchReport& report) {
  Json flights = Json::array();
  for (const auto& f : report.flights) {
    Json j;
    j["name"] = f.flight.name;
    j["status"] = f.status;
    j["exit_code"] = f.exit_code;
    j["reason"] = f.reason;
    j["workspace"] = f.workspace.string();
    j["images"] = f.flight.images_dir.string();
    j["time_s"] = f.time_s;
    j["figures"] = f.figures;
    if (report.engine == "slurm") j["job_id"] = f.job_id;
    j["skipped"] = f.skipped;
    flights.push_back(std::move(j));
  }
  Json j;
  j["engine"] = report.engine;
  if (report.engine == "slurm") {
    j["array_job_id"] = report.array_job_id;
    j["summary_job_id"] = report.summary_job_id;
  }
  j["flights"] = std::move(flights);
  j["exit_code"] = static_cast<int>(report.exit_code);
  j["time_s"] = report.time_s;
  return j;
}

}  // namespace geoalign
