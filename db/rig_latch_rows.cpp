// RunStore's rig latches (schema v5, run_store.cpp's migrations): a physical rig's fault latch
// and its counts, one row per rig id, so that a rig that tripped is still latched after the
// server restarts. Same connection and mutex as the runs; each save is one statement (its own
// transaction).
#include <stdexcept>

#include "db/run_store.hpp"
#include "db/sqlite/statement.hpp"

#define FULCRUM_NOW "strftime('%Y-%m-%dT%H:%M:%fZ','now')"

namespace fulcrum::db {

namespace {

// The row's shape, before anything is written: an invalid_argument naming the field.
void check_latch(const RigLatchRow& r) {
    const std::string at = "save_rig_latch(" + r.rig_id.substr(0, 100) + "): ";
    if (r.rig_id.empty()) throw std::invalid_argument("save_rig_latch: rig_id is empty");
    if (r.driver.empty()) throw std::invalid_argument(at + "driver is empty");
    if (r.address.empty()) throw std::invalid_argument(at + "address is empty");
    if (r.state != "idle" && r.state != "running" && r.state != "fault")
        throw std::invalid_argument(at + "state \"" + r.state.substr(0, 40) + "\" is not idle, running or fault");
    if (r.state == "running" && r.run_id <= 0)
        throw std::invalid_argument(at + "a running rig needs the run on it (run_id > 0)");
    if (r.state == "fault" && (r.fault.empty() || r.fault_at.empty() || r.run_id <= 0))
        throw std::invalid_argument(at + "a fault needs its reason, its time and the run that tripped it (run_id > 0)");
    if (r.faults < 0 || r.runs < 0) throw std::invalid_argument(at + "faults and runs are counts (>= 0)");
}

}  // namespace

std::vector<RigLatchRow> RunStore::rig_latches() {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_,
                 "SELECT rig_id, driver, address, state, fault, fault_at, run_id, faults, runs, updated_at "
                 "FROM rig_latches ORDER BY rig_id",
                 "read rig latches");
    std::vector<RigLatchRow> out;
    while (st.step()) {
        RigLatchRow r;
        r.rig_id = st.text(0);
        r.driver = st.text(1);
        r.address = st.text(2);
        r.state = st.text(3);
        r.fault = st.text(4);
        r.fault_at = st.text(5);
        r.run_id = st.is_null(6) ? 0 : st.int64(6);
        r.faults = st.int64(7);
        r.runs = st.int64(8);
        r.updated_at = st.text(9);
        out.push_back(std::move(r));
    }
    return out;
}

void RunStore::save_rig_latch(const RigLatchRow& row) {
    check_latch(row);
    const bool fault = row.state == "fault";
    const bool with_run = fault || row.state == "running";
    // No check_reserve: a latch is safety, stored whatever the reserve says; on SQLITE_FULL
    // the ballast goes for it (freeing), as for a run's end.
    freeing("store the latch of rig " + row.rig_id, [&] {
        std::lock_guard<std::mutex> lock(mutex_);
        Statement st(db_,
                     "INSERT INTO rig_latches(rig_id, driver, address, state, fault, fault_at, run_id, faults, runs, "
                     "updated_at) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, " FULCRUM_NOW
                     ") "
                     "ON CONFLICT(rig_id) DO UPDATE SET driver=excluded.driver, address=excluded.address, "
                     "state=excluded.state, fault=excluded.fault, fault_at=excluded.fault_at, run_id=excluded.run_id, "
                     "faults=excluded.faults, runs=excluded.runs, updated_at=excluded.updated_at",
                     "store rig latch");
        st.bind(1, row.rig_id).bind(2, row.driver).bind(3, row.address).bind(4, row.state);
        st.bind(5, fault ? row.fault : std::string());
        if (fault) st.bind(6, row.fault_at);
        else st.bind_null(6);
        if (with_run) st.bind(7, row.run_id);
        else st.bind_null(7);
        st.bind(8, row.faults).bind(9, row.runs);
        st.run();
    });
}

}  // namespace fulcrum::db
