#include "src/render/Renderer.h"

#define GL_GLEXT_PROTOTYPES
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "src/OutputFile.h"

namespace soilbox {
namespace {
unsigned char* zlibCompress(unsigned char* data, int length, int* outLength, int quality);
}  // namespace
}  // namespace soilbox

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wunused-function"
// stb's own deflate is the slow part of its PNG writer (45-90 ms a 1280x720 frame at any
// compression level); stb takes a zlib-style compressor in its place (zlibCompress below).
#define STBIW_ZLIB_COMPRESS soilbox::zlibCompress
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb_image_write.h>
#pragma GCC diagnostic pop

namespace soilbox {
namespace {

// Lighting, shared by the baked terrain shading and GL's fixed-function lighting of boxes and
// spheres: colour = albedo * (kAmbient + kDiffuse * max(0, n . sun)). The sun stands high
// behind and to the right of a dozer driving along +x, where the follow camera is, so the
// faces the camera sees are lit and the box faces are told apart by their shade.
const Eigen::Vector3f kSun = Eigen::Vector3f(-0.45f, -0.25f, 0.86f).normalized();
constexpr float kAmbient = 0.38f;
constexpr float kDiffuse = 0.62f;

// Soil tones (RGB in [0, 1]) and the thresholds that pick them.
const Eigen::Vector3f kRampLow(0.33f, 0.38f, 0.22f);   // low ground: dark olive loam
const Eigen::Vector3f kRampMid(0.60f, 0.48f, 0.30f);   // brown
const Eigen::Vector3f kRampHigh(0.85f, 0.74f, 0.58f);  // high ground: pale, dry sand
const Eigen::Vector3f kLooseSoil(0.95f, 0.84f, 0.66f); // cut or dumped soil: loose, lighter than any ramp tone
const Eigen::Vector3f kBedrock(0.52f, 0.52f, 0.52f);
constexpr float kLooseMix = 0.6f;            // share of the loose tone in a disturbed cell
constexpr double kPressedMin = 0.003;        // m, plastic sinkage from which a cell is a rut
constexpr double kRutFullDepth = 0.10;       // m, sinkage of the darkest rut
constexpr float kRutShadeMin = 0.80f;        // colour factor of a just-pressed cell
constexpr float kRutShadeDeep = 0.55f;       // colour factor at kRutFullDepth and below
constexpr double kBedrockExposed = 0.001;    // m, soil thinner than this shows bedrock

// Level of detail: llvmpipe's cost is per triangle far more than per pixel, so a tile whose
// quads would come out smaller than kLodQuadPixels on screen (measured at the tile's point
// nearest to the eye) is drawn from every second, fourth or eighth vertex.
constexpr std::array<int, 4> kLodStride = {1, 2, 4, 8};
constexpr double kLodQuadPixels = 6.0;

struct Vertex {
  float x, y, z;              // m, world
  std::uint8_t r, g, b, a;    // shaded colour; a = 255 pads the vertex to 16 bytes
};
static_assert(sizeof(Vertex) == 16, "terrain vertices are packed in 16 bytes");
static_assert((Renderer::kTileQuads + 1) * (Renderer::kTileQuads + 1) <= 65536,
              "a tile's vertices are indexed with 16-bit indices");

struct Tile {
  int i0 = 0, j0 = 0;  // first vertex (= cell) of the tile
  int ni = 0, nj = 0;  // vertices along i and j
  GLuint vbo = 0, ibo = 0;
  std::array<GLsizei, 4> lodCount{};   // indices of each level of detail
  std::array<GLsizei, 4> lodOffset{};  // first index of each level in ibo
  int lodLevels = 1;
  float zMin = 0, zMax = 0;  // m, over the tile's vertices
  bool dirty = true;
};

// ---- DEFLATE for the PNG frames ------------------------------------------------------------
// A zlib stream (RFC 1950/1951) made the way zlib's fastest level makes it: greedy LZ77 matches
// found through a hash of the next four bytes with one candidate per hash (no chains), coded
// with a dynamic Huffman block per kBlockSymbols symbols. Rendered frames are long runs (sky)
// and smooth gradients that the PNG filter turns into small residuals, which this codes about
// 7x faster than stb (1280x720: 7 ms against 46 ms at stb's level 1, files 3 % larger).
// Deterministic: the same bytes in give the same bytes out.
constexpr int kHashBits = 15;
constexpr int kWindow = 32768;
constexpr int kMaxMatch = 258;
constexpr std::size_t kBlockSymbols = 1 << 16;

struct BitSink {
  std::vector<unsigned char>& out;
  std::uint64_t acc = 0;
  int count = 0;
  void put(std::uint32_t bits, int length) {
    acc |= static_cast<std::uint64_t>(bits) << count;
    count += length;
    if (count >= 32) {
      const unsigned char word[4] = {static_cast<unsigned char>(acc), static_cast<unsigned char>(acc >> 8),
                                     static_cast<unsigned char>(acc >> 16), static_cast<unsigned char>(acc >> 24)};
      out.insert(out.end(), word, word + 4);
      acc >>= 32;
      count -= 32;
    }
  }
  void flush() {
    for (; count > 0; count -= 8, acc >>= 8) out.push_back(static_cast<unsigned char>(acc));
    acc = 0;
    count = 0;
  }
};

// Length symbols 257..285 and distance symbols 0..29: base values and extra bits (RFC 1951 3.2.5).
constexpr std::array<int, 29> kLenBase = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                          31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
constexpr std::array<int, 29> kLenExtra = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                           2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
constexpr std::array<int, 30> kDistBase = {1,    2,    3,    4,    5,    7,     9,     13,    17,  25,
                                           33,   49,   65,   97,   129,  193,   257,   385,   513, 769,
                                           1025, 1537, 2049, 3073, 4097, 6145,  8193,  12289, 16385, 24577};
constexpr std::array<int, 30> kDistExtra = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                            6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};

// Symbol of a match length (3..258) and of a distance (1..32768), by table: every match asks.
struct SymbolTables {
  std::array<std::uint8_t, kMaxMatch + 1> len{};
  std::array<std::uint8_t, 512> distLow{};   // distance - 1 < 256
  std::array<std::uint8_t, 256> distHigh{};  // (distance - 1) >> 7 for distance - 1 >= 256
  SymbolTables() {
    for (int l = 3; l <= kMaxMatch; ++l)
      len[l] = static_cast<std::uint8_t>(std::upper_bound(kLenBase.begin(), kLenBase.end(), l) - kLenBase.begin() - 1);
    auto slow = [](int d) {
      return static_cast<std::uint8_t>(std::upper_bound(kDistBase.begin(), kDistBase.end(), d) - kDistBase.begin() - 1);
    };
    for (int d = 1; d <= 256; ++d) distLow[d - 1] = slow(d);
    // From 257 on, distance codes span multiples of 128, so (d - 1) >> 7 picks the code.
    for (int q = 2; q < 256; ++q) distHigh[q] = slow((q << 7) + 1);
  }
};
const SymbolTables kSymbols;

int lengthSymbol(int len) { return kSymbols.len[len]; }  // index into kLenBase
int distanceSymbol(int dist) {
  return dist <= 256 ? kSymbols.distLow[dist - 1] : kSymbols.distHigh[(dist - 1) >> 7];
}

// Huffman code lengths for `freq`, none longer than `limit`. When the optimal code is too
// deep the frequencies are halved (kept above zero) and the code rebuilt, which flattens it.
std::vector<std::uint8_t> codeLengths(std::vector<std::uint32_t> freq, int limit) {
  const int n = static_cast<int>(freq.size());
  std::vector<std::uint8_t> lengths(n, 0);
  for (;;) {
    std::vector<int> leaves;
    for (int k = 0; k < n; ++k)
      if (freq[k] > 0) leaves.push_back(k);
    if (leaves.empty()) return lengths;
    if (leaves.size() == 1) {
      lengths[leaves[0]] = 1;
      return lengths;
    }
    std::stable_sort(leaves.begin(), leaves.end(), [&](int a, int b) { return freq[a] < freq[b]; });
    // Two-queue Huffman: leaves in weight order, internal nodes appear in weight order too.
    std::vector<std::uint64_t> weight;
    std::vector<int> parent;
    for (int leaf : leaves) weight.push_back(freq[leaf]);
    parent.assign(leaves.size(), -1);
    std::size_t nextLeaf = 0, nextNode = leaves.size();
    auto takeLightest = [&]() {
      const bool leaf = nextLeaf < leaves.size() &&
                        (nextNode >= weight.size() || weight[nextLeaf] <= weight[nextNode]);
      return leaf ? nextLeaf++ : nextNode++;
    };
    while (weight.size() < 2 * leaves.size() - 1) {
      const std::size_t a = takeLightest(), b = takeLightest();
      weight.push_back(weight[a] + weight[b]);
      parent.push_back(-1);
      parent[a] = parent[b] = static_cast<int>(weight.size() - 1);
    }
    std::vector<int> depth(weight.size(), 0);
    for (std::size_t k = weight.size() - 1; k-- > 0;) depth[k] = depth[parent[k]] + 1;
    int deepest = 0;
    for (std::size_t k = 0; k < leaves.size(); ++k) deepest = std::max(deepest, depth[k]);
    if (deepest <= limit) {
      for (std::size_t k = 0; k < leaves.size(); ++k) lengths[leaves[k]] = static_cast<std::uint8_t>(depth[k]);
      return lengths;
    }
    for (std::uint32_t& f : freq)
      if (f > 0) f = (f + 1) / 2;
  }
}

// Canonical codes (RFC 1951 3.2.2), bit-reversed because DEFLATE sends Huffman codes MSB first
// into an LSB-first stream.
std::vector<std::uint32_t> canonicalCodes(const std::vector<std::uint8_t>& lengths) {
  std::array<std::uint32_t, 16> count{}, next{};
  for (std::uint8_t l : lengths) ++count[l];
  count[0] = 0;
  for (int bits = 1, code = 0; bits < 16; ++bits) {
    code = (code + static_cast<int>(count[bits - 1])) << 1;
    next[bits] = static_cast<std::uint32_t>(code);
  }
  std::vector<std::uint32_t> codes(lengths.size(), 0);
  for (std::size_t k = 0; k < lengths.size(); ++k) {
    const int l = lengths[k];
    if (l == 0) continue;
    const std::uint32_t c = next[l]++;
    std::uint32_t r = 0;
    for (int b = 0; b < l; ++b) r |= ((c >> b) & 1u) << (l - 1 - b);
    codes[k] = r;
  }
  return codes;
}

// One symbol of the LZ77 stream: a literal (dist == 0) or a match.
struct Lz {
  std::uint16_t litOrLen;
  std::uint16_t dist;
};

void writeBlock(const std::vector<Lz>& syms, bool last, BitSink& bits) {
  std::vector<std::uint32_t> litFreq(286, 0), distFreq(30, 0);
  for (const Lz& s : syms) {
    if (s.dist == 0) {
      ++litFreq[s.litOrLen];
    } else {
      ++litFreq[257 + lengthSymbol(s.litOrLen)];
      ++distFreq[distanceSymbol(s.dist)];
    }
  }
  litFreq[256] = 1;
  const std::vector<std::uint8_t> litLen = codeLengths(litFreq, 15);
  std::vector<std::uint8_t> distLen = codeLengths(distFreq, 15);
  if (std::all_of(distLen.begin(), distLen.end(), [](std::uint8_t l) { return l == 0; }))
    distLen[0] = 1;  // a block without matches still declares one distance code
  int hlit = 286, hdist = 30;
  while (hlit > 257 && litLen[hlit - 1] == 0) --hlit;
  while (hdist > 1 && distLen[hdist - 1] == 0) --hdist;

  // The code lengths, run-length coded with symbols 16 (repeat previous), 17 and 18 (zeros).
  std::vector<std::uint8_t> all(litLen.begin(), litLen.begin() + hlit);
  all.insert(all.end(), distLen.begin(), distLen.begin() + hdist);
  struct Rle { std::uint8_t sym, extra; };
  std::vector<Rle> rle;
  for (std::size_t k = 0; k < all.size();) {
    std::size_t run = 1;
    while (k + run < all.size() && all[k + run] == all[k]) ++run;
    if (all[k] == 0 && run >= 3) {
      const std::size_t r = std::min<std::size_t>(run, 138);
      rle.push_back(r >= 11 ? Rle{18, static_cast<std::uint8_t>(r - 11)} : Rle{17, static_cast<std::uint8_t>(r - 3)});
      k += r;
    } else if (all[k] != 0 && run >= 4) {
      rle.push_back({all[k], 0});
      const std::size_t r = std::min<std::size_t>(run - 1, 6);
      rle.push_back({16, static_cast<std::uint8_t>(r - 3)});
      k += 1 + r;
    } else {
      rle.push_back({all[k], 0});
      ++k;
    }
  }
  std::vector<std::uint32_t> clFreq(19, 0);
  for (const Rle& r : rle) ++clFreq[r.sym];
  const std::vector<std::uint8_t> clLen = codeLengths(clFreq, 7);
  const std::vector<std::uint32_t> clCode = canonicalCodes(clLen);
  static constexpr std::array<int, 19> kOrder = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
  int hclen = 19;
  while (hclen > 4 && clLen[kOrder[hclen - 1]] == 0) --hclen;

  bits.put(last ? 1 : 0, 1);
  bits.put(2, 2);  // dynamic Huffman
  bits.put(static_cast<std::uint32_t>(hlit - 257), 5);
  bits.put(static_cast<std::uint32_t>(hdist - 1), 5);
  bits.put(static_cast<std::uint32_t>(hclen - 4), 4);
  for (int k = 0; k < hclen; ++k) bits.put(clLen[kOrder[k]], 3);
  for (const Rle& r : rle) {
    bits.put(clCode[r.sym], clLen[r.sym]);
    if (r.sym == 16) bits.put(r.extra, 2);
    if (r.sym == 17) bits.put(r.extra, 3);
    if (r.sym == 18) bits.put(r.extra, 7);
  }
  const std::vector<std::uint32_t> litCode = canonicalCodes(litLen), distCode = canonicalCodes(distLen);
  for (const Lz& s : syms) {
    if (s.dist == 0) {
      bits.put(litCode[s.litOrLen], litLen[s.litOrLen]);
      continue;
    }
    const int ls = lengthSymbol(s.litOrLen), ds = distanceSymbol(s.dist);
    bits.put(litCode[257 + ls], litLen[257 + ls]);
    bits.put(static_cast<std::uint32_t>(s.litOrLen - kLenBase[ls]), kLenExtra[ls]);
    bits.put(distCode[ds], distLen[ds]);
    bits.put(static_cast<std::uint32_t>(s.dist - kDistBase[ds]), kDistExtra[ds]);
  }
  bits.put(litCode[256], litLen[256]);
}

unsigned char* zlibCompress(unsigned char* data, int length, int* outLength, int /*quality*/) {
  std::vector<unsigned char> out = {0x78, 0x01};  // deflate, 32 KiB window, fastest level
  out.reserve(static_cast<std::size_t>(length) / 4 + 1024);
  BitSink bits{out};
  std::vector<std::int32_t> head(1u << kHashBits, -1);
  std::vector<Lz> syms;
  syms.reserve(kBlockSymbols);
  const int n = length;
  int i = 0;
  while (i < n) {
    int matchLen = 0, matchDist = 0;
    if (i + 4 <= n) {
      std::uint32_t word;
      std::memcpy(&word, data + i, 4);
      const std::uint32_t h = (word * 2654435761u) >> (32 - kHashBits);
      const int cand = head[h];
      head[h] = i;
      if (cand >= 0 && i - cand <= kWindow && std::memcmp(data + cand, data + i, 4) == 0) {
        const int most = std::min(kMaxMatch, n - i);
        matchLen = 4;
        // Extend eight bytes at a time; the first differing byte is the lowest set bit of the
        // XOR (x86-64 and every platform we build on are little-endian).
        while (matchLen + 8 <= most) {
          std::uint64_t x, y;
          std::memcpy(&x, data + cand + matchLen, 8);
          std::memcpy(&y, data + i + matchLen, 8);
          if (x != y) {
            matchLen += __builtin_ctzll(x ^ y) / 8;
            break;
          }
          matchLen += 8;
        }
        if (matchLen + 8 > most)
          while (matchLen < most && data[cand + matchLen] == data[i + matchLen]) ++matchLen;
        matchDist = i - cand;
      }
    }
    if (matchLen > 0) {
      syms.push_back({static_cast<std::uint16_t>(matchLen), static_cast<std::uint16_t>(matchDist)});
      i += matchLen;
    } else {
      syms.push_back({data[i], 0});
      ++i;
    }
    if (syms.size() == kBlockSymbols) {
      writeBlock(syms, i >= n, bits);
      syms.clear();
    }
  }
  if (!syms.empty() || n == 0) writeBlock(syms, true, bits);
  bits.flush();
  std::uint32_t a = 1, b = 0;  // Adler-32, reduced every 5552 bytes as zlib does
  for (int k = 0; k < n;) {
    const int end = std::min(n, k + 5552);
    for (; k < end; ++k) {
      a += data[k];
      b += a;
    }
    a %= 65521u;
    b %= 65521u;
  }
  const std::uint32_t adler = (b << 16) | a;
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<unsigned char>(adler >> shift));
  auto* result = static_cast<unsigned char*>(std::malloc(out.size()));
  if (!result) return nullptr;
  std::memcpy(result, out.data(), out.size());
  *outLength = static_cast<int>(out.size());
  return result;
}

