// The off-screen renderer and the cameras. Oracles: a look-at camera puts its target at the
// image centre and a straight-down camera sees flat ground lit only through its normal, so the
// colour there is the ramp colour times one shade factor (chromaticity preserved); the terrain
// cache must give the same bytes as a fresh renderer; the PNG must decode to the frame; the
// follow camera's filters have closed forms.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "soil/HeightGrid.h"
#include "src/render/Camera.h"
#include "src/render/Renderer.h"
#include "tests/TestSupport.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
// A private decoder for this test only (static: it cannot clash with the library's reader).
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <stb_image.h>
#pragma GCC diagnostic pop

using soilbox::CameraView;
using soilbox::FollowCamera;
using soilbox::RenderBox;
using soilbox::Renderer;
using soilbox::RenderSphere;

namespace {

constexpr int kW = 160, kH = 120;

soil::HeightGrid makeGrid(int nx, int ny, double base, double bed,
                          const std::function<double(int, int)>& bump = nullptr) {
  soil::GridSpec s{nx, ny, 0.1, 0.0, 0.0};
  std::vector<double> z(static_cast<std::size_t>(nx) * ny), b(z.size(), bed);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) z[j * nx + i] = base + (bump ? bump(i, j) : 0.0);
  return soil::HeightGrid(s, z, b, 1800.0);
}

// 60 x 40 cells (6 x 4 m) of flat ground at z = 0 with a flat-topped 1 m plateau.
soil::HeightGrid plateauGrid() {
  return makeGrid(60, 40, 0.0, -1.0,
                  [](int i, int j) { return i >= 35 && i < 50 && j >= 10 && j < 30 ? 1.0 : 0.0; });
}

RenderBox testBox() {
  RenderBox b;
  b.pose = Eigen::Isometry3d::Identity();
  b.pose.translation() = Eigen::Vector3d(1.5, 2.0, 0.5);
  b.halfExtents = Eigen::Vector3d(0.4, 0.3, 0.3);
  b.color = Eigen::Vector3f(0.9f, 0.6f, 0.1f);
  return b;
}

RenderSphere testSphere() { return {Eigen::Vector3d(1.5, 3.3, 0.3), 0.3, {0.2f, 0.4f, 0.9f}}; }

CameraView lookDown(const Eigen::Vector3d& at, double height) {
  CameraView v;
  v.eye = at + Eigen::Vector3d(0, 0, height);
  v.target = at;
  v.up = Eigen::Vector3d::UnitY();
  return v;
}

Eigen::Vector3f pixel(const Renderer& r, int x, int y) {
  const std::uint8_t* p = r.rgb().data() + (static_cast<std::size_t>(y) * r.width() + x) * 3;
  return Eigen::Vector3f(p[0], p[1], p[2]) / 255.0f;
}
Eigen::Vector3f centre(const Renderer& r) { return pixel(r, r.width() / 2, r.height() / 2); }

// Colour with its brightness divided out: shading by a white light leaves it unchanged.
Eigen::Vector3f chroma(const Eigen::Vector3f& c) { return c / c.sum(); }
float luminance(const Eigen::Vector3f& c) { return 0.2126f * c.x() + 0.7152f * c.y() + 0.0722f * c.z(); }

// Ramp position of height z for a grid whose heights span [zMin, zMax] (Renderer.h's rule).
double rampT(double z, double zMin, double zMax) {
  const double lo = std::floor(zMin / Renderer::kRampStep) * Renderer::kRampStep;
  const double hi = std::max(std::ceil(zMax / Renderer::kRampStep) * Renderer::kRampStep,
                             lo + Renderer::kRampStep);
  return (z - lo) / (hi - lo);
}

// 8-bit quantisation moves a chromaticity by at most about 0.5/255 over the channel sum.
constexpr float kChromaTol = 0.01f;

}  // namespace

