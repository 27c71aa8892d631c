#include "requests/import_request.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "requests/column_mapping.hpp"
#include "requests/csv_reader.hpp"
#include "requests/design.hpp"
#include "requests/json_io.hpp"
#include "requests/json_parse.hpp"
#include "requests/metrics_json.hpp"
#include "requests/plant_request.hpp"

namespace fulcrum::requests {

using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- the "csv" string of a body, found without parsing it ----------------------------------

std::size_t skip_ws(std::string_view s, std::size_t i) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\n' || s[i] == '\r')) ++i;
    return i;
}

int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

// The code unit of "\uXXXX" at s[i] (i at the 'u'), or -1.
long hex4(std::string_view s, std::size_t i) {
    if (i + 4 >= s.size()) return -1;
    long v = 0;
    for (std::size_t k = 1; k <= 4; ++k) {
        const int d = hex_digit(s[i + k]);
        if (d < 0) return -1;
        v = v * 16 + d;
    }
    return v;
}

// A well-formed UTF-8 sequence starting at s[i]: its length, or 0.
std::size_t utf8_length(std::string_view s, std::size_t i) {
    const auto b = static_cast<unsigned char>(s[i]);
    std::size_t n = b < 0x80                 ? 1
                    : b >= 0xC2 && b <= 0xDF ? 2
                    : b >= 0xE0 && b <= 0xEF ? 3
                    : b >= 0xF0 && b <= 0xF4 ? 4
                                             : 0;
    if (n == 0 || i + n > s.size()) return 0;
    for (std::size_t k = 1; k < n; ++k)
        if ((static_cast<unsigned char>(s[i + k]) & 0xC0) != 0x80) return 0;
    const auto b1 = static_cast<unsigned char>(s[i + 1 < s.size() ? i + 1 : i]);
    if ((b == 0xE0 && b1 < 0xA0) || (b == 0xED && b1 > 0x9F) || (b == 0xF0 && b1 < 0x90) || (b == 0xF4 && b1 > 0x8F))
        return 0;  // overlong, a surrogate, past U+10FFFF
    return n;
}

// The string starting at s[i] (a '"'): the index of its closing quote, or npos when it is not
// a valid JSON string (a control character, a bad escape or surrogate, bad UTF-8), as
// nlohmann's lexer would refuse it.
std::size_t string_end(std::string_view s, std::size_t i) {
    for (++i; i < s.size();) {
        const char c = s[i];
        if (c == '"') return i;
        if (static_cast<unsigned char>(c) < 0x20) return std::string_view::npos;
        if (c != '\\') {
            const std::size_t n = utf8_length(s, i);
            if (n == 0) return std::string_view::npos;
            i += n;
            continue;
        }
        if (i + 1 >= s.size()) return std::string_view::npos;
        const char e = s[i + 1];
        if (e == 'u') {
            const long u = hex4(s, i + 1);
            if (u < 0 || (u >= 0xDC00 && u <= 0xDFFF)) return std::string_view::npos;
            i += 6;
            if (u >= 0xD800 && u <= 0xDBFF) {  // a high surrogate: a low one must follow
                const long lo = i + 1 < s.size() && s[i] == '\\' && s[i + 1] == 'u' ? hex4(s, i + 1) : -1;
                if (lo < 0xDC00 || lo > 0xDFFF) return std::string_view::npos;
                i += 6;
            }
            continue;
        }
        if (std::string_view("\"\\/bfnrt").find(e) == std::string_view::npos) return std::string_view::npos;
        i += 2;
    }
    return std::string_view::npos;
}

// The value starting at s[i]: the index just past it (its structure is nlohmann's to check).
std::size_t value_end(std::string_view s, std::size_t i) {
    if (i >= s.size()) return std::string_view::npos;
    if (s[i] == '"') {
        const std::size_t e = string_end(s, i);
        return e == std::string_view::npos ? e : e + 1;
    }
    if (s[i] == '{' || s[i] == '[') {
        std::size_t depth = 0;
        while (i < s.size()) {
            const char c = s[i];
            if (c == '"') {
                i = string_end(s, i);
                if (i == std::string_view::npos) return i;
            } else if (c == '{' || c == '[') {
                ++depth;
            } else if (c == '}' || c == ']') {
                if (--depth == 0) return i + 1;
            }
            ++i;
        }
        return std::string_view::npos;
    }
    while (i < s.size() && std::string_view(",}] \t\r\n").find(s[i]) == std::string_view::npos) ++i;
    return i;
}

