// Keyboard replays: parsing (keys, states, times, line numbers), comments and blank lines,
// stateAt (events at or before t, applied in order), and the compiled-in push replay.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "src/InputError.h"
#include "src/Replay.h"

using namespace soilbox;

namespace {

bool same(const vehicle::KeyState& a, const vehicle::KeyState& b) {
  return a.forward == b.forward && a.backward == b.backward && a.left == b.left && a.right == b.right &&
         a.bladeUp == b.bladeUp && a.bladeDown == b.bladeDown && a.brake == b.brake;
}

}  // namespace

TEST(Replay, ParsesEventsWithTimesKeysStatesAndLines) {
  const Replay r = Replay::parse("0 W down\n0.5 A down\n1.25 A up\n2 SPACE down\n", "r.keys");
  ASSERT_EQ(r.events().size(), 4u);
  EXPECT_EQ(r.events()[0].time, 0.0);
  EXPECT_EQ(r.events()[0].key, Key::W);
  EXPECT_TRUE(r.events()[0].down);
  EXPECT_EQ(r.events()[2].time, 1.25);
  EXPECT_EQ(r.events()[2].key, Key::A);
  EXPECT_FALSE(r.events()[2].down);
  EXPECT_EQ(r.events()[3].key, Key::Space);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(r.events()[k].line, k + 1);
  EXPECT_EQ(r.endTime(), 2.0);
}

TEST(Replay, SkipsCommentsBlankLinesAndCarriageReturns) {
  const Replay r = Replay::parse(
      "# a header comment\n\n   \n1.0 W down   # drive\r\n\t2.0\tW\tup\r\n# trailing\n", "c.keys");
  ASSERT_EQ(r.events().size(), 2u);
  EXPECT_EQ(r.events()[0].line, 4);
  EXPECT_EQ(r.events()[1].line, 5);
  EXPECT_FALSE(r.events()[1].down);
}

TEST(Replay, EmptyReplayHoldsNoKeys) {
  const Replay r = Replay::parse("# nothing\n", "e.keys");
  EXPECT_TRUE(r.events().empty());
  EXPECT_EQ(r.endTime(), 0.0);
  EXPECT_TRUE(same(r.stateAt(100.0), vehicle::KeyState{}));
}

TEST(Replay, EveryKeyDrivesItsOwnField) {
  const struct {
    const char* name;
    bool vehicle::KeyState::*field;
  } keys[] = {{"W", &vehicle::KeyState::forward},  {"S", &vehicle::KeyState::backward},
              {"A", &vehicle::KeyState::left},     {"D", &vehicle::KeyState::right},
              {"Q", &vehicle::KeyState::bladeUp},  {"E", &vehicle::KeyState::bladeDown},
              {"SPACE", &vehicle::KeyState::brake}};
  for (const auto& k : keys) {
    SCOPED_TRACE(k.name);
    const Replay r = Replay::parse(std::string("1 ") + k.name + " down\n", "k.keys");
    vehicle::KeyState expected;
    expected.*k.field = true;
    EXPECT_TRUE(same(r.stateAt(1.0), expected));
    EXPECT_TRUE(same(r.stateAt(0.999), vehicle::KeyState{}));
  }
}

TEST(Replay, StateAtAppliesEventsUpToAndIncludingT) {
  const Replay r = Replay::parse("1.0 W down\n2.0 E down\n2.0 D down\n3.0 E up\n4.0 W up\n", "s.keys");
  EXPECT_FALSE(r.stateAt(0.5).forward);
  EXPECT_TRUE(r.stateAt(1.0).forward);  // an event at t is in effect at t
  vehicle::KeyState at2 = r.stateAt(2.0);
  EXPECT_TRUE(at2.forward && at2.bladeDown && at2.right);
  vehicle::KeyState at3 = r.stateAt(3.5);
  EXPECT_TRUE(at3.forward && !at3.bladeDown && at3.right);
  vehicle::KeyState at5 = r.stateAt(5.0);
  EXPECT_TRUE(!at5.forward && !at5.bladeDown && at5.right);
}

TEST(Replay, EqualTimesAreAllowedAndAppliedInFileOrder) {
  const Replay r = Replay::parse("1.0 W down\n1.0 W up\n1.0 W down\n", "eq.keys");
  EXPECT_EQ(r.events().size(), 3u);
  EXPECT_TRUE(r.stateAt(1.0).forward);
  const Replay r2 = Replay::parse("1.0 W down\n1.0 W up\n", "eq2.keys");
  EXPECT_FALSE(r2.stateAt(1.0).forward);
}

