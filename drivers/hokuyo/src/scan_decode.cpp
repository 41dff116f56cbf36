#include "slant/hokuyo/scan_decode.hpp"

#include <cstring>

#include "slant/hokuyo/encoding.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) || defined(__i386__)
#include <tmmintrin.h>  // SSSE3, used only in functions built for it and run when the CPU has it
#define SLANT_SCIP_SSSE3 1
#endif

namespace slant::hokuyo {

namespace {

// Each value is (c0 - 0x30) << 12 | (c1 - 0x30) << 6 | (c2 - 0x30); the chars
// are checked, so every part is below 64 and the offsets come off in one go.
constexpr std::uint32_t kOffset3 = 0x30u * ((1u << 12) + (1u << 6) + 1u);
constexpr std::uint32_t kOffset2 = 0x30u * ((1u << 6) + 1u);

void decode_scalar(const char* chars, int count, int cpv, int stride, std::uint32_t* out) {
  const auto* u = reinterpret_cast<const unsigned char*>(chars);
  const auto step = static_cast<std::size_t>(stride);
  if (cpv == 3) {
    for (int i = 0; i < count; ++i, u += step) {
      out[i] = (std::uint32_t{u[0]} << 12) + (std::uint32_t{u[1]} << 6) + u[2] - kOffset3;
    }
  } else if (cpv == 2) {
    for (int i = 0; i < count; ++i, u += step) {
      out[i] = (std::uint32_t{u[0]} << 6) + u[1] - kOffset2;
    }
  } else {
    for (int i = 0; i < count; ++i, chars += step) decode_chars(chars, cpv, out[i]);
  }
}

#ifdef SLANT_SCIP_SSSE3
// 4 values of 3 chars from 16 loaded bytes (12 used): each value's chars,
// offset removed, are placed in a 32-bit lane as [c2, c1, c0, 0]; then
// c2 + 64 c1 (16 bits) and c0 are paired up and joined as low + 4096 high.
__attribute__((target("ssse3"))) void decode3_ssse3(const char* chars, int count, std::uint32_t* out) {
  const __m128i offset = _mm_set1_epi8(0x30);
  const __m128i order = _mm_setr_epi8(2, 1, 0, -1, 5, 4, 3, -1, 8, 7, 6, -1, 11, 10, 9, -1);
  const __m128i low_weights = _mm_setr_epi8(1, 64, 1, 0, 1, 64, 1, 0, 1, 64, 1, 0, 1, 64, 1, 0);
  const __m128i high_weights = _mm_setr_epi16(1, 4096, 1, 4096, 1, 4096, 1, 4096);
  int i = 0;
  for (; i + 4 <= count; i += 4) {
    __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(chars + 3 * i));
    v = _mm_shuffle_epi8(_mm_sub_epi8(v, offset), order);
    v = _mm_madd_epi16(_mm_maddubs_epi16(v, low_weights), high_weights);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), v);
  }
  decode_scalar(chars + 3 * i, count - i, 3, 3, out + i);
}

// 8 values of 2 chars from 16 bytes: 64 c0 + c1 in 16 bits, widened to 32.
__attribute__((target("ssse3"))) void decode2_ssse3(const char* chars, int count, std::uint32_t* out) {
  const __m128i offset = _mm_set1_epi8(0x30);
  const __m128i weights = _mm_setr_epi8(64, 1, 64, 1, 64, 1, 64, 1, 64, 1, 64, 1, 64, 1, 64, 1);
  const __m128i zero = _mm_setzero_si128();
  int i = 0;
  for (; i + 8 <= count; i += 8) {
    __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(chars + 2 * i));
    v = _mm_maddubs_epi16(_mm_sub_epi8(v, offset), weights);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), _mm_unpacklo_epi16(v, zero));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i + 4), _mm_unpackhi_epi16(v, zero));
  }
  decode_scalar(chars + 2 * i, count - i, 2, 2, out + i);
}

bool detect_ssse3() {
#if defined(__SSSE3__)
  return true;
#else
  __builtin_cpu_init();  // may run before the library's own initialisation
  return __builtin_cpu_supports("ssse3") != 0;
#endif
}
const bool kHaveSsse3 = detect_ssse3();
#endif

}  // namespace

LineVerdict check_data_line(const char* payload, std::size_t n, char sum, char* copy_to) {
  std::size_t i = 0;
  unsigned total = 0;
  unsigned outside = 0;  // any char - 0x30 with a bit above the low 6 set: outside 0x30..0x6F
#if defined(__SSE2__)
  __m128i sums = _mm_setzero_si128();
  __m128i bits = _mm_setzero_si128();
  const __m128i offset = _mm_set1_epi8(0x30);
  for (; i + 16 <= n; i += 16) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(payload + i));
    sums = _mm_add_epi64(sums, _mm_sad_epu8(v, _mm_setzero_si128()));
    bits = _mm_or_si128(bits, _mm_sub_epi8(v, offset));
    // A rejected line's copy is never used: copying before the verdict is fine.
    if (copy_to != nullptr) _mm_storeu_si128(reinterpret_cast<__m128i*>(copy_to + i), v);
  }
  total = static_cast<unsigned>(_mm_cvtsi128_si32(sums)) +
          static_cast<unsigned>(_mm_cvtsi128_si32(_mm_unpackhi_epi64(sums, sums)));
  const __m128i high = _mm_and_si128(bits, _mm_set1_epi8(static_cast<char>(0xC0)));
  outside = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(high, _mm_setzero_si128()))) ^ 0xFFFFu;
#endif
  for (std::size_t k = i; k < n; ++k) {
    const auto c = static_cast<unsigned char>(payload[k]);
    total += c;
    outside |= static_cast<unsigned char>(c - 0x30u) & 0xC0u;
  }
  if (static_cast<char>((total & 0x3Fu) + 0x30u) != sum) return LineVerdict::kBadSum;
  if (outside != 0) return LineVerdict::kBadChar;
  if (copy_to != nullptr && i < n) std::memcpy(copy_to + i, payload + i, n - i);
  return LineVerdict::kOk;
}

void decode_values(const char* chars, int count, int chars_per_value, int stride, std::uint32_t* out) {
#ifdef SLANT_SCIP_SSSE3
  if (kHaveSsse3 && stride == chars_per_value) {
    if (chars_per_value == 3) {
      decode3_ssse3(chars, count, out);
      return;
    }
    if (chars_per_value == 2) {
      decode2_ssse3(chars, count, out);
      return;
    }
  }
#endif
  decode_scalar(chars, count, chars_per_value, stride, out);
}

const char* decode_path() {
#ifdef SLANT_SCIP_SSSE3
  if (kHaveSsse3) return "ssse3";
#endif
  return "scalar";
}

}  // namespace slant::hokuyo
