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
#include <memory>
#include <string>
#include <vector>

#include "soil/detail/HeightGrid.h"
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

// The heights of a grid, as the initial surface that colours are relative to.
std::shared_ptr<const std::vector<double>> surfaceOf(const soil::HeightGrid& g) {
  soilbox::TerrainSnapshot t;
  t.capture(g);
  return std::make_shared<const std::vector<double>>(t.height);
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
  EXPECT_LT((chroma(centre(r)) - chroma(testSphere().color)).norm(), kChromaTol) << centre(r).transpose();
}

TEST(Renderer, ColourFollowsTheHeightAboveTheInitialSurface) {
  // The plateau was raised 1 m above a flat initial surface: it takes the fill end of the
  // scale; the ground around it is untouched and keeps the untouched colour.
  const soil::HeightGrid grid = plateauGrid();
  const soil::HeightGrid flat = makeGrid(60, 40, 0.0, -1.0);
  soilbox::RenderOptions o;
  o.initialSurface = surfaceOf(flat);
  Renderer r(kW, kH);
  r.render(grid, {testBox()}, {}, lookDown({4.25, 2.0, 1.0}, 4.0), o);  // plateau top, z = 1
  const Eigen::Vector3f high = centre(r);
  r.render(grid, {testBox()}, {}, lookDown({0.6, 1.0, 0.0}, 4.0), o);  // low ground, z = 0
  const Eigen::Vector3f low = centre(r);
  const Eigen::Vector3f fill = soilbox::terrainColor(1.0, 0.0, false, false);
  const Eigen::Vector3f untouched = soilbox::terrainColor(0.0, 0.0, false, false);
  EXPECT_LT((chroma(high) - chroma(fill)).norm(), kChromaTol) << high.transpose();
  EXPECT_LT((chroma(low) - chroma(untouched)).norm(), kChromaTol) << low.transpose();
  EXPECT_GT((chroma(fill) - chroma(untouched)).norm(), 5 * kChromaTol);  // the test can tell
  // Both are flat and face the same sun, so their brightness ratio is the albedos'.
  EXPECT_NEAR(luminance(high) / luminance(low), luminance(fill) / luminance(untouched), 0.03);
  // Cut below the initial surface goes the other way: darker than untouched, and not the fill hue.
  const Eigen::Vector3f cut = soilbox::terrainColor(-1.0, 0.0, false, false);
  EXPECT_LT(luminance(cut), luminance(untouched));
  EXPECT_GT((chroma(cut) - chroma(fill)).norm(), 5 * kChromaTol);
  // Without an initial surface the plateau counts as untouched.
  r.render(grid, {testBox()}, {}, lookDown({4.25, 2.0, 1.0}, 4.0));
  EXPECT_LT((chroma(centre(r)) - chroma(untouched)).norm(), kChromaTol);
}

TEST(Renderer, UntouchedGroundKeepsItsColourWhileOtherGroundChanges) {
  // The old renderer rescaled its ramp to each frame's height range, so untouched ground
  // changed colour when a pit or a berm appeared elsewhere. The scale is now fixed per run.
  soil::HeightGrid grid = makeGrid(100, 40, 0.6, -0.9);
  soilbox::RenderOptions o;
  o.initialSurface = surfaceOf(grid);
  Renderer r(kW, kH);
  CameraView v;
  v.eye = Eigen::Vector3d(5.0, -6.0, 5.0);  // from the side: image x runs along world x
  v.target = Eigen::Vector3d(5.0, 2.0, 0.6);
  r.render(grid, {}, {}, v, o);
  const std::vector<std::uint8_t> before = r.rgb();
  for (int j = 5; j < 35; ++j)
    for (int i = 60; i < 95; ++i) {
      if (i < 75)
        grid.removeAbove(i, j, -0.4);  // a 1 m pit
      else
        grid.addMass(i, j, 1800.0 * 0.01 * 1.2, 1500.0);  // a berm of loose soil
    }
  r.render(grid, {}, {}, v, o);
  const std::vector<std::uint8_t> after = r.rgb();
  // Pixels that see the untouched part (x < 6 m, and the left third of the image lies within
  // it at every depth it shows) keep their bytes; the changed part does change.
  for (const Eigen::Vector3d& nearest : {Eigen::Vector3d(5.9, -0.0, 0.6), Eigen::Vector3d(5.9, 4.0, 0.6)})
    ASSERT_GT(soilbox::projectToImage(v, kW, kH, nearest).x(), kW / 3.0 + 2);
  int changedLeft = 0, changedRight = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const std::size_t p = (static_cast<std::size_t>(y) * kW + x) * 3;
      const bool changed =
          before[p] != after[p] || before[p + 1] != after[p + 1] || before[p + 2] != after[p + 2];
      (x < kW / 3 ? changedLeft : changedRight) += changed;
    }
  EXPECT_EQ(changedLeft, 0);
  EXPECT_GT(changedRight, 100);
}

