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
#include <stb_easy_font.h>
#include <stb_image_write.h>
#pragma GCC diagnostic pop

namespace soilbox {
namespace {

// Lighting of everything (terrain, machine, particles), in one shader: colour = albedo *
// (kAmbient + kDiffuse * shadow * max(0, n . sun)), shadow in [0, 1] from the shadow map. The
// sun stands high ahead and to the left of a dozer driving along +x, on the side the follow
// camera looks from, so the faces the camera sees are lit and the shadows fall behind and to
// the right, beside the machine.
const Eigen::Vector3f kSun = Eigen::Vector3f(0.30f, 0.55f, 0.78f).normalized();
constexpr float kAmbient = 0.38f;
constexpr float kDiffuse = 0.62f;

// Soil tones (RGB in [0, 1]) and the thresholds that pick them (terrainColor()).
const Eigen::Vector3f kSoilUntouched(0.58f, 0.47f, 0.33f);  // the initial surface: brown
const Eigen::Vector3f kSoilCut(0.30f, 0.30f, 0.34f);        // kReliefRange below it: grey subsoil
const Eigen::Vector3f kSoilFill(0.90f, 0.62f, 0.28f);       // kReliefRange above it: orange berm
const Eigen::Vector3f kLooseSoil(0.96f, 0.86f, 0.66f);      // loose (cut or dumped) soil tint
const Eigen::Vector3f kBedrock(0.52f, 0.52f, 0.52f);
constexpr float kLooseMix = 0.35f;         // share of the loose tint in a disturbed cell
constexpr double kPressedMin = 0.003;      // m, plastic sinkage from which a cell is compacted
constexpr double kRutFullDepth = 0.10;     // m, sinkage of the darkest rut
constexpr float kRutShadeMin = 0.80f;      // colour factor of a just-pressed cell
constexpr float kRutShadeDeep = 0.55f;     // colour factor at kRutFullDepth and below
constexpr double kBedrockExposed = 0.001;  // m, soil thinner than this shows bedrock

// Shadow map: a square depth texture seen from the sun, fitted around the shadow casters (the
// machine and the particles) and no larger than kShadowMaxHalf m a side; the terrain receives
// shadows but casts none (the sun is high and the berms are low). kSamples-sample
// anti-aliasing through a multisample framebuffer resolved into OSMesa's buffer.
constexpr int kShadowSize = 2048;        // texels a side
constexpr double kShadowMaxHalf = 40.0;  // m
constexpr int kSamples = 4;

// Level of detail: llvmpipe's cost is per triangle far more than per pixel, so a tile whose
// quads would come out smaller than kLodQuadPixels on screen (measured at the tile's point
// nearest to the eye) is drawn from every second, fourth or eighth vertex.
constexpr std::array<int, 4> kLodStride = {1, 2, 4, 8};
constexpr double kLodQuadPixels = 6.0;

struct Vertex {
  float x, y, z;                // m, world
  std::int8_t nx, ny, nz, pad;  // unit normal * 127
  std::uint8_t r, g, b, a;      // albedo; a = 255
};
static_assert(sizeof(Vertex) == 20, "terrain vertices are packed in 20 bytes");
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
                                     static_cast<unsigned char>(acc >> 16),
                                     static_cast<unsigned char>(acc >> 24)};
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
constexpr std::array<int, 30> kDistBase = {1,    2,    3,    4,    5,    7,    9,    13,    17,    25,
                                           33,   49,   65,   97,   129,  193,  257,  385,   513,   769,
                                           1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
constexpr std::array<int, 30> kDistExtra = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                            6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};

// Symbol of a match length (3..258) and of a distance (1..32768), by table: every match asks.
struct SymbolTables {
  std::array<std::uint8_t, kMaxMatch + 1> len{};
  std::array<std::uint8_t, 512> distLow{};   // distance - 1 < 256
  std::array<std::uint8_t, 256> distHigh{};  // (distance - 1) >> 7 for distance - 1 >= 256
  SymbolTables() {
    for (int l = 3; l <= kMaxMatch; ++l)
      len[l] = static_cast<std::uint8_t>(std::upper_bound(kLenBase.begin(), kLenBase.end(), l) -
                                         kLenBase.begin() - 1);
    auto slow = [](int d) {
      return static_cast<std::uint8_t>(std::upper_bound(kDistBase.begin(), kDistBase.end(), d) -
                                       kDistBase.begin() - 1);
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
      const bool leaf =
          nextLeaf < leaves.size() && (nextNode >= weight.size() || weight[nextLeaf] <= weight[nextNode]);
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
      for (std::size_t k = 0; k < leaves.size(); ++k)
        lengths[leaves[k]] = static_cast<std::uint8_t>(depth[k]);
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
  struct Rle {
    std::uint8_t sym, extra;
  };
  std::vector<Rle> rle;
  for (std::size_t k = 0; k < all.size();) {
    std::size_t run = 1;
    while (k + run < all.size() && all[k + run] == all[k]) ++run;
    if (all[k] == 0 && run >= 3) {
      const std::size_t r = std::min<std::size_t>(run, 138);
      rle.push_back(r >= 11 ? Rle{18, static_cast<std::uint8_t>(r - 11)}
                            : Rle{17, static_cast<std::uint8_t>(r - 3)});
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
  static constexpr std::array<int, 19> kOrder = {16, 17, 18, 0, 8,  7, 9,  6, 10, 5,
                                                 11, 4,  12, 3, 13, 2, 14, 1, 15};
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

std::uint8_t toByte(float c) { return static_cast<std::uint8_t>(std::clamp(c, 0.0f, 1.0f) * 255.0f + 0.5f); }

bool sameSpec(const soil::GridSpec& a, const soil::GridSpec& b) {
  return a.nx == b.nx && a.ny == b.ny && a.dx == b.dx && a.x0 == b.x0 && a.y0 == b.y0;
}

// Triangulates the band between a full-resolution polyline `outer` and a coarser one `inner`
// that run side by side, advancing along whichever is behind (by the coordinate u along the
// side), so that every vertex of both is used and the band has no gaps.
void zipper(const std::vector<GLushort>& outer, const std::vector<int>& uOuter,
            const std::vector<GLushort>& inner, const std::vector<int>& uInner, std::vector<GLushort>& out) {
  std::size_t a = 0, b = 0;
  while (a + 1 < outer.size() || b + 1 < inner.size()) {
    const bool stepOuter = b + 1 == inner.size() || (a + 1 < outer.size() && uOuter[a + 1] <= uInner[b + 1]);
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
        out.insert(out.end(), {vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j), vid(i + 1, j + 1),
                               vid(i, j + 1)});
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
    outer.clear();
    inner.clear();
    uOuter.clear();
    uInner.clear();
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
    const Eigen::Vector3f t1 = std::abs(nz.x()) > 0.5f ? Eigen::Vector3f(0, 1, 0) : Eigen::Vector3f(1, 0, 0);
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
constexpr std::size_t kSphereFacesFiner = 320;
constexpr double kSphereFinePixels = 6.0;
constexpr double kSphereFinerPixels = 16.0;
constexpr std::size_t kCylinderSides = 16;

// A closed unit cylinder: axis along y from -1 to 1, radius 1, kCylinderSides sides.
void emitCylinder() {
  glBegin(GL_QUADS);
  for (std::size_t k = 0; k < kCylinderSides; ++k) {
    const double a0 = 2.0 * M_PI * k / kCylinderSides, a1 = 2.0 * M_PI * (k + 1) / kCylinderSides;
    const float x0 = static_cast<float>(std::cos(a0)), z0 = static_cast<float>(std::sin(a0));
    const float x1 = static_cast<float>(std::cos(a1)), z1 = static_cast<float>(std::sin(a1));
    // Counter-clockwise seen from outside: (x0,-1), (x0,+1), (x1,+1), (x1,-1) runs that way
    // for an angle that grows from +x towards +z, seen from outside.
    glNormal3f(x0, 0, z0);
    glVertex3f(x0, -1, z0);
    glVertex3f(x0, 1, z0);
    glNormal3f(x1, 0, z1);
    glVertex3f(x1, 1, z1);
    glVertex3f(x1, -1, z1);
  }
  glEnd();
  for (float side : {-1.0f, 1.0f}) {
    glBegin(GL_POLYGON);
    glNormal3f(0, side, 0);
    for (std::size_t k = 0; k < kCylinderSides; ++k) {
      const std::size_t kk = side > 0 ? kCylinderSides - 1 - k : k;  // counter-clockwise from outside
      const double a = 2.0 * M_PI * kk / kCylinderSides;
      glVertex3f(static_cast<float>(std::cos(a)), side, static_cast<float>(std::sin(a)));
    }
    glEnd();
  }
}

void emitSphere(int subdivisions) {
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
    std::vector<std::array<Eigen::Vector3f, 3>> tris = {{a, b, c}}, next;
    for (int level = 0; level < subdivisions; ++level) {
      next.clear();
      for (const auto& t : tris) {
        const Eigen::Vector3f ab = (t[0] + t[1]).normalized(), bc = (t[1] + t[2]).normalized(),
                              ca = (t[2] + t[0]).normalized();
        next.push_back({t[0], ab, ca});
        next.push_back({ab, t[1], bc});
        next.push_back({ca, bc, t[2]});
        next.push_back({ab, bc, ca});
      }
      tris.swap(next);
    }
    for (const auto& t : tris)
      for (const auto& p : t) put(p);
  }
  glEnd();
}

// The one shader of lit geometry. World position and normal come from the modelview through
// the inverse of the view matrix, so objects keep using glMultMatrix and display lists.
const char* const kVertexShader = R"glsl(
#version 120
uniform mat4 uViewInverse;
uniform mat4 uShadowMatrix;
uniform vec3 uSun;
varying float vLit;
varying vec4 vShadow;
varying vec3 vWorld;
void main() {
  vec4 eye = gl_ModelViewMatrix * gl_Vertex;
  vec4 world = uViewInverse * eye;
  // Lambert per vertex (the terrain's vertices are its cells; boxes are flat-faced).
  vLit = max(dot(normalize(mat3(uViewInverse) * (gl_NormalMatrix * gl_Normal)), uSun), 0.0);
  vShadow = uShadowMatrix * world;
  vWorld = world.xyz;
  gl_FrontColor = gl_Color;
  gl_BackColor = gl_Color;
  gl_Position = gl_ProjectionMatrix * eye;
}
)glsl";

const char* const kFragmentShader = R"glsl(
#version 120
uniform float uAmbient;
uniform float uDiffuse;
uniform float uShadowOn;
uniform sampler2DShadow uShadowMap;
uniform float uGrid;
varying float vLit;
varying vec4 vShadow;
varying vec3 vWorld;
void main() {
  float lit = vLit;
  float shadow = 1.0;
  vec3 s = vShadow.xyz;  // orthographic light: w = 1
  if (uShadowOn > 0.5 && lit > 0.0 && all(greaterThan(s, vec3(0.0))) && all(lessThan(s, vec3(1.0))))
    shadow = shadow2D(uShadowMap, s).r;  // the comparison filtered over 2 x 2 texels
  vec3 albedo = gl_Color.rgb;
  if (uGrid > 0.0) {
    // Faint lines every uGrid m on the terrain, about a pixel wide at any distance: the scale.
    vec2 f = abs(fract(vWorld.xy / uGrid + 0.5) - 0.5) * uGrid / max(fwidth(vWorld.xy), vec2(1e-6));
    albedo *= 1.0 - 0.12 * (1.0 - clamp(min(f.x, f.y), 0.0, 1.0));
  }
  gl_FragColor = vec4(albedo * (uAmbient + uDiffuse * lit * shadow), gl_Color.a);
}
)glsl";

GLuint compileShader(GLenum kind, const char* source) {
  const GLuint sh = glCreateShader(kind);
  glShaderSource(sh, 1, &source, nullptr);
  glCompileShader(sh);
  GLint ok = 0;
  glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetShaderInfoLog(sh, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("Renderer: shader does not compile: ") + log);
  }
  return sh;
}

Eigen::Matrix4f toFloat(const Eigen::Matrix4d& m) { return m.cast<float>(); }

}  // namespace

Eigen::Vector3f terrainColor(double relativeHeight, double sinkage, bool disturbed, bool bedrock) {
  if (bedrock) return kBedrock;
  const float t = static_cast<float>(std::clamp(relativeHeight / kReliefRange, -1.0, 1.0));
  Eigen::Vector3f c = t >= 0.0f ? kSoilUntouched + (kSoilFill - kSoilUntouched) * t
                                : kSoilUntouched + (kSoilCut - kSoilUntouched) * (-t);
  if (sinkage > kPressedMin) {
    const float depth = static_cast<float>(std::min(1.0, sinkage / kRutFullDepth));
    c *= kRutShadeMin + (kRutShadeDeep - kRutShadeMin) * depth;
  } else if (disturbed) {
    c = c + (kLooseSoil - c) * kLooseMix;
  }
  return c;
}

Eigen::Vector3f sunDirection() { return kSun; }

struct Renderer::Impl {
  OSMesaContext context = nullptr;
  std::vector<std::uint8_t> rgba;  // [height][width][4], bottom row first (OSMesa's order)
  GLuint cubeList = 0, cylinderList = 0, sphereLists[3] = {0, 0, 0};  // spheres: 20, 80, 320 faces
  GLuint program = 0;
  GLint uViewInverse = -1, uShadowMatrix = -1, uSun = -1, uAmbient = -1, uDiffuse = -1, uShadowOn = -1,
        uShadowMap = -1, uGrid = -1;
  GLuint shadowFbo = 0, shadowTexture = 0;
  GLuint msFbo = 0, msColor = 0, msDepth = 0;