TEST(Renderer, BoxAtImageCentreAndSkyAboveHorizon) {
  const soil::HeightGrid grid = plateauGrid();
  Renderer r(kW, kH);
  CameraView v;
  v.eye = Eigen::Vector3d(-3.0, 2.0, 2.0);
  v.target = testBox().pose.translation();  // a look-at camera images its target at the centre
  r.render(grid, {testBox()}, {testSphere()}, v);
  for (int dy = -1; dy <= 0; ++dy)
    for (int dx = -1; dx <= 0; ++dx) {
      const Eigen::Vector3f c = pixel(r, kW / 2 + dx, kH / 2 + dy);
      EXPECT_LT((chroma(c) - chroma(testBox().color)).norm(), kChromaTol) << c.transpose();
      EXPECT_LT(c.maxCoeff(), testBox().color.maxCoeff() + 0.01f);  // shaded, never brighter
    }
  // The view looks 18.4 deg down and the top row 25 deg above that, 6.6 deg above the horizon;
  // the highest ground (the plateau) lies 8.7 deg below it: the top row sees only sky.
  for (int x = 0; x < kW; x += 16) {
    const Eigen::Vector3f c = pixel(r, x, 0);
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(std::lround(c[k] * 255.0f), std::lround(Renderer::kSkyColor[k] * 255.0f));
  }
  EXPECT_EQ(r.stats().tilesRebuilt, 1);  // the whole 60 x 40 grid is one tile
}

TEST(Renderer, SphereSeenFromAboveHasItsColour) {
  const soil::HeightGrid grid = plateauGrid();
  Renderer r(kW, kH);
  r.render(grid, {testBox()}, {testSphere()}, lookDown(testSphere().center, 4.0));
  EXPECT_LT((chroma(centre(r)) - chroma(testSphere().color)).norm(), kChromaTol)
      << centre(r).transpose();
}

TEST(Renderer, HigherGroundGetsTheHigherRampColour) {
  const soil::HeightGrid grid = plateauGrid();
  Renderer r(kW, kH);
  r.render(grid, {testBox()}, {}, lookDown({4.25, 2.0, 1.0}, 4.0));  // plateau top, z = 1
  const Eigen::Vector3f high = centre(r);
  r.render(grid, {testBox()}, {}, lookDown({0.6, 1.0, 0.0}, 4.0));   // low ground, z = 0
  const Eigen::Vector3f low = centre(r);
  const Eigen::Vector3f rampHigh = soilbox::terrainRampColor(rampT(1.0, 0.0, 1.0));
  const Eigen::Vector3f rampLow = soilbox::terrainRampColor(rampT(0.0, 0.0, 1.0));
  EXPECT_LT((chroma(high) - chroma(rampHigh)).norm(), kChromaTol) << high.transpose();
  EXPECT_LT((chroma(low) - chroma(rampLow)).norm(), kChromaTol) << low.transpose();
  EXPECT_GT((chroma(rampHigh) - chroma(rampLow)).norm(), 5 * kChromaTol);  // the test can tell
  // Both are flat and face the same sun, so their brightness ratio is the ramp's.
  EXPECT_NEAR(luminance(high) / luminance(low), luminance(rampHigh) / luminance(rampLow), 0.03);
}

TEST(Renderer, RutsDarkerDisturbedSoilLighterBedrockGrey) {
  // 100 x 40 cells at z = 0.6 on 1.5 m of soil; 20 x 20-cell patches: untouched (i < 20),
  // pressed (20..39), disturbed without a height change (40..59).
  soil::HeightGrid grid = makeGrid(100, 40, 0.6, -0.9);
  for (int j = 10; j < 30; ++j)
    for (int i = 20; i < 60; ++i) {
      if (i < 40) {
        grid.compact(i, j, 1810.0);  // 1.5 m * (1 - 1800/1810) = 8.3 mm of plastic sinkage
      } else {
        const double m = grid.removeMass(i, j, 1.0);
        grid.addMass(i, j, m, grid.density(i, j));
      }
    }
  const double zPressed = grid.height(30, 20);
  ASSERT_GT(grid.bekkerReference(30, 20) - zPressed, 0.008);
  ASSERT_NEAR(grid.height(50, 20), 0.6, 1e-12);
  ASSERT_TRUE(grid.disturbed(50, 20));

  Renderer r(kW, kH);
  auto seen = [&](double x) {
    r.render(grid, {}, {}, lookDown({x, 2.0, 0.6}, 3.0));
    return centre(r);
  };
  const Eigen::Vector3f untouched = seen(1.05), pressed = seen(3.05), disturbed = seen(5.05);
  // Flat patches under one sun share one shade factor; divide it out with the untouched patch.
  const float shade = luminance(untouched) / luminance(soilbox::terrainRampColor(rampT(0.6, zPressed, 0.6)));
  const float rutFactor =
      luminance(pressed) / (shade * luminance(soilbox::terrainRampColor(rampT(zPressed, zPressed, 0.6))));
  EXPECT_LE(rutFactor, 0.80f + 0.02f);  // a rut is at least 20 % darker than its ramp colour ...
  EXPECT_GE(rutFactor, 0.55f - 0.02f);  // ... and never darker than the deepest-rut factor
  EXPECT_GT(luminance(disturbed), 1.2f * luminance(untouched));

  // A pit dug to bedrock shows grey rock.
  for (int j = 10; j < 30; ++j)
    for (int i = 70; i < 90; ++i) grid.removeAbove(i, j, -2.0);
  ASSERT_NEAR(grid.height(80, 20), -0.9, 1e-12);
  r.render(grid, {}, {}, lookDown({8.05, 2.0, -0.9}, 3.0));
  const Eigen::Vector3f rock = centre(r);
  EXPECT_LT((chroma(rock) - Eigen::Vector3f::Constant(1.0f / 3.0f)).norm(), kChromaTol)
      << rock.transpose();
}

