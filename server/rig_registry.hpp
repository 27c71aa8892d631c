#pragma once
// The physical rigs a server offers (fulcrum serve --rig PORT), their state and their latch.
//   idle     free: a run may take it
//   running  held by one run; a second run gets 409 naming the run that holds it
//   fault    the run on it failed (safety envelope, lost link, CRC burst, overruns, the
//            device's watchdog): latched until an explicit reset (POST /api/rigs/{id}/reset,
//            the dashboard's Reset button); it never re-arms by itself, not even by a restart
// Ids are URL-safe: "serial-" + the port's path below /dev with '/' as '-' (/dev/ttyACM0 ->
// serial-ttyACM0, /dev/pts/3 -> serial-pts-3). A rig must be declared to be run: an API client
// cannot make the server open an arbitrary device file.
//
// Persistence (db::RunStore::save_rig_latch, table rig_latches, keyed by the id with the
// driver and the port beside it): an acquire stores the rig running with its run, each
// release stores the rig's state (idle or fault, the fault's reason, time and run) and its
// counts (runs, faults) before it returns; a reset
// stores it idle (the counts kept) before it clears the latch in memory. On construction the
// stored rows of the declared rigs are loaded: a rig latched before a restart comes back
// `fault` with its reason, time, run and counts (`fault.restored`; its last link figures are
// not kept: `link` is null until it runs again). A rig stored running comes back `fault` too:
// the process ended during its run without a confirmed stop (killed, crashed, power lost).
// Rows of rigs not declared now stay in the store untouched and are not listed.
//   - A release the store cannot take (busy, full disk beyond the ballast) keeps the state in
//     memory (`fault.stored` false), logs it once, and store_pending() tries again (the lab's
//     janitor, every second); a server stopped before then logs what it could not keep.
//   - A reset the store cannot take throws the store's db::Error (the route's 503 busy / 507
//     full) and clears nothing: a latch is never cleared in memory only.
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace fulcrum::db {
class RunStore;
struct RigLatchRow;
}  // namespace fulcrum::db

namespace fulcrum::server {

class RigRegistry {
public:
    // Ports as given to --rig (paths under /dev/). `store` (not owned, outliving this; null:
    // nothing is stored, the latches live as long as the process) holds the latches: the
    // declared rigs' rows are loaded here. Throws db::Error when they cannot be read (the
    // server does not start offering rigs whose latch it does not know).
    explicit RigRegistry(const std::vector<std::string>& serial_ports, db::RunStore* store = nullptr);

    static std::string id_of_port(const std::string& port);
    // Throws HttpError 400 (rig.port not declared), 409 (held by a run, or latched in fault)
    // when the run may not take the rig; else marks it running under run_id.
    void acquire(const std::string& port, std::int64_t run_id, const nlohmann::json& info,
                 std::function<nlohmann::json()> link);
    // The same checks without taking it (before the run is created in the store).
    void check(const std::string& port) const;
    // The run on a rig ended: `failed` latches the fault with the reason; anything else
    // frees it. Stores the rig's new state before it returns (a store fault is kept for
    // store_pending(), logged once; it never throws for it). Returns false when run_id held
    // no rig.
    bool release(std::int64_t run_id, const std::string& status, const std::string& error);
    // Clears a latched fault, in the store first; 404 unknown rig, 409 while a run holds it;
    // db::Error (nothing cleared) when the store cannot take it.
    nlohmann::json reset(const std::string& id);
    // Stores the states a release could not store; the number still unstored. Never throws.
    std::size_t store_pending();
    nlohmann::json list() const;
    nlohmann::json get(const std::string& id) const;  // 404 for an unknown id

private:
    struct Entry {
        std::string id, port, state = "idle";
        std::int64_t run_id = 0;               // running: the run; fault: the run that tripped it
        std::string fault, fault_at;           // the reason, ISO time
        nlohmann::json info;                   // of the last run (driver, mode, envelope...)
        std::function<nlohmann::json()> link;  // live while running
        nlohmann::json last_link;              // the last run's figures, kept after it ended
        std::uint64_t runs = 0, faults = 0;
        bool stored = true;          // the store holds this state (false: a release it could not take)
        bool unstored_said = false;  // that was logged (once per state not stored)
        bool restored = false;       // latched before this process started (loaded from the store)
    };
    nlohmann::json to_json(const Entry& e) const;
    db::RigLatchRow row_of(const Entry& e, const std::string& state) const;
    // Loads the declared rigs' stored rows (the constructor).
    void load();
    // Stores e's state (the lock held): true when stored; false, logged once, when not (it
    // catches every std::exception: the janitor's tick must not throw).
    bool persist(Entry& e);
    const Entry& checked(const std::string& port) const;  // the lock held
    db::RunStore* store_ = nullptr;
    mutable std::mutex mutex_;           // held across the store's writes: a reset and a release never cross
    std::map<std::string, Entry> rigs_;  // by id
    std::map<std::int64_t, std::string> by_run_;
};

}  // namespace fulcrum::server
