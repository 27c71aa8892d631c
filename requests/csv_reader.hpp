#pragma once
// Reading recorded runs: CSV with a header row and numeric columns.
//
//   t,theta,u            the header: column names, optionally in double quotes ("theta",
//   0,0.35,1.2           with "" for a quote inside); the delimiter is the first of
//   0.001,0.349,1.19     ',' ';' or tab found in the header outside quotes (one column if none)
//
// Blank lines (also whitespace-only) are skipped, a UTF-8 byte order mark and CRLF line ends
// are accepted, spaces around cells are ignored. Every data cell must be a finite number in
// C syntax (the decimal separator is '.'), optionally in double quotes.
//
// The file is streamed line by line: only the parsed numbers are kept.
// Errors are requests::RequestError with the file, the line and the column in the message
// ("run.csv: line 12, column 'theta': not a number 'abc'"), field "csv" for the file and its
// layout, or the column's name for a bad cell.
#include <cstddef>
#include <istream>
#include <string>
#include <vector>

#include "requests/design.hpp"

namespace fulcrum::requests {

struct CsvTable {
    std::vector<std::string> names;             // header order
    std::vector<std::vector<double>> columns;   // columns[j][i]: row i of column names[j]

    std::size_t rows() const { return columns.empty() ? 0 : columns.front().size(); }
    // Index of the column called `name`, or -1.
    int find(const std::string& name) const;
    // The same, or else the column of `name` in `unit` as core/runtime/csv_writer's header
    // names it ("theta" in "rad" is "theta_rad", "x_c_dot" in "m/s" "x_c_dot_m_per_s"): a
    // file Fulcrum exported is read by its bare names, in the unit they are read in, and a
    // "theta_deg" is never taken for radians.
    int find(const std::string& name, const std::string& unit) const;
    // "t, theta, u" for messages: at most 20 names, each cut to 40 characters ("...").
    std::string names_list() const;
};

// The longest line read (1 MiB): a longer one is refused after this many bytes of it, so a file
// that is no CSV (/dev/zero's one endless line) is not read whole. Messages quote at most 40
// characters of a cell or a column name.
constexpr std::size_t kMaxCsvLineBytes = std::size_t{1} << 20;

// Reads the file at `path`, a regular file. RequestError("csv", "cannot open ...", "input")
// when it cannot be read, ("... is not a regular file ...") for /dev/zero, a FIFO, a folder.
CsvTable read_csv(const std::string& path);
// Reads from a stream; `source` names it in messages (a path, or "stdin").
CsvTable read_csv(std::istream& in, const std::string& source);

}  // namespace fulcrum::requests
