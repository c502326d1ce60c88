// Video output. Oracles: the frame writer hands a video pipe every frame in submission order
// whatever the thread count (a stand-in "ffmpeg" that stores the raw stream, compared with frames
// drawn on one thread); `soilbox run --video` writes an MP4 (and a GIF) that ffprobe decodes to
// the run's frame count and size, keeps no PNG without --frames, and refuses before any step,
// with exit code 2, when ffmpeg is missing. The ffprobe tests skip where ffmpeg is not installed.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "soil/detail/HeightGrid.h"
#include "src/render/FrameWriter.h"
#include "src/render/Video.h"
#include "tests/TestSupport.h"

namespace fs = std::filesystem;

namespace {

// The exit code of a shell command.
int runShell(const std::string& cmd) { return soilbox::test::exitCode(std::system(cmd.c_str())); }

std::vector<char> readBytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

bool have(const char* tool) { return runShell(std::string("command -v ") + tool + " >/dev/null 2>&1") == 0; }

int countPngs(const fs::path& d) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(d)) n += e.path().extension() == ".png";
  return n;
}

// ffprobe's decoded frame count, width and height of the first video stream.
nlohmann::json probe(const fs::path& video) {
  const fs::path out = video.string() + ".probe.json";
  const std::string cmd =
      "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
      "stream=nb_read_frames,width,height,codec_name -of json '" +
      video.string() + "' > '" + out.string() + "'";
  if (runShell(cmd) != 0) return {};
  std::ifstream f(out);
  return nlohmann::json::parse(f)["streams"][0];
}

soil::HeightGrid waveGrid(double phase) {
  soil::GridSpec s{80, 60, 0.1, 0.0, 0.0};
  std::vector<double> z(80 * 60), b(z.size(), -1.0);
  for (int j = 0; j < 60; ++j)
    for (int i = 0; i < 80; ++i) z[j * 80 + i] = 0.2 * std::sin(0.2 * i + phase) * std::cos(0.15 * j);
  return soil::HeightGrid(s, z, b, 1800.0);
}

}  // namespace

TEST(VideoPipe, GetsEveryFrameInOrderAtAnyThreadCount) {
  const soilbox::test::ScratchDir scratch("pipe");
  const fs::path d = scratch.path();
  // A stand-in for ffmpeg: stores the raw RGB stream in its last argument (the temporary file).
  const fs::path fake = d / "fake-ffmpeg";
  std::ofstream(fake) << "#!/bin/sh\nfor last; do :; done\ncat > \"$last\"\n";
  fs::permissions(fake, fs::perms::owner_all);
  constexpr int kW = 96, kH = 64, kFrames = 9;
  std::vector<std::vector<std::uint8_t>> expected;
  for (int threads : {1, 2}) {
    const fs::path video = d / ("v" + std::to_string(threads) + ".mp4");
    soilbox::VideoPipe pipe(fake.string(), video.string(), kW, kH, 30.0);
    {
      soilbox::FrameWriter writer(kW, kH, threads, &pipe);
      soilbox::Renderer oracle(kW, kH);
      for (int k = 0; k < kFrames; ++k) {
        soilbox::FrameScene& s = writer.next();
        s.terrain.capture(waveGrid(0.4 * k));
        s.boxes = {{Eigen::Isometry3d(Eigen::Translation3d(2.0 + 0.4 * k, 3.0, 0.5)),
                    {0.5, 0.4, 0.3},
                    {0.9f, 0.6f, 0.1f}}};
        s.view.eye = Eigen::Vector3d(-2.0, -1.0, 4.0);
        s.view.target = Eigen::Vector3d(4.0, 3.0, 0.0);
        s.path.clear();  // video only
        if (threads == 1) {
          oracle.render(s.terrain, s.boxes, s.spheres, s.view, s.options);
          expected.push_back(oracle.rgb());
        }
        writer.submit();
      }
      writer.finish();
    }
    pipe.close();
    EXPECT_EQ(pipe.frames(), kFrames);
    const std::vector<char> raw = readBytes(video);
    ASSERT_EQ(raw.size(), static_cast<std::size_t>(kFrames) * kW * kH * 3) << threads;
    for (int k = 0; k < kFrames; ++k)
      EXPECT_TRUE(std::equal(
          expected[k].begin(), expected[k].end(),
          reinterpret_cast<const std::uint8_t*>(raw.data()) + static_cast<std::size_t>(k) * kW * kH * 3))
          << "frame " << k << " with " << threads << " threads";
    EXPECT_FALSE(fs::exists(video.string() + ".partial"));
  }
  EXPECT_FALSE(expected[0] == expected[1]);  // consecutive frames differ: order is observable
  EXPECT_EQ(countPngs(d), 0);
  fs::remove_all(d);
}