TEST(Replay, BuiltinPushIsTheAssetFileAndLoadsByItsPath) {
  const std::string path = std::string(SOILBOX_SOURCE_DIR) + "/assets/replays/push.keys";
  std::ifstream f(path, std::ios::binary);
  std::ostringstream text;
  text << f.rdbuf();
  EXPECT_EQ(std::string(builtinPushReplay()), text.str());
  const Replay builtin = Replay::load(kBuiltinPushReplayPath);
  const Replay file = Replay::load(path);
  ASSERT_EQ(builtin.events().size(), file.events().size());
  // The push: half throttle and a 0.10 m depth hold from 0 s, the carry at ground level from
  // 6.5 s, the lift at 14.5 s, brake 16-17 s, reverse with an S-bend 17.5-26 s, brake, the second
  // pass from 27.5 s, spilled at 42 s, brake at 43.5 s.
  EXPECT_EQ(builtin.inputAt(0.0).throttle.value_or(9), 0.5);
  EXPECT_EQ(builtin.inputAt(1.0).holdDepth.value_or(9), 0.10);
  EXPECT_EQ(builtin.inputAt(7.0).holdDepth.value_or(9), 0.0);
  EXPECT_EQ(builtin.inputAt(15.0).holdDepth.value_or(9), -0.5);
  EXPECT_TRUE(builtin.stateAt(16.5).brake);
  EXPECT_EQ(builtin.inputAt(18.0).throttle.value_or(9), -0.8);
  EXPECT_EQ(builtin.inputAt(18.0).steer.value_or(9), 0.4);
  EXPECT_EQ(builtin.inputAt(30.0).holdDepth.value_or(9), 0.10);
  EXPECT_EQ(builtin.inputAt(44.0).throttle.value_or(9), 0.0);
  EXPECT_EQ(builtin.endTime(), 44.5);
}

TEST(Replay, ErrorsNameTheFileAndLine) {
  try {
    Replay::parse("1.0 W down\n\n0.5 W up\n", "dec.keys");
    FAIL() << "decreasing time accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "dec.keys");
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("dec.keys:3: times must never decrease"), std::string::npos)
        << e.what();
  }
  try {
    Replay::load("/nonexistent/soilbox/none.keys");
    FAIL() << "missing file accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 0);
    EXPECT_NE(std::string(e.what()).find("/nonexistent/soilbox/none.keys: cannot open"), std::string::npos)
        << e.what();
  }
  try {
    Replay::load(std::filesystem::temp_directory_path().string());
    FAIL() << "a folder accepted as a replay";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder"), std::string::npos) << e.what();
  }
}

// The continuous inputs: THROTTLE, STEER and BLADE take their axis from its keys, HOLD takes the
// blade; a key of the axis (down or up) hands it back, BLADE and HOLD replace each other.
TEST(Replay, ContinuousInputsTakeTheirAxisUntilAKeyTakesItBack) {
  const Replay r = Replay::parse(
      "0 THROTTLE 0.5\n0 STEER -0.25\n1 HOLD 0.1\n2 W down\n3 BLADE -0.5\n4 HOLD 0.2\n"
      "5 Q down\n5.5 Q up\n6 A down\n",
      "c.keys");
  ASSERT_EQ(r.events().size(), 9u);
  EXPECT_EQ(r.events()[0].input, Input::Throttle);
  EXPECT_EQ(r.events()[0].value, 0.5);
  EXPECT_EQ(r.events()[2].input, Input::Hold);
  EXPECT_EQ(r.events()[6].input, Input::None);
  const vehicle::OperatorInput at0 = r.inputAt(0.0), at1 = r.inputAt(1.0), at2 = r.inputAt(2.0);
  EXPECT_EQ(at0.throttle.value_or(9), 0.5);
  EXPECT_EQ(at0.steer.value_or(9), -0.25);
  EXPECT_FALSE(at0.holdDepth || at0.bladeRate);
  EXPECT_EQ(at1.holdDepth.value_or(9), 0.1);
  EXPECT_FALSE(at2.throttle);  // W took the throttle back
  EXPECT_TRUE(at2.keys.forward);
  EXPECT_EQ(at2.steer.value_or(9), -0.25);
  const vehicle::OperatorInput at3 = r.inputAt(3.0), at4 = r.inputAt(4.0), at5 = r.inputAt(5.0);
  EXPECT_EQ(at3.bladeRate.value_or(9), -0.5);
  EXPECT_FALSE(at3.holdDepth);  // BLADE replaced the hold
  EXPECT_EQ(at4.holdDepth.value_or(9), 0.2);
  EXPECT_FALSE(at4.bladeRate);  // and HOLD the blade rate
  EXPECT_FALSE(at5.holdDepth);  // a blade key took the blade back
  EXPECT_TRUE(at5.keys.bladeUp);
  EXPECT_FALSE(r.inputAt(5.5).holdDepth);
  EXPECT_FALSE(r.inputAt(6.0).steer);
  EXPECT_TRUE(r.stateAt(6.0).left);
  EXPECT_EQ(r.endTime(), 6.0);
}

// The controls follow the values at their rates: THROTTLE 0.5 ramps to half throttle, the brake
// still cuts it, HOLD hands the lift to the dozer (the lever rests at 0).
TEST(Replay, ControlsFollowContinuousInputs) {
  const vehicle::DozerSettings s;
  vehicle::Controls c;
  vehicle::OperatorInput in;
  in.throttle = 0.5;
  in.steer = -1.0;
  in.bladeRate = 0.25;
  for (int k = 0; k < 120; ++k) vehicle::updateControls(c, in, s, 1.0 / 60.0);
  EXPECT_NEAR(c.throttle, 0.5, 1e-12);
  EXPECT_NEAR(c.steer, -1.0, 1e-12);
  EXPECT_NEAR(c.bladeLift, 0.25, 1e-12);
  EXPECT_FALSE(c.hold);
  in.keys.brake = true;
  in.bladeRate.reset();
  in.holdDepth = 0.1;
  for (int k = 0; k < 120; ++k) vehicle::updateControls(c, in, s, 1.0 / 60.0);
  EXPECT_EQ(c.throttle, 0.0);
  EXPECT_TRUE(c.hold);
  EXPECT_EQ(c.holdDepth, 0.1);
  EXPECT_EQ(c.bladeLift, 0.0);
}
