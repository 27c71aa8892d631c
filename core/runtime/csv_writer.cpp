#include "core/runtime/csv_writer.hpp"

#include <charconv>
#include <cmath>

namespace fulcrum::core {

namespace {

// A cell is at most 24 characters (shortest round-trip of a double: "-2.2250738585072014e-308").
constexpr std::size_t kMaxCell = 32;

inline char* put(char* p, char* end, double v, ColumnFormat f) {
    if (!std::isfinite(v)) {
        const char* s = std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
        while (*s) *p++ = *s++;
        return p;
    }
    switch (f) {
        case ColumnFormat::fixed_us: return std::to_chars(p, end, v, std::chars_format::fixed, 6).ptr;
        case ColumnFormat::integer: return std::to_chars(p, end, static_cast<long long>(std::llround(v))).ptr;
        case ColumnFormat::shortest: return std::to_chars(p, end, v).ptr;
    }
    return p;
}

}  // namespace

void append_csv_header(std::string& out, const SampleLayout& layout) {
    const auto& cols = layout.columns();
    for (std::size_t i = 0; i < cols.size(); ++i) {
        if (i) out += ',';
        out += cols[i].name;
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
    for (std::int64_t r = 0; r < rows; ++r) {
        const double* row = data + static_cast<std::size_t>(r) * w;
        for (std::size_t c = 0; c < w; ++c) {
            if (c) *p++ = ',';
            p = put(p, end, row[c], cols[c].format);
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
