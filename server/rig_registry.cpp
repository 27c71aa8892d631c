#include "server/rig_registry.hpp"

#include <cctype>
#include <chrono>
#include <ctime>

#include "server/router.hpp"

namespace fulcrum::server {

namespace {
std::string now_iso() {
    const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
    std::tm tm{};
    gmtime_r(&t, &tm);
    char b[32];
    std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return b;
}
}  // namespace

std::string RigRegistry::id_of_port(const std::string& port) {
    std::string rest = port.rfind("/dev/", 0) == 0 ? port.substr(5) : port;
    for (char& c : rest)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.')) c = '-';
    return "serial-" + rest;
}

RigRegistry::RigRegistry(const std::vector<std::string>& serial_ports) {
    for (const auto& p : serial_ports) {
        Entry e;
        e.id = id_of_port(p);
        e.port = p;
        e.info = {{"driver", "serial"}, {"port", p}};
        rigs_[e.id] = std::move(e);
    }
}

const RigRegistry::Entry& RigRegistry::checked(const std::string& port) const {
    const auto it = rigs_.find(id_of_port(port));
    if (it == rigs_.end() || it->second.port != port) {
        std::string declared;
        for (const auto& [id, e] : rigs_) declared += (declared.empty() ? "" : ", ") + e.port;
        throw HttpError{400,
                        "rig.port " + port.substr(0, 200) + " is not a rig of this server (" +
                            (declared.empty() ? "it declares none" : "it declares " + declared) +
                            "); start it with fulcrum serve --rig " + port.substr(0, 200),
                        "rig.port", "value"};
    }
    const Entry& e = it->second;
    if (e.state == "running")
        throw HttpError{409, "the rig " + e.id + " (" + e.port + ") is in use by run " + std::to_string(e.run_id) +
                                 ": one run at a time per rig",
                        "rig.port", "busy"};
    if (e.state == "fault")
        throw HttpError{409, "the rig " + e.id + " is latched in fault since run " + std::to_string(e.run_id) + ": " +
                                 e.fault + ". Check the rig, then reset it (POST /api/rigs/" + e.id + "/reset)",
                        "rig.port", "fault"};
    return e;
}

void RigRegistry::check(const std::string& port) const {
    std::lock_guard<std::mutex> lock(mutex_);
    checked(port);
}

void RigRegistry::acquire(const std::string& port, std::int64_t run_id, const nlohmann::json& info,
                          std::function<nlohmann::json()> link) {
    std::lock_guard<std::mutex> lock(mutex_);
    Entry& e = const_cast<Entry&>(checked(port));
    e.state = "running";
    e.run_id = run_id;
    e.info = info;
    e.link = std::move(link);
    ++e.runs;
    by_run_[run_id] = e.id;
}

bool RigRegistry::release(std::int64_t run_id, const std::string& status, const std::string& error) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto r = by_run_.find(run_id);
    if (r == by_run_.end()) return false;
    Entry& e = rigs_.at(r->second);
    by_run_.erase(r);
    if (e.link) e.last_link = e.link();
    e.link = nullptr;
    if (status == "failed") {
        e.state = "fault";
        e.fault = error.empty() ? "the run failed" : error;
        e.fault_at = now_iso();
        ++e.faults;
    } else {
        e.state = "idle";
    }
    return true;
}

nlohmann::json RigRegistry::reset(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = rigs_.find(id);
    if (it == rigs_.end()) throw HttpError{404, "no rig " + id.substr(0, 100), "id", "not_found"};
    Entry& e = it->second;
    if (e.state == "running")
        throw HttpError{409, "the rig " + e.id + " is running run " + std::to_string(e.run_id) + ": stop it first", "id",
                        "busy"};
    e.state = "idle";
    e.fault.clear();
    e.fault_at.clear();
    return to_json(e);
}

nlohmann::json RigRegistry::to_json(const Entry& e) const {
    nlohmann::json j = {{"id", e.id},     {"driver", "serial"}, {"port", e.port}, {"state", e.state},
                        {"info", e.info}, {"runs", e.runs},     {"faults", e.faults}};
    j["run_id"] = e.state == "idle" && e.run_id == 0 ? nlohmann::json() : nlohmann::json(e.run_id);
    if (e.state == "fault") j["fault"] = {{"reason", e.fault}, {"at", e.fault_at}, {"run_id", e.run_id}};
    j["link"] = e.link ? e.link() : e.last_link;
    return j;
}

nlohmann::json RigRegistry::list() const {
    std::lock_guard<std::mutex> lock(mutex_);
    nlohmann::json out = nlohmann::json::array();
    for (const auto& [id, e] : rigs_) out.push_back(to_json(e));
    return out;
}

nlohmann::json RigRegistry::get(const std::string& id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = rigs_.find(id);
    if (it == rigs_.end()) throw HttpError{404, "no rig " + id.substr(0, 100), "id", "not_found"};
    return to_json(it->second);
}

}  // namespace fulcrum::server
