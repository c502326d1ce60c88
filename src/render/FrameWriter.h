#pragma once
// Renders a run's frames and writes them as PNG files, on the calling thread or pipelined on
// worker threads beside the simulation, and hands them to a video pipe in order.
//
// Design note. With one thread every frame is drawn and encoded inside submit(), and llvmpipe
// rasterises on that thread too. With two or more, the caller (the simulation loop) only copies
// what a frame shows into a FrameScene (terrain snapshot, boxes, spheres, view: 2 MB for the
// default scene's 80,000 cells; the copy is O(cells), like the renderer's change detection) and
// steps on. kRenderers render threads, each with its own OSMesa context and terrain cache, take
// the scenes: one submits a frame's triangles (llvmpipe does its vertex work and binning on the
// submitting thread) while the other's frame is rasterised by llvmpipe's threads. An encoder
// thread deflates and writes the drawn frames meanwhile. A frame's pixels depend only on its
// scene, not on what a renderer drew before (the terrain cache gives a fresh renderer's bytes:
// tests/test_renderer.cpp), so every frame's pixels and bytes are those of the one-thread path
// whichever thread drew it and whatever the thread count. Two render threads may finish frames
// out of order; the encoder writes them out in submission order (it waits for the next one),
// which the video needs.
//
// The simulation may run ahead of the renderers by up to kMaxScenes frames, fewer when their
// copies would pass kQueueBytes: the push alternates phases where rendering is the slower side
// (few particles) with phases where the simulation is, and a deep queue lets the renderers catch
// up in the second kind. kImages drawn frames may wait for the encoder. A worker's error is
// rethrown by the next next() or by finish(); the destructor writes what was submitted first.
//
// llvmpipe reads LP_NUM_THREADS once, when the process creates its first GL context; the
// first FrameWriter of a process sets it from `threads` unless the environment already has it
// (0, i.e. rasterise on the calling thread, for one thread). llvmpipe's pixels do not depend
// on its thread count (tests/test_threads.cpp compares the bytes).
#include <condition_variable>
#include <deque>
#include <exception>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "src/render/Camera.h"
#include "src/render/Renderer.h"
#include "src/render/Video.h"

namespace soilbox {

/// Everything one frame shows, copied at the frame's time.
struct FrameScene {
  TerrainSnapshot terrain;
  std::vector<RenderBox> boxes;
  std::vector<RenderSphere> spheres;
  CameraView view;
  RenderOptions options;
  std::string path;   ///< PNG file to write (empty: none, e.g. a video-only run)
  long sequence = 0;  ///< set by submit(): frames reach the video in this order
};

class FrameWriter {
 public:
  /// threads >= 1. Throws std::runtime_error if the renderer cannot be made (Renderer's rules).
  /// video: where every frame also goes, in submission order (may be null; not owned).
  FrameWriter(int width, int height, int threads, VideoPipe* video = nullptr);
  ~FrameWriter();
  FrameWriter(const FrameWriter&) = delete;
  FrameWriter& operator=(const FrameWriter&) = delete;

  /// The scene to fill for the next frame; its buffers are reused from earlier frames. Blocks
  /// while kScenes frames wait for the renderer.
  FrameScene& next();
  /// Draws and writes (one thread) or queues (two or more) the scene filled since next().
  void submit();
  /// Waits until every submitted frame is written; rethrows the first error of a worker.
  void finish();

  static constexpr std::size_t kMaxScenes = 48;  ///< frames waiting for or in the renderer
  static constexpr std::size_t kQueueBytes = std::size_t{256} << 20;  ///< bytes, their copies
  static constexpr int kImages = 3;     ///< drawn frames that may wait for or be in the encoder
  static constexpr int kRenderers = 2;  ///< render threads, each with its own GL context

 private:
  struct Image {
    std::vector<std::uint8_t> rgb;
    std::string path;
    long sequence = 0;
  };
  void output(const std::vector<std::uint8_t>& rgb, const std::string& path);
  void renderLoop(std::promise<void>& started);
  void encodeLoop();
  void fail(std::exception_ptr e);                           // with mutex_ held
  void rethrowIfFailed(std::unique_lock<std::mutex>& lock);  // with mutex_ held; releases it to throw

  int width_, height_;  // px
  VideoPipe* video_ = nullptr;
  long submitted_ = 0;                // frames submitted
  long nextOut_ = 0;                  // the frame the encoder writes next
  std::unique_ptr<Renderer> inline_;  // one thread: the renderer lives here
  // Scenes are made as the queue deepens and never move: workers hold them by pointer.
  std::vector<std::unique_ptr<FrameScene>> scenes_;
  std::size_t sceneLimit_ = 2;  // scenes allowed, from the size of the last one submitted
  std::vector<Image> images_;
  FrameScene* filling_ = nullptr;  // scene handed out by next()

  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<FrameScene*> freeScenes_, toRender_;
  std::deque<int> freeImages_, toEncode_;
  int rendering_ = 0, encoding_ = 0;  // frames a worker has taken and not finished
  bool closing_ = false;              // no more frames: workers leave once their queue is empty
  std::exception_ptr error_;
  std::vector<std::thread> renderThreads_;
  std::thread encodeThread_;
};

}  // namespace soilbox
