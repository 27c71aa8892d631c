#include "requests/csv_reader.hpp"

#include "core/runtime/csv_writer.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

namespace fulcrum::requests {

namespace {

bool is_blank(const std::string& s) { return s.find_first_not_of(" \t\r\n\f\v") == std::string::npos; }

std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r\n\f\v");
    if (b == std::string::npos) return "";
    const auto e = s.find_last_not_of(" \t\r\n\f\v");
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

struct Cell {
    std::string text;
    bool quoted = false;
};

// Splits one line into cells; a cell may be "quoted" with "" for a quote. Throws a message
// (without the location, added by the caller) on an unterminated quote or text after one.
std::vector<Cell> split(const std::string& line, char delim) {
    std::vector<Cell> cells;
    std::size_t i = 0;
    const std::size_t n = line.size();
    while (true) {
        Cell cell;
        while (i < n && (line[i] == ' ' || (line[i] == '\t' && delim != '\t'))) ++i;
        if (i < n && line[i] == '"') {
            cell.quoted = true;
            ++i;
            bool closed = false;
            while (i < n) {
                if (line[i] == '"') {
                    if (i + 1 < n && line[i + 1] == '"') {
                        cell.text += '"';
                        i += 2;
                        continue;
                    }
                    ++i;
                    closed = true;
                    break;
                }
                cell.text += line[i++];
            }
            if (!closed) throw std::string("unterminated quote");
            while (i < n && line[i] != delim) {
                if (!std::isspace(static_cast<unsigned char>(line[i])))
                    throw std::string("unexpected text after a closing quote");
                ++i;
            }
        } else {
            const std::size_t start = i;
            while (i < n && line[i] != delim) ++i;
            cell.text = trim(line.substr(start, i - start));
        }
        cells.push_back(std::move(cell));
        if (i >= n) break;
        ++i;  // the delimiter
    }
    return cells;
}

// A cell or a column name in a message: at most kQuotedChars bytes of it (cut at a UTF-8
// character's start) and "..." after a longer one, so an error never echoes a file's content
// (a line of /etc/passwd, a megabyte of a cell).
constexpr std::size_t kQuotedChars = 40;
std::string shorten(const std::string& s) {
    if (s.size() <= kQuotedChars) return s;
    std::size_t cut = kQuotedChars;
    while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;
    return s.substr(0, cut) + "...";
}
std::string quote(const std::string& s) { return "'" + shorten(s) + "'"; }

// std::getline with a cap: false at the end of the input; RequestError("csv") once line
// `line_no` passes kMaxCsvLineBytes, having read no more of it than that. `buf` holds
// kMaxCsvLineBytes + 1 chars (istream::getline's fast path, which stores the terminating NUL).
bool read_line(std::istream& in, std::vector<char>& buf, std::string& line, const std::string& source,
               std::size_t line_no) {
    in.getline(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    if (in.fail() && !in.bad()) {
        if (got == 0) return false;  // the end (an empty line counts its '\n')
        throw RequestError("csv",
                           source + ": line " + std::to_string(line_no) + " is longer than " +
                               std::to_string(kMaxCsvLineBytes) + " bytes; is this a CSV file?",
                           "input");
    }
    if (in.bad()) return false;                         // read_csv reports it
    line.assign(buf.data(), in.eof() ? got : got - 1);  // without the '\n' getline took
    return true;
}

}  // namespace

int CsvTable::find(const std::string& name) const {
    for (std::size_t j = 0; j < names.size(); ++j)
        if (names[j] == name) return static_cast<int>(j);
    return -1;
}

int CsvTable::find(const std::string& name, const std::string& unit) const {
    const int exact = find(name);
    return exact >= 0 || unit.empty() ? exact : find(core::csv_column_name(name, unit));
}

std::string CsvTable::names_list() const {
    constexpr std::size_t kListed = 20;  // a message names at most this many columns
    std::string s;
    for (std::size_t j = 0; j < names.size() && j < kListed; ++j) s += (j ? ", " : "") + shorten(names[j]);
    if (names.size() > kListed) s += ", ... (" + std::to_string(names.size()) + " columns)";
    return s;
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
    CsvTable table;
    std::string line;
    std::size_t line_no = 0;
    char delim = ',';
    bool have_header = false;
    auto where = [&](std::size_t ln) { return source + ": line " + std::to_string(ln); };

    std::vector<char> buf(kMaxCsvLineBytes + 1);
    while (read_line(in, buf, line, source, line_no + 1)) {
        ++line_no;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);
        if (is_blank(line)) continue;

        if (!have_header) {
            delim = detect_delimiter(line);
            std::vector<Cell> cells;
            try {
                cells = split(line, delim);
            } catch (const std::string& why) {
                throw RequestError("csv", where(line_no) + " (header): " + why, "input");
            }
            std::set<std::string> seen;
            for (std::size_t j = 0; j < cells.size(); ++j) {
                const std::string name = cells[j].quoted ? cells[j].text : trim(cells[j].text);
                if (name.empty())
                    throw RequestError("csv", where(line_no) + " (header): column " + std::to_string(j + 1) +
                                                  " has no name",
                                       "input");
                if (!seen.insert(name).second)
                    throw RequestError("csv", where(line_no) + " (header): column name " + quote(name) +
                                                  " appears twice",
                                       "input");
                table.names.push_back(name);
            }
            table.columns.assign(table.names.size(), {});
            have_header = true;
            continue;
        }

        std::vector<Cell> cells;
        try {
            cells = split(line, delim);
        } catch (const std::string& why) {
            throw RequestError("csv", where(line_no) + ": " + why, "input");
        }
        if (cells.size() != table.names.size())
            throw RequestError("csv", where(line_no) + ": " + std::to_string(cells.size()) + " field(s) but the header has " +
                                          std::to_string(table.names.size()) + " column(s) (" + table.names_list() + ")",
                               "input");
        for (std::size_t j = 0; j < cells.size(); ++j) {
            const std::string& name = table.names[j];
            const std::string text = trim(cells[j].text);
            const std::string at = where(line_no) + ", column " + quote(name) + ": ";
            if (text.empty()) throw RequestError(name, at + "empty cell; every cell must be a number", "value");
            const char* b = text.data();
            const char* e = b + text.size();
            if (*b == '+' && e - b > 1) ++b;
            double v = 0.0;
            const auto res = std::from_chars(b, e, v);
            if (res.ec == std::errc::result_out_of_range)
                throw RequestError(name, at + "number out of range " + quote(text), "non_finite");
            if (res.ec != std::errc() || res.ptr != e)
                throw RequestError(name, at + "not a number " + quote(text), "value");
            if (!std::isfinite(v))
                throw RequestError(name, at + "not finite " + quote(text) + "; every number must be finite",
                                   "non_finite");
            table.columns[j].push_back(v);
        }
    }
    if (in.bad()) throw RequestError("csv", source + ": read error after line " + std::to_string(line_no), "input");
    if (!have_header) throw RequestError("csv", source + ": the file is empty; a header row is needed", "input");
    return table;
}

}  // namespace fulcrum::requests