TEST(Renderer, ShadowUnderTheBoxIsDarkerThanWithTheLightOff) {
  // A box held 1 m over flat ground: the sun's ray through its centre meets the ground at p,
  // inside the box's shadow. With the shadow map that pixel keeps only the ambient share.
  const soil::HeightGrid grid = makeGrid(80, 80, 0.0, -1.0);
  RenderBox b = testBox();
  b.pose.translation() = Eigen::Vector3d(4.0, 4.0, 1.2);
  b.halfExtents = Eigen::Vector3d(0.5, 0.5, 0.2);
  const Eigen::Vector3d sun = soilbox::sunDirection().cast<double>();
  const Eigen::Vector3d p = b.pose.translation() - sun * (b.pose.translation().z() / sun.z());
  CameraView v;
  v.eye = p + Eigen::Vector3d(-0.3, -2.5, 3.0);  // beside the box, seeing p
  v.target = p;
  Renderer r(kW, kH);
  soilbox::RenderOptions lit, shadowed;
  lit.shadows = false;
  r.render(grid, {b}, {}, v, lit);
  const Eigen::Vector3f off = centre(r);
  const std::vector<std::uint8_t> offFrame = r.rgb();
  r.render(grid, {b}, {}, v, shadowed);
  const Eigen::Vector3f on = centre(r);
  // Flat ground facing the sun: ambient 0.38, full light 1.0; a shadow keeps 0.38 of the light.
  EXPECT_LT(luminance(on), 0.5f * luminance(off)) << on.transpose() << " vs " << off.transpose();
  EXPECT_NEAR(luminance(on) / luminance(off), 0.38f / (0.38f + 0.62f * static_cast<float>(sun.z())), 0.03f);
  // Ground far from the shadow is lit the same in both frames (bottom-left corner: towards -x).
  EXPECT_EQ(offFrame[(static_cast<std::size_t>(kH - 2) * kW + 2) * 3],
            r.rgb()[(static_cast<std::size_t>(kH - 2) * kW + 2) * 3]);
}

TEST(Renderer, SpheresCoverTheirProjectedArea) {
  // Seen straight down through an orthographic camera a sphere of radius r covers a disk of
  // pi (r * px/m)^2 pixels. Four spheres of a colour the ground does not have.
  const soil::HeightGrid grid = makeGrid(60, 60, 0.0, -1.0);
  CameraView v;
  v.target = Eigen::Vector3d(3.0, 3.0, 0.0);
  v.eye = v.target + Eigen::Vector3d(0, 0, 20.0);
  v.up = Eigen::Vector3d::UnitY();
  v.orthographic = true;
  v.orthoHalfHeight = 2.0;  // 120 rows over 4 m: 30 px/m
  const double r0 = 0.6;
  std::vector<RenderSphere> spheres;
  for (double dx : {-0.75, 0.75})
    for (double dy : {-0.7, 0.7})
      spheres.push_back({v.target + Eigen::Vector3d(1.6 * dx, dy, 0.7), r0, {0.1f, 0.3f, 0.95f}});
  Renderer r(kW, kH);
  soilbox::RenderOptions o;
  o.shadows = false;
  r.render(grid, {}, spheres, v, o);
  int blue = 0;
  for (std::size_t p = 0; p < r.rgb().size(); p += 3) blue += r.rgb()[p + 2] > r.rgb()[p] + 40;
  const double pxPerM = 0.5 * kH / v.orthoHalfHeight;
  const double expected = 4 * M_PI * (r0 * pxPerM) * (r0 * pxPerM);
  EXPECT_NEAR(blue, expected, 0.05 * expected);
}

TEST(Renderer, ReadoutDrawsOnlyInTheTopLeftCorner) {
  const soil::HeightGrid grid = plateauGrid();
  CameraView v;
  v.eye = Eigen::Vector3d(-2.0, -3.0, 3.0);
  v.target = Eigen::Vector3d(3.0, 2.0, 0.3);
  Renderer r(320, 240);
  r.render(grid, {testBox()}, {}, v);
  const std::vector<std::uint8_t> plain = r.rgb();
  soilbox::RenderOptions o;
  o.readout = "t 1.00 s\nspeed 1.20 m/s";
  r.render(grid, {testBox()}, {}, v, o);
  int inside = 0, outside = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const std::size_t p = (static_cast<std::size_t>(y) * 320 + x) * 3;
      const bool changed =
          plain[p] != r.rgb()[p] || plain[p + 1] != r.rgb()[p + 1] || plain[p + 2] != r.rgb()[p + 2];
      (x < 200 && y < 80 ? inside : outside) += changed;  // two lines of 14 px, 8 px pads
    }
  EXPECT_GT(inside, 500);
  EXPECT_EQ(outside, 0);
}