std::uint8_t toByte(float c) {
  return static_cast<std::uint8_t>(std::clamp(c, 0.0f, 1.0f) * 255.0f + 0.5f);
}

bool sameSpec(const soil::GridSpec& a, const soil::GridSpec& b) {
  return a.nx == b.nx && a.ny == b.ny && a.dx == b.dx && a.x0 == b.x0 && a.y0 == b.y0;
}

// Column-major 4x4 matrices for glLoadMatrixd.
Eigen::Matrix4d lookAt(const CameraView& v) {
  const Eigen::Vector3d f = (v.target - v.eye).normalized();
  Eigen::Vector3d up = v.up.normalized();
  if (std::abs(f.dot(up)) > 0.999999) up = std::abs(f.z()) < 0.9 ? Eigen::Vector3d::UnitZ()
                                                                   : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d s = f.cross(up).normalized();
  const Eigen::Vector3d u = s.cross(f);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(v.eye);
  m(1, 3) = -u.dot(v.eye);
  m(2, 3) = f.dot(v.eye);
  return m;
}

Eigen::Matrix4d perspective(double fovDeg, double aspect, double zNear, double zFar) {
  const double f = 1.0 / std::tan(fovDeg * M_PI / 360.0);
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = f / aspect;
  p(1, 1) = f;
  p(2, 2) = (zFar + zNear) / (zNear - zFar);
  p(2, 3) = 2.0 * zFar * zNear / (zNear - zFar);
  p(3, 2) = -1.0;
  return p;
}

