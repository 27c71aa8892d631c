#pragma once
// The physical rigs a server offers (fulcrum serve --rig PORT), their state and their latch.
//   idle     free: a run may take it
//   running  held by one run; a second run gets 409 naming the run that holds it
//   fault    the run on it failed (safety envelope, lost link, CRC burst, overruns, the
//            device's watchdog): latched until an explicit reset (POST /api/rigs/{id}/reset,
//            the dashboard's Reset button); it never re-arms by itself
// Ids are URL-safe: "serial-" + the port's path below /dev with '/' as '-' (/dev/ttyACM0 ->
// serial-ttyACM0, /dev/pts/3 -> serial-pts-3). A rig must be declared to be run: an API client
// cannot make the server open an arbitrary device file.
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace fulcrum::server {

class RigRegistry {
public:
    // Ports as given to --rig (paths under /dev/).
    explicit RigRegistry(const std::vector<std::string>& serial_ports);

    static std::string id_of_port(const std::string& port);
    // Throws HttpError 400 (rig.port not declared), 409 (held by a run, or latched in fault)
    // when the run may not take the rig; else marks it running under run_id.
    void acquire(const std::string& port, std::int64_t run_id, const nlohmann::json& info,
                 std::function<nlohmann::json()> link);
    // The same checks without taking it (before the run is created in the store).
    void check(const std::string& port) const;
    // The run on a rig ended: `failed` latches the fault with the reason; anything else
    // frees it. Returns false when run_id held no rig.
    bool release(std::int64_t run_id, const std::string& status, const std::string& error);
    // Clears a latched fault; 404 unknown rig, 409 while a run holds it.
    nlohmann::json reset(const std::string& id);
    nlohmann::json list() const;
    nlohmann::json get(const std::string& id) const;  // 404 for an unknown id

private:
    struct Entry {
        std::string id, port, state = "idle";
        std::int64_t run_id = 0;              // running: the run; fault: the run that tripped it
        std::string fault, fault_at;           // the reason, ISO time
        nlohmann::json info;                   // of the last run (driver, mode, envelope...)
        std::function<nlohmann::json()> link;  // live while running
        nlohmann::json last_link;              // the last run's figures, kept after it ended
        std::uint64_t runs = 0, faults = 0;
    };
    nlohmann::json to_json(const Entry& e) const;
    const Entry& checked(const std::string& port) const;  // the lock held
    mutable std::mutex mutex_;
    std::map<std::string, Entry> rigs_;        // by id
    std::map<std::int64_t, std::string> by_run_;
};

}  // namespace fulcrum::server
