#include "core/workspace_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include "core/error.h"

namespace geoalign {

namespace fs = std::filesystem;

namespace {

std::string ReadAll(int fd) {
  std::string s;
  char buf[512];
  if (::lseek(fd, 0, SEEK_SET) < 0) return s;
  ssize_t n;
  while ((n = ::read(fd, buf, sizeof(buf))) > 0 && s.size() < 4096) s.append(buf, n);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

std::string HostName() {
  char host[256] = {};
  if (::gethostname(host, sizeof(host) - 1) != 0) return "unknown";
  return host;
}

std::string NowUtc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace

fs::path WorkspaceLock::LockPath(const fs::path& workspace) { return workspace / ".geoalign.lock"; }

WorkspaceLock::WorkspaceLock(const fs::path& workspace, const std::string& command)
    : path_(LockPath(workspace)) {
  // The file may be removed by the holder between our open and our flock:
  // then the lock we got is on a dead inode, and we try again.
  for (int attempt = 0; attempt < 10; ++attempt) {
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) {
      throw BadInput(workspace.string(),
                     std::string("cannot create the workspace lock: ") + std::strerror(errno));
    }
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      const std::string holder = ReadAll(fd_);
      ::close(fd_);
      fd_ = -1;
      if (err == EWOULDBLOCK) {
        throw BadInput(workspace.string(),
                       "workspace in use by another geoalign (" +
                           (holder.empty() ? std::string("holder unknown") : holder) + "; lock " +
                           path_.string() + "): wait for it or use another --out");
      }
      throw BadInput(workspace.string(),
                     std::string("cannot lock the workspace: ") + std::strerror(err));
    }
    struct stat held {
    }, now{};
    if (::fstat(fd_, &held) == 0 && ::stat(path_.c_str(), &now) == 0 && held.st_ino == now.st_ino &&
        held.st_dev == now.st_dev) {
      break;
    }
    ::close(fd_);
    fd_ = -1;
  }
  if (fd_ < 0) throw BadInput(workspace.string(), "cannot lock the workspace (it keeps changing)");
  took_over_ = ReadAll(fd_);
  const std::string me = "pid " + std::to_string(::getpid()) + " host " + HostName() + " command " +
                         command + " since " + NowUtc() + "\n";
  // A failed write leaves the lock held all the same, only its holder unnamed.
  if (::ftruncate(fd_, 0) == 0) {
    const ssize_t written = ::pwrite(fd_, me.data(), me.size(), 0);
    (void)written;
  }
}

WorkspaceLock::~WorkspaceLock() {
  if (fd_ < 0) return;
  std::error_code ec;
  fs::remove(path_, ec);  // while still held: no one can lock the old inode after us
  ::close(fd_);
}

}  // namespace geoalign