// Triangulates the band between a full-resolution polyline `outer` and a coarser one `inner`
// that run side by side, advancing along whichever is behind (by the coordinate u along the
// side), so that every vertex of both is used and the band has no gaps.
void zipper(const std::vector<GLushort>& outer, const std::vector<int>& uOuter,
            const std::vector<GLushort>& inner, const std::vector<int>& uInner,
            std::vector<GLushort>& out) {
  std::size_t a = 0, b = 0;
  while (a + 1 < outer.size() || b + 1 < inner.size()) {
    const bool stepOuter =
        b + 1 == inner.size() || (a + 1 < outer.size() && uOuter[a + 1] <= uInner[b + 1]);
    if (stepOuter) {
      out.insert(out.end(), {outer[a], outer[a + 1], inner[b]});
      ++a;
    } else {
      out.insert(out.end(), {outer[a], inner[b + 1], inner[b]});
      ++b;
    }
  }
}

// Sample positions 0, s, 2s, ..., n-1 (the last one always included).
std::vector<int> strided(int n, int s) {
  std::vector<int> p;
  for (int k = 0; k < n - 1; k += s) p.push_back(k);
  p.push_back(n - 1);
  return p;
}

// Indices of a tile of ni x nj vertices drawn from every stride-th vertex. For stride > 1 the
// outermost ring of the tile keeps every vertex and is zipped to the coarse interior, so the
// tile's border is the same at every level and neighbours at different levels meet without
// cracks.
std::vector<GLushort> tileIndices(int ni, int nj, int stride) {
  std::vector<GLushort> out;
  auto vid = [ni](int i, int j) { return static_cast<GLushort>(j * ni + i); };
  if (stride == 1) {
    for (int j = 0; j + 1 < nj; ++j)
      for (int i = 0; i + 1 < ni; ++i)
        out.insert(out.end(), {vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j),
                               vid(i + 1, j + 1), vid(i, j + 1)});
    return out;
  }
  const std::vector<int> pi = strided(ni, stride), pj = strided(nj, stride);
  // Coarse interior: the quads between the inner ring's samples.
  for (std::size_t b = 1; b + 2 < pj.size(); ++b)
    for (std::size_t a = 1; a + 2 < pi.size(); ++a)
      out.insert(out.end(), {vid(pi[a], pj[b]), vid(pi[a + 1], pj[b]), vid(pi[a + 1], pj[b + 1]),
                             vid(pi[a], pj[b]), vid(pi[a + 1], pj[b + 1]), vid(pi[a], pj[b + 1])});
  const int iIn0 = pi[1], iIn1 = pi[pi.size() - 2], jIn0 = pj[1], jIn1 = pj[pj.size() - 2];
  std::vector<GLushort> outer, inner;
  std::vector<int> uOuter, uInner;
  auto side = [&](bool alongI, int outerLine, int innerLine, int outerFrom, int outerTo,
                  const std::vector<int>& innerSamples) {
    outer.clear(); inner.clear(); uOuter.clear(); uInner.clear();
    for (int k = outerFrom; k <= outerTo; ++k) {
      outer.push_back(alongI ? vid(k, outerLine) : vid(outerLine, k));
      uOuter.push_back(k);
    }
    for (int k : innerSamples) {
      inner.push_back(alongI ? vid(k, innerLine) : vid(innerLine, k));
      uInner.push_back(k);
    }
    zipper(outer, uOuter, inner, uInner, out);
  };
  const std::vector<int> innerI(pi.begin() + 1, pi.end() - 1);
  const std::vector<int> innerJ(pj.begin() + 1, pj.end() - 1);
  side(true, 0, jIn0, 0, ni - 1, innerI);
  side(true, nj - 1, jIn1, 0, ni - 1, innerI);
  side(false, 0, iIn0, 0, nj - 1, innerJ);
  side(false, ni - 1, iIn1, 0, nj - 1, innerJ);
  return out;
}

