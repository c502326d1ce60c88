#pragma once
// The simulation's state as bytes, for save and restore (checkpoints) and for the whole-state hash.
//
// Design note. Every object that a step mutates writes the fields that determine its future, in a
// fixed order, into a StateWriter, and reads them back in the same order from a StateReader. The
// bytes are the objects' own memory (doubles, integers, Eigen vectors): a checkpoint is for the same
// build on the same platform, like the determinism guarantee it extends. The whole-state hash is the
// FNV-1a digest of those bytes, so whatever a checkpoint keeps, the hash covers, and nothing else.
// The soil module does no file I/O: the bytes go to a file in src/.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "soil/detail/Hash.h"

namespace soil {

/// Types a state archive copies as bytes: values without owned memory or pointers (numbers, enums,
/// fixed-size Eigen vectors and plain structs of them).
template <class T>
constexpr bool kStateBytes = std::is_trivially_destructible_v<T> && !std::is_pointer_v<T>;

class StateWriter {
 public:
  template <class T>
  void put(const T& value) {
    static_assert(kStateBytes<T>, "state fields are plain values");
    const auto* p = reinterpret_cast<const unsigned char*>(&value);
    bytes_.insert(bytes_.end(), p, p + sizeof(T));
  }
  template <class T>
  void put(const std::vector<T>& values) {
    static_assert(kStateBytes<T>, "state fields are plain values");
    put(static_cast<std::uint64_t>(values.size()));
    if (values.empty()) return;  // an empty vector's data() may be null
    const auto* p = reinterpret_cast<const unsigned char*>(values.data());
    bytes_.insert(bytes_.end(), p, p + values.size() * sizeof(T));
  }
  /// A section tag: a reader that meets another tag reports which part of the state is off.
  void tag(const char (&name)[5]) { put(packTag(name)); }

  const std::vector<unsigned char>& bytes() const { return bytes_; }
  std::uint64_t digest() const {
    Fnv1a h;
    h.mix(bytes_);
    return h.value();
  }

  static std::uint32_t packTag(const char (&name)[5]) {
    std::uint32_t t = 0;
    std::memcpy(&t, name, 4);
    return t;
  }

 private:
  std::vector<unsigned char> bytes_;
};

/// Reads what a StateWriter wrote. Throws std::runtime_error on truncated or mismatched data.
class StateReader {
 public:
  StateReader(const unsigned char* data, std::size_t size) : data_(data), size_(size) {}
  explicit StateReader(const std::vector<unsigned char>& bytes) : StateReader(bytes.data(), bytes.size()) {}

  template <class T>
  void get(T& value) {
    static_assert(kStateBytes<T>, "state fields are plain values");
    need(sizeof(T));
    std::memcpy(static_cast<void*>(&value), data_ + at_, sizeof(T));
    at_ += sizeof(T);
  }
  template <class T>
  void get(std::vector<T>& values) {
    static_assert(kStateBytes<T>, "state fields are plain values");
    std::uint64_t n = 0;
    get(n);
    if (n > (size_ - at_) / sizeof(T)) throw std::runtime_error("state data ends inside an array");
    values.resize(static_cast<std::size_t>(n));
    if (n == 0) return;  // an empty vector's data() may be null, which memcpy may not be given
    std::memcpy(static_cast<void*>(values.data()), data_ + at_, static_cast<std::size_t>(n) * sizeof(T));
    at_ += static_cast<std::size_t>(n) * sizeof(T);
  }
  /// Reads an array that must have `expected` elements (a size fixed by the scene).
  template <class T>
  void getSized(std::vector<T>& values, std::size_t expected, const char* what) {
    get(values);
    if (values.size() != expected)
      throw std::runtime_error(std::string("state holds ") + std::to_string(values.size()) + " " + what +
                               ", the scene " + std::to_string(expected));
  }
  void expectTag(const char (&name)[5]) {
    std::uint32_t t = 0;
    get(t);
    if (t != StateWriter::packTag(name))
      throw std::runtime_error(std::string("state data is not in the expected order at section '") + name +
                               "'");
  }
  bool atEnd() const { return at_ == size_; }

 private:
  void need(std::size_t n) const {
    if (n > size_ - at_) throw std::runtime_error("state data ends early");
  }
  const unsigned char* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

}  // namespace soil