  // Terrain cache: the grid as last uploaded, and the tiles built from it.
  bool hasGrid = false;
  soil::GridSpec spec;
  std::vector<double> height, reference;               // [nx*ny] m
  std::vector<std::uint8_t> disturbed;                 // [nx*ny]
  std::shared_ptr<const std::vector<double>> initial;  // the surface colours are relative to
  double zLo = 0, zHi = 0;                             // m, the grid's height range
  int tilesX = 0, tilesY = 0;
  std::vector<Tile> tiles;  // [tilesY][tilesX]
  std::vector<Vertex> staging;
  int rebuilt = 0;               // tiles rebuilt by the last sync
  TerrainSnapshot own;           // render(HeightGrid) draws from this copy
  std::vector<char> textBuffer;  // stb_easy_font's quads of the readout

  void makeCurrent(int w, int h) {
    if (!OSMesaMakeCurrent(context, rgba.data(), GL_UNSIGNED_BYTE, w, h))
      throw std::runtime_error("Renderer: OSMesaMakeCurrent failed");
  }
  void resetTerrain(const soil::GridSpec& gridSpec);
  void syncTerrain(const TerrainSnapshot& grid,
                   const std::shared_ptr<const std::vector<double>>& initialSurface);
  void drawObjects(const std::vector<RenderBox>& boxes, const std::vector<RenderSphere>& spheres,
                   const Eigen::Vector3d& eye, double pixelsPerRad, bool orthographic, double orthoPixelsPerM,
                   bool translucent, std::size_t* triangles);
  void drawReadout(const std::string& text, int width, int height);
  void rebuildTile(const TerrainSnapshot& grid, Tile& t);
  /// Draws the tiles in view; returns the tiles drawn and adds their triangles to `triangles`.
  int drawTerrain(const Eigen::Matrix4d& viewProj, const CameraView& view, double pixelsPerRad,
                  double orthoPixelsPerM, std::size_t& triangles);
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
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(t.ni * t.nj * sizeof(Vertex)), nullptr,
                   GL_DYNAMIC_DRAW);
      glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, t.ibo);
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(all.size() * sizeof(GLushort)),
                   all.data(), GL_STATIC_DRAW);
    }
  }
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  hasGrid = true;
}