// The span [begin, end) of the escaped text of the top-level "csv" string of an object
// body; false for anything else (the whole body is then parsed, with nlohmann's messages).
bool find_csv(std::string_view s, std::size_t& begin, std::size_t& end) {
    std::size_t i = skip_ws(s, 0);
    if (i >= s.size() || s[i] != '{') return false;
    bool found = false;
    i = skip_ws(s, i + 1);
    if (i < s.size() && s[i] == '}') return false;
    for (;;) {
        if (i >= s.size() || s[i] != '"') return false;
        const std::size_t key_end = string_end(s, i);
        if (key_end == std::string_view::npos) return false;
        const bool is_csv = s.substr(i + 1, key_end - i - 1) == "csv";
        i = skip_ws(s, key_end + 1);
        if (i >= s.size() || s[i] != ':') return false;
        i = skip_ws(s, i + 1);
        const std::size_t after = value_end(s, i);
        if (after == std::string_view::npos) return false;
        if (is_csv) {
            if (found || s[i] != '"') return false;
            found = true;
            begin = i + 1;
            end = after - 1;
        }
        i = skip_ws(s, after);
        if (i < s.size() && s[i] == ',') {
            i = skip_ws(s, i + 1);
            continue;
        }
        if (i < s.size() && s[i] == '}') return found && skip_ws(s, i + 1) == s.size();
        return false;
    }
}

