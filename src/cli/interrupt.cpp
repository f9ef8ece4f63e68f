/// \file
/// SIGINT / SIGTERM flag (interrupt.hpp).

#include "interrupt.hpp"

#include <signal.h>

#include <atomic>

namespace cannula::cli {

namespace {

// Written by the handler, read by the planner's threads: a lock-free atomic is both
// async-signal-safe and visible across threads.
std::atomic<int> received_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal flag must be lock-free");

extern "C" void onInterrupt(int signal_number) {
  received_signal.store(signal_number, std::memory_order_relaxed);
}

}  // namespace

void installInterruptHandler() {
  struct sigaction action {};
  action.sa_handler = onInterrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;  // interrupted reads and writes resume
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

bool interruptRequested() { return received_signal.load(std::memory_order_relaxed) != 0; }

int interruptSignal() { return received_signal.load(std::memory_order_relaxed); }

}  // namespace cannula::cli
