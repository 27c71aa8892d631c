#include "core/runtime/sample_layout.hpp"

#include <limits>
#include <stdexcept>

namespace fulcrum::core {

const char* to_string(ColumnRole role) {
    switch (role) {
        case ColumnRole::time: return "time";
        case ColumnRole::state: return "state";
        case ColumnRole::input: return "input";
        case ColumnRole::estimate: return "estimate";
        case ColumnRole::measurement: return "measurement";
        case ColumnRole::mode: return "mode";
        case ColumnRole::held: return "held";
    }
    return "unknown";
}

SampleLayout::SampleLayout(std::vector<Channel> states, std::vector<Channel> inputs, std::vector<Channel> measured,
                           bool held)
    : n_(static_cast<Eigen::Index>(states.size())),
      m_(static_cast<Eigen::Index>(inputs.size())),
      p_(static_cast<Eigen::Index>(measured.size())),
      held_(held) {
    columns_.push_back({"t", "s", ColumnRole::time, 0, ColumnFormat::fixed_us});
    for (Eigen::Index i = 0; i < n_; ++i) {
        const Channel& c = states[static_cast<std::size_t>(i)];
        columns_.push_back({c.name, c.unit, ColumnRole::state, i, ColumnFormat::shortest});
    }
    for (Eigen::Index i = 0; i < m_; ++i) {
        const Channel& c = inputs[static_cast<std::size_t>(i)];
        columns_.push_back({c.name, c.unit, ColumnRole::input, i, ColumnFormat::shortest});
    }
    for (Eigen::Index i = 0; i < n_; ++i) {
        const Channel& c = states[static_cast<std::size_t>(i)];
        columns_.push_back({c.name + "_hat", c.unit, ColumnRole::estimate, i, ColumnFormat::shortest});
    }
    for (Eigen::Index i = 0; i < p_; ++i) {
        const Channel& c = measured[static_cast<std::size_t>(i)];
        columns_.push_back({c.name + "_meas", c.unit, ColumnRole::measurement, i, ColumnFormat::shortest});
    }
    columns_.push_back({"mode", "", ColumnRole::mode, 0, ColumnFormat::integer});
    if (held_) columns_.push_back({"held", "", ColumnRole::held, 0, ColumnFormat::integer});
}

SampleLayout SampleLayout::with_held() const {
    SampleLayout out = *this;
    if (!out.held_) {
        out.held_ = true;
        out.columns_.push_back({"held", "", ColumnRole::held, 0, ColumnFormat::integer});
    }
    return out;
}

std::size_t SampleLayout::held_col() const {
    if (!held_)
        throw std::logic_error("the sample layout has no held column (a simulated run's rows are all measured)");
    return columns_.size() - 1;
}

SampleLayout SampleLayout::from_names(const std::vector<std::string>& names, const std::vector<std::string>& units) {
    if (units.size() != names.size())
        throw std::invalid_argument("stored units: " + std::to_string(units.size()) + " for " +
                                    std::to_string(names.size()) + " columns");
    SampleLayout l = from_names(names);
    for (std::size_t i = 0; i < units.size(); ++i) l.columns_[i].unit = units[i];
    return l;
}

SampleLayout SampleLayout::from_names(const std::vector<std::string>& stored) {
    // A trailing "held" (a hardware rig's run) after "mode"; the rest is the layout of old.
    const bool held = stored.size() >= 4 && stored.back() == "held";
    const std::vector<std::string> names(stored.begin(), stored.end() - (held ? 1 : 0));
    auto ends = [](const std::string& s, const std::string& suffix) {
        return s.size() > suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (names.size() < 3 || names.front() != "t" || names.back() != "mode")
        throw std::invalid_argument("stored columns must start with t and end with mode (or mode, held)");
    std::vector<Channel> states, inputs, measured;
    std::size_t i = 1;
    for (; i + 1 < names.size() && !(names[i] == "u" || names[i].rfind("u_", 0) == 0); ++i)
        states.push_back({names[i], ""});
    for (; i + 1 < names.size() && (names[i] == "u" || names[i].rfind("u_", 0) == 0); ++i)
        inputs.push_back({names[i], ""});
    i += states.size();  // the estimates repeat the states
    for (; i + 1 < names.size(); ++i) {
        if (!ends(names[i], "_meas"))
            throw std::invalid_argument("stored column \"" + names[i] + "\" is not a measurement");
        measured.push_back({names[i].substr(0, names[i].size() - 5), ""});
    }
    SampleLayout out(std::move(states), std::move(inputs), std::move(measured), held);
    if (!out.matches(stored)) throw std::invalid_argument("stored columns do not follow the sample layout");
    return out;
}

std::vector<std::string> SampleLayout::names() const {
    std::vector<std::string> out;
    out.reserve(columns_.size());
    for (const auto& c : columns_) out.push_back(c.name);
    return out;
}

long SampleLayout::find(const std::string& name) const {
    for (std::size_t i = 0; i < columns_.size(); ++i)
        if (columns_[i].name == name) return static_cast<long>(i);
    return -1;
}

bool SampleLayout::matches(const std::vector<std::string>& names) const {
    if (names.size() != columns_.size()) return false;
    for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i] != columns_[i].name) return false;
    return true;
}

void SampleLayout::pack(double t, const Eigen::VectorXd* x, const Eigen::VectorXd& u, const Eigen::VectorXd& x_hat,
                        const Eigen::VectorXd& y, int mode, bool held, double* row) const {
    std::size_t c = 0;
    row[c++] = t;
    for (Eigen::Index i = 0; i < n_; ++i) row[c++] = x ? (*x)(i) : std::numeric_limits<double>::quiet_NaN();
    for (Eigen::Index i = 0; i < m_; ++i) row[c++] = u(i);
    for (Eigen::Index i = 0; i < n_; ++i) row[c++] = x_hat(i);
    for (Eigen::Index i = 0; i < p_; ++i) row[c++] = y(i);
    row[c++] = static_cast<double>(mode);
    if (held_) row[c] = held ? 1.0 : 0.0;
}

}  // namespace fulcrum::core