// The lines of a JSON string's escaped text, unescaped as they are read (find_csv checked it).
class JsonStringLines : public CsvLines {
public:
    explicit JsonStringLines(std::string_view escaped) : s_(escaped) {}
    bool next(std::string& line) override {
        line.clear();
        if (pos_ >= s_.size()) return false;
        while (pos_ < s_.size()) {
            const std::size_t b = std::min(s_.find('\\', pos_), s_.size());
            line.append(s_.data() + pos_, b - pos_);
            pos_ = b;
            if (pos_ >= s_.size()) break;
            const char e = s_[pos_ + 1];
            pos_ += 2;
            switch (e) {
                case 'n': return true;
                case 'r': line += '\r'; break;
                case 't': line += '\t'; break;
                case 'b': line += '\b'; break;
                case 'f': line += '\f'; break;
                case 'u': {
                    long cp = hex4(s_, pos_ - 1);
                    pos_ += 4;
                    if (cp >= 0xD800 && cp <= 0xDBFF) {
                        cp = 0x10000 + ((cp - 0xD800) << 10) + (hex4(s_, pos_ + 1) - 0xDC00);
                        pos_ += 6;
                    }
                    if (cp == '\n') return true;
                    append_utf8(line, cp);
                    break;
                }
                default: line += e;  // " \ /
            }
        }
        return true;
    }

private:
    static void append_utf8(std::string& out, long cp) {
        if (cp < 0x80) {
            out += static_cast<char>(cp);
        } else if (cp < 0x800) {
            out += static_cast<char>(0xC0 | (cp >> 6));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else if (cp < 0x10000) {
            out += static_cast<char>(0xE0 | (cp >> 12));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else {
            out += static_cast<char>(0xF0 | (cp >> 18));
            out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        }
    }

    std::string_view s_;
    std::size_t pos_ = 0;
};

// ---- the request's fields -----------------------------------------------------------------

struct ImportFields {
    std::unique_ptr<core::Plant> plant;
    std::string name, file;
    ColumnMapping mapping;
};

ImportFields read_fields(const json& request) {
    require_object(request, "body");
    reject_unknown_keys(request, {"plant", "parameter_set", "params", "name", "file", "csv", "columns", "units"}, "");
    ImportFields f;
    f.plant = plant_from_json(request);
    const core::Plant& plant = *f.plant;
    f.name = string_in(request, "name", "", "name");
    f.file = string_in(request, "file", "import.csv", "file");
    if (!request.contains("csv") || !request["csv"].is_string())
        throw RequestError("csv", "csv must be the file's text (a header row, then numeric rows)", "value");
    f.mapping = column_mapping_from_json(request, plant, false);
    // Only measured channels can be stored as measurements.
    const auto measured = plant.measured_states();
    const auto names = plant.state_names();
    for (const auto& [s, col] : f.mapping.outputs)
        if (std::find(measured.begin(), measured.end(), s) == measured.end()) {
            std::string list;
            for (Eigen::Index m : measured) list += (list.empty() ? "" : ", ") + names[static_cast<std::size_t>(m)];
            throw RequestError("columns.outputs." + names[static_cast<std::size_t>(s)],
                               names[static_cast<std::size_t>(s)] + " is not a measured channel of " + plant.id() +
                                   " (" + list + "): an imported run stores measurements only",
                               "value");
        }
    return f;
}

// ---- the rows ------------------------------------------------------------------------------

// Where each mapped column goes in the stored row.
struct RowPlan {
    ResolvedColumns cols;
    std::vector<std::size_t> output_col;  // layout column of each output
    std::size_t input_col = 0;
};

RowPlan plan_rows(const core::Plant& plant, const core::SampleLayout& layout, const CsvReader& reader,
                  const ImportFields& f) {
    RowPlan p{resolve_columns(plant, reader.names(), f.file, f.mapping, false), {}, layout.input_col(0)};
    const auto measured = plant.measured_states();
    for (Eigen::Index s : p.cols.states)
        p.output_col.push_back(
            layout.measurement_col(std::find(measured.begin(), measured.end(), s) - measured.begin()));
    return p;
}

// A mapped cell in SI: "nan" is an unknown value (what the CSV writer writes for one), +-inf an
// error, and so is a value the unit makes infinite (to_si).
double mapped_value(const CsvReader& r, const ResolvedColumn& c, bool nan_allowed) {
    const double v = r.value(static_cast<std::size_t>(c.index));
    if (!std::isfinite(v) && !(nan_allowed && std::isnan(v))) {
        const std::string& name = r.names()[static_cast<std::size_t>(c.index)];
        throw RequestError("csv",
                           r.where() + ", column " + quote_cell(name) + ": not finite " +
                               quote_cell(r.text(static_cast<std::size_t>(c.index))) +
                               (nan_allowed ? "; a measured value is a finite number or nan (unknown)"
                                            : "; every time must be a finite number"),
                           "non_finite");
    }
    return to_si(c, v, r.row(), r.line(), r.text(static_cast<std::size_t>(c.index)));
}

// The file's own errors (its layout, a bad cell) are the field "csv"'s.
template <class F>
auto csv_field(F&& f) {
    try {
        return f();
    } catch (const RequestError& e) {
        if (e.field() == "csv") throw;
        throw RequestError("csv", e.what(), e.kind());
    }
}

// Reads every data row into out.chunks, checking the row cap and reserving each chunk first;
// the columns it read.
ResolvedColumns read_rows(CsvLines& lines, const ImportFields& f, const ImportLimits& limits, PreparedImport& out) {
    CsvReader reader = csv_field([&] { return CsvReader(lines, f.file, true); });
    const RowPlan p = plan_rows(*f.plant, out.layout, reader, f);
    // A hardware run's export marks its rows held or measured: the import keeps the marks.
    if (p.cols.held.index >= 0) out.layout = out.layout.with_held();
    const std::size_t w = out.layout.width();
    const std::size_t chunk_values = static_cast<std::size_t>(kImportChunkRows) * w;
    double t_before = -std::numeric_limits<double>::infinity();
    std::string t_before_text;
    while (csv_field([&] { return reader.next_row(); })) {
        const std::int64_t k = reader.row();
        if (k > limits.max_rows)
            throw RequestError("csv",
                               f.file + " has more than " + std::to_string(limits.max_rows) + " rows (" +
                                   reader.where() + " is row " + std::to_string(k) + "); a run keeps at most " +
                                   std::to_string(limits.max_rows) + " (limit max_samples_per_run)",
                               "too_large");
        if ((k - 1) % kImportChunkRows == 0) {
            if (limits.reserve) limits.reserve(chunk_values * sizeof(double));
            out.chunks.emplace_back();
            out.chunks.back().reserve(chunk_values);
        }
        std::vector<double>& chunk = out.chunks.back();
        chunk.resize(chunk.size() + w, kNaN);
        double* row = chunk.data() + chunk.size() - w;
        const double t = mapped_value(reader, p.cols.t, false);
        if (!(t > t_before))
            throw time_not_increasing(f.file, p.cols.t.column, k, reader.line(),
                                      reader.text(static_cast<std::size_t>(p.cols.t.index)), t_before_text);
        t_before = t;
        t_before_text = reader.text(static_cast<std::size_t>(p.cols.t.index));
        row[core::SampleLayout::time_col()] = t;
        if (p.cols.input.index >= 0) row[p.input_col] = mapped_value(reader, p.cols.input, true);
        for (std::size_t j = 0; j < p.cols.outputs.size(); ++j)
            row[p.output_col[j]] = mapped_value(reader, p.cols.outputs[j], true);
        row[out.layout.mode_col()] = 0.0;
        if (p.cols.held.index >= 0) {
            const auto j = static_cast<std::size_t>(p.cols.held.index);
            row[out.layout.held_col()] =
                held_value(reader.value(j), reader.text(j), reader.where() + " (data row " + std::to_string(k) + ")")
                    ? 1.0
                    : 0.0;
        }
    }
    out.row_count = reader.row();
    if (out.row_count < 1) throw RequestError("csv", f.file + " has a header and no data rows", "value");
    return p.cols;
}

// Column `col` of the stored rows.
Eigen::VectorXd stored_column(const PreparedImport& run, std::size_t col) {
    Eigen::VectorXd v(run.row_count);
    const std::size_t w = run.layout.width();
    Eigen::Index k = 0;
    for (const auto& chunk : run.chunks)
        for (std::size_t i = col; i < chunk.size(); i += w) v(k++) = chunk[i];
    return v;
}

// Metrics on what was measured, when the balanced signal is; the signals are reserved first.
json import_metrics(const PreparedImport& run, const ImportLimits& limits) {
    const core::Plant& plant = *run.plant;
    const auto names = plant.state_names();
    const auto measured = plant.measured_states();
    const bool has_u = run.spec.at("columns").contains("input");
    const json& outputs = run.spec.at("columns").at("outputs");
    const bool balanced = plant.balanced_signal() == "u" ? has_u : outputs.contains(plant.balanced_signal());
    if (!balanced || run.row_count < 2) return nullptr;
    if (limits.reserve)
        limits.reserve(static_cast<std::size_t>(run.row_count) * sizeof(double) *
                       (2 + outputs.size() + (has_u ? 1 : 0)));
    std::map<std::string, Eigen::VectorXd> signals;
    for (std::size_t i = 0; i < measured.size(); ++i) {
        const std::string& name = names[static_cast<std::size_t>(measured[i])];
        if (outputs.contains(name))
            signals[name] = stored_column(run, run.layout.measurement_col(static_cast<Eigen::Index>(i)));
    }
    if (has_u) signals["u"] = stored_column(run, run.layout.input_col(0));
    try {
        return run_metrics_json(stored_column(run, core::SampleLayout::time_col()), signals, plant.balanced_signal());
    } catch (const std::exception& e) {
        return {{"error", std::string("no metrics: ") + e.what()}};
    }
}

// The spec the store keeps: where the run came from and how it was read, not its text.
json import_spec(const json& request, const ImportFields& f, const ResolvedColumns& cols, std::int64_t rows) {
    const auto names = f.plant->state_names();
    json columns = {{"t", f.mapping.t}, {"outputs", json::object()}};
    for (const auto& [s, col] : f.mapping.outputs)
        columns["outputs"][names[static_cast<std::size_t>(s)]] = col.empty() ? json(nullptr) : json(col);
    if (cols.input.index >= 0) columns["input"] = f.mapping.input;
    json spec = {{"source", "imported"}, {"plant", f.plant->id()},   {"file", f.file},
                 {"columns", columns},   {"units", f.mapping.units}, {"rows", rows}};
    for (const char* k : {"parameter_set", "params"})
        if (request.contains(k)) spec[k] = request[k];
    return spec;
}

PreparedImport prepare(const json& request, CsvLines& lines, const ImportLimits& limits) {
    ImportFields f = read_fields(request);
    PreparedImport out;
    out.layout = plant_layout(*f.plant);
    out.name = f.name;
    const ResolvedColumns cols = read_rows(lines, f, limits, out);
    out.spec = import_spec(request, f, cols, out.row_count);
    out.plant = std::move(f.plant);
    out.metrics = import_metrics(out, limits);
    return out;
}

}  // namespace

core::SampleLayout plant_layout(const core::Plant& plant) {
    const auto names = plant.state_names();
    const auto units = plant.state_units();
    std::vector<core::Channel> states, measured, inputs;
    for (std::size_t i = 0; i < names.size(); ++i) states.push_back({names[i], units[i]});
    for (Eigen::Index s : plant.measured_states())
        measured.push_back({names[static_cast<std::size_t>(s)], units[static_cast<std::size_t>(s)]});
    for (Eigen::Index j = 0; j < plant.m(); ++j)
        inputs.push_back({plant.m() == 1 ? "u" : "u_" + std::to_string(j), "V"});
    return core::SampleLayout(std::move(states), std::move(inputs), std::move(measured));
}

ImportBody parse_import_body(const std::string& body, std::size_t max_depth) {
    ImportBody out;
    std::size_t begin = 0, end = 0;
    if (!find_csv(body, begin, end)) {
        out.request = parse_request_json(body, max_depth);
        return out;
    }
    // The rest of the body is small: the request without the file's text ("csv": "").
    std::string rest;
    rest.reserve(body.size() - (end - begin));
    rest.append(body, 0, begin).append(body, end, std::string::npos);
    out.request = parse_request_json(rest, max_depth);
    out.csv = std::string_view(body).substr(begin, end - begin);
    out.csv_escaped = true;
    return out;
}

PreparedImport prepare_import(const ImportBody& body, const ImportLimits& limits) {
    return as_request_error([&] {
        if (!body.csv_escaped) return prepare_import(body.request, limits);
        JsonStringLines lines(body.csv);
        return prepare(body.request, lines, limits);
    });
}

PreparedImport prepare_import(const json& request, const ImportLimits& limits) {
    return as_request_error([&] {
        std::string_view text;
        if (request.is_object() && request.contains("csv") && request["csv"].is_string())
            text = request["csv"].get_ref<const std::string&>();
        TextLines lines(text);
        return prepare(request, lines, limits);
    });
}

}  // namespace fulcrum::requests
