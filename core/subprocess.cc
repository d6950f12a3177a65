#include "core/subprocess.h"

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "core/huge_pages.h"

extern char** environ;

namespace geoalign {

namespace fs = std::filesystem;

std::string CurrentExecutablePath() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) return "";
  buf[n] = 0;
  return buf;
}

std::string SubprocessResult::TailText() const {
  std::string s;
  for (const auto& l : tail) {
    if (!s.empty()) s += " | ";
    s += l;
  }
  return s;
}

bool SubprocessOptions::IsValid(std::string* error) const {
  if (argv.empty() || argv[0].empty()) return *error = "empty command", false;
  if (tail_lines < 0) return *error = "tail_lines must be >= 0", false;
  return true;
}

SubprocessResult RunSubprocess(const SubprocessOptions& options) {
  SubprocessResult result;
  if (!options.IsValid(&result.error)) return result;  // not started, with the reason
  std::ofstream log;
  if (!options.log_path.empty()) {
    log.open(options.log_path, std::ios::app);
    if (!log) throw BadInput(options.log_path, "cannot open log file for writing");
  }

  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    result.error = std::string("pipe: ") + std::strerror(errno);
    return result;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  if (options.capture_stdout) {
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
  } else {
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  }
  posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
  // The child gets default signal dispositions, in its own process group so
  // a terminal Ctrl-C reaches us first and we decide.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t def;
  sigemptyset(&def);
  sigaddset(&def, SIGINT);
  sigaddset(&def, SIGTERM);
  posix_spawnattr_setsigdefault(&attr, &def);
  posix_spawnattr_setpgroup(&attr, 0);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETPGROUP);

  std::vector<char*> argv;
  for (const auto& a : options.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = 0;
  // geoalign's own programs keep the malloc tunables the launcher set; other
  // programs (COLMAP, Slurm's) get the user's environment as it was.
  const bool ours = fs::path(options.argv[0]).filename().string().rfind("geoalign", 0) == 0;
  std::vector<char*> env;
  if (!ours) env = EnvironmentWithoutOurTunables();
  const int rc =
      posix_spawnp(&pid, argv[0], &actions, &attr, argv.data(), ours ? environ : env.data());
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  ::close(fds[1]);
  if (rc != 0) {
    ::close(fds[0]);
    result.error = options.argv[0] + ": " + std::strerror(rc);
    return result;
  }
  result.started = true;

  std::deque<std::string> tail;
  std::string partial;
  auto emit = [&](const std::string& line) {
    if (log) log << line << '\n';
    if (options.on_line) options.on_line(line);
    tail.push_back(line);
    while (static_cast<int>(tail.size()) > options.tail_lines) tail.pop_front();
  };
  auto interrupt_time = std::chrono::steady_clock::time_point();
  bool sent_kill = false;
  char buf[8192];
  for (;;) {
    if (InterruptRequested() && !result.interrupted) {
      result.interrupted = true;
      ::kill(-pid, SIGTERM);
      interrupt_time = std::chrono::steady_clock::now();
    }
    if (result.interrupted && !sent_kill &&
        std::chrono::steady_clock::now() - interrupt_time > std::chrono::seconds(5)) {
      ::kill(-pid, SIGKILL);
      sent_kill = true;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int pr = ::poll(&p, 1, 200);
    if (pr < 0 && errno == EINTR) continue;
    if (pr <= 0) continue;
    const ssize_t n = ::read(fds[0], buf, sizeof(buf));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // EOF: every writer closed
    for (ssize_t i = 0; i < n; ++i) {
      const char c = buf[i];
      if (c == '\n' || c == '\r') {
        if (!partial.empty()) emit(partial);
        partial.clear();
      } else {
        partial.push_back(c);
      }
    }
  }
  if (!partial.empty()) emit(partial);
  ::close(fds[0]);

  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) result.term_signal = WTERMSIG(status);
  result.tail.assign(tail.begin(), tail.end());
  return result;
}

}  // namespace geoalign
