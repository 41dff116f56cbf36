#pragma once
// SCIP 2.0 character encoding (scip2.md): each char carries 6 bits as char - 0x30,
// most significant first; every line ends in a sum char over its payload.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace slant::hokuyo {

inline constexpr char kEncodingOffset = 0x30;
// Encoded chars are 0x30..0x6F; anything else in scan data is corruption.
inline constexpr bool is_encoded_char(char c) { return c >= 0x30 && c <= 0x6F; }

// Sum char: (sum of the payload bytes & 0x3F) + 0x30.
inline constexpr char sum_char(std::string_view payload) {
  unsigned sum = 0;
  for (char c : payload) sum += static_cast<unsigned char>(c);
  return static_cast<char>((sum & 0x3Fu) + 0x30u);
}

// Decodes n (1..4) chars. Returns false if a char is outside the encoding range.
inline constexpr bool decode_chars(const char* chars, int n, std::uint32_t& value) {
  std::uint32_t v = 0;
  for (int i = 0; i < n; ++i) {
    if (!is_encoded_char(chars[i])) return false;
    v = (v << 6) | static_cast<std::uint32_t>(chars[i] - kEncodingOffset);
  }
  value = v;
  return true;
}

// Largest value n chars can carry (2: 4095, 3: 262143, 4: 16777215).
inline constexpr std::uint32_t max_encodable(int n) { return (1u << (6 * n)) - 1u; }

// Writes value as n chars (values too large are clamped to the largest encodable).
inline constexpr void encode_chars(std::uint32_t value, int n, char* out) {
  const std::uint32_t v = value > max_encodable(n) ? max_encodable(n) : value;
  for (int i = 0; i < n; ++i) {
    const int shift = 6 * (n - 1 - i);
    out[i] = static_cast<char>(((v >> shift) & 0x3Fu) + 0x30u);
  }
}

}  // namespace slant::hokuyo
