#pragma once
// Wall time per stage of the step (seconds), for the summary and the metrics. Reading the clock
// never influences the physics.
#include <array>
#include <chrono>
#include <cstddef>

namespace soilbox {

enum class Stage : std::size_t {
  Controls,
  Vehicle,
  Excavation,
  Dem,
  Settle,
  Avalanche,
  Ledger,
  Metrics,
  Render,
  Count
};

constexpr std::array<const char*, static_cast<std::size_t>(Stage::Count)> kStageNames = {
    "controls", "vehicle", "excavation", "dem", "settle", "avalanche", "ledger", "metrics", "render"};

struct Profile {
  std::array<double, static_cast<std::size_t>(Stage::Count)> total{};  ///< s, whole run
  std::array<double, static_cast<std::size_t>(Stage::Count)> last{};   ///< s, last step

  void add(Stage s, double seconds) {
    total[static_cast<std::size_t>(s)] += seconds;
    last[static_cast<std::size_t>(s)] += seconds;
  }
  void beginStep() { last.fill(0.0); }
};

/// Times a scope into one stage of a profile.
class StageTimer {
 public:
  StageTimer(Profile& p, Stage s) : profile_(p), stage_(s), start_(Clock::now()) {}
  ~StageTimer() { profile_.add(stage_, std::chrono::duration<double>(Clock::now() - start_).count()); }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;

 private:
  using Clock = std::chrono::steady_clock;
  Profile& profile_;
  Stage stage_;
  Clock::time_point start_;
};

}  // namespace soilbox