void Renderer::Impl::syncTerrain(const TerrainSnapshot& grid,
                                 const std::shared_ptr<const std::vector<double>>& initialSurface) {
  if (!hasGrid || !sameSpec(spec, grid.spec)) resetTerrain(grid.spec);
  const std::size_t cells = static_cast<std::size_t>(spec.nx) * spec.ny;
  std::shared_ptr<const std::vector<double>> surface =
      initialSurface && initialSurface->size() == cells ? initialSurface : nullptr;
  if (surface != initial) {  // another reference surface: every colour changes
    initial = surface;
    for (Tile& t : tiles) t.dirty = true;
  }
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
  zLo = zMin;
  zHi = zMax;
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
      const Eigen::Vector3f n =
          Eigen::Vector3f(static_cast<float>(-gx), static_cast<float>(-gy), 1.0f).normalized();
      const Eigen::Vector3f c = terrainColor(initial ? h - (*initial)[k] : 0.0, reference[k] - h,
                                             disturbed[k] != 0, h - grid.bedrock[k] < kBedrockExposed);
      Vertex& v = staging[static_cast<std::size_t>(b) * t.ni + a];
      v.nx = static_cast<std::int8_t>(std::lround(n.x() * 127.0f));
      v.ny = static_cast<std::int8_t>(std::lround(n.y() * 127.0f));
      v.nz = static_cast<std::int8_t>(std::lround(n.z() * 127.0f));
      v.pad = 0;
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

int Renderer::Impl::drawTerrain(const Eigen::Matrix4d& viewProj, const CameraView& view, double pixelsPerRad,
                                double orthoPixelsPerM, std::size_t& triangles) {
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
      const Eigen::Vector4d p =
          viewProj * Eigen::Vector4d(c & 1 ? xb : xa, c & 2 ? yb : ya, c & 4 ? t.zMax : t.zMin, 1.0);
      for (int axis = 0; axis < 3; ++axis) {
        outside[2 * axis] += p[axis] < -p.w();
        outside[2 * axis + 1] += p[axis] > p.w();
      }
    }
    if (std::find(outside.begin(), outside.end(), 8) != outside.end()) continue;
    const Eigen::Vector3d nearest(
        std::clamp(view.eye.x(), xa, xb), std::clamp(view.eye.y(), ya, yb),
        std::clamp(view.eye.z(), static_cast<double>(t.zMin), static_cast<double>(t.zMax)));
    const double dist = (nearest - view.eye).norm();
    const double cellPixels = orthoPixelsPerM > 0.0 ? spec.dx * orthoPixelsPerM
                              : dist > 0.0          ? spec.dx * pixelsPerRad / dist
                                                    : INFINITY;
    int lod = 0;
    while (lod + 1 < t.lodLevels && cellPixels * kLodStride[lod] < kLodQuadPixels) ++lod;
    visible.push_back({dist, k, lod});
  }
  // Front to back, so that the depth test rejects hidden terrain before it is shaded.
  std::sort(visible.begin(), visible.end(), [](const Visible& a, const Visible& b) {
    return a.dist < b.dist || (a.dist == b.dist && a.tile < b.tile);
  });
  glDisable(GL_CULL_FACE);
  glEnableClientState(GL_VERTEX_ARRAY);
  glEnableClientState(GL_NORMAL_ARRAY);
  glEnableClientState(GL_COLOR_ARRAY);
  for (const Visible& v : visible) {
    const Tile& t = tiles[v.tile];
    glBindBuffer(GL_ARRAY_BUFFER, t.vbo);
    glVertexPointer(3, GL_FLOAT, sizeof(Vertex), reinterpret_cast<const void*>(0));
    glNormalPointer(GL_BYTE, sizeof(Vertex), reinterpret_cast<const void*>(offsetof(Vertex, nx)));
    glColorPointer(4, GL_UNSIGNED_BYTE, sizeof(Vertex), reinterpret_cast<const void*>(offsetof(Vertex, r)));
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, t.ibo);
    glDrawElements(GL_TRIANGLES, t.lodCount[v.lod], GL_UNSIGNED_SHORT,
                   reinterpret_cast<const void*>(t.lodOffset[v.lod] * sizeof(GLushort)));
    triangles += static_cast<std::size_t>(t.lodCount[v.lod] / 3);
  }
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  glDisableClientState(GL_COLOR_ARRAY);
  glDisableClientState(GL_NORMAL_ARRAY);
  glDisableClientState(GL_VERTEX_ARRAY);
  return static_cast<int>(visible.size());
}

