#pragma once
// The one layout of a recorded sample row, owned here and used by every reader and writer of
// samples: the loop (pack), the CSV writer, the run store's columns, crash recovery (unpack by
// role, never by position), the WebSocket frames (they carry columns()) and the browser (it
// reads the column meta from the API).
//
//   row = [ t | x_0 .. x_{n-1} | u_0 .. u_{m-1} | x_hat_0 .. x_hat_{n-1} | y_0 .. y_{p-1} | mode [| held] ]
//   t [s]; x: true states (NaN where the rig cannot know them: a real rig); u: applied input
//   [V]; x_hat: the controller's estimate; y: the measured channels; mode: the controller's mode
//   (0 balance, 1 swing-up, ...), stored as a double holding a whole number; held (a hardware
//   rig's runs only, with_held()): 1 for a row the rig did not measure (Rig::held(): a sample
//   lost on the line, y repeats the row before), 0 for a measured one. A simulator's layout has
//   no held column (its rows are all measured), so its runs' columns are as they always were.
//
// Names: "t", the state names, the input names ("u" when the rig has one input, else
// "u_0".. "u_{m-1}"), "<state>_hat", "<channel>_meas", "mode", "held". Units come with each
// column ("" for mode and held).
#include <Eigen/Dense>
#include <cstddef>
#include <string>
#include <vector>

namespace fulcrum::core {

enum class ColumnRole { time, state, input, estimate, measurement, mode, held };
const char* to_string(ColumnRole role);

// How a column is written as text (CSV, and nothing else): time with 6 decimals (1 us),
// mode and held as integers, every other value as the shortest decimal that reads back to the
// same double.
enum class ColumnFormat { fixed_us, integer, shortest };

struct Column {
    std::string name;  // "theta", "theta_hat", "theta_meas", "u", "t", "mode", "held"
    std::string unit;  // "rad", "V", "s", "" for mode and held
    ColumnRole role;
    Eigen::Index index;  // which state / input / channel; 0 for time, mode and held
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
    // held: the trailing held column (a hardware rig's runs).
    SampleLayout(std::vector<Channel> states, std::vector<Channel> inputs, std::vector<Channel> measured,
                 bool held = false);
    // This layout with the held column after mode (itself when it has one).
    SampleLayout with_held() const;
    // The layout of stored column names (a run stored without its units): roles by the naming
    // rules above, units empty; the names end with "mode", or with "mode", "held" (a run stored
    // before the held column existed ends with "mode" and loads as it was).
    // std::invalid_argument when the names do not follow them.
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
    std::size_t mode_col() const { return columns_.size() - (held_ ? 2 : 1); }
    bool has_held() const { return held_; }
    // The held column: the last one. std::logic_error when the layout has none.
    std::size_t held_col() const;
    // Index of the column called `name`, or -1.
    long find(const std::string& name) const;

    // Writes one sample into row[0 .. width()); x may be null (a real rig): NaN states. held:
    // the row was not measured (Rig::held()), written as 1 / 0 when the layout has the column
    // (a layout without it has only measured rows: the flag is then not stored).
    void pack(double t, const Eigen::VectorXd* x, const Eigen::VectorXd& u, const Eigen::VectorXd& x_hat,
              const Eigen::VectorXd& y, int mode, bool held, double* row) const;

    // True when `names` (a stored run's columns) are exactly this layout's names.
    bool matches(const std::vector<std::string>& names) const;

private:
    std::vector<Column> columns_;
    Eigen::Index n_ = 0, m_ = 0, p_ = 0;
    bool held_ = false;
};

}  // namespace fulcrum::core
