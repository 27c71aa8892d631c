#include "requests/csv_reader.hpp"

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

#include "core/runtime/csv_writer.hpp"

#include <sys/stat.h>

namespace fulcrum::requests {

namespace {

constexpr const char* kSpace = " \t\r\n\f\v";

bool is_blank(std::string_view s) { return s.find_first_not_of(kSpace) == std::string_view::npos; }

std::string_view trim(std::string_view s) {
    const auto b = s.find_first_not_of(kSpace);
    if (b == std::string_view::npos) return {};
    const auto e = s.find_last_not_of(kSpace);
    return s.substr(b, e - b + 1);
}

// The first of , ; tab outside double quotes, or ',' when there is none (one column).
char detect_delimiter(const std::string& header) {
    bool quoted = false;
    for (char c : header) {
        if (c == '"') quoted = !quoted;
        else if (!quoted && (c == ',' || c == ';' || c == '\t')) return c;
    }
    return ',';
}

}  // namespace

bool StreamLines::next(std::string& line) {
    // istream::getline with a cap instead of std::getline, which would read /dev/zero's one
    // line until memory ran out: fail without bad is the end of the input (nothing read) or a
    // line past the cap (the buffer filled with no '\n').
    buf_.resize(kMaxCsvLineBytes + 1);
    in_.getline(buf_.data(), static_cast<std::streamsize>(buf_.size()));
    const auto got = static_cast<std::size_t>(in_.gcount());
    if (in_.bad()) throw RequestError("csv", "the file could not be read to its end (a read error)", "input");
    if (in_.fail()) {
        if (got == 0) return false;
        throw RequestError("csv",
                           source_ + ": line " + std::to_string(lines_ + 1) + " is longer than " +
                               std::to_string(kMaxCsvLineBytes) + " bytes; is this a CSV file?",
                           "input");
    }
    ++lines_;
    line.assign(buf_.data(), in_.eof() ? got : got - 1);  // without the '\n' getline took
    return true;
}

bool TextLines::next(std::string& line) {
    if (pos_ >= text_.size()) return false;
    const std::size_t end = text_.find('\n', pos_);
    const std::size_t stop = end == std::string_view::npos ? text_.size() : end;
    line.assign(text_.data() + pos_, stop - pos_);
    pos_ = end == std::string_view::npos ? text_.size() : end + 1;
    return true;
}

int find_column(const std::vector<std::string>& names, const std::string& name, const std::string& unit) {
    for (std::size_t j = 0; j < names.size(); ++j)
        if (names[j] == name) return static_cast<int>(j);
    if (unit.empty()) return -1;
    const std::string with_unit = core::csv_column_name(name, unit);
    for (std::size_t j = 0; j < names.size(); ++j)
        if (names[j] == with_unit) return static_cast<int>(j);
    return -1;
}

namespace {
// At most kCsvQuoteChars bytes of `text`, cut at a UTF-8 character's start (back over the
// continuation bytes 10xxxxxx), with "..." after a longer one: an error never echoes a file's
// content (a line of /etc/passwd, a megabyte of a cell).
std::string shortened(std::string_view text) {
    if (text.size() <= kCsvQuoteChars) return std::string(text);
    std::size_t cut = kCsvQuoteChars;
    while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
    return std::string(text.substr(0, cut)) + "...";
}
}  // namespace

std::string names_list(const std::vector<std::string>& names) {
    constexpr std::size_t kListed = 20;  // a message names at most this many columns
    std::string s;
    for (std::size_t j = 0; j < names.size() && j < kListed; ++j) s += (j ? ", " : "") + shortened(names[j]);
    if (names.size() > kListed) s += ", ... (" + std::to_string(names.size()) + " columns)";
    return s;
}

std::string quote_cell(std::string_view text) { return "'" + shortened(text) + "'"; }

CsvReader::CsvReader(CsvLines& lines, std::string source, bool allow_non_finite)
    : lines_(lines), source_(std::move(source)), allow_non_finite_(allow_non_finite) {
    if (!next_line()) throw RequestError("csv", source_ + ": the file is empty; a header row is needed", "input");
    delim_ = detect_delimiter(line_);
    try {
        split_cells();
    } catch (const std::string& why) {
        throw RequestError("csv", where() + " (header): " + why, "input");
    }
    std::set<std::string> seen;
    for (std::size_t j = 0; j < cells_.size(); ++j) {
        // A quoted name keeps its spaces; "" inside it is one quote.
        std::string name;
        const std::string_view raw = text(j);
        for (std::size_t i = 0; i < raw.size(); ++i) {
            name += raw[i];
            if (raw[i] == '"' && i + 1 < raw.size() && raw[i + 1] == '"') ++i;
        }
        if (name.empty())
            throw RequestError("csv", where() + " (header): column " + std::to_string(j + 1) + " has no name", "input");
        if (!seen.insert(name).second)
            throw RequestError("csv", where() + " (header): column name " + quote_cell(name) + " appears twice",
                               "input");
        names_.push_back(std::move(name));
    }
    values_.assign(names_.size(), 0.0);
}

std::string CsvReader::where() const { return source_ + ": line " + std::to_string(line_no_); }

bool CsvReader::next_line() {
    while (lines_.next(line_)) {
        ++line_no_;
        if (!line_.empty() && line_.back() == '\r') line_.pop_back();
        if (line_no_ == 1 && line_.rfind("\xEF\xBB\xBF", 0) == 0) line_.erase(0, 3);
        if (!is_blank(line_)) return true;
    }
    return false;
}

// Cells of line_ as (offset, length): a "quoted" cell without its quotes ("" inside kept as
// is), an unquoted one without the spaces around it. Throws a message (without the location,
// added by the caller) on an unterminated quote or text after one.
void CsvReader::split_cells() {
    cells_.clear();
    const std::string& line = line_;
    const std::size_t n = line.size();
    std::size_t i = 0;
    while (true) {
        while (i < n && (line[i] == ' ' || (line[i] == '\t' && delim_ != '\t'))) ++i;
        if (i < n && line[i] == '"') {
            const std::size_t start = ++i;
            bool closed = false;
            while (i < n) {
                if (line[i] == '"') {
                    if (i + 1 < n && line[i + 1] == '"') {
                        i += 2;
                        continue;
                    }
                    closed = true;
                    break;
                }
                ++i;
            }
            if (!closed) throw std::string("unterminated quote");
            cells_.emplace_back(start, i - start);
            ++i;  // the closing quote
            while (i < n && line[i] != delim_) {
                if (!std::isspace(static_cast<unsigned char>(line[i])))
                    throw std::string("unexpected text after a closing quote");
                ++i;
            }
        } else {
            const std::size_t start = i;
            while (i < n && line[i] != delim_) ++i;
            const std::string_view cell = trim(std::string_view(line).substr(start, i - start));
            cells_.emplace_back(cell.empty() ? start : static_cast<std::size_t>(cell.data() - line.data()),
                                cell.size());
        }
        if (i >= n) break;
        ++i;  // the delimiter
    }
}

bool CsvReader::next_row() {
    if (!next_line()) return false;
    try {
        split_cells();
    } catch (const std::string& why) {
        throw RequestError("csv", where() + ": " + why, "input");
    }
    if (cells_.size() != names_.size())
        throw RequestError("csv",
                           where() + ": " + std::to_string(cells_.size()) + " field(s) but the header has " +
                               std::to_string(names_.size()) + " column(s) (" + names_list(names_) + ")",
                           "input");
    ++row_;
    parse_cells();
    return true;
}

void CsvReader::parse_cells() {
    for (std::size_t j = 0; j < cells_.size(); ++j) {
        const std::string_view cell = trim(text(j));
        const std::string& name = names_[j];
        const auto at = [&] { return where() + ", column " + quote_cell(name) + ": "; };
        if (cell.empty()) throw RequestError(name, at() + "empty cell; every cell must be a number", "value");
        const char* b = cell.data();
        const char* e = b + cell.size();
        if (*b == '+' && e - b > 1) ++b;
        double v = 0.0;
        const auto res = std::from_chars(b, e, v);
        if (res.ec == std::errc::result_out_of_range)
            throw RequestError(name, at() + "number out of range " + quote_cell(cell), "non_finite");
        if (res.ec != std::errc() || res.ptr != e)
            throw RequestError(name, at() + "not a number " + quote_cell(cell), "value");
        if (!allow_non_finite_ && !std::isfinite(v))
            throw RequestError(name, at() + "not finite " + quote_cell(cell) + "; every number must be finite",
                               "non_finite");
        values_[j] = v;
    }
}

CsvTable read_csv(const std::string& path) {
    // A regular file only: /dev/zero, a FIFO or a directory would be read forever, wait for a
    // writer, or fail half-way. (Checked by name before the open; a file swapped in between
    // still meets the line cap.)
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
        throw RequestError("csv", "\"" + path + "\" is not a regular file; a CSV file is needed", "input");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw RequestError("csv", "cannot open CSV file \"" + path + "\": " + std::strerror(errno), "input");
    return read_csv(in, path);
}

CsvTable read_csv(std::istream& in, const std::string& source) {
    StreamLines lines(in, source);
    CsvReader reader(lines, source);
    CsvTable table;
    table.names = reader.names();
    table.columns.assign(table.names.size(), {});
    while (reader.next_row())
        for (std::size_t j = 0; j < table.names.size(); ++j) table.columns[j].push_back(reader.value(j));
    return table;
}

}  // namespace fulcrum::requests