Renderer::Renderer(int width, int height) : width_(width), height_(height), impl_(std::make_unique<Impl>()) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    throw std::runtime_error("Renderer: frame size must be 1..16384 pixels a side, got " +
                             std::to_string(width) + "x" + std::to_string(height));
  const int attribs[] = {OSMESA_FORMAT,
                         OSMESA_RGBA,
                         OSMESA_DEPTH_BITS,
                         24,
                         OSMESA_PROFILE,
                         OSMESA_COMPAT_PROFILE,
                         OSMESA_CONTEXT_MAJOR_VERSION,
                         2,
                         OSMESA_CONTEXT_MINOR_VERSION,
                         1,
                         0};
  impl_->context = OSMesaCreateContextAttribs(attribs, nullptr);
  if (!impl_->context) throw std::runtime_error("Renderer: OSMesa could not create a GL context");
  impl_->rgba.assign(static_cast<std::size_t>(width) * height * 4, 0);
  impl_->makeCurrent(width, height);

  impl_->cubeList = glGenLists(5);
  impl_->cylinderList = impl_->cubeList + 1;
  glNewList(impl_->cubeList, GL_COMPILE);
  emitCube();
  glEndList();
  glNewList(impl_->cylinderList, GL_COMPILE);
  emitCylinder();
  glEndList();
  for (int k = 0; k < 3; ++k) {
    impl_->sphereLists[k] = impl_->cubeList + 2 + k;
    glNewList(impl_->sphereLists[k], GL_COMPILE);
    emitSphere(k);
    glEndList();
  }

  // The lit shader.
  const GLuint vs = compileShader(GL_VERTEX_SHADER, kVertexShader);
  const GLuint fs = compileShader(GL_FRAGMENT_SHADER, kFragmentShader);
  impl_->program = glCreateProgram();
  glAttachShader(impl_->program, vs);
  glAttachShader(impl_->program, fs);
  glLinkProgram(impl_->program);
  GLint linked = 0;
  glGetProgramiv(impl_->program, GL_LINK_STATUS, &linked);
  if (!linked) throw std::runtime_error("Renderer: the shader program does not link");
  glDeleteShader(vs);
  glDeleteShader(fs);
  const GLuint p = impl_->program;
  impl_->uViewInverse = glGetUniformLocation(p, "uViewInverse");
  impl_->uShadowMatrix = glGetUniformLocation(p, "uShadowMatrix");
  impl_->uSun = glGetUniformLocation(p, "uSun");
  impl_->uAmbient = glGetUniformLocation(p, "uAmbient");
  impl_->uDiffuse = glGetUniformLocation(p, "uDiffuse");
  impl_->uShadowOn = glGetUniformLocation(p, "uShadowOn");
  impl_->uShadowMap = glGetUniformLocation(p, "uShadowMap");
  impl_->uGrid = glGetUniformLocation(p, "uGrid");

  // The shadow map: a depth texture compared in the shader (sampler2DShadow, linear: 2 x 2 PCF).
  glGenTextures(1, &impl_->shadowTexture);
  glBindTexture(GL_TEXTURE_2D, impl_->shadowTexture);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT24, kShadowSize, kShadowSize, 0, GL_DEPTH_COMPONENT,
               GL_UNSIGNED_INT, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
  glBindTexture(GL_TEXTURE_2D, 0);
  glGenFramebuffers(1, &impl_->shadowFbo);
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->shadowFbo);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, impl_->shadowTexture, 0);
  glDrawBuffer(GL_NONE);
  glReadBuffer(GL_NONE);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("Renderer: the shadow-map framebuffer is incomplete");

  // The multisample frame, resolved into OSMesa's buffer after each frame.
  glGenRenderbuffers(1, &impl_->msColor);
  glBindRenderbuffer(GL_RENDERBUFFER, impl_->msColor);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, kSamples, GL_RGBA8, width, height);
  glGenRenderbuffers(1, &impl_->msDepth);
  glBindRenderbuffer(GL_RENDERBUFFER, impl_->msDepth);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, kSamples, GL_DEPTH_COMPONENT24, width, height);
  glGenFramebuffers(1, &impl_->msFbo);
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->msFbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, impl_->msColor);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, impl_->msDepth);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("Renderer: the multisample framebuffer is incomplete");
  glBindFramebuffer(GL_FRAMEBUFFER, 0);

  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glShadeModel(GL_SMOOTH);
  glCullFace(GL_BACK);
  glFrontFace(GL_CCW);
  // Box poses scale the unit cube: normals must be renormalised after the modelview.
  glEnable(GL_NORMALIZE);
  glClearColor(kSkyColor[0], kSkyColor[1], kSkyColor[2], 1.0f);

  rgb_.resize(static_cast<std::size_t>(width) * height * 3);
  for (std::size_t q = 0; q < rgb_.size(); q += 3)
    for (int c = 0; c < 3; ++c) rgb_[q + c] = toByte(kSkyColor[c]);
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
                      const std::vector<RenderSphere>& spheres, const CameraView& view,
                      const RenderOptions& options) {
  impl_->own.capture(grid);
  render(impl_->own, boxes, spheres, view, options);
}

