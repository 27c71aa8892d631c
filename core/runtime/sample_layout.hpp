#pragma once
// The one layout of a recorded sample row, owned here and used by every reader and writer of
// samples: the loop (pack), the CSV writer, the run store's columns, crash recovery (unpack by
// role, never by position), the WebSocket frames (they carry columns()) and the browser (it
// reads the column meta from the API).
//
//   row = [ t | x_0 .. x_{n-1} | u_0 .. u_{m-1} | x_hat_0 .. x_hat_{n-1} | y_0 .. y_{p-1} | mode ]
//   t [s]; x: true states (NaN where the rig cannot know them: a real rig); u: applied input
//   [V]; x_hat: the controller's estimate; y: the measured channels; mode: the controller's mode
//   (0 balance, 1 swing-up, ...), stored as a double holding a whole number.
//
// Names: "t", the state names, the input names ("u" when the rig has one input, else
// "u_0".. "u_{m-1}"), "<state>_hat", "<channel>_meas", "mode". Units come with each column.
#include <Eigen/Dense>
#include <cstddef>
#include <string>
#include <vector>

namespace fulcrum::core {

enum class ColumnRole { time, state, input, estimate, measurement, mode };
const char* to_string(ColumnRole role);

// How a column is written as text (CSV, and nothing else): time with 6 decimals (1 us),
// mode as an integer, every other value as the shortest decimal that reads back to the
// same double.
enum class ColumnFormat { fixed_us, integer, shortest };

struct Column {
    std::string name;    // "theta", "theta_hat", "theta_meas", "u", "t", "mode"
    std::string unit;    // "rad", "V", "s", "" for mode
    ColumnRole role;
    Eigen::Index index;  // which state / input / channel; 0 for time and mode
    ColumnFormat format;
};

// A named channel of a rig (a measurement or a command), with its unit.
struct Channel {
    std::string name;  // "theta", "u"
    std::string unit;  // "rad", "V"
};

class SampleLayout {
public:
    SampleLayout() = default;
    SampleLayout(std::vector<Channel> states, std::vector<Channel> inputs, std::vector<Channel> measured);
    // The layout of stored column names (a run stored without its units): roles by the naming
    // rules above, units empty. std::invalid_argument when the names do not follow them.
    static SampleLayout from_names(const std::vector<std::string>& names);
    // The same with the stored units (one per name; a run stored with its layout), so its CSV
    // header says them. std::invalid_argument when the sizes differ.
    static SampleLayout from_names(const std::vector<std::string>& names, const std::vector<std::string>& units);

    const std::vector<Column>& columns() const { return columns_; }
    std::vector<std::string> names() const;
    std::size_t width() const { return columns_.size(); }
    Eigen::Index n() const { return n_; }
    Eigen::Index m() const { return m_; }
    Eigen::Index p() const { return p_; }

    // Offsets into a row.
    static constexpr std::size_t time_col() { return 0; }
    std::size_t state_col(Eigen::Index i) const { return 1 + static_cast<std::size_t>(i); }
    std::size_t input_col(Eigen::Index i) const { return 1 + static_cast<std::size_t>(n_ + i); }
    std::size_t estimate_col(Eigen::Index i) const { return 1 + static_cast<std::size_t>(n_ + m_ + i); }
    std::size_t measurement_col(Eigen::Index i) const { return 1 + static_cast<std::size_t>(2 * n_ + m_ + i); }
    std::size_t mode_col() const { return columns_.size() - 1; }
    // Index of the column called `name`, or -1.
    long find(const std::string& name) const;

    // Writes one sample into row[0 .. width()); x may be null (a real rig): NaN states.
    void pack(double t, const Eigen::VectorXd* x, const Eigen::VectorXd& u, const Eigen::VectorXd& x_hat,
              const Eigen::VectorXd& y, int mode, double* row) const;

    // True when `names` (a stored run's columns) are exactly this layout's names.
    bool matches(const std::vector<std::string>& names) const;

private:
    std::vector<Column> columns_;
    Eigen::Index n_ = 0, m_ = 0, p_ = 0;
};

}  // namespace fulcrum::core