// A closed unit cube (half extent 1), outward normals, counter-clockwise faces.
void emitCube() {
  static const float n[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  glBegin(GL_QUADS);
  for (const auto& f : n) {
    const Eigen::Vector3f nz(f[0], f[1], f[2]);
    // Two tangents with t1 x t2 = n, so the corners run counter-clockwise seen from outside.
    const Eigen::Vector3f t1 = std::abs(nz.x()) > 0.5f ? Eigen::Vector3f(0, 1, 0)
                                                        : Eigen::Vector3f(1, 0, 0);
    const Eigen::Vector3f t2 = nz.cross(t1);
    glNormal3f(nz.x(), nz.y(), nz.z());
    const float c[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    for (const auto& k : c) {
      const Eigen::Vector3f p = nz + k[0] * t1 + k[1] * t2;
      glVertex3f(p.x(), p.y(), p.z());
    }
  }
  glEnd();
}

// Unit spheres: an icosahedron (20 faces) and the same subdivided once (80 faces), smooth
// normals. A particle is drawn with the coarse one when its radius covers fewer than
// kSphereFinePixels on screen: a 5 cm particle 15 m away at 720 rows is under 3 px.
constexpr std::size_t kSphereFacesCoarse = 20;
constexpr std::size_t kSphereFacesFine = 80;
constexpr double kSphereFinePixels = 6.0;

void emitSphere(bool subdivide) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<Eigen::Vector3f> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  const int faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                            {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                            {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                            {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  glBegin(GL_TRIANGLES);
  auto put = [](const Eigen::Vector3f& p) {
    glNormal3f(p.x(), p.y(), p.z());
    glVertex3f(p.x(), p.y(), p.z());
  };
  for (const auto& f : faces) {
    const Eigen::Vector3f a = v[f[0]], b = v[f[1]], c = v[f[2]];
    if (!subdivide) {
      put(a);
      put(b);
      put(c);
      continue;
    }
    const Eigen::Vector3f ab = (a + b).normalized(), bc = (b + c).normalized(),
                          ca = (c + a).normalized();
    for (const auto& tri : {std::array<Eigen::Vector3f, 3>{a, ab, ca},
                            std::array<Eigen::Vector3f, 3>{ab, b, bc},
                            std::array<Eigen::Vector3f, 3>{ca, bc, c},
                            std::array<Eigen::Vector3f, 3>{ab, bc, ca}})
      for (const auto& p : tri) put(p);
  }
  glEnd();
}

}  // namespace

Eigen::Vector3f terrainRampColor(double t) {
  const float s = static_cast<float>(std::clamp(t, 0.0, 1.0));
  return s < 0.5f ? kRampLow + (kRampMid - kRampLow) * (2.0f * s)
                  : kRampMid + (kRampHigh - kRampMid) * (2.0f * s - 1.0f);
}

struct Renderer::Impl {
  OSMesaContext context = nullptr;
  std::vector<std::uint8_t> rgba;  // [height][width][4], bottom row first (OSMesa's order)
  GLuint cubeList = 0, sphereCoarseList = 0, sphereFineList = 0;

  // Terrain cache: the grid as last uploaded, and the tiles built from it.
  bool hasGrid = false;
  soil::GridSpec spec;
  std::vector<double> height, reference;  // [nx*ny] m
  std::vector<std::uint8_t> disturbed;    // [nx*ny]
  double rampLo = 0, rampHi = 0;           // m
  int tilesX = 0, tilesY = 0;
  std::vector<Tile> tiles;                 // [tilesY][tilesX]
  std::vector<Vertex> staging;
  int rebuilt = 0;                         // tiles rebuilt by the last sync
  TerrainSnapshot own;                     // render(HeightGrid) draws from this copy

  void makeCurrent(int w, int h) {
    if (!OSMesaMakeCurrent(context, rgba.data(), GL_UNSIGNED_BYTE, w, h))
      throw std::runtime_error("Renderer: OSMesaMakeCurrent failed");
  }
  void resetTerrain(const soil::GridSpec& gridSpec);
  void syncTerrain(const TerrainSnapshot& grid);
  void rebuildTile(const TerrainSnapshot& grid, Tile& t);
  /// Draws the tiles in view; returns the tiles drawn and adds their triangles to `triangles`.
  int drawTerrain(const Eigen::Matrix4d& viewProj, const CameraView& view, double pixelsPerRad,
                  std::size_t& triangles);
};

void Renderer::Impl::resetTerrain(const soil::GridSpec& gridSpec) {
  for (Tile& t : tiles) {
    glDeleteBuffers(1, &t.vbo);
    glDeleteBuffers(1, &t.ibo);
  }
  tiles.clear();
  spec = gridSpec;
  const std::size_t n = static_cast<std::size_t>(spec.nx) * spec.ny;
  // NaN never compares equal, so the first sync rebuilds every tile.
  height.assign(n, std::nan(""));
  reference.assign(n, std::nan(""));
  disturbed.assign(n, 0);
  // Tiles share their border vertices: tile (tx, ty) spans vertices tx*T .. min(tx*T+T, nx-1).
  tilesX = std::max(1, (spec.nx - 1 + kTileQuads - 1) / kTileQuads);
  tilesY = std::max(1, (spec.ny - 1 + kTileQuads - 1) / kTileQuads);
  tiles.resize(static_cast<std::size_t>(tilesX) * tilesY);
  for (int ty = 0; ty < tilesY; ++ty) {
    for (int tx = 0; tx < tilesX; ++tx) {
      Tile& t = tiles[ty * tilesX + tx];
      t.i0 = tx * kTileQuads;
      t.j0 = ty * kTileQuads;
      t.ni = std::min(kTileQuads, spec.nx - 1 - t.i0) + 1;
      t.nj = std::min(kTileQuads, spec.ny - 1 - t.j0) + 1;
      std::vector<GLushort> all;
      for (std::size_t lod = 0; lod < kLodStride.size(); ++lod) {
        const int s = kLodStride[lod];
        // A coarse level needs a coarse interior inside the full-resolution ring.
        if (lod > 0 && (t.ni - 1 < 4 * s || t.nj - 1 < 4 * s)) break;
        const std::vector<GLushort> idx = tileIndices(t.ni, t.nj, s);
        t.lodOffset[lod] = static_cast<GLsizei>(all.size());
        t.lodCount[lod] = static_cast<GLsizei>(idx.size());
        t.lodLevels = static_cast<int>(lod) + 1;
        all.insert(all.end(), idx.begin(), idx.end());
      }
      glGenBuffers(1, &t.vbo);
      glGenBuffers(1, &t.ibo);
      glBindBuffer(GL_ARRAY_BUFFER, t.vbo);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(t.ni * t.nj * sizeof(Vertex)),
                   nullptr, GL_DYNAMIC_DRAW);
      glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, t.ibo);
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(all.size() * sizeof(GLushort)),
                   all.data(), GL_STATIC_DRAW);
    }
  }
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  hasGrid = true;
}

