#include "core/runtime/csv_writer.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace fulcrum::core {

namespace {

// A cell is at most 24 characters (shortest round-trip of a double: "-2.2250738585072014e-308").
constexpr std::size_t kMaxCell = 32;

// v with 6 decimals exactly as std::to_chars(p, end, v, fixed, 6) writes it (the correctly
// rounded decimal, an exact tie to even), a third of its time: the time column is a ninth of a
// row's cells. For 0 <= v < 2^20 s, v * 1e6 < 2^40 is within 2^-13 of the exact product, so
// rounding it to the nearest integer is the correct rounding whenever its fraction is not
// within 2^-10 of one half; those values (and everything else) take std::to_chars.
inline char* put_fixed_us(char* p, char* end, double v) {
    if (v >= 0.0 && v < 1048576.0 && !std::signbit(v)) {
        const double s = v * 1e6;
        const double whole = std::floor(s);
        const double f = s - whole;  // exact
        if (std::abs(f - 0.5) > 1.0 / 1024) {
            const auto q = static_cast<std::uint64_t>(whole) + (f > 0.5 ? 1u : 0u);
            p = std::to_chars(p, end, q / 1000000u).ptr;
            *p++ = '.';
            std::uint64_t r = q % 1000000u;
            for (int i = 5; i >= 0; --i) {
                p[i] = static_cast<char>('0' + r % 10u);
                r /= 10u;
            }
            return p + 6;
        }
    }
    // Beyond 1e15 s (no run's time) a fixed cell would outgrow kMaxCell: shortest instead.
    if (!(std::abs(v) < 1e15)) return std::to_chars(p, end, v).ptr;
    return std::to_chars(p, end, v, std::chars_format::fixed, 6).ptr;
}

inline char* put(char* p, char* end, double v, ColumnFormat f) {
    if (!std::isfinite(v)) {
        const char* s = std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
        while (*s) *p++ = *s++;
        return p;
    }
    switch (f) {
        case ColumnFormat::fixed_us: return put_fixed_us(p, end, v);
        case ColumnFormat::integer: return std::to_chars(p, end, static_cast<long long>(std::llround(v))).ptr;
        case ColumnFormat::shortest: return std::to_chars(p, end, v).ptr;
    }
    return p;
}

}  // namespace

std::string csv_column_name(const std::string& name, const std::string& unit) {
    if (unit.empty()) return name;
    std::string out = name + "_";
    for (char c : unit) {
        if (c == '/') out += "_per_";
        else if (c == ' ' || c == '^') out += c == ' ' ? "_" : "";
        else out += c;
    }
    return out;
}

void append_csv_header(std::string& out, const SampleLayout& layout) {
    const auto& cols = layout.columns();
    for (std::size_t i = 0; i < cols.size(); ++i) {
        if (i) out += ',';
        out += csv_column_name(cols[i].name, cols[i].unit);
    }
    out += '\n';
}

void append_csv_rows(std::string& out, const SampleLayout& layout, const double* data, std::int64_t rows) {
    const auto& cols = layout.columns();
    const std::size_t w = cols.size();
    if (rows <= 0 || w == 0) return;
    const std::size_t row_max = w * (kMaxCell + 1);
    std::size_t used = out.size();
    out.resize(used + static_cast<std::size_t>(rows) * row_max);
    char* p = out.data() + used;
    char* const end = out.data() + out.size();
    // A cell holding the same double as the cell above it is copied, not formatted again
    // (std::to_chars is most of the writer's time): the encoder readings, and the estimates
    // that are those readings, repeat in 77 % (cart) and 99.7 % (tilt) of a seesaw run's rows.
    struct Last {
        std::uint64_t bits = 0;
        std::size_t len = 0;  // 0: nothing yet (a cell has at least one character)
        char text[kMaxCell];
    };
    std::vector<Last> last(w);
    for (std::int64_t r = 0; r < rows; ++r) {
        const double* row = data + static_cast<std::size_t>(r) * w;
        for (std::size_t c = 0; c < w; ++c) {
            if (c) *p++ = ',';
            std::uint64_t bits;
            std::memcpy(&bits, row + c, sizeof bits);
            Last& l = last[c];
            if (l.len != 0 && l.bits == bits) {
                std::memcpy(p, l.text, l.len);
                p += l.len;
                continue;
            }
            char* const q = put(p, end, row[c], cols[c].format);
            l.bits = bits;
            l.len = static_cast<std::size_t>(q - p);
            if (l.len > kMaxCell) l.len = 0;  // never: every format fits kMaxCell
            else std::memcpy(l.text, p, l.len);
            p = q;
        }
        *p++ = '\n';
    }
    out.resize(static_cast<std::size_t>(p - out.data()));
}

void write_csv(const Recording& recording, std::ostream& out) {
    std::string buf;
    append_csv_header(buf, recording.layout());
    const std::int64_t n = recording.rows();
    const std::int64_t piece = 512;
    for (std::int64_t k = 0; k < n; k += piece) {
        append_csv_rows(buf, recording.layout(), recording.row(k), std::min(piece, n - k));
        out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
        buf.clear();
    }
    if (!buf.empty()) out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}

}  // namespace fulcrum::core
