#pragma once
// A video made from a run's frames by the system's ffmpeg: raw RGB frames go down a pipe to
// `ffmpeg -f rawvideo`, which encodes H.264 in an MP4 (yuv420p, CRF 18, so any player opens it)
// or an animated GIF (one palette for the whole clip, made by ffmpeg's palettegen). Nothing is
// kept on disk but the video: ffmpeg writes a temporary file beside it that is renamed into
// place when it has finished, so a failed run leaves no half video.
//
// The pipe is a socket pair written with MSG_NOSIGNAL: if ffmpeg dies, the write fails with an
// error instead of raising SIGPIPE in the whole process.
#include <sys/types.h>
#include <cstdint>
#include <string>
#include <vector>

namespace soilbox {

class VideoPipe {
 public:
  /// The ffmpeg executable on PATH (or SOILBOX_FFMPEG when set), "" when there is none.
  static std::string findFfmpeg();
  /// True for a path that ends in .mp4 or .gif (any case).
  static bool supportedPath(const std::string& path);

  /// Starts ffmpeg. Throws std::runtime_error if it cannot be started.
  VideoPipe(const std::string& ffmpeg, const std::string& path, int width, int height, double fps);
  ~VideoPipe();  ///< stops ffmpeg without keeping the video if close() was not called
  VideoPipe(const VideoPipe&) = delete;
  VideoPipe& operator=(const VideoPipe&) = delete;

  /// One frame, width x height x 3 bytes, top row first. Throws std::runtime_error.
  void write(const std::vector<std::uint8_t>& rgb);
  /// Ends the stream, waits for ffmpeg and moves the video into place. Throws on failure.
  void close();
  long frames() const { return frames_; }

 private:
  std::string path_, temp_;
  int width_, height_;
  int fd_ = -1;
  pid_t pid_ = -1;
  long frames_ = 0;
};

}  // namespace soilbox
