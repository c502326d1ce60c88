#pragma once
// 64-bit FNV-1a over raw bytes: the digest every state object (grid, DEM, hybrid, dozer) uses for
// its determinism hash, so that equal states give equal hashes on every platform of one build.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace soil {

class Fnv1a {
 public:
  void mix(const void* data, std::size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t b = 0; b < bytes; ++b) {
      h_ ^= p[b];
      h_ *= 1099511628211ull;
    }
  }
  template <class T>
  void mix(const std::vector<T>& v) {
    mix(v.data(), v.size() * sizeof(T));
  }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = 1469598103934665603ull;
};

}  // namespace soil