TEST(Renderer, EdgesAreAntiAliased) {
  // 4x multisampling: a box's silhouette against the sky leaves pixels between the two colours.
  const soil::HeightGrid grid = plateauGrid();
  CameraView v;
  RenderBox b = testBox();
  b.pose.translation() = Eigen::Vector3d(1.5, 2.0, 3.0);
  v.eye = Eigen::Vector3d(1.5, -1.0, 0.6);
  v.target = b.pose.translation();  // looking 39 deg up: only the box and the sky in view
  b.pose.linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix() * b.pose.linear();  // slanted edges
  Renderer r(kW, kH);
  soilbox::RenderOptions o;
  o.shadows = false;
  const Eigen::Vector3f sky(Renderer::kSkyColor[0], Renderer::kSkyColor[1], Renderer::kSkyColor[2]);
  auto mixedPixels = [&] {
    int mixed = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 1; x < kW; ++x) {
        const Eigen::Vector3f c = pixel(r, x, y), left = pixel(r, x - 1, y);
        // A pixel right of the sky whose colour lies between the sky's and its right neighbour's.
        if ((left - sky).norm() < 0.01f && (c - sky).norm() > 0.05f) {
          const Eigen::Vector3f next = pixel(r, std::min(kW - 1, x + 1), y);
          // A blend: every channel that differs between sky and box lies strictly between them.
          int between = 0, differing = 0;
          for (int k = 0; k < 3; ++k) {
            if (std::abs(sky[k] - next[k]) < 0.1f) continue;
            ++differing;
            between += c[k] > std::min(sky[k], next[k]) + 0.02f && c[k] < std::max(sky[k], next[k]) - 0.02f;
          }
          if (differing >= 2 && between == differing) ++mixed;
        }
      }
    return mixed;
  };
  r.render(grid, {b}, {}, v, o);
  EXPECT_GT(mixedPixels(), 5);
  o.antialias = false;  // one sample a pixel: every pixel is sky or box
  r.render(grid, {b}, {}, v, o);
  EXPECT_EQ(mixedPixels(), 0);
}

