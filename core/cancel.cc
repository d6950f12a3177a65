#include "core/cancel.h"

#include <csignal>
#include <cstring>

namespace geoalign {
namespace {

volatile std::sig_atomic_t g_interrupt_signal = 0;

void OnSignal(int signal) { g_interrupt_signal = signal; }

std::string SignalName(int signal) {
  if (signal == SIGINT) return "SIGINT";
  if (signal == SIGTERM) return "SIGTERM";
  return "signal " + std::to_string(signal);
}

}  // namespace

void InstallInterruptHandlers() {
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool InterruptRequested() { return g_interrupt_signal != 0; }
int InterruptSignal() { return g_interrupt_signal; }
int InterruptExitCode() { return 128 + (g_interrupt_signal != 0 ? g_interrupt_signal : SIGINT); }
void ClearInterruptForTesting() { g_interrupt_signal = 0; }
void RequestInterruptForTesting(int signal) { g_interrupt_signal = signal; }

Interrupted::Interrupted(const std::string& where)
    : std::runtime_error("interrupted by " + SignalName(InterruptSignal()) + " (" + where + ")"),
      signal_(InterruptSignal()) {}

void ThrowIfInterrupted(const std::string& where) {
  if (InterruptRequested()) throw Interrupted(where);
}

}  // namespace geoalign
