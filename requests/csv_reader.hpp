#pragma once
// Reading recorded runs: CSV with a header row and numeric columns.
//
//   t,theta,u            the header: column names, optionally in double quotes ("theta",
//   0,0.35,1.2           with "" for a quote inside); the delimiter is the first of
//   0.001,0.349,1.19     ',' ';' or tab found in the header outside quotes (one column if none)
//
// Blank lines (also whitespace-only) are skipped, a UTF-8 byte order mark and CRLF line ends
// are accepted, spaces around cells are ignored. Every data cell must be a number in C syntax
// (the decimal separator is '.'), optionally in double quotes; read_csv takes finite numbers
// only, a CsvReader made with allow_non_finite also "nan" and "inf" (what
// core/runtime/csv_writer writes for an unknown value), for its caller to check the columns it uses.
//
// The file is read in one pass, line by line (CsvReader): only the current line is held.
// Errors are requests::RequestError with the file, the line and the column in the message
// ("run.csv: line 12, column 'theta': not a number 'abc'"), field "csv" for the file and its
// layout, or the column's name for a bad cell. A bad cell is quoted up to kCsvQuoteChars.
#include <cstddef>
#include <cstdint>
#include <istream>
#include <string>
#include <string_view>
#include <vector>

#include "requests/design.hpp"

namespace fulcrum::requests {

// Characters of a bad cell (or name) an error quotes; a longer one is cut, with "...".
inline constexpr std::size_t kCsvQuoteChars = 40;
// The longest line read (1 MiB): a longer one is refused after this many bytes of it, so a file
// that is no CSV (/dev/zero's one endless line) is not read whole.
inline constexpr std::size_t kMaxCsvLineBytes = std::size_t{1} << 20;

// A file's lines, read once: a stream, a string, or the JSON-escaped text of a request's
// "csv" string (requests/import_request.cpp).
class CsvLines {
public:
    virtual ~CsvLines() = default;
    // The next line, without its '\n', into `line`; false at the end of the text.
    virtual bool next(std::string& line) = 0;
};

// The lines of a stream (std::getline); a read error is a RequestError("csv", ..., "input").
// A line past kMaxCsvLineBytes is a RequestError("csv", "<source>: line N is longer than ...").
class StreamLines : public CsvLines {
public:
    explicit StreamLines(std::istream& in, std::string source = "the file") : in_(in), source_(std::move(source)) {}
    bool next(std::string& line) override;

private:
    std::istream& in_;
    std::string source_;
    std::vector<char> buf_;  // kMaxCsvLineBytes + 1: istream::getline stores the terminating NUL
    std::size_t lines_ = 0;
};

// The lines of a text held elsewhere (not copied; it must outlive the reader).
class TextLines : public CsvLines {
public:
    explicit TextLines(std::string_view text) : text_(text) {}
    bool next(std::string& line) override;

private:
    std::string_view text_;
    std::size_t pos_ = 0;
};

// Index of the column called `name` in `names`, or else of `name` in `unit` as
// core/runtime/csv_writer's header names it ("theta" in "rad" is "theta_rad", "x_c_dot" in
// "m/s" "x_c_dot_m_per_s"): a file Fulcrum exported is read by its bare names, in the unit
// they are read in, and a "theta_deg" is never taken for radians. -1 when there is none.
int find_column(const std::vector<std::string>& names, const std::string& name, const std::string& unit = "");
// "t, theta, u" for messages: at most 20 names, each cut to kCsvQuoteChars characters ("...").
std::string names_list(const std::vector<std::string>& names);
// 'text' for messages, cut to kCsvQuoteChars characters ("...") at a UTF-8 character boundary.
std::string quote_cell(std::string_view text);

// A CSV read row by row. The constructor reads up to the header (throws RequestError "csv" for
// an empty file or a bad header); next_row() reads and parses the next data row.
class CsvReader {
public:
    // `source` names the file in messages (a path, "stdin", the import's "file").
    CsvReader(CsvLines& lines, std::string source, bool allow_non_finite = false);

    const std::vector<std::string>& names() const { return names_; }
    // Reads the next data row: false at the end of the file. Throws RequestError naming the
    // line (field "csv" for its layout, the column's name for a bad cell).
    bool next_row();
    // Of the row just read: column j's number (NaN or +-inf only with allow_non_finite) and its text.
    double value(std::size_t j) const { return values_[j]; }
    const double* values() const { return values_.data(); }
    std::string_view text(std::size_t j) const { return {line_.data() + cells_[j].first, cells_[j].second}; }
    std::int64_t row() const { return row_; }      // data rows read so far: the current one's number (1-based)
    std::size_t line() const { return line_no_; }  // its line in the file (1-based)
    // "run.csv: line 12" (the current line).
    std::string where() const;
    const std::string& source() const { return source_; }

private:
    bool next_line();    // the next non-blank line into line_; false at the end
    void split_cells();  // cells_ of line_ (quotes stripped); throws a message without the location
    void parse_cells();

    CsvLines& lines_;
    std::string source_;
    bool allow_non_finite_ = false;
    char delim_ = ',';
    std::vector<std::string> names_;
    std::string line_;
    std::vector<std::pair<std::size_t, std::size_t>> cells_;  // (offset, length) in line_
    std::vector<double> values_;
    std::size_t line_no_ = 0;
    std::int64_t row_ = 0;
};

struct CsvTable {
    std::vector<std::string> names;            // header order
    std::vector<std::vector<double>> columns;  // columns[j][i]: row i of column names[j]

    std::size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
    // Index of the column called `name`, or -1.
    int find(const std::string& name) const { return find_column(names, name); }
    // The same, or else the column of `name` in `unit` (find_column).
    int find(const std::string& name, const std::string& unit) const { return find_column(names, name, unit); }
    // "t, theta, u" for messages.
    std::string names_list() const { return requests::names_list(names); }
};

// Reads the file at `path`, a regular file. RequestError("csv", "cannot open ...", "input")
// when it cannot be read, ("... is not a regular file ...") for /dev/zero, a FIFO, a folder.
CsvTable read_csv(const std::string& path);
// Reads from a stream; `source` names it in messages (a path, or "stdin").
CsvTable read_csv(std::istream& in, const std::string& source);

}  // namespace fulcrum::requests
