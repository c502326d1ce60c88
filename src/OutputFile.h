#pragma once
// Output files that are whole or absent. An OutputFile checks its location when it is opened
// (before a run's first step), writes into PATH.part next to it, checks every write, and on
// commit() flushes, syncs, closes and renames the part file over PATH. Destroyed without a
// commit (an error, an exception, an interrupted run) it removes the part file, so a reader sees
// the old file, no file, or the whole new one, never half a file and never .part debris.
//
// The location rule (docs/cli.md, "Output files"):
// - a new name, or an existing regular file: written through PATH.part and a rename;
// - a symbolic link: followed; its final target is the file written (through a part file next
//   to the target), the link itself stays a link; a dangling link is refused;
// - a character device or a FIFO (/dev/stdout, /dev/null, a pipe): written directly, never
//   renamed over, every write still checked (so /dev/full fails the run);
// - a folder, a socket or a block device: refused.
// A refused or unwritable location is bad input (InputError, exit code 2, before the first
// step); a write that fails later is an OutputError (exit code 5) naming the file.
#include <cstdio>
#include <stdexcept>
#include <string>

namespace soilbox {

/// A write to an output file failed (full disk, I/O error): exit code 5; what() names the file.
class OutputError : public std::runtime_error {
 public:
  OutputError(std::string file, const std::string& message)
      : std::runtime_error(file + ": " + message), file_(std::move(file)) {}
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

class OutputFile {
 public:
  /// Checks path's location and opens it for writing (see the rule above); createFolder: creates
  /// missing parent folders first. Throws InputError when the location is refused or cannot be
  /// written.
  explicit OutputFile(std::string path, bool createFolder = false);
  ~OutputFile();  // removes the part file unless committed
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  const std::string& path() const { return path_; }
  /// The stream to write to; check each write with check(), or write through write().
  std::FILE* stream() { return file_; }
  /// Writes n bytes. Throws OutputError.
  void write(const char* data, std::size_t n);
  void write(const std::string& text) { write(text.data(), text.size()); }
  /// Throws OutputError when the stream is in error or rc (an fprintf/fputs result) is negative.
  void check(int rc);
  /// Hands what was written to the system (fflush). Throws OutputError.
  void flush();
  /// Flushes, syncs, closes and renames the part file over the target. Throws OutputError (the
  /// part file is removed then).
  void commit();

  /// Checks a folder that will receive output files: an existing folder (or a symbolic link to
  /// one) or a new one that can be created, and writable. Creates it. Throws InputError.
  static void prepareFolder(const std::string& dir);

 private:
  void fail(const std::string& what);  // closes, removes the part file, throws OutputError
  std::string path_;                   // the name the user gave
  std::string target_;                 // the file finally written (path_, or a symbolic link's target)
  std::string part_;                   // target_ + ".part"; empty when writing a device or FIFO directly
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

/// Writes text to path as a whole (an OutputFile opened, written and committed). For files
/// written while a run goes on: any failure, a refused location included, is an OutputError.
void writeWholeFile(const std::string& path, const std::string& text);

}  // namespace soilbox