TEST(Video, RunWritesAnMp4ThatDecodesToEveryFrame) {
  ASSERT_TRUE(have("ffmpeg") && have("ffprobe")) << "ffmpeg is missing: tools/install-deps installs it";
  const soilbox::test::ScratchDir scratch("mp4");
  const fs::path d = scratch.path();
  ASSERT_EQ(runShell(std::string(SOILBOX_BINARY) +
                     " run --duration 1 --fps 10 --size 320x180 --quiet "
                     "--readout --video " +
                     (d / "v.mp4").string() + " >/dev/null 2>&1"),
            0);
  const nlohmann::json s = probe(d / "v.mp4");
  ASSERT_FALSE(s.is_null());
  EXPECT_EQ(s["codec_name"], "h264");
  EXPECT_EQ(s["width"], 320);
  EXPECT_EQ(s["height"], 180);
  EXPECT_EQ(s["nb_read_frames"], "11");  // 0, 0.1, ..., 1.0 s
  EXPECT_EQ(countPngs(d), 0);            // no PNG kept without --frames
  EXPECT_FALSE(fs::exists(d / "v.mp4.partial"));
  fs::remove_all(d);
}

TEST(Video, RunWritesAGifAndFramesTogether) {
  ASSERT_TRUE(have("ffmpeg") && have("ffprobe")) << "ffmpeg is missing: tools/install-deps installs it";
  const soilbox::test::ScratchDir scratch("gif");
  const fs::path d = scratch.path();
  ASSERT_EQ(runShell(std::string(SOILBOX_BINARY) +
                     " run --duration 0.5 --fps 10 --size 160x90 --quiet "
                     "--threads 2 --frames " +
                     (d / "f").string() + " --video " + (d / "v.gif").string() + " >/dev/null 2>&1"),
            0);
  const nlohmann::json s = probe(d / "v.gif");
  ASSERT_FALSE(s.is_null());
  EXPECT_EQ(s["codec_name"], "gif");
  EXPECT_EQ(s["width"], 160);
  EXPECT_EQ(s["nb_read_frames"], "6");
  EXPECT_EQ(countPngs(d / "f"), 6);
  fs::remove_all(d);
}

TEST(Video, MissingFfmpegIsRefusedBeforeTheFirstStep) {
  const soilbox::test::ScratchDir scratch("missing");
  const fs::path d = scratch.path();
  // env sets the empty PATH for soilbox only (the shell still finds env itself).
  const std::string cmd = "env -u SOILBOX_FFMPEG PATH=/nonexistent " + std::string(SOILBOX_BINARY) +
                          " run --duration 1 --quiet --video " + (d / "v.mp4").string() + " --summary " +
                          (d / "s.json").string() + " --metrics " + (d / "m.csv").string() + " 2> " +
                          (d / "err.txt").string();
  EXPECT_EQ(runShell(cmd), 2);
  const std::vector<char> err = readBytes(d / "err.txt");
  const std::string message(err.begin(), err.end());
  EXPECT_NE(message.find("ffmpeg was not found"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(d / "v.mp4"));
  EXPECT_FALSE(fs::exists(d / "s.json"));
  EXPECT_FALSE(fs::exists(d / "m.csv"));  // nothing was started
  // A video name that is neither .mp4 nor .gif is refused too.
  EXPECT_EQ(runShell(std::string(SOILBOX_BINARY) + " run --duration 0.1 --quiet --video " +
                     (d / "v.avi").string() + " >/dev/null 2>&1"),
            2);
  fs::remove_all(d);
}