void Renderer::Impl::drawObjects(const std::vector<RenderBox>& boxes,
                                 const std::vector<RenderSphere>& spheres, const Eigen::Vector3d& eye,
                                 double pixelsPerRad, bool orthographic, double orthoPixelsPerM,
                                 bool translucent, std::size_t* triangles) {
  for (const RenderBox& b : boxes) {
    if ((b.alpha < 1.0f) != translucent) continue;
    glPushMatrix();
    glMultMatrixd(b.pose.matrix().data());
    glScaled(std::abs(b.halfExtents.x()), std::abs(b.halfExtents.y()), std::abs(b.halfExtents.z()));
    glColor4f(b.color.x(), b.color.y(), b.color.z(), b.alpha);
    const bool cylinder = b.shape == RenderBox::Shape::Cylinder;
    glCallList(cylinder ? cylinderList : cubeList);
    glPopMatrix();
    if (triangles) *triangles += cylinder ? 4 * kCylinderSides - 4 : 12;
  }
  if (translucent) return;
  for (const RenderSphere& p : spheres) {
    const double r = std::abs(p.radius);
    const double pixels =
        orthographic ? r * orthoPixelsPerM : r * pixelsPerRad / std::max(1e-9, (p.center - eye).norm());
    const int level = pixels >= kSphereFinerPixels ? 2 : pixels >= kSphereFinePixels ? 1 : 0;
    glPushMatrix();
    glTranslated(p.center.x(), p.center.y(), p.center.z());
    glScaled(r, r, r);
    glColor3f(p.color.x(), p.color.y(), p.color.z());
    glCallList(sphereLists[level]);
    glPopMatrix();
    if (triangles)
      *triangles += level == 2 ? kSphereFacesFiner : level == 1 ? kSphereFacesFine : kSphereFacesCoarse;
  }
}

