#pragma once
// Bad input: one message naming the file, the line and what was expected. The CLI prints
// what() and exits with code 2 before any output file is started.
#include <stdexcept>
#include <string>

namespace soilbox {

class InputError : public std::runtime_error {
 public:
  /// line <= 0 when the problem has no line (a missing file, a bad command-line value).
  InputError(std::string file, int line, const std::string& message)
      : std::runtime_error(format(file, line, message)), file_(std::move(file)), line_(line) {}
  const std::string& file() const { return file_; }
  int line() const { return line_; }

 private:
  static std::string format(const std::string& file, int line, const std::string& message) {
    if (file.empty()) return message;
    return line > 0 ? file + ":" + std::to_string(line) + ": " + message : file + ": " + message;
  }
  std::string file_;
  int line_;
};

}  // namespace soilbox
