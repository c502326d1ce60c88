// The progress line: rounded figures, elapsed time and an ETA from the rate so far (closed form:
// wall * (1 - done) / done), and the verbose figures.
#include <gtest/gtest.h>

#include <string>

#include "src/Replay.h"
#include "src/Runner.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"

TEST(Progress, ShowsElapsedEtaAndRoundedFigures) {
  soilbox::SceneConfig scene = soilbox::defaultScene();
  scene.sim.duration = 20.0;
  soilbox::Simulation sim(scene, soilbox::Replay::parse(soilbox::builtinPushReplay(), "push"));
  const long total = 1200;  // 20 s at 1/60 s
  EXPECT_EQ(soilbox::progressLine(sim, 20.0, total, 0.0, false),
            "soilbox: t 0.0 / 20.0 s (0%), elapsed 0:00, ETA 0:00, 0.00x real time");
  for (int k = 0; k < 30; ++k) sim.step();  // 0.5 s: 2.5 % done
  // 5 s of wall time for 2.5 %: 195 s to go.
  EXPECT_EQ(soilbox::progressLine(sim, 20.0, total, 5.0, false),
            "soilbox: t 0.5 / 20.0 s (2%), elapsed 0:05, ETA 3:15, 0.10x real time");
  const std::string v = soilbox::progressLine(sim, 20.0, total, 4000.0, true);
  EXPECT_EQ(
      v.rfind("soilbox: t 0.5 / 20.0 s (2%), elapsed 1:06:40, ETA 43:20:00, 0.00x real time, blade ", 0), 0u)
      << v;
  EXPECT_NE(v.find(" kN, particles 0, mass drift "), std::string::npos) << v;
  EXPECT_NE(v.find(", speed "), std::string::npos) << v;
}
