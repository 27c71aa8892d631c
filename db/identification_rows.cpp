// RunStore's identifications (schema v4, run_store.cpp's migrations): what an identification
// job asked, what it found, and which stored runs it read. Same connection and mutex as the
// runs; one transaction for a row and its run links.
#include <algorithm>

#include "db/run_store.hpp"
#include "db/sqlite/statement.hpp"
#include "db/sqlite/transaction.hpp"

#define FULCRUM_NOW "strftime('%Y-%m-%dT%H:%M:%fZ','now')"

namespace fulcrum::db {

namespace {

#define FULCRUM_IDENTIFICATION_COLUMNS "id, created, name, status, plant, spec, result, error, finished"

IdentificationRow read_identification(const Statement& st) {
    IdentificationRow r;
    r.id = st.int64(0);
    r.created = st.text(1);
    r.name = st.text(2);
    r.status = st.text(3);
    r.plant = st.text(4);
    r.spec = st.json_or_null(5);
    r.result = st.json_or_null(6);
    r.error = st.text(7);
    r.finished = st.text_or_null(8);
    return r;
}

void read_links(Database& db, IdentificationRow& r) {
    Statement st(db, "SELECT run_id, role FROM identification_runs WHERE identification_id=?1 ORDER BY rowid",
                 "read identification runs");
    st.bind(1, r.id);
    while (st.step()) (st.text(1) == "validation" ? r.validation_runs : r.estimation_runs).push_back(st.int64(0));
}

}  // namespace

std::int64_t RunStore::create_identification(const std::string& name, const std::string& plant,
                                             const nlohmann::json& spec,
                                             const std::vector<std::int64_t>& estimation_runs,
                                             const std::vector<std::int64_t>& validation_runs) {
    const std::string spec_text = spec.dump();
    std::lock_guard<std::mutex> lock(mutex_);
    Transaction tx(db_, "create identification");
    Statement st(db_,
                 "INSERT INTO identifications(created, name, status, plant, spec) VALUES(" FULCRUM_NOW
                 ", ?1, 'running', ?2, ?3)",
                 "create identification");
    st.bind(1, name).bind(2, plant).bind(3, spec_text);
    st.run();
    const std::int64_t id = db_.last_insert_rowid();
    // A run named twice in one role is one link (INSERT OR IGNORE on the key).
    for (const auto& [runs, role] :
         {std::pair{&estimation_runs, "estimation"}, std::pair{&validation_runs, "validation"}})
        for (std::int64_t run : *runs) {
            Statement link(
                db_, "INSERT OR IGNORE INTO identification_runs(identification_id, run_id, role) VALUES(?1, ?2, ?3)",
                "link identification runs");
            link.bind(1, id).bind(2, run).bind(3, std::string(role));
            link.run();
        }
    tx.commit();
    return id;
}

bool RunStore::finish_identification(std::int64_t id, const std::string& status, const nlohmann::json& result,
                                     const std::string& error) {
    // interrupted: the server stopped during the job (with the estimate so far).
    if (status != "completed" && status != "cancelled" && status != "failed" && status != "interrupted")
        throw std::invalid_argument("an identification ends completed, cancelled, failed or interrupted, not \"" +
                                    status + "\"");
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "UPDATE identifications SET status=?2, result=?3, error=?4, finished=" FULCRUM_NOW " WHERE id=?1",
                 "finish identification");
    st.bind(1, id).bind(2, status).bind_json_or_null(3, result).bind(4, error);
    st.run();
    return db_.changes() > 0;
}

std::optional<IdentificationRow> RunStore::get_identification(std::int64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT " FULCRUM_IDENTIFICATION_COLUMNS " FROM identifications WHERE id=?1",
                 "read identification");
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    IdentificationRow r = read_identification(st);
    read_links(db_, r);
    return r;
}

std::vector<IdentificationRow> RunStore::list_identifications(std::int64_t limit, std::int64_t offset) {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_,
                 "SELECT " FULCRUM_IDENTIFICATION_COLUMNS " FROM identifications ORDER BY id DESC LIMIT ?1 OFFSET ?2",
                 "list identifications");
    st.bind(1, limit > 0 ? limit : std::int64_t{-1}).bind(2, std::max<std::int64_t>(0, offset));
    std::vector<IdentificationRow> out;
    while (st.step()) out.push_back(read_identification(st));
    for (auto& r : out) read_links(db_, r);  // another statement's text: the list's guard may stay
    return out;
}

std::int64_t RunStore::count_identifications() {
    std::lock_guard<std::mutex> lock(mutex_);
    Statement st(db_, "SELECT count(*) FROM identifications", "count identifications");
    return st.step() ? st.int64(0) : 0;
}

}  // namespace fulcrum::db
