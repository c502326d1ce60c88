#pragma once
// Off-screen renderer: draws the soil grid, the dozer's boxes and the DEM spheres into an RGB
// frame with OSMesa (Mesa's software GL, llvmpipe) and writes it as PNG with stb_image_write.
//
// Design note. The renderer only reads simulation state; it never changes it. It has to keep
// up with a real-time loop on two CPU cores, so the terrain, which is most of the geometry, is
// cached on the GL side: the grid is cut into tiles of kTileQuads x kTileQuads quads, each
// tile a vertex buffer (position + colour) drawn with one indexed glDrawElements call. Each
// frame compares the grid's heights, Bekker references and disturbed flags with the copy taken
// at the last upload and rebuilds only the tiles whose cells (or whose cells' neighbours, which
// enter the normals) changed. The terrain's sun-and-ambient shading is Lambertian and the sun
// is fixed, so it is view-independent and is baked into the vertex colours when a tile is
// rebuilt: drawing terrain costs no lighting. Boxes and spheres use GL's fixed-function
// lighting with the same sun; a sphere is a display list of 80 faces, or 20 when it is only a
// few pixels wide. Tiles outside the view frustum are skipped, the rest are drawn
// front to back, and a tile whose quads would be only a few pixels wide on screen is drawn
// from every second, fourth or eighth vertex inside a full-resolution border ring, so that
// neighbouring tiles at different levels of detail meet without cracks. llvmpipe's cost is per
// triangle far more than per pixel, which is why the level of detail pays.
//
// PNG frames go through stb_image_write with a faster deflate plugged in (Renderer.cpp).
// A frame can be drawn from a TerrainSnapshot, a copy of what the renderer reads of the grid,
// so that the simulation steps on while another thread draws (src/render/FrameWriter.h).
//
// The colour ramp spans the grid's height range rounded outwards to kRampStep, so it is a
// function of the current grid alone (a fresh renderer draws the same frame as one that has
// seen the whole run) and moves, forcing a full rebuild, only when a height crosses a step.
//
// Output is deterministic: the same grid, objects and view give the same bytes.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "soil/SoilWorld.h"
#include "src/render/Camera.h"

namespace soilbox {

/// An oriented box (dozer chassis, tracks, blade, arms); pose maps box frame to world.
struct RenderBox {
  Eigen::Isometry3d pose;
  Eigen::Vector3d halfExtents;  ///< m
  Eigen::Vector3f color;        ///< linear RGB in [0, 1]
};

/// A DEM particle.
struct RenderSphere {
  Eigen::Vector3d center;  ///< m
  double radius;           ///< m
  Eigen::Vector3f color;   ///< RGB in [0, 1]
};

/// What the renderer reads of a height grid, copied at a frame's time.
struct TerrainSnapshot {
  soil::GridSpec spec;
  std::vector<double> height;           ///< [ny][nx] m, surface
  std::vector<double> reference;        ///< [ny][nx] m, Bekker reference
  std::vector<double> bedrock;          ///< [ny][nx] m
  std::vector<std::uint8_t> disturbed;  ///< [ny][nx] 0/1
  /// Copies `grid` into this snapshot, reusing its storage.
  void capture(const soil::HeightGrid& grid);
};

/// Writes an 8-bit RGB frame (top row first, 3 bytes a pixel) as PNG; the same pixels give the
/// same bytes. Safe to call from any thread. Throws std::runtime_error on failure.
void writeRgbPng(const std::string& path, const std::vector<std::uint8_t>& rgb, int width,
                 int height);

/// Colour of undisturbed soil at a position t in [0, 1] of the colour ramp (0: lowest height
/// of the ramp, 1: highest), before shading.
Eigen::Vector3f terrainRampColor(double t);

/// What the last frame cost the renderer, for profiles and tests.
struct RenderStats {
  int tilesRebuilt = 0;        ///< terrain tiles whose vertices were recomputed and uploaded
  int tilesDrawn = 0;          ///< terrain tiles inside the view frustum
  std::size_t triangles = 0;   ///< triangles submitted: terrain, boxes and spheres
};

class Renderer {
 public:
  /// Throws std::runtime_error if the size is not positive or OSMesa cannot make a context.
  Renderer(int width, int height);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Draws one frame. Throws std::invalid_argument for a non-finite or degenerate view.
  void render(const soil::HeightGrid& grid, const std::vector<RenderBox>& boxes,
              const std::vector<RenderSphere>& spheres, const CameraView& view);
  /// The same from a snapshot of the grid.
  void render(const TerrainSnapshot& terrain, const std::vector<RenderBox>& boxes,
              const std::vector<RenderSphere>& spheres, const CameraView& view);
  /// Writes the last frame as an 8-bit RGB PNG; throws std::runtime_error on failure.
  void writePng(const std::string& path) const;
  /// The last frame, top row first, 3 bytes a pixel (all sky before the first render).
  const std::vector<std::uint8_t>& rgb() const;
  const RenderStats& stats() const { return stats_; }
  int width() const { return width_; }
  int height() const { return height_; }

  static constexpr int kTileQuads = 64;     ///< quads along a terrain tile's side
  static constexpr double kRampStep = 0.25; ///< m, the ramp's ends are multiples of this
  /// Background colour (RGB in [0, 1]).
  static constexpr float kSkyColor[3] = {0.62f, 0.74f, 0.88f};

 private:
  struct Impl;
  int width_;
  int height_;
  std::unique_ptr<Impl> impl_;
  std::vector<std::uint8_t> rgb_;  // [height][width][3], top row first
  RenderStats stats_;
};

}  // namespace soilbox
