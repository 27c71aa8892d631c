#include "db/sample_blob.hpp"

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

namespace fulcrum::db {

// Shifts rather than an #if on the byte order: the one code path is the one the tests run,
// and GCC compiles the loops below to plain 8-byte moves on a little-endian host.

void encode_samples(const double* values, std::size_t n, std::vector<unsigned char>& out) {
    out.resize(n * kSampleBytes);
    unsigned char* p = out.data();
    for (std::size_t i = 0; i < n; ++i, p += kSampleBytes) {
        std::uint64_t bits;
        std::memcpy(&bits, values + i, sizeof bits);
        for (std::size_t b = 0; b < kSampleBytes; ++b) p[b] = static_cast<unsigned char>(bits >> (8 * b));
    }
}

void decode_samples(const void* blob, std::size_t bytes, std::vector<double>& out) {
    if (bytes % kSampleBytes != 0)
        throw std::invalid_argument("sample blob of " + std::to_string(bytes) + " bytes is not a whole number of " +
                                    "8-byte doubles");
    const std::size_t n = bytes / kSampleBytes;
    out.resize(n);
    const auto* p = static_cast<const unsigned char*>(blob);
    for (std::size_t i = 0; i < n; ++i, p += kSampleBytes) {
        std::uint64_t bits = 0;
        for (std::size_t b = 0; b < kSampleBytes; ++b) bits |= std::uint64_t{p[b]} << (8 * b);
        std::memcpy(&out[i], &bits, sizeof bits);
    }
}

}  // namespace fulcrum::db