void Renderer::Impl::drawReadout(const std::string& text, int width, int height) {
  if (text.empty()) return;
  constexpr float kScale = 2.0f;  // stb_easy_font's glyphs are about 7 px tall: 14 px
  constexpr float kPad = 8.0f;    // px
  textBuffer.resize(1 << 18);
  std::vector<char>& buffer = textBuffer;
  const int quads = stb_easy_font_print(0, 0, const_cast<char*>(text.c_str()), nullptr, buffer.data(),
                                        static_cast<int>(buffer.size()));
  const float w = stb_easy_font_width(const_cast<char*>(text.c_str())) * kScale;
  const float h = stb_easy_font_height(const_cast<char*>(text.c_str())) * kScale;
  glUseProgram(0);
  glDisable(GL_DEPTH_TEST);
  glMatrixMode(GL_PROJECTION);
  glLoadIdentity();
  glOrtho(0, width, height, 0, -1, 1);  // y down, as stb_easy_font lays out its text
  glMatrixMode(GL_MODELVIEW);
  glLoadIdentity();
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glColor4f(0.0f, 0.0f, 0.0f, 0.55f);
  glRectf(kPad, kPad, kPad + w + 2 * kPad, kPad + h + kPad);
  glDisable(GL_BLEND);
  glTranslatef(2 * kPad, 1.5f * kPad, 0);
  glScalef(kScale, kScale, 1);
  glColor3f(1.0f, 1.0f, 1.0f);
  glEnableClientState(GL_VERTEX_ARRAY);
  glVertexPointer(2, GL_FLOAT, 16, buffer.data());
  glDrawArrays(GL_QUADS, 0, quads * 4);
  glDisableClientState(GL_VERTEX_ARRAY);
  glEnable(GL_DEPTH_TEST);
}

