#pragma once
// The one CSV format of a run's samples, written by `fulcrum simulate --csv`, the server's
// samples.csv stream and anything else that exports a run:
//   header   the layout's columns joined by ',' and a '\n', each as csv_column_name(): its
//            name and its unit, "t_s,x_c_m,theta_rad,x_c_dot_m_per_s,...,u_V,...,mode", so a
//            file read elsewhere (MATLAB's readtable, pandas) says its units (names valid as
//            MATLAB and Python identifiers: '/' is "_per_")
//   rows     one line a sample, '\n'-terminated: the time column with 6 decimals (1 us;
//            shortest form from 1e15 s on, where 6 decimals no longer fit a cell),
//            "mode" as an integer, every other column as the shortest decimal that reads back
//            to the same double (std::to_chars), "nan" for an unknown value (a real rig's
//            true state).
// The header and the rows of consecutive pieces concatenate to the whole file, so a stream
// may write a run piece by piece.
#include <cstddef>
#include <cstdint>
#include <ostream>
#include <string>

#include "core/runtime/recording.hpp"
#include "core/runtime/sample_layout.hpp"

namespace fulcrum::core {

// "theta" in "rad" -> "theta_rad", "x_c_dot" in "m/s" -> "x_c_dot_m_per_s", "mode" (no
// unit) -> "mode". requests/csv_reader finds a column by its bare name too.
std::string csv_column_name(const std::string& name, const std::string& unit);
void append_csv_header(std::string& out, const SampleLayout& layout);
// Appends `rows` rows of layout.width() doubles (row-major).
void append_csv_rows(std::string& out, const SampleLayout& layout, const double* data, std::int64_t rows);
// Header and every published row of the recording, to `out` in pieces of about 64 KiB.
void write_csv(const Recording& recording, std::ostream& out);

}  // namespace fulcrum::core
