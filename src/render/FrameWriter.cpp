#include "src/render/FrameWriter.h"

#include <algorithm>
#include <cstdlib>
#include <future>
#include <stdexcept>

namespace soilbox {

FrameWriter::FrameWriter(int width, int height, int threads, VideoPipe* video)
    : width_(width), height_(height), video_(video) {
  if (threads < 1) throw std::invalid_argument("FrameWriter: threads must be >= 1");
  // Before the first GL context: llvmpipe reads it once per process (FrameWriter.h).
  setenv("LP_NUM_THREADS", std::to_string(threads == 1 ? 0 : threads).c_str(), 0);
  scenes_.push_back(std::make_unique<FrameScene>());
  if (threads == 1) {
    inline_ = std::make_unique<Renderer>(width, height);
    return;
  }
  freeScenes_.push_back(scenes_[0].get());
  images_.resize(kImages);
  for (int k = 0; k < kImages; ++k) freeImages_.push_back(k);
  // Each render thread makes its renderer (a GL context stays on its thread); a failure to
  // make one surfaces here, before any frame is written.
  std::vector<std::promise<void>> started(kRenderers);
  for (int k = 0; k < kRenderers; ++k)
    renderThreads_.emplace_back([this, &started, k] { renderLoop(started[k]); });
  std::exception_ptr failed;
  for (std::promise<void>& p : started) {
    try {
      p.get_future().get();
    } catch (...) {
      failed = std::current_exception();
    }
  }
  if (failed) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closing_ = true;
    }
    changed_.notify_all();
    for (std::thread& t : renderThreads_) t.join();
    std::rethrow_exception(failed);
  }
  encodeThread_ = std::thread([this] { encodeLoop(); });
}

FrameWriter::~FrameWriter() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closing_ = true;
  }
  changed_.notify_all();
  for (std::thread& t : renderThreads_)
    if (t.joinable()) t.join();
  if (encodeThread_.joinable()) encodeThread_.join();
}

FrameScene& FrameWriter::next() {
  if (inline_) return *scenes_[0];
  std::unique_lock<std::mutex> lock(mutex_);
  if (filling_) return *filling_;  // next() again before submit(): the same scene
  if (freeScenes_.empty() && scenes_.size() < sceneLimit_) {
    scenes_.push_back(std::make_unique<FrameScene>());
    freeScenes_.push_back(scenes_.back().get());
  }
  changed_.wait(lock, [this] { return error_ || !freeScenes_.empty(); });
  rethrowIfFailed(lock);
  filling_ = freeScenes_.front();
  freeScenes_.pop_front();
  return *filling_;
}

void FrameWriter::submit() {
  if (inline_) {
    const FrameScene& s = *scenes_[0];
    inline_->render(s.terrain, s.boxes, s.spheres, s.view, s.options);
    output(inline_->rgb(), s.path);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!filling_) throw std::logic_error("FrameWriter::submit without next");
    filling_->sequence = submitted_++;
    const FrameScene& s = *filling_;
    const std::size_t bytes = s.terrain.height.size() * (3 * sizeof(double) + 1) +
                              s.spheres.size() * sizeof(RenderSphere) + s.boxes.size() * sizeof(RenderBox) +
                              1;
    sceneLimit_ = std::clamp<std::size_t>(kQueueBytes / bytes, 2, kMaxScenes);
    toRender_.push_back(filling_);
    filling_ = nullptr;
  }
  changed_.notify_all();
}

void FrameWriter::output(const std::vector<std::uint8_t>& rgb, const std::string& path) {
  if (!path.empty()) writeRgbPng(path, rgb, width_, height_);
  if (video_) video_->write(rgb);
}

void FrameWriter::finish() {
  if (inline_) return;
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] {
    return error_ || (toRender_.empty() && rendering_ == 0 && toEncode_.empty() && encoding_ == 0);
  });
  rethrowIfFailed(lock);
}

void FrameWriter::fail(std::exception_ptr e) {
  if (!error_) error_ = e;
  changed_.notify_all();
}

void FrameWriter::rethrowIfFailed(std::unique_lock<std::mutex>& lock) {
  if (!error_) return;
  const std::exception_ptr e = error_;
  // Thrown with mutex_ released: the unwinder takes its own lock (libgcc's frame registry, which
  // llvmpipe's JIT also takes), and never under ours.
  lock.unlock();
  std::rethrow_exception(e);
}

void FrameWriter::renderLoop(std::promise<void>& started) {
  std::unique_ptr<Renderer> renderer;
  try {
    renderer = std::make_unique<Renderer>(width_, height_);
  } catch (...) {
    started.set_exception(std::current_exception());
    return;
  }
  started.set_value();
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    changed_.wait(lock, [this] { return error_ || closing_ || !toRender_.empty(); });
    if (error_ || toRender_.empty()) break;  // failed, or closing with nothing left
    FrameScene* const s = toRender_.front();
    toRender_.pop_front();
    ++rendering_;
    lock.unlock();
    try {
      const FrameScene& scene = *s;
      renderer->render(scene.terrain, scene.boxes, scene.spheres, scene.view, scene.options);
      lock.lock();
      // A frame more than kImages - 2 ahead of the one the encoder waits for must not take an
      // image: the waited-for frame would find none free.
      changed_.wait(lock, [this, s] {
        return error_ || (!freeImages_.empty() && s->sequence < nextOut_ + kImages - 1);
      });
      if (error_) break;
      const int im = freeImages_.front();
      freeImages_.pop_front();
      lock.unlock();
      images_[im].rgb = renderer->rgb();
      images_[im].path = scene.path;
      images_[im].sequence = scene.sequence;
      lock.lock();
      toEncode_.push_back(im);
      freeScenes_.push_back(s);
      --rendering_;
      changed_.notify_all();
    } catch (...) {
      if (!lock.owns_lock()) lock.lock();
      fail(std::current_exception());
      break;
    }
  }
  lock.unlock();
  changed_.notify_all();  // the encoder may be waiting for this thread to be done
}

void FrameWriter::encodeLoop() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    // The next frame in submission order, once it is drawn.
    auto next = [this] {
      return std::find_if(toEncode_.begin(), toEncode_.end(),
                          [this](int im) { return images_[im].sequence == nextOut_; });
    };
    changed_.wait(lock, [&] {
      return error_ || next() != toEncode_.end() || (closing_ && toRender_.empty() && rendering_ == 0);
    });
    if (error_ || next() == toEncode_.end()) break;
    const auto at = next();
    const int im = *at;
    toEncode_.erase(at);
    ++nextOut_;
    ++encoding_;
    lock.unlock();
    try {
      output(images_[im].rgb, images_[im].path);
    } catch (...) {
      lock.lock();
      fail(std::current_exception());
      break;
    }
    lock.lock();
    freeImages_.push_back(im);
    --encoding_;
    changed_.notify_all();
  }
}

}  // namespace soilbox
