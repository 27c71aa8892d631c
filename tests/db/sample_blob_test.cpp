// db/sample_blob.hpp: the bytes of a chunk are IEEE 754 binary64 little-endian, bit for bit.
// References: the bit patterns of the IEEE 754 standard written out by hand.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "db/sample_blob.hpp"

using fulcrum::db::decode_samples;
using fulcrum::db::encode_samples;

namespace {

double from_bits(std::uint64_t bits) {
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
}

std::uint64_t bits_of(double d) {
    std::uint64_t bits;
    std::memcpy(&bits, &d, sizeof bits);
    return bits;
}

// The 8 bytes of `bits`, least significant first, written out independently of the codec.
std::vector<unsigned char> le(std::uint64_t bits) {
    std::vector<unsigned char> out;
    for (int b = 0; b < 8; ++b) out.push_back(static_cast<unsigned char>((bits >> (8 * b)) & 0xff));
    return out;
}

}  // namespace

TEST_CASE("sample blob: known values encode to their IEEE 754 bytes, least significant first", "[db][blob]") {
    struct Case {
        double value;
        std::vector<unsigned char> bytes;
    };
    const Case cases[] = {
        {1.0, {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f}},
        {-2.0, {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0}},
        {0.1, {0x9a, 0x99, 0x99, 0x99, 0x99, 0x99, 0xb9, 0x3f}},
        {0.0, {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}},
        {-0.0, {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80}},
        {std::numeric_limits<double>::infinity(), {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x7f}},
        {std::numeric_limits<double>::denorm_min(), {0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}},
    };
    for (const auto& c : cases) {
        INFO("value " << c.value);
        std::vector<unsigned char> out;
        encode_samples(&c.value, 1, out);
        CHECK(out == c.bytes);
    }
    // A row of two: value k at bytes [8k, 8k + 8).
    const double row[] = {1.0, -2.0};
    std::vector<unsigned char> out;
    encode_samples(row, 2, out);
    REQUIRE(out.size() == 16);
    CHECK(std::vector<unsigned char>(out.begin(), out.begin() + 8) == cases[0].bytes);
    CHECK(std::vector<unsigned char>(out.begin() + 8, out.end()) == cases[1].bytes);
}

TEST_CASE("sample blob: NaN payloads, -0.0, infinities and subnormals round-trip bit for bit", "[db][blob]") {
    const std::uint64_t patterns[] = {
        0x7ff8000000000000ull,  // the default quiet NaN
        0xfff8000000000000ull,  // negative quiet NaN
        0x7ff8000000000123ull,  // quiet NaN with a payload
        0x7ff0000000000001ull,  // signalling NaN (must not be quieted on the way)
        0xfff7ffffffffffffull,  // negative signalling NaN, every payload bit set
        0x8000000000000000ull,  // -0.0
        0x0000000000000000ull,  // +0.0
        0x7ff0000000000000ull,  // +inf
        0xfff0000000000000ull,  // -inf
        0x0000000000000001ull,  // smallest subnormal
        0x800fffffffffffffull,  // largest negative subnormal
        0x7fefffffffffffffull,  // DBL_MAX
        0x3fb999999999999aull,  // 0.1
    };
    std::vector<double> values;
    for (auto p : patterns) values.push_back(from_bits(p));
    std::vector<unsigned char> blob;
    encode_samples(values.data(), values.size(), blob);
    REQUIRE(blob.size() == values.size() * 8);
    for (std::size_t i = 0; i < values.size(); ++i) {
        INFO("pattern " << i);
        CHECK(std::vector<unsigned char>(blob.begin() + 8 * i, blob.begin() + 8 * i + 8) == le(patterns[i]));
    }
    std::vector<double> back;
    decode_samples(blob.data(), blob.size(), back);
    REQUIRE(back.size() == values.size());
    for (std::size_t i = 0; i < values.size(); ++i) {
        INFO("pattern " << i);
        CHECK(bits_of(back[i]) == patterns[i]);
    }
    CHECK(std::signbit(back[5]));  // -0.0 kept its sign
}

TEST_CASE("sample blob: arbitrary bit patterns round-trip, decode refuses a ragged blob", "[db][blob]") {
    std::mt19937_64 rng(20250131);
    std::vector<std::uint64_t> bits(10007);
    for (auto& b : bits) b = rng();
    std::vector<double> values(bits.size());
    for (std::size_t i = 0; i < bits.size(); ++i) values[i] = from_bits(bits[i]);
    std::vector<unsigned char> blob;
    encode_samples(values.data(), values.size(), blob);
    std::vector<double> back;
    decode_samples(blob.data(), blob.size(), back);
    REQUIRE(back.size() == bits.size());
    std::size_t same = 0;
    for (std::size_t i = 0; i < bits.size(); ++i) same += bits_of(back[i]) == bits[i];
    CHECK(same == bits.size());
    // Spot check against the hand-written byte order.
    CHECK(std::vector<unsigned char>(blob.begin() + 8 * 4242, blob.begin() + 8 * 4243) == le(bits[4242]));

    encode_samples(values.data(), 0, blob);
    CHECK(blob.empty());
    decode_samples(nullptr, 0, back);
    CHECK(back.empty());
    try {
        decode_samples(blob.data(), 12, back);
        FAIL("decoded 12 bytes");
    } catch (const std::invalid_argument& e) {
        CHECK(std::string(e.what()) == "sample blob of 12 bytes is not a whole number of 8-byte doubles");
    }
}