TEST(Renderer, SameInputSameBytes) {
  const soil::HeightGrid grid = plateauGrid();
  CameraView v;
  v.eye = Eigen::Vector3d(-2.0, -3.0, 3.0);
  v.target = Eigen::Vector3d(3.0, 2.0, 0.3);
  Renderer a(kW, kH), b(kW, kH);
  a.render(grid, {testBox()}, {testSphere()}, v);
  const std::vector<std::uint8_t> first = a.rgb();
  a.render(grid, {testBox()}, {testSphere()}, v);
  b.render(grid, {testBox()}, {testSphere()}, v);
  EXPECT_EQ(a.rgb(), first);
  EXPECT_EQ(b.rgb(), first);
  EXPECT_EQ(a.stats().tilesRebuilt, 0);  // nothing changed: nothing rebuilt
}

TEST(Renderer, TileCacheRebuildsOnlyWhatChangedAndMatchesAFreshRenderer) {
  // 200 x 100 cells: 4 x 2 tiles of 64 quads (vertices 0..64, 64..128, 128..192, 192..199).
  soil::HeightGrid grid = makeGrid(200, 100, 0.1, -1.0,
                                   [](int i, int j) { return 0.05 * std::sin(0.2 * i + 0.1 * j); });
  CameraView v;
  v.eye = Eigen::Vector3d(-3.0, 5.0, 6.0);
  v.target = Eigen::Vector3d(10.0, 5.0, 0.0);
  Renderer cached(kW, kH);
  cached.render(grid, {}, {}, v);
  EXPECT_EQ(cached.stats().tilesRebuilt, 8);

  // A cut inside tile (0, 0), the soil dumped next to it: only that tile changes.
  const double m = grid.removeAbove(30, 30, grid.height(30, 30) - 0.02);
  grid.addMass(31, 30, m, 1500.0);
  cached.render(grid, {}, {}, v);
  EXPECT_EQ(cached.stats().tilesRebuilt, 1);
  Renderer fresh(kW, kH);
  fresh.render(grid, {}, {}, v);
  EXPECT_EQ(cached.rgb(), fresh.rgb());

  // Cell 65 lies in tile (1, 0) only, but its height enters the normal of vertex 64, which
  // tiles (0, 0) and (1, 0) share: both are rebuilt.
  grid.compact(65, 30, 1850.0);
  cached.render(grid, {}, {}, v);
  EXPECT_EQ(cached.stats().tilesRebuilt, 2);
  fresh.render(grid, {}, {}, v);
  EXPECT_EQ(cached.rgb(), fresh.rgb());
  EXPECT_GT(cached.stats().tilesDrawn, 0);
}