void Renderer::Impl::syncTerrain(const TerrainSnapshot& grid) {
  if (!hasGrid || !sameSpec(spec, grid.spec)) resetTerrain(grid.spec);
  const int nx = spec.nx, ny = spec.ny;
  double zMin = grid.height[0], zMax = zMin;
  for (int j = 0; j < ny; ++j) {
    // A changed cell moves its own vertex and the normals of its 8 neighbours: it dirties the
    // tiles holding vertices j-1..j+1 x i-1..i+1 (a tile border vertex lives in two tiles).
    const int tyLo = std::max(0, (j - 2) / kTileQuads);
    const int tyHi = std::min(tilesY - 1, (j + 1) / kTileQuads);
    for (int i = 0; i < nx; ++i) {
      const int k = j * nx + i;
      const double h = grid.height[k];
      zMin = std::min(zMin, h);
      zMax = std::max(zMax, h);
      const double r = grid.reference[k];
      const std::uint8_t d = grid.disturbed[k];
      if (h == height[k] && r == reference[k] && d == disturbed[k]) continue;
      height[k] = h;
      reference[k] = r;
      disturbed[k] = d;
      const int txLo = std::max(0, (i - 2) / kTileQuads);
      const int txHi = std::min(tilesX - 1, (i + 1) / kTileQuads);
      for (int ty = tyLo; ty <= tyHi; ++ty)
        for (int tx = txLo; tx <= txHi; ++tx) tiles[ty * tilesX + tx].dirty = true;
    }
  }
  const double lo = std::floor(zMin / kRampStep) * kRampStep;
  const double hi = std::max(std::ceil(zMax / kRampStep) * kRampStep, lo + kRampStep);
  if (lo != rampLo || hi != rampHi) {
    rampLo = lo;
    rampHi = hi;
    for (Tile& t : tiles) t.dirty = true;
  }
  rebuilt = 0;
  for (Tile& t : tiles)
    if (t.dirty) {
      rebuildTile(grid, t);
      ++rebuilt;
    }
}

