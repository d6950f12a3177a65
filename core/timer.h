#pragma once
// Wall-clock timing of a stage or a step: `Stopwatch watch; ...; watch.Seconds()`.

#include <chrono>

namespace geoalign {

// Starts on construction; Seconds() is the wall time since then (or since
// the last Restart()), on the steady clock.
class Stopwatch {
 public:
  Stopwatch() : start_(Clock::now()) {}
  void Restart() { start_ = Clock::now(); }
  double Seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_;
};

}  // namespace geoalign
