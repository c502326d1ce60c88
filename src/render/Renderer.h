#pragma once
// Off-screen renderer: draws the soil grid, the machine and the DEM spheres into an RGB frame
// with OSMesa (Mesa's software GL, llvmpipe) and writes it as PNG with stb_image_write.
//
// Design note. The renderer only reads simulation state; it never changes it. It has to keep
// up with a real-time loop on two CPU cores, so the terrain, which is most of the geometry, is
// cached on the GL side: the grid is cut into tiles of kTileQuads x kTileQuads quads, each
// tile a vertex buffer (position, normal, albedo) drawn with one indexed glDrawElements call.
// Each frame compares the grid's heights, Bekker references and disturbed flags with the copy
// taken at the last upload and rebuilds only the tiles whose cells (or whose cells' neighbours,
// which enter the normals) changed. Colours are on a scale fixed for the run (terrainColor():
// height relative to the initial surface, loose and compacted soil told apart), so untouched
// ground keeps its colour from the first frame to the last.
//
// Lighting is one directional sun with a shadow map: a first pass draws the shadow casters
// (machine and particles; their back faces, so lit faces do not shadow themselves) into a
// 2048^2 depth texture seen from the sun, fitted around them; the lit pass (one GLSL shader
// for terrain, boxes, cylinders and spheres: Lambert per vertex, the shadow per pixel) compares
// against it with one hardware-filtered (2 x 2 texel) comparison.
// The frame is drawn 4x multisampled and resolved into OSMesa's buffer; see-through boxes
// (particle walls) come last without depth writes, then the optional readout (stb_easy_font).
// Tiles outside the view frustum are skipped, the rest are drawn front to back, and a tile
// whose quads would be only a few pixels wide on screen is drawn from every second, fourth or
// eighth vertex inside a full-resolution border ring, so that neighbouring tiles at different
// levels of detail meet without cracks. A sphere is a display list of 20, 80 or 320 faces by
// its size on screen. llvmpipe's cost is per triangle far more than per pixel, which is why
// the level of detail pays.
//
// PNG frames go through stb_image_write with a faster deflate plugged in (Renderer.cpp).
// A frame can be drawn from a TerrainSnapshot, a copy of what the renderer reads of the grid,
// so that the simulation steps on while another thread draws (src/render/FrameWriter.h).
//
// Output is deterministic: the same grid, objects, view and options give the same bytes.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "soil/SoilWorld.h"
#include "src/render/Camera.h"

namespace soilbox {

/// An oriented box (the parts of the machine, walls); pose maps the box frame to world. A
/// cylinder has its axis along the frame's y: half length halfExtents.y, radii halfExtents.x
/// (along x) and halfExtents.z (along z).
struct RenderBox {
  enum class Shape { Box, Cylinder };
  Eigen::Isometry3d pose;
  Eigen::Vector3d halfExtents;  ///< m
  Eigen::Vector3f color;        ///< linear RGB in [0, 1]
  Shape shape = Shape::Box;
  /// 1: opaque. Below 1: see-through (a particle wall), drawn after everything opaque, casting
  /// no shadow.
  float alpha = 1.0f;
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
void writeRgbPng(const std::string& path, const std::vector<std::uint8_t>& rgb, int width, int height);

/// Albedo of a terrain cell (before lighting). The scale is fixed for a whole run: the colour
/// follows the height relative to the run's initial surface (m, brown at 0, towards grey at
/// -kReliefRange and below, towards orange at +kReliefRange and above); loose (disturbed) soil
/// is tinted lighter, compacted soil (plastic sinkage below the Bekker reference, m) darker,
/// and bare bedrock is grey. Untouched ground keeps one colour through the run.
Eigen::Vector3f terrainColor(double relativeHeight, double sinkage, bool disturbed, bool bedrock);
/// m, the relative height at which terrainColor() reaches its end colours.
constexpr double kReliefRange = 0.5;
/// m, spacing of the terrain's grid lines (RenderOptions::gridLines).
constexpr double kGridLineSpacing = 1.0;
/// The unit direction towards the sun (world, z up) that lights and shadows every frame.
Eigen::Vector3f sunDirection();

/// How a frame is drawn, beside what it shows.
struct RenderOptions {
  /// The run's initial surface, [ny][nx] m, that terrain colours are relative to (none, or a
  /// size other than the grid's: every height counts as unchanged).
  std::shared_ptr<const std::vector<double>> initialSurface;
  bool shadows = true;  ///< the shadow map; false: the sun lights everything it faces
  /// 4x multisample anti-aliasing. It about doubles llvmpipe's cost of a frame (docs/outputs.md).
  bool antialias = true;
  /// Faint lines every kGridLineSpacing m on the terrain (the scale of the picture).
  bool gridLines = false;
  /// Lines written in the top-left corner over a dark box (empty: none).
  std::string readout;
};

/// What the last frame cost the renderer, for profiles and tests.
struct RenderStats {
  int tilesRebuilt = 0;       ///< terrain tiles whose vertices were recomputed and uploaded
  int tilesDrawn = 0;         ///< terrain tiles inside the view frustum
  std::size_t triangles = 0;  ///< triangles submitted: terrain, boxes and spheres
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
              const std::vector<RenderSphere>& spheres, const CameraView& view,
              const RenderOptions& options = {});
  /// The same from a snapshot of the grid.
  void render(const TerrainSnapshot& terrain, const std::vector<RenderBox>& boxes,
              const std::vector<RenderSphere>& spheres, const CameraView& view,
              const RenderOptions& options = {});
  /// Writes the last frame as an 8-bit RGB PNG; throws std::runtime_error on failure.
  void writePng(const std::string& path) const;
  /// The last frame, top row first, 3 bytes a pixel (all sky before the first render).
  const std::vector<std::uint8_t>& rgb() const;
  const RenderStats& stats() const { return stats_; }
  int width() const { return width_; }
  int height() const { return height_; }

  static constexpr int kTileQuads = 64;  ///< quads along a terrain tile's side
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