TEST(CameraRig, EveryPresetFramesTheBlade) {
  soilbox::RigTarget t;
  t.bladeCenter = Eigen::Vector3d(5.0, 1.0, 0.9);
  t.bladeEdge = Eigen::Vector3d(5.0, 1.0, 0.25);
  t.heading = 0.4;
  const soil::HeightGrid grid = makeGrid(150, 100, 0.0, -1.0);  // 15 x 10 m
  for (soilbox::CameraPreset preset : {soilbox::CameraPreset::Follow, soilbox::CameraPreset::Side,
                                       soilbox::CameraPreset::Blade, soilbox::CameraPreset::Top}) {
    soilbox::CameraRig rig(preset, 10.0, 4.5, 50.0);
    CameraView v = rig.update(t, 0.0);
    for (int k = 0; k < 60; ++k) v = rig.update(t, 1.0 / 30.0);  // settled: the filters have converged
    const Eigen::Vector3d c = soilbox::projectToImage(v, 1280, 720, t.bladeCenter);
    EXPECT_GT(c.x(), 1280.0 / 3) << static_cast<int>(preset);
    EXPECT_LT(c.x(), 2 * 1280.0 / 3) << static_cast<int>(preset);
    EXPECT_GT(c.y(), 720.0 / 3) << static_cast<int>(preset);
    EXPECT_LT(c.y(), 2 * 720.0 / 3) << static_cast<int>(preset);
    EXPECT_GT(c.z(), 0.0);
    // projectToImage is where the renderer draws: a small box at the blade centre covers the
    // pixel it names.
    RenderBox marker;
    marker.pose = Eigen::Isometry3d::Identity();
    marker.pose.translation() = t.bladeCenter;
    marker.halfExtents = Eigen::Vector3d::Constant(0.15);
    marker.color = Eigen::Vector3f(0.1f, 0.2f, 0.95f);
    Renderer r(320, 180);
    r.render(grid, {marker}, {}, v);
    const Eigen::Vector3d q = soilbox::projectToImage(v, 320, 180, t.bladeCenter);
    const Eigen::Vector3f seen = pixel(r, static_cast<int>(q.x()), static_cast<int>(q.y()));
    EXPECT_LT((chroma(seen) - chroma(marker.color)).norm(), kChromaTol) << static_cast<int>(preset);
  }
  soilbox::CameraPreset p{};
  EXPECT_TRUE(soilbox::cameraPresetNamed("top", p));
  EXPECT_EQ(p, soilbox::CameraPreset::Top);
  EXPECT_FALSE(soilbox::cameraPresetNamed("orbit", p));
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
  const float shade = luminance(untouched) / luminance(soilbox::terrainColor(0.0, 0.0, false, false));
  const float rutFactor =
      luminance(pressed) / (shade * luminance(soilbox::terrainColor(0.0, 0.0, false, false)));
  EXPECT_LE(rutFactor, 0.80f + 0.02f);  // a rut is at least 20 % darker than its ramp colour ...
  EXPECT_GE(rutFactor, 0.55f - 0.02f);  // ... and never darker than the deepest-rut factor
  EXPECT_GT(luminance(disturbed), 1.2f * luminance(untouched));

  // A pit dug to bedrock shows grey rock.
  for (int j = 10; j < 30; ++j)
    for (int i = 70; i < 90; ++i) grid.removeAbove(i, j, -2.0);
  ASSERT_NEAR(grid.height(80, 20), -0.9, 1e-12);
  r.render(grid, {}, {}, lookDown({8.05, 2.0, -0.9}, 3.0));
  const Eigen::Vector3f rock = centre(r);
  EXPECT_LT((chroma(rock) - Eigen::Vector3f::Constant(1.0f / 3.0f)).norm(), kChromaTol) << rock.transpose();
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
  soil::HeightGrid grid =
      makeGrid(200, 100, 0.1, -1.0, [](int i, int j) { return 0.05 * std::sin(0.2 * i + 0.1 * j); });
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
    return (static_cast<std::uint32_t>(bytes[at]) << 24) | (bytes[at + 1] << 16) | (bytes[at + 2] << 8) |
           bytes[at + 3];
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

// Oracle: the rig's first-order filters in closed form, and the shortest turn across +-pi.
TEST(CameraRig, FiltersFollowTheirClosedForm) {
  soilbox::CameraRig rig(soilbox::CameraPreset::Follow, 10.0, 5.0, 40.0);
  soilbox::RigTarget t;
  t.heading = 3.0;
  const CameraView v0 = rig.update(t, 0.1);  // the first call snaps
  const Eigen::Vector3d look0 =
      soilbox::CameraRig::kBermLead * Eigen::Vector3d(std::cos(3.0), std::sin(3.0), 0.0);
  EXPECT_NEAR((v0.target - look0).norm(), 0.0, 1e-15);
  const double dt = 0.05;
  t.bladeCenter = t.bladeEdge = Eigen::Vector3d(1.0, 0.0, 0.0);
  t.heading = -3.0;
  const CameraView v1 = rig.update(t, dt);
  const Eigen::Vector3d look1 =
      Eigen::Vector3d(1.0, 0.0, 0.0) +
      soilbox::CameraRig::kBermLead * Eigen::Vector3d(std::cos(-3.0), std::sin(-3.0), 0.0);
  const double aPos = 1.0 - std::exp(-dt / soilbox::CameraRig::kPositionTau);
  EXPECT_NEAR((v1.target - (look0 + aPos * (look1 - look0))).norm(), 0.0, 1e-14);
  // The heading crossed +-pi: 3.0 -> -3.0 is a 0.283 rad turn the short way, not 6 rad back.
  const double aHead = 1.0 - std::exp(-dt / soilbox::CameraRig::kHeadingTau);
  const double az = 3.0 + aHead * (2.0 * M_PI - 6.0) + soilbox::CameraRig::kFollowAzimuth;
  EXPECT_NEAR(v1.eye.x(), v1.target.x() + 10.0 * std::cos(az), 1e-12);
  EXPECT_NEAR(v1.eye.y(), v1.target.y() + 10.0 * std::sin(az), 1e-12);
  EXPECT_NEAR(v1.eye.z(), v1.target.z() + 5.0, 1e-12);
  EXPECT_THROW(soilbox::CameraRig(soilbox::CameraPreset::Follow, 0.0, 1.0, 50.0), std::invalid_argument);
  EXPECT_THROW(rig.update(t, -1.0), std::invalid_argument);
}