TEST(Renderer, CoarseDistantTilesLeaveNoCracks) {
  // Bumpy 30 x 30 m ground seen 45 deg down from 5 m up inside it: every ray hits ground, so
  // a crack between tiles drawn at different levels of detail would show sky.
  const soil::HeightGrid grid = makeGrid(300, 300, 0.0, -1.0, [](int i, int j) {
    return 0.3 * std::sin(0.13 * i) * std::cos(0.11 * j) + 0.1 * std::sin(0.7 * i + 0.4 * j);
  });
  Renderer r(320, 240);
  CameraView v;
  v.eye = Eigen::Vector3d(8.0, 9.0, 5.0);
  v.target = Eigen::Vector3d(13.0, 14.0, 5.0 - 5.0 * std::sqrt(2.0));
  r.render(grid, {}, {}, v);
  int sky = 0;
  const std::vector<std::uint8_t>& px = r.rgb();
  for (std::size_t p = 0; p < px.size(); p += 3)
    sky += px[p] == std::lround(Renderer::kSkyColor[0] * 255.0f) &&
           px[p + 1] == std::lround(Renderer::kSkyColor[1] * 255.0f) &&
           px[p + 2] == std::lround(Renderer::kSkyColor[2] * 255.0f);
  EXPECT_EQ(sky, 0);
  // The view spans 5 to 14 m, so distant tiles were decimated: fewer triangles than cells.
  EXPECT_LT(r.stats().triangles, 2u * 299u * 299u / 2u);
}

TEST(Renderer, WritesAReadablePng) {
  const soil::HeightGrid grid = plateauGrid();
  Renderer r(kW, kH);
  CameraView v;
  v.eye = Eigen::Vector3d(-3.0, 2.0, 2.0);
  v.target = Eigen::Vector3d(3.0, 2.0, 0.0);
  r.render(grid, {testBox()}, {testSphere()}, v);
  const soilbox::test::ScratchDir scratch;
  const std::string path = (scratch / "frame.png").string();
  r.writePng(path);
  std::ifstream in(path, std::ios::binary);
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                         std::istreambuf_iterator<char>());
  ASSERT_GE(bytes.size(), 33u);
  const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  EXPECT_TRUE(std::equal(signature, signature + 8, bytes.begin()));
  auto be32 = [&](std::size_t at) {
    return (static_cast<std::uint32_t>(bytes[at]) << 24) | (bytes[at + 1] << 16) |
           (bytes[at + 2] << 8) | bytes[at + 3];
  };
  EXPECT_EQ(be32(8), 13u);  // IHDR length
  EXPECT_EQ(std::string(bytes.begin() + 12, bytes.begin() + 16), "IHDR");
  EXPECT_EQ(be32(16), static_cast<std::uint32_t>(kW));
  EXPECT_EQ(be32(20), static_cast<std::uint32_t>(kH));
  EXPECT_EQ(bytes[24], 8);  // bit depth
  EXPECT_EQ(bytes[25], 2);  // colour type: RGB
  // It decodes to exactly the frame.
  int w = 0, h = 0, n = 0;
  unsigned char* decoded = stbi_load_from_memory(bytes.data(), static_cast<int>(bytes.size()), &w, &h, &n, 3);
  ASSERT_NE(decoded, nullptr) << stbi_failure_reason();
  EXPECT_EQ(w, kW);
  EXPECT_EQ(h, kH);
  EXPECT_TRUE(std::equal(r.rgb().begin(), r.rgb().end(), decoded));
  stbi_image_free(decoded);
  std::remove(path.c_str());

  EXPECT_THROW(r.writePng((scratch / "no_such_dir" / "frame.png").string()), std::runtime_error);
}

TEST(Renderer, LargeFramePngRoundTrips) {
  // 640 x 480 of textured ground: more than one deflate block (64 Ki symbols each).
  const soil::HeightGrid grid = makeGrid(200, 200, 0.0, -1.0, [](int i, int j) {
    return 0.2 * std::sin(0.9 * i) * std::cos(1.3 * j) + 0.05 * ((i * 7 + j * 13) % 5);
  });
  Renderer r(640, 480);
  CameraView v;
  v.eye = Eigen::Vector3d(-2.0, -2.0, 6.0);
  v.target = Eigen::Vector3d(10.0, 10.0, 0.0);
  r.render(grid, {testBox()}, {testSphere()}, v);
  const soilbox::test::ScratchDir scratch;
  const std::string path = (scratch / "large.png").string();
  r.writePng(path);
  int w = 0, h = 0, n = 0;
  unsigned char* decoded = stbi_load(path.c_str(), &w, &h, &n, 3);
  ASSERT_NE(decoded, nullptr) << stbi_failure_reason();
  ASSERT_EQ(w, 640);
  ASSERT_EQ(h, 480);
  EXPECT_TRUE(std::equal(r.rgb().begin(), r.rgb().end(), decoded));
  stbi_image_free(decoded);
  std::remove(path.c_str());
}

