#pragma once
// SIGINT and SIGTERM during a run: the first one asks the run to stop at the end of the step it
// is in (the outputs are then closed whole and the summary says "ended": "interrupted", exit
// code 130); a second one ends the process at once (the default action), leaving the old files
// or none, never half a file (only .part files can remain then).
namespace soilbox {

/// Installs the handlers for its lifetime and restores the previous ones when destroyed.
class StopSignal {
 public:
  StopSignal();
  ~StopSignal();
  StopSignal(const StopSignal&) = delete;
  StopSignal& operator=(const StopSignal&) = delete;
  /// True once SIGINT or SIGTERM arrived.
  bool requested() const;
  /// The signal that arrived (0 if none).
  int signal() const;
};

}  // namespace soilbox