void Renderer::Impl::rebuildTile(const TerrainSnapshot& grid, Tile& t) {
  const int nx = spec.nx, ny = spec.ny;
  const double dx = spec.dx;
  const double rampScale = 1.0 / (rampHi - rampLo);
  staging.resize(static_cast<std::size_t>(t.ni) * t.nj);
  float zMin = INFINITY, zMax = -INFINITY;
  for (int b = 0; b < t.nj; ++b) {
    const int j = t.j0 + b;
    const int jm = std::max(j - 1, 0), jp = std::min(j + 1, ny - 1);
    for (int a = 0; a < t.ni; ++a) {
      const int i = t.i0 + a;
      const int im = std::max(i - 1, 0), ip = std::min(i + 1, nx - 1);
      const int k = j * nx + i;
      const double h = height[k];
      // Central differences (one-sided at the border) give the vertex normal.
      const double gx = ip > im ? (height[j * nx + ip] - height[j * nx + im]) / ((ip - im) * dx) : 0.0;
      const double gy = jp > jm ? (height[jp * nx + i] - height[jm * nx + i]) / ((jp - jm) * dx) : 0.0;
      const Eigen::Vector3f n = Eigen::Vector3f(static_cast<float>(-gx), static_cast<float>(-gy), 1.0f).normalized();
      Eigen::Vector3f c;
      const double sinkage = reference[k] - h;
      if (h - grid.bedrock[k] < kBedrockExposed) {
        c = kBedrock;
      } else {
        c = terrainRampColor((h - rampLo) * rampScale);
        if (sinkage > kPressedMin) {
          const float depth = static_cast<float>(std::min(1.0, sinkage / kRutFullDepth));
          c *= kRutShadeMin + (kRutShadeDeep - kRutShadeMin) * depth;
        } else if (disturbed[k]) {
          c = c + (kLooseSoil - c) * kLooseMix;
        }
      }
      c *= kAmbient + kDiffuse * std::max(0.0f, n.dot(kSun));
      Vertex& v = staging[static_cast<std::size_t>(b) * t.ni + a];
      v.x = static_cast<float>(spec.x0 + (i + 0.5) * dx);
      v.y = static_cast<float>(spec.y0 + (j + 0.5) * dx);
      v.z = static_cast<float>(h);
      v.r = toByte(c.x());
      v.g = toByte(c.y());
      v.b = toByte(c.z());
      v.a = 255;
      zMin = std::min(zMin, v.z);
      zMax = std::max(zMax, v.z);
    }
  }
  t.zMin = zMin;
  t.zMax = zMax;
  glBindBuffer(GL_ARRAY_BUFFER, t.vbo);
  glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(staging.size() * sizeof(Vertex)),
                  staging.data());
  t.dirty = false;
}

int Renderer::Impl::drawTerrain(const Eigen::Matrix4d& viewProj, const CameraView& view,
                                double pixelsPerRad, std::size_t& triangles) {
  struct Visible {
    double dist;  // m, eye to the tile's nearest point
    int tile;
    int lod;
  };
  std::vector<Visible> visible;
  for (int k = 0; k < static_cast<int>(tiles.size()); ++k) {
    const Tile& t = tiles[k];
    const double xa = spec.x0 + (t.i0 + 0.5) * spec.dx, xb = xa + (t.ni - 1) * spec.dx;
    const double ya = spec.y0 + (t.j0 + 0.5) * spec.dx, yb = ya + (t.nj - 1) * spec.dx;
    // Frustum culling: skip the tile when all corners of its box lie outside one clip plane.
    std::array<int, 6> outside{};
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector4d p = viewProj * Eigen::Vector4d(c & 1 ? xb : xa, c & 2 ? yb : ya,
                                                           c & 4 ? t.zMax : t.zMin, 1.0);
      for (int axis = 0; axis < 3; ++axis) {
        outside[2 * axis] += p[axis] < -p.w();
        outside[2 * axis + 1] += p[axis] > p.w();
      }
    }
    if (std::find(outside.begin(), outside.end(), 8) != outside.end()) continue;
    const Eigen::Vector3d nearest(std::clamp(view.eye.x(), xa, xb),
                                  std::clamp(view.eye.y(), ya, yb),
                                  std::clamp(view.eye.z(), static_cast<double>(t.zMin),
                                             static_cast<double>(t.zMax)));
    const double dist = (nearest - view.eye).norm();
    const double cellPixels = dist > 0.0 ? spec.dx * pixelsPerRad / dist : INFINITY;
    int lod = 0;
    while (lod + 1 < t.lodLevels && cellPixels * kLodStride[lod] < kLodQuadPixels) ++lod;
    visible.push_back({dist, k, lod});
  }
  // Front to back, so that the depth test rejects hidden terrain before it is shaded.
  std::sort(visible.begin(), visible.end(), [](const Visible& a, const Visible& b) {
    return a.dist < b.dist || (a.dist == b.dist && a.tile < b.tile);
  });
  glDisable(GL_LIGHTING);
  glDisable(GL_CULL_FACE);
  glEnableClientState(GL_VERTEX_ARRAY);
  glEnableClientState(GL_COLOR_ARRAY);
  for (const Visible& v : visible) {
    const Tile& t = tiles[v.tile];
    glBindBuffer(GL_ARRAY_BUFFER, t.vbo);
    glVertexPointer(3, GL_FLOAT, sizeof(Vertex), reinterpret_cast<const void*>(0));
    glColorPointer(4, GL_UNSIGNED_BYTE, sizeof(Vertex),
                   reinterpret_cast<const void*>(offsetof(Vertex, r)));
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, t.ibo);
    glDrawElements(GL_TRIANGLES, t.lodCount[v.lod], GL_UNSIGNED_SHORT,
                   reinterpret_cast<const void*>(t.lodOffset[v.lod] * sizeof(GLushort)));
    triangles += static_cast<std::size_t>(t.lodCount[v.lod] / 3);
  }
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  glDisableClientState(GL_COLOR_ARRAY);
  glDisableClientState(GL_VERTEX_ARRAY);
  return static_cast<int>(visible.size());
}