void Renderer::render(const TerrainSnapshot& grid, const std::vector<RenderBox>& boxes,
                      const std::vector<RenderSphere>& spheres, const CameraView& view,
                      const RenderOptions& options) {
  if (!view.eye.allFinite() || !view.target.allFinite() || !view.up.allFinite() ||
      !((view.target - view.eye).norm() > 0.0) || !(view.up.norm() > 0.0) ||
      !(view.fovDeg > 0.0 && view.fovDeg < 180.0) ||
      (view.orthographic && !(view.orthoHalfHeight > 0.0 && std::isfinite(view.orthoHalfHeight))))
    throw std::invalid_argument(
        "Renderer::render: the camera view must be finite, with eye != "
        "target, a non-zero up, 0 < fovDeg < 180 and orthoHalfHeight > 0");
  const std::size_t cells = static_cast<std::size_t>(grid.spec.nx) * grid.spec.ny;
  if (cells == 0 || grid.height.size() != cells || grid.reference.size() != cells ||
      grid.bedrock.size() != cells || grid.disturbed.size() != cells)
    throw std::invalid_argument("Renderer::render: the terrain snapshot is empty or not nx x ny");
  impl_->makeCurrent(width_, height_);
  impl_->syncTerrain(grid, options.initialSurface);

  // The depth range covers the whole scene: the grid's box and every object. The shadow
  // casters' box (opaque objects) sizes the shadow map.
  const soil::GridSpec& s = grid.spec;
  Eigen::AlignedBox3d scene(Eigen::Vector3d(s.x0, s.y0, impl_->zLo - 0.01),
                            Eigen::Vector3d(s.x0 + s.nx * s.dx, s.y0 + s.ny * s.dx, impl_->zHi + 0.01));
  Eigen::AlignedBox3d casters;
  for (const RenderBox& b : boxes) {
    if (!b.pose.matrix().allFinite() || !b.halfExtents.allFinite() || !b.color.allFinite() ||
        !std::isfinite(b.alpha))
      throw std::invalid_argument("Renderer::render: a box has a non-finite pose, size or colour");
    const double reach = b.halfExtents.norm();
    for (double sign : {-1.0, 1.0}) {
      scene.extend(b.pose.translation() + sign * Eigen::Vector3d::Constant(reach));
      if (b.alpha >= 1.0f) casters.extend(b.pose.translation() + sign * Eigen::Vector3d::Constant(reach));
    }
  }
  for (const RenderSphere& p : spheres) {
    if (!p.center.allFinite() || !std::isfinite(p.radius) || !p.color.allFinite())
      throw std::invalid_argument("Renderer::render: a sphere has a non-finite centre, radius or colour");
    for (double sign : {-1.0, 1.0}) {
      scene.extend(p.center + sign * Eigen::Vector3d::Constant(std::abs(p.radius)));
      casters.extend(p.center + sign * Eigen::Vector3d::Constant(std::abs(p.radius)));
    }
  }
  double zFar = 1.0;
  for (int c = 0; c < 8; ++c)
    zFar = std::max(zFar, (scene.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c)) - view.eye).norm());
  zFar *= 1.01;
  // 24-bit depth: near = far / 4000 keeps the depth step under ~1 cm at 60 m.
  const double zNear = view.orthographic ? 0.01 : std::max(0.01, zFar / 4000.0);
  const Eigen::Matrix4d proj = projectionMatrix(view, static_cast<double>(width_) / height_, zNear, zFar);
  const Eigen::Matrix4d viewM = viewMatrix(view);
  const double pixelsPerRad = 0.5 * height_ / std::tan(view.fovDeg * M_PI / 360.0);
  const double orthoPixelsPerM = view.orthographic ? 0.5 * height_ / view.orthoHalfHeight : 0.0;
  stats_ = RenderStats{};

  // Shadow pass: the casters' depth seen from the sun (orthographic), back faces only, so a
  // lit front face never shadows itself.
  const bool shadows = options.shadows && !casters.isEmpty();
  Eigen::Matrix4d shadowMatrix = Eigen::Matrix4d::Identity();
  if (shadows) {
    const Eigen::Vector3d sun = kSun.cast<double>();
    const Eigen::Vector3d focus = casters.center();
    const double half = std::min(kShadowMaxHalf, 0.5 * casters.diagonal().norm() + 0.5);
    CameraView light;
    light.target = focus;
    light.eye = focus + sun * (half + 10.0);
    light.up = std::abs(sun.z()) > 0.99 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
    light.orthographic = true;
    light.orthoHalfHeight = half;
    const Eigen::Matrix4d lightVP = projectionMatrix(light, 1.0, 0.1, 2.0 * half + 20.0) * viewMatrix(light);
    Eigen::Matrix4d bias = Eigen::Matrix4d::Identity() * 0.5;
    bias(3, 3) = 1.0;
    bias.block<3, 1>(0, 3) = Eigen::Vector3d::Constant(0.5);
    shadowMatrix = bias * lightVP;
    glBindFramebuffer(GL_FRAMEBUFFER, impl_->shadowFbo);
    glViewport(0, 0, kShadowSize, kShadowSize);
    glClear(GL_DEPTH_BUFFER_BIT);
    glUseProgram(0);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glMatrixMode(GL_MODELVIEW);
    glLoadMatrixd(lightVP.data());
    glEnable(GL_CULL_FACE);
    glCullFace(GL_FRONT);
    glEnable(GL_POLYGON_OFFSET_FILL);
    glPolygonOffset(1.0f, 2.0f);
    impl_->drawObjects(boxes, spheres, light.eye, 0.5 * kShadowSize / half, true, 0.5 * kShadowSize / half,
                       false, nullptr);
    glDisable(GL_POLYGON_OFFSET_FILL);
    glCullFace(GL_BACK);
    glDisable(GL_CULL_FACE);
  }

  // Multisampled into its own framebuffer and resolved below, or straight into OSMesa's buffer.
  glBindFramebuffer(GL_FRAMEBUFFER, options.antialias ? impl_->msFbo : 0);
  glViewport(0, 0, width_, height_);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(proj.data());
  glMatrixMode(GL_MODELVIEW);
  glLoadMatrixd(viewM.data());
  glUseProgram(impl_->program);
  const Eigen::Matrix4f viewInverse = toFloat(viewM.inverse());
  const Eigen::Matrix4f shadowF = toFloat(shadowMatrix);
  glUniformMatrix4fv(impl_->uViewInverse, 1, GL_FALSE, viewInverse.data());
  glUniformMatrix4fv(impl_->uShadowMatrix, 1, GL_FALSE, shadowF.data());
  glUniform3f(impl_->uSun, kSun.x(), kSun.y(), kSun.z());
  glUniform1f(impl_->uAmbient, kAmbient);
  glUniform1f(impl_->uDiffuse, kDiffuse);
  glUniform1f(impl_->uShadowOn, shadows ? 1.0f : 0.0f);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, impl_->shadowTexture);
  glUniform1i(impl_->uShadowMap, 0);

  stats_.tilesRebuilt = impl_->rebuilt;
  glUniform1f(impl_->uGrid, options.gridLines ? static_cast<float>(kGridLineSpacing) : 0.0f);
  stats_.tilesDrawn = impl_->drawTerrain(proj * viewM, view, pixelsPerRad, orthoPixelsPerM, stats_.triangles);
  glUniform1f(impl_->uGrid, 0.0f);
  // Terrain first: drawing the lit objects before it measured 3x slower on llvmpipe.
  glEnable(GL_CULL_FACE);
  impl_->drawObjects(boxes, spheres, view.eye, pixelsPerRad, view.orthographic, orthoPixelsPerM, false,
                     &stats_.triangles);
  // See-through walls last, without writing depth, so the particles behind them stay visible.
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glDepthMask(GL_FALSE);
  glDisable(GL_CULL_FACE);
  impl_->drawObjects(boxes, spheres, view.eye, pixelsPerRad, view.orthographic, orthoPixelsPerM, true,
                     &stats_.triangles);
  glDepthMask(GL_TRUE);
  glDisable(GL_BLEND);
  glBindTexture(GL_TEXTURE_2D, 0);
  glUseProgram(0);
  impl_->drawReadout(options.readout, width_, height_);

  // Resolve the samples into OSMesa's buffer.
  glBindFramebuffer(GL_READ_FRAMEBUFFER, impl_->msFbo);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
  if (options.antialias)
    glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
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

void writeRgbPng(const std::string& path, const std::vector<std::uint8_t>& rgb, int width, int height) {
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
    static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                               static_cast<std::size_t>(size));
  };
  if (!stbi_write_png_to_func(append, &png, width, height, 3, rgb.data(), width * 3))
    throw std::runtime_error("Renderer: could not encode PNG '" + path + "'");
  writeWholeFile(path, png);
}

void Renderer::writePng(const std::string& path) const { writeRgbPng(path, rgb_, width_, height_); }

const std::vector<std::uint8_t>& Renderer::rgb() const { return rgb_; }

}  // namespace soilbox
