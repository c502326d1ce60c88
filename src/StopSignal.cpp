#include "src/StopSignal.h"

#include <csignal>

namespace soilbox {

namespace {

volatile std::sig_atomic_t gStopSignal = 0;
struct sigaction gPreviousInt {
}, gPreviousTerm{};

extern "C" void onStopSignal(int sig) {
  gStopSignal = sig;
  std::signal(sig, SIG_DFL);  // a second signal ends the process
}

}  // namespace

StopSignal::StopSignal() {
  gStopSignal = 0;
  struct sigaction a {};
  a.sa_handler = onStopSignal;
  sigemptyset(&a.sa_mask);
  a.sa_flags = 0;
  sigaction(SIGINT, &a, &gPreviousInt);
  sigaction(SIGTERM, &a, &gPreviousTerm);
}

StopSignal::~StopSignal() {
  sigaction(SIGINT, &gPreviousInt, nullptr);
  sigaction(SIGTERM, &gPreviousTerm, nullptr);
}

bool StopSignal::requested() const { return gStopSignal != 0; }
int StopSignal::signal() const { return gStopSignal; }

}  // namespace soilbox