Renderer::Renderer(int width, int height)
    : width_(width), height_(height), impl_(std::make_unique<Impl>()) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    throw std::runtime_error("Renderer: frame size must be 1..16384 pixels a side, got " +
                             std::to_string(width) + "x" + std::to_string(height));
  impl_->context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
  if (!impl_->context) throw std::runtime_error("Renderer: OSMesa could not create a GL context");
  impl_->rgba.assign(static_cast<std::size_t>(width) * height * 4, 0);
  impl_->makeCurrent(width, height);

  impl_->cubeList = glGenLists(3);
  impl_->sphereCoarseList = impl_->cubeList + 1;
  impl_->sphereFineList = impl_->cubeList + 2;
  glNewList(impl_->cubeList, GL_COMPILE);
  emitCube();
  glEndList();
  glNewList(impl_->sphereCoarseList, GL_COMPILE);
  emitSphere(false);
  glEndList();
  glNewList(impl_->sphereFineList, GL_COMPILE);
  emitSphere(true);
  glEndList();

  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glShadeModel(GL_SMOOTH);
  glCullFace(GL_BACK);
  glFrontFace(GL_CCW);
  const GLfloat black[4] = {0, 0, 0, 1};
  const GLfloat ambient[4] = {kAmbient, kAmbient, kAmbient, 1};
  const GLfloat diffuse[4] = {kDiffuse, kDiffuse, kDiffuse, 1};
  glLightModelfv(GL_LIGHT_MODEL_AMBIENT, ambient);
  glLightfv(GL_LIGHT0, GL_AMBIENT, black);
  glLightfv(GL_LIGHT0, GL_DIFFUSE, diffuse);
  glLightfv(GL_LIGHT0, GL_SPECULAR, black);
  glEnable(GL_LIGHT0);
  glMaterialfv(GL_FRONT_AND_BACK, GL_SPECULAR, black);
  glMaterialfv(GL_FRONT_AND_BACK, GL_EMISSION, black);
  glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
  glEnable(GL_COLOR_MATERIAL);
  // Box poses scale the unit cube: normals must be renormalised after the modelview.
  glEnable(GL_NORMALIZE);
  glClearColor(kSkyColor[0], kSkyColor[1], kSkyColor[2], 1.0f);

  rgb_.resize(static_cast<std::size_t>(width) * height * 3);
  for (std::size_t p = 0; p < rgb_.size(); p += 3)
    for (int c = 0; c < 3; ++c) rgb_[p + c] = toByte(kSkyColor[c]);
}

Renderer::~Renderer() {
  if (impl_->context) OSMesaDestroyContext(impl_->context);
}

void TerrainSnapshot::capture(const soil::HeightGrid& grid) {
  spec = grid.spec();
  const std::size_t n = static_cast<std::size_t>(spec.nx) * spec.ny;
  height.resize(n);
  reference.resize(n);
  bedrock.resize(n);
  disturbed.resize(n);
  for (int j = 0, k = 0; j < spec.ny; ++j)
    for (int i = 0; i < spec.nx; ++i, ++k) {
      height[k] = grid.height(i, j);
      reference[k] = grid.bekkerReference(i, j);
      bedrock[k] = grid.bedrock(i, j);
      disturbed[k] = grid.disturbed(i, j) ? 1 : 0;
    }
}

void Renderer::render(const soil::HeightGrid& grid, const std::vector<RenderBox>& boxes,
                      const std::vector<RenderSphere>& spheres, const CameraView& view) {
  impl_->own.capture(grid);
  render(impl_->own, boxes, spheres, view);
}

