#pragma once
// fulcrum::db sample blobs — a chunk of samples (row-major float64, as the run store keeps
// them in samples.data) as bytes, and back.
//
//   value k of the chunk  <->  bytes [8k, 8k + 8): its IEEE 754 binary64 bit pattern,
//                              least significant byte first (little-endian)
//
// whatever the host's byte order, so a file moves between machines. Bit-exact both ways:
// NaN payloads, -0.0, infinities and subnormals come back as they went in (the bits are
// copied as integers, never through floating-point arithmetic).
#include <cstddef>
#include <vector>

namespace fulcrum::db {

constexpr std::size_t kSampleBytes = 8;

// Replaces `out` with the n * 8 bytes of values[0 .. n).
void encode_samples(const double* values, std::size_t n, std::vector<unsigned char>& out);
// Replaces `out` with the bytes / 8 values of `blob`; std::invalid_argument when `bytes` is
// not a multiple of 8.
void decode_samples(const void* blob, std::size_t bytes, std::vector<double>& out);

}  // namespace fulcrum::db
