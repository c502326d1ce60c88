#include "src/render/Video.h"

#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>

extern char** environ;

namespace soilbox {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

std::string VideoPipe::findFfmpeg() {
  if (const char* forced = std::getenv("SOILBOX_FFMPEG"))
    return access(forced, X_OK) == 0 ? std::string(forced) : std::string();
  const char* path = std::getenv("PATH");
  if (!path) return {};
  std::string dirs = path;
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    const std::string dir = dirs.substr(start, end - start);
    if (!dir.empty()) {
      const std::string candidate = dir + "/ffmpeg";
      if (access(candidate.c_str(), X_OK) == 0) return candidate;
    }
    start = end + 1;
  }
  return {};
}

bool VideoPipe::supportedPath(const std::string& path) {
  const std::string p = lower(path);
  return endsWith(p, ".mp4") || endsWith(p, ".gif");
}

VideoPipe::VideoPipe(const std::string& ffmpeg, const std::string& path, int width, int height, double fps)
    : path_(path), width_(width), height_(height) {
  const bool gif = endsWith(lower(path), ".gif");
  temp_ = path + ".partial";
  char size[32], rate[32];
  std::snprintf(size, sizeof size, "%dx%d", width, height);
  std::snprintf(rate, sizeof rate, "%.9g", fps);
  std::vector<std::string> args = {ffmpeg, "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                                   "-f",   "rawvideo", "-pix_fmt",     "rgb24",     "-s",    size,
                                   "-r",   rate,       "-i",           "pipe:0"};
  if (gif) {
    // One palette for the clip; GIF frame delays are in 1/100 s, so keep fps at most 50.
    args.insert(
        args.end(),
        {"-vf", "split[a][b];[a]palettegen=stats_mode=full[p];[b][p]paletteuse=dither=bayer", "-f", "gif"});
  } else {
    // yuv420p halves the chroma resolution: both sides must be even.
    args.insert(args.end(), {"-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-preset", "veryfast",
                             "-crf", "18", "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4"});
  }
  args.push_back(temp_);
  int sv[2];
  if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
    throw std::runtime_error(std::string("video: cannot make a pipe to ffmpeg: ") + std::strerror(errno));
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, sv[1], 0);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const int rc = posix_spawn(&pid_, ffmpeg.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(sv[1]);
  if (rc != 0) {
    ::close(sv[0]);
    pid_ = -1;
    throw std::runtime_error("video: cannot start " + ffmpeg + ": " + std::strerror(rc));
  }
  fd_ = sv[0];
  shutdown(fd_, SHUT_RD);
}

VideoPipe::~VideoPipe() {
  if (fd_ >= 0) ::close(fd_);
  if (pid_ > 0) {
    int status = 0;
    waitpid(pid_, &status, 0);
    std::error_code ec;
    std::filesystem::remove(temp_, ec);
  }
}

void VideoPipe::write(const std::vector<std::uint8_t>& rgb) {
  if (rgb.size() != static_cast<std::size_t>(width_) * height_ * 3)
    throw std::runtime_error("video: a frame is not width x height x 3 bytes");
  const std::uint8_t* p = rgb.data();
  std::size_t left = rgb.size();
  while (left > 0) {
    const ssize_t n = send(fd_, p, left, MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("video: ffmpeg stopped reading frames for " + path_ + " (" +
                               std::strerror(errno) + ")");
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  ++frames_;
}

void VideoPipe::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  int status = 0;
  const pid_t pid = pid_;
  pid_ = -1;
  if (pid <= 0 || waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::error_code ec;
    std::filesystem::remove(temp_, ec);
    throw std::runtime_error("video: ffmpeg failed to write " + path_);
  }
  std::error_code ec;
  std::filesystem::rename(temp_, path_, ec);
  if (ec) throw std::runtime_error("video: cannot move " + temp_ + " to " + path_ + ": " + ec.message());
}

}  // namespace soilbox
