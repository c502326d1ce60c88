#include "src/OutputFile.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>

#include "src/InputError.h"

namespace soilbox {

namespace fs = std::filesystem;

namespace {

std::string errnoText() { return std::strerror(errno); }

// Creates the folder that will hold `file` (its parent), or names why it cannot.
void makeParent(const std::string& user, const fs::path& file) {
  const fs::path parent = file.parent_path();
  if (parent.empty()) return;
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) throw InputError(user, 0, "cannot create the folder " + parent.string() + ": " + ec.message());
  if (!fs::is_directory(parent, ec))
    throw InputError(user, 0, parent.string() + " is not a folder; expected a folder for the output file");
}

}  // namespace

OutputFile::OutputFile(std::string path, bool createFolder) : path_(std::move(path)) {
  if (path_.empty()) throw InputError("", 0, "an output file needs a name");
  target_ = path_;
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0 && S_ISLNK(st.st_mode)) {
    std::error_code ec;
    const fs::path resolved = fs::canonical(path_, ec);  // every link on the way followed
    if (ec)
      throw InputError(path_, 0,
                       "is a symbolic link whose target cannot be reached (" + ec.message() +
                           "); expected a file, a new name or a link to a file");
    target_ = resolved.string();
  }
  if (::stat(target_.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw InputError(path_, 0, "is a folder; expected a file name for this output");
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) {
      // A device or a pipe: written directly (never replaced by a regular file).
      file_ = std::fopen(target_.c_str(), "w");
      if (!file_) throw InputError(path_, 0, "cannot open the device for writing: " + errnoText());
      return;
    }
    if (!S_ISREG(st.st_mode))
      throw InputError(path_, 0,
                       "is neither a regular file, a character device nor a FIFO; "
                       "expected a file name for this output");
    if (::access(target_.c_str(), W_OK) != 0)
      throw InputError(path_, 0, "cannot be overwritten: " + errnoText());
  } else if (createFolder) {
    makeParent(path_, fs::path(target_));
  }
  part_ = target_ + ".part";
  // O_EXCL after an unlink: the part file is ours, never a link planted under that name.
  ::unlink(part_.c_str());
  const int fd = ::open(part_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw InputError(path_, 0, "cannot create the output file " + part_ + ": " + errnoText());
  file_ = ::fdopen(fd, "w");
  if (!file_) {
    ::close(fd);
    ::unlink(part_.c_str());
    throw InputError(path_, 0, "cannot open the output file: " + errnoText());
  }
}

OutputFile::~OutputFile() {
  if (file_) std::fclose(file_);
  if (!committed_ && !part_.empty()) ::unlink(part_.c_str());
}

void OutputFile::fail(const std::string& what) {
  const std::string reason = what + (errno ? std::string(": ") + errnoText() : std::string());
  if (file_) std::fclose(file_);
  file_ = nullptr;
  if (!part_.empty()) ::unlink(part_.c_str());
  committed_ = false;
  throw OutputError(path_, reason);
}

void OutputFile::write(const char* data, std::size_t n) {
  if (!file_) throw OutputError(path_, "written after it was closed");
  errno = 0;
  if (n > 0 && std::fwrite(data, 1, n, file_) != n) fail("cannot write the output file");
}

void OutputFile::check(int rc) {
  if (!file_) throw OutputError(path_, "written after it was closed");
  if (rc < 0 || std::ferror(file_)) fail("cannot write the output file");
}

void OutputFile::flush() {
  if (!file_) return;
  errno = 0;
  if (std::fflush(file_) != 0 || std::ferror(file_)) fail("cannot write the output file");
}

void OutputFile::commit() {
  if (!file_) throw OutputError(path_, "committed twice");
  flush();
  // Regular files are synced before the rename, so that a crash leaves the old or the new file.
  errno = 0;
  if (!part_.empty() && ::fsync(::fileno(file_)) != 0) fail("cannot sync the output file");
  std::FILE* f = file_;
  file_ = nullptr;
  errno = 0;
  if (std::fclose(f) != 0) fail("cannot close the output file");
  if (!part_.empty()) {
    errno = 0;
    if (std::rename(part_.c_str(), target_.c_str()) != 0) fail("cannot rename " + part_ + " over it");
  }
  committed_ = true;
}

void OutputFile::prepareFolder(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);  // follows a link to a folder; fails on a file
  if (ec) throw InputError(dir, 0, "cannot create the output folder: " + ec.message());
  if (!fs::is_directory(dir, ec))
    throw InputError(dir, 0, "is not a folder; expected a folder for the output files");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InputError(dir, 0, "cannot write into the output folder: " + errnoText());
}

void writeWholeFile(const std::string& path, const std::string& text) {
  std::unique_ptr<OutputFile> f;
  try {
    f = std::make_unique<OutputFile>(path);
  } catch (const InputError& e) {  // a location that fails while outputs are written: a failed write
    throw OutputError(path, e.what());
  }
  f->write(text);
  f->commit();
}

}  // namespace soilbox