TEST(Renderer, RejectsBadSizesAndViews) {
  EXPECT_THROW(Renderer(0, 10), std::runtime_error);
  EXPECT_THROW(Renderer(10, -1), std::runtime_error);
  Renderer r(8, 8);
  const soil::HeightGrid grid = plateauGrid();
  CameraView v;
  v.eye = v.target = Eigen::Vector3d(1, 1, 1);
  EXPECT_THROW(r.render(grid, {}, {}, v), std::invalid_argument);
  v.target = Eigen::Vector3d(2, 1, 1);
  v.fovDeg = std::nan("");
  EXPECT_THROW(r.render(grid, {}, {}, v), std::invalid_argument);
}

TEST(FollowCamera, SettlesBehindAndBesideTheHeading) {
  const double distance = 14.0, height = 7.0, heading = 0.7;
  FollowCamera cam(distance, height, 50.0);
  cam.update(Eigen::Vector3d(-5, 3, 0), -2.5, 0.0);  // start elsewhere, facing elsewhere
  const Eigen::Vector3d target(1.0, 2.0, 0.5);
  CameraView v;
  for (int k = 0; k < 600; ++k) v = cam.update(target, heading, 1.0 / 60.0);  // 10 s
  // Left over after 10 s: exp(-10 / 0.25) of the position, exp(-10 / 0.6) = 6e-8 of the turn.
  const double az = heading + M_PI + FollowCamera::kSideAngle;
  EXPECT_NEAR((v.target - target).norm(), 0.0, 1e-9);
  EXPECT_NEAR(v.eye.x(), target.x() + distance * std::cos(az), 1e-5);
  EXPECT_NEAR(v.eye.y(), target.y() + distance * std::sin(az), 1e-5);
  EXPECT_NEAR(v.eye.z(), target.z() + height, 1e-12);
  const Eigen::Vector2d back = (v.eye - target).head<2>();
  EXPECT_NEAR(back.norm(), distance, 1e-9);
  EXPECT_LT(back.dot(Eigen::Vector2d(std::cos(heading), std::sin(heading))), 0.0);  // behind
  EXPECT_DOUBLE_EQ(v.fovDeg, 50.0);
}

TEST(FollowCamera, FiltersFollowTheirClosedForm) {
  FollowCamera cam(10.0, 5.0, 40.0);
  const CameraView v0 = cam.update(Eigen::Vector3d::Zero(), 3.0, 0.1);  // first call snaps
  EXPECT_NEAR(v0.target.norm(), 0.0, 1e-15);
  const double dt = 0.05;
  const CameraView v1 = cam.update(Eigen::Vector3d(1.0, 0.0, 0.0), -3.0, dt);
  const double aPos = 1.0 - std::exp(-dt / FollowCamera::kPositionTau);
  EXPECT_NEAR(v1.target.x(), aPos, 1e-15);
  // The heading crossed +-pi: 3.0 -> -3.0 is a 0.283 rad turn the short way, not 6 rad back.
  const double aHead = 1.0 - std::exp(-dt / FollowCamera::kHeadingTau);
  const double filtered = 3.0 + aHead * (2.0 * M_PI - 6.0);
  const double az = filtered + M_PI + FollowCamera::kSideAngle;
  EXPECT_NEAR(v1.eye.x(), v1.target.x() + 10.0 * std::cos(az), 1e-12);
  EXPECT_NEAR(v1.eye.y(), v1.target.y() + 10.0 * std::sin(az), 1e-12);
  EXPECT_THROW(FollowCamera(0.0, 1.0, 50.0), std::invalid_argument);
  EXPECT_THROW(cam.update(Eigen::Vector3d::Zero(), 0.0, -1.0), std::invalid_argument);
}