void Renderer::render(const TerrainSnapshot& grid, const std::vector<RenderBox>& boxes,
                      const std::vector<RenderSphere>& spheres, const CameraView& view) {
  if (!view.eye.allFinite() || !view.target.allFinite() || !view.up.allFinite() ||
      !((view.target - view.eye).norm() > 0.0) || !(view.up.norm() > 0.0) ||
      !(view.fovDeg > 0.0 && view.fovDeg < 180.0))
    throw std::invalid_argument("Renderer::render: the camera view must be finite, with eye != "
                                "target, a non-zero up and 0 < fovDeg < 180");
  const std::size_t cells = static_cast<std::size_t>(grid.spec.nx) * grid.spec.ny;
  if (cells == 0 || grid.height.size() != cells || grid.reference.size() != cells ||
      grid.bedrock.size() != cells || grid.disturbed.size() != cells)
    throw std::invalid_argument("Renderer::render: the terrain snapshot is empty or not nx x ny");
  impl_->makeCurrent(width_, height_);
  impl_->syncTerrain(grid);

  // The depth range covers the whole scene: the grid's box and every object.
  const soil::GridSpec& s = grid.spec;
  Eigen::AlignedBox3d scene(
      Eigen::Vector3d(s.x0, s.y0, impl_->rampLo),
      Eigen::Vector3d(s.x0 + s.nx * s.dx, s.y0 + s.ny * s.dx, impl_->rampHi));
  for (const RenderBox& b : boxes) {
    if (!b.pose.matrix().allFinite() || !b.halfExtents.allFinite() || !b.color.allFinite())
      throw std::invalid_argument("Renderer::render: a box has a non-finite pose, size or colour");
    const double reach = b.halfExtents.norm();
    scene.extend(b.pose.translation() + Eigen::Vector3d::Constant(reach));
    scene.extend(b.pose.translation() - Eigen::Vector3d::Constant(reach));
  }
  for (const RenderSphere& p : spheres) {
    if (!p.center.allFinite() || !std::isfinite(p.radius) || !p.color.allFinite())
      throw std::invalid_argument("Renderer::render: a sphere has a non-finite centre, radius or colour");
    scene.extend(p.center + Eigen::Vector3d::Constant(std::abs(p.radius)));
    scene.extend(p.center - Eigen::Vector3d::Constant(std::abs(p.radius)));
  }
  double zFar = 1.0;
  for (int c = 0; c < 8; ++c)
    zFar = std::max(zFar, (scene.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c)) - view.eye).norm());
  zFar *= 1.01;
  // 24-bit depth: near = far / 4000 keeps the depth step under ~1 cm at 60 m.
  const double zNear = std::max(0.01, zFar / 4000.0);
  const Eigen::Matrix4d proj =
      perspective(view.fovDeg, static_cast<double>(width_) / height_, zNear, zFar);
  const Eigen::Matrix4d viewM = lookAt(view);

  glViewport(0, 0, width_, height_);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(proj.data());
  glMatrixMode(GL_MODELVIEW);
  glLoadMatrixd(viewM.data());
  const GLfloat sun[4] = {kSun.x(), kSun.y(), kSun.z(), 0.0f};
  glLightfv(GL_LIGHT0, GL_POSITION, sun);  // a direction, fixed in world (after the view)

  const double pixelsPerRad = 0.5 * height_ / std::tan(view.fovDeg * M_PI / 360.0);
  stats_ = RenderStats{};
  stats_.tilesRebuilt = impl_->rebuilt;
  stats_.tilesDrawn = impl_->drawTerrain(proj * viewM, view, pixelsPerRad, stats_.triangles);
  stats_.triangles += 12 * boxes.size();

  // Terrain first: drawing the lit objects before it measured 3x slower on llvmpipe.
  glEnable(GL_LIGHTING);
  glEnable(GL_CULL_FACE);
  for (const RenderBox& b : boxes) {
    glPushMatrix();
    glMultMatrixd(b.pose.matrix().data());
    glScaled(std::abs(b.halfExtents.x()), std::abs(b.halfExtents.y()), std::abs(b.halfExtents.z()));
    glColor3f(b.color.x(), b.color.y(), b.color.z());
    glCallList(impl_->cubeList);
    glPopMatrix();
  }
  for (const RenderSphere& p : spheres) {
    const double r = std::abs(p.radius);
    const bool fine = r * pixelsPerRad >= kSphereFinePixels * (p.center - view.eye).norm();
    glPushMatrix();
    glTranslated(p.center.x(), p.center.y(), p.center.z());
    glScaled(r, r, r);
    glColor3f(p.color.x(), p.color.y(), p.color.z());
    glCallList(fine ? impl_->sphereFineList : impl_->sphereCoarseList);
    glPopMatrix();
    stats_.triangles += fine ? kSphereFacesFine : kSphereFacesCoarse;
  }
  glDisable(GL_CULL_FACE);
  glDisable(GL_LIGHTING);
  glFinish();

  // OSMesa's rows run bottom-up; the frame runs top-down, without alpha.
  const std::size_t w = static_cast<std::size_t>(width_);
  for (int y = 0; y < height_; ++y) {
    const std::uint8_t* src = impl_->rgba.data() + (static_cast<std::size_t>(height_ - 1 - y) * w) * 4;
    std::uint8_t* dst = rgb_.data() + static_cast<std::size_t>(y) * w * 3;
    for (std::size_t x = 0; x < w; ++x) {
      dst[3 * x] = src[4 * x];
      dst[3 * x + 1] = src[4 * x + 1];
      dst[3 * x + 2] = src[4 * x + 2];
    }
  }
}

void writeRgbPng(const std::string& path, const std::vector<std::uint8_t>& rgb, int width,
                 int height) {
  // The Sub filter: about as small as stb's per-row choice among all five filters (3 %
  // larger here) at a fifth of the filtering cost, and half the cost of Paeth. stb keeps the
  // choice in a global: set once, so that encoder threads never write it.
  static const bool subFilter = (stbi_write_force_png_filter = 1, true);
  (void)subFilter;
  if (rgb.size() != static_cast<std::size_t>(width) * height * 3)
    throw std::runtime_error("writeRgbPng: the frame is not width x height x 3 bytes");
  // Encoded in memory, then written whole through an OutputFile (every write checked, a part
  // file and a rename): stbi_write_png itself ignores fwrite's and fclose's results.
  std::string png;
  const auto append = [](void* context, void* data, int size) {
    static_cast<std::string*>(context)->append(static_cast<const char*>(data), static_cast<std::size_t>(size));
  };
  if (!stbi_write_png_to_func(append, &png, width, height, 3, rgb.data(), width * 3))
    throw std::runtime_error("Renderer: could not encode PNG '" + path + "'");
  writeWholeFile(path, png);
}

void Renderer::writePng(const std::string& path) const { writeRgbPng(path, rgb_, width_, height_); }

const std::vector<std::uint8_t>& Renderer::rgb() const { return rgb_; }

}  // namespace soilbox
