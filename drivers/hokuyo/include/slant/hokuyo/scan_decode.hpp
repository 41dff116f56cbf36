#pragma once
// The hot part of reading a scan: checking its data lines and turning their
// 6-bit characters into values (scip2.md). One pass per line checks every
// char (0x30..0x6F) and sums the payload for its sum char, 16 bytes at a time
// where the CPU has SSE2; values are then decoded 4 (3-char) or 8 (2-char) at
// a time with SSSE3 when the CPU has it (checked once at run time), else one
// by one. Results are the same on every path: same values, same verdicts.
#include <cstddef>
#include <cstdint>

namespace slant::hokuyo {

enum class LineVerdict : std::uint8_t { kOk, kBadSum, kBadChar };

// Checks one data line: `payload` (n chars) against its sum char. A wrong sum
// is reported before a char outside the encoding (the order the parser
// rejects in). On kOk the payload is copied to `copy_to` (n bytes), when given.
LineVerdict check_data_line(const char* payload, std::size_t n, char sum, char* copy_to);

// Chars read past the last value by decode_values: a buffer it reads must have
// this many bytes of room after the data (their contents do not matter).
inline constexpr std::size_t kDecodePadding = 16;

// Decodes `count` values of `chars_per_value` (2 or 3) chars each, the first
// at `chars`, each `stride` chars after the one before (chars_per_value for
// MD/GD/MS/GS; 2 x chars_per_value for the ranges or the intensities of ME).
// The chars must have been checked (0x30..0x6F).
void decode_values(const char* chars, int count, int chars_per_value, int stride, std::uint32_t* out);

// Which path decode_values takes here: "ssse3" or "scalar" (for reports).
const char* decode_path();

}  // namespace slant::hokuyo
