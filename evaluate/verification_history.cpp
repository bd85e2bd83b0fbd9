#include "evaluate/verification_history.h"

#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

#include "core/error.h"
#include "core/json_reader.h"
#include "core/utc_time.h"

namespace tracemet {
namespace fs = std::filesystem;

namespace {

constexpr const char* kApplicationName = "tracemet.verification_history";

// The records table of schema 2 (docs/formats.md "Verification history"). The migration to
// schema 2 creates this very table, so it is named for its version: a schema 3 gets its own.
constexpr const char* kRecordsTableSchema2 = R"sql(
CREATE TABLE records (
  id               INTEGER PRIMARY KEY AUTOINCREMENT,
  run_id           TEXT NOT NULL CHECK (run_id <> ''),
  time_utc         TEXT NOT NULL CHECK (julianday(time_utc) IS NOT NULL),
  plan_id          TEXT NOT NULL,
  check_id         TEXT NOT NULL CHECK (check_id <> ''),
  quantity         TEXT NOT NULL,
  value_mm         REAL NOT NULL,
  U_mm             REAL NOT NULL CHECK (U_mm >= 0),
  k                REAL NOT NULL CHECK (k > 0),
  mpe_lower_mm     REAL NOT NULL,
  mpe_upper_mm     REAL NOT NULL CHECK (mpe_lower_mm <= mpe_upper_mm),
  verdict          TEXT NOT NULL CHECK (verdict IN ('pass', 'fail', 'inconclusive')),
  scan_id          TEXT NOT NULL,
  software_version TEXT NOT NULL,
  git_commit       TEXT NOT NULL,
  extras_json      TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(extras_json)),
  UNIQUE (run_id, check_id)
);
CREATE INDEX records_by_check_time ON records (check_id, time_utc);
)sql";

constexpr const char* kMetaTable = R"sql(
CREATE TABLE meta (
  key   TEXT PRIMARY KEY NOT NULL,
  value TEXT NOT NULL
) WITHOUT ROWID;
)sql";

// Schema 1 → 2 after creating kRecordsTableSchema2: µm → mm, the symmetric MPE becomes the zone
// [−MPE, +MPE], git commit unknown.
constexpr const char* kCopySchema1To2 = R"sql(
INSERT INTO records (run_id, time_utc, plan_id, check_id, quantity, value_mm, U_mm, k,
                     mpe_lower_mm, mpe_upper_mm, verdict, scan_id, software_version,
                     git_commit, extras_json)
  SELECT run_id, time_utc, plan_id, check_id, quantity, value_um / 1000.0, U_um / 1000.0, k,
         -mpe_um / 1000.0, mpe_um / 1000.0, verdict, scan_id, software_version, '',
         json_object('migrated_from_schema', 1)
  FROM checks ORDER BY id;
DROP TABLE checks;
)sql";

// kMigrations[v - 1] takes schema v to v + 1: create the new tables, copy, drop the old.
struct Migration {
  const char* create;
  const char* copy;
};
const Migration kMigrations[] = {{kRecordsTableSchema2, kCopySchema1To2}};
static_assert(sizeof(kMigrations) / sizeof(kMigrations[0]) == kHistorySchemaVersion - 1);

std::string hex_id(int id) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08X", static_cast<unsigned>(id));
  return buf;
}

// The first 16 bytes of every SQLite 3 database file.
bool has_sqlite_header(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char header[16] = {};
  in.read(header, sizeof header);
  return in.gcount() == 16 && std::string(header, 16) == std::string("SQLite format 3\0", 16);
}

}  // namespace

Verdict parse_verdict(const std::string& name, const std::string& where) {
  if (name == "pass") return Verdict::kPass;
  if (name == "fail") return Verdict::kFail;
  if (name == "inconclusive") return Verdict::kInconclusive;
  throw InputError(where + ": unknown verdict '" + name + "' (pass, fail, inconclusive)");
}

void HistoryOpenOptions::validate() const {
  require(busy_timeout_ms > 0, "history options", "busy_timeout_ms must be > 0");
}

// ---------------------------------------------------------------------------------------------

struct VerificationHistory::Impl {
  std::string path;
  HistoryOpenOptions options;
  HistoryOpenSummary summary;
  sqlite3* db = nullptr;

  ~Impl() {
    if (db) sqlite3_close_v2(db);
  }

  // A database-level failure: corrupt/foreign content is the user's input, anything else
  // (locks not obtained, disk, permissions) is i/o.
  [[noreturn]] void fail(int rc, const std::string& doing) const {
    const std::string message = path + ": " + doing + ": " + sqlite3_errstr(rc) +
                                (db ? std::string(" (") + sqlite3_errmsg(db) + ")" : "");
    const int primary = rc & 0xff;
    if (primary == SQLITE_NOTADB || primary == SQLITE_CORRUPT)
      throw InputError(message + "; it is not a tracemet verification history");
    // A constraint the stored data break (e.g. a run with a check twice in an old schema).
    if (primary == SQLITE_CONSTRAINT) throw InputError(message);
    if (primary == SQLITE_BUSY || primary == SQLITE_LOCKED)
      throw IoError(message + "; another process held the database longer than " +
                    std::to_string(options.busy_timeout_ms) + " ms (busy_timeout_ms)");
    throw IoError(message);
  }

  void exec(const char* sql, const std::string& doing) {
    char* err = nullptr;
    const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &err);
    sqlite3_free(err);
    if (rc != SQLITE_OK) fail(rc, doing);
  }

  // A prepared statement that finalises itself.
  class Statement {
   public:
    Statement(const Impl& impl, const char* sql) : impl_(impl) {
      const int rc = sqlite3_prepare_v2(impl.db, sql, -1, &stmt_, nullptr);
      if (rc != SQLITE_OK) impl.fail(rc, "preparing a query");
    }
    ~Statement() { sqlite3_finalize(stmt_); }
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;
    sqlite3_stmt* get() const { return stmt_; }
    // True while a row is available.
    bool step(const std::string& doing) {
      const int rc = sqlite3_step(stmt_);
      if (rc == SQLITE_ROW) return true;
      if (rc == SQLITE_DONE) return false;
      impl_.fail(rc, doing);
    }
    void bind(int i, const std::string& s) {
      sqlite3_bind_text(stmt_, i, s.c_str(), static_cast<int>(s.size()), SQLITE_TRANSIENT);
    }
    void bind(int i, double x) { sqlite3_bind_double(stmt_, i, x); }
    std::string text(int i) const {
      const unsigned char* s = sqlite3_column_text(stmt_, i);
      return s ? reinterpret_cast<const char*>(s) : "";
    }
    double real(int i) const { return sqlite3_column_double(stmt_, i); }
    long long integer(int i) const { return sqlite3_column_int64(stmt_, i); }

   private:
    const Impl& impl_;
    sqlite3_stmt* stmt_ = nullptr;
  };

  long long query_integer(const char* sql, const std::string& doing) const {
    Statement s(*this, sql);
    return s.step(doing) ? s.integer(0) : 0;
  }

  std::string query_text(const char* sql, const std::string& doing) const {
    Statement s(*this, sql);
    return s.step(doing) ? s.text(0) : "";
  }

  // What the file holds, read without writing anything.
  struct State {
    int application_id = 0;
    int user_version = 0;
    std::vector<std::string> tables;  // user tables, sorted
    [[nodiscard]] bool empty() const { return application_id == 0 && tables.empty(); }
    [[nodiscard]] bool ours() const { return application_id == kHistoryApplicationId; }
  };

  // One read transaction for all three reads: read one by one, a concurrent creator's commit
  // can fall between them (tables seen, application id not yet).
  State read_state() {
    const bool own_transaction = sqlite3_get_autocommit(db) != 0;
    if (own_transaction) exec("BEGIN", "reading the history header");
    try {
      State st = read_state_in_transaction();
      if (own_transaction) exec("COMMIT", "reading the history header");
      return st;
    } catch (...) {
      if (own_transaction) sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
      throw;
    }
  }

  State read_state_in_transaction() const {
    State st;
    st.application_id =
        static_cast<int>(query_integer("PRAGMA application_id", "reading the application id"));
    st.user_version =
        static_cast<int>(query_integer("PRAGMA user_version", "reading the schema version"));
    Statement s(*this,
                "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE "
                "'sqlite_%' ORDER BY name");
    while (s.step("listing the tables")) st.tables.push_back(s.text(0));
    return st;
  }

  // InputError unless `st` is empty or a tracemet history this program can read or migrate.
  void require_usable(const State& st) const {
    if (st.empty()) return;
    if (!st.ours()) {
      std::string tables;
      for (const auto& t : st.tables) tables += (tables.empty() ? "" : ", ") + t;
      throw InputError(path + ": not a tracemet verification history (an SQLite database with " +
                       "application_id " + hex_id(st.application_id) + ", expected " +
                       hex_id(kHistoryApplicationId) +
                       "; tables: " + (tables.empty() ? "none" : tables) +
                       "); it was left unchanged: give the path of a history or of a new file");
    }
    if (st.user_version > kHistorySchemaVersion)
      throw InputError(path + ": verification history of schema " +
                       std::to_string(st.user_version) + ", newer than this tracemet (reads up " +
                       "to schema " + std::to_string(kHistorySchemaVersion) +
                       "); use a newer tracemet");
    if (st.user_version < 1)
      throw InputError(path + ": tracemet application id but schema version " +
                       std::to_string(st.user_version) + ": a damaged verification history");
  }

  void write_meta() {
    Statement s(*this, "INSERT OR REPLACE INTO meta (key, value) VALUES (?1, ?2)");
    const std::pair<std::string, std::string> rows[] = {
        {"application", kApplicationName},
        {"schema_version", std::to_string(kHistorySchemaVersion)},
        {"written_by", std::string("tracemet ") + TRACEMET_VERSION}};
    for (const auto& [key, value] : rows) {
      sqlite3_reset(s.get());
      s.bind(1, key);
      s.bind(2, value);
      s.step("writing the meta table");
    }
  }

  void set_version_pragmas() {
    const std::string sql = "PRAGMA application_id = " + std::to_string(kHistoryApplicationId) +
                            "; PRAGMA user_version = " + std::to_string(kHistorySchemaVersion);
    exec(sql.c_str(), "writing the schema version");
  }

  // Creates or migrates the schema in one IMMEDIATE transaction. The state is read again
  // under the write lock: another process may have created or migrated the file meanwhile.
  void prepare_schema() {
    exec("BEGIN IMMEDIATE", "locking the history to initialise it");
    try {
      const State st = read_state();
      require_usable(st);
      if (st.empty()) {
        exec(kMetaTable, "creating the history schema");
        exec(kRecordsTableSchema2, "creating the history schema");
        set_version_pragmas();
        write_meta();
        summary.created = true;
      } else if (st.user_version < kHistorySchemaVersion) {
        for (int v = st.user_version; v < kHistorySchemaVersion; ++v) {
          const std::string doing = "migrating the history from schema " + std::to_string(v) +
                                    " to " + std::to_string(v + 1);
          exec(kMigrations[v - 1].create, doing);
          exec(kMigrations[v - 1].copy, doing);
        }
        set_version_pragmas();
        write_meta();
        summary.migrated_from_version = st.user_version;
      }
      exec("COMMIT", "committing the history schema");
    } catch (...) {
      sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
      throw;
    }
  }

  // A current-schema history must also say so in its meta table.
  void check_meta() const {
    const std::string app =
        query_text("SELECT value FROM meta WHERE key = 'application'", "reading the meta table");
    const std::string version =
        query_text("SELECT value FROM meta WHERE key = 'schema_version'", "reading the meta table");
    if (app != kApplicationName || version != std::to_string(kHistorySchemaVersion))
      throw InputError(path + ": meta table says application '" + app + "', schema '" + version +
                       "' but the header says tracemet schema " +
                       std::to_string(kHistorySchemaVersion) + ": a damaged verification history");
  }

  // Switching to WAL needs an exclusive lock for a moment; the busy handler is not consulted
  // for every path inside the journal-mode change, so wait here too.
  void use_wal() {
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(options.busy_timeout_ms);
    for (;;) {
      // (query_text finalises its statement: an open one would count as a transaction.)
      if (query_text("PRAGMA journal_mode", "reading the journal mode") == "wal") break;
      Statement set(*this, "PRAGMA journal_mode = WAL");
      const int rc = sqlite3_step(set.get());
      if (rc == SQLITE_ROW && set.text(0) == "wal") break;
      if ((rc & 0xff) != SQLITE_BUSY && (rc & 0xff) != SQLITE_LOCKED && rc != SQLITE_ROW)
        fail(rc, "switching to WAL journal mode");
      if (std::chrono::steady_clock::now() > deadline) fail(SQLITE_BUSY, "switching to WAL");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    summary.journal_mode = "wal";
  }

  void open() {
    options.validate();
    std::error_code ec;
    const bool exists = fs::exists(path, ec);
    if (exists && fs::is_directory(path, ec))
      throw IoError(path + ": is a directory, expected a verification history file");
    if (!exists && !options.create_if_missing)
      throw IoError(path + ": verification history does not exist");
    // Refuse a file that is not SQLite at all before SQLite touches it.
    if (exists && fs::file_size(path, ec) > 0 && !has_sqlite_header(path))
      throw InputError(path +
                       ": not a tracemet verification history (not an SQLite database "
                       "file); it was left unchanged: give the path of a history or of "
                       "a new file");
    const int flags = SQLITE_OPEN_READWRITE | (options.create_if_missing ? SQLITE_OPEN_CREATE : 0);
    const int rc = sqlite3_open_v2(path.c_str(), &db, flags, nullptr);
    if (rc != SQLITE_OK) fail(rc, "cannot open the verification history");
    sqlite3_extended_result_codes(db, 1);
    sqlite3_busy_timeout(db, options.busy_timeout_ms);

    const State st = read_state();  // reads only: a foreign file is refused untouched
    require_usable(st);
    if (st.empty() || st.user_version < kHistorySchemaVersion) prepare_schema();
    check_meta();
    use_wal();
  }
};

namespace {

void validate_record(const HistoryRecord& r, const std::string& where) {
  auto check = [&](bool ok, const std::string& what) {
    if (!ok) throw InputError(where + ": " + what);
  };
  check(!r.run_id.empty(), "run_id is empty");
  check(!r.check_id.empty(), "check_id is empty");
  check(is_utc_iso8601(r.time_utc),
        "time_utc '" + r.time_utc + "' is not UTC ISO 8601 (YYYY-MM-DDTHH:MM:SSZ)");
  check(std::isfinite(r.value_mm), "value_mm is not finite");
  check(std::isfinite(r.expanded_uncertainty_mm) && r.expanded_uncertainty_mm >= 0,
        "U_mm must be finite and >= 0");
  check(std::isfinite(r.coverage_factor) && r.coverage_factor > 0, "k must be finite and > 0");
  check(std::isfinite(r.mpe_zone_mm.lower) && std::isfinite(r.mpe_zone_mm.upper) &&
            r.mpe_zone_mm.lower <= r.mpe_zone_mm.upper,
        "the MPE zone must be finite with lower <= upper");
  const Json extras = parse_json(r.extras_json, where + ": extras_json");
  check(extras.is_object(), "extras_json must be a JSON object");
}

}  // namespace

VerificationHistory::VerificationHistory(const std::string& path, const HistoryOpenOptions& options)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->options = options;
  impl_->open();
}

VerificationHistory::~VerificationHistory() = default;
VerificationHistory::VerificationHistory(VerificationHistory&&) noexcept = default;
VerificationHistory& VerificationHistory::operator=(VerificationHistory&&) noexcept = default;

const std::string& VerificationHistory::path() const { return impl_->path; }
const HistoryOpenSummary& VerificationHistory::open_summary() const { return impl_->summary; }

void VerificationHistory::append(const std::vector<HistoryRecord>& records) {
  Impl& im = *impl_;
  std::set<std::pair<std::string, std::string>> keys;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const std::string where =
        im.path + ": record " + std::to_string(i) + " (" + records[i].check_id + ")";
    validate_record(records[i], where);
    if (!keys.insert({records[i].run_id, records[i].check_id}).second)
      throw InputError(where + ": run '" + records[i].run_id + "' has this check twice");
  }
  if (records.empty()) return;

  im.exec("BEGIN IMMEDIATE", "locking the history to append");
  try {
    Impl::Statement insert(
        im,
        "INSERT INTO records (run_id, time_utc, plan_id, check_id, quantity, value_mm, U_mm, k, "
        "mpe_lower_mm, mpe_upper_mm, verdict, scan_id, software_version, git_commit, "
        "extras_json) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)");
    for (std::size_t i = 0; i < records.size(); ++i) {
      const HistoryRecord& r = records[i];
      sqlite3_reset(insert.get());
      insert.bind(1, r.run_id);
      insert.bind(2, r.time_utc);
      insert.bind(3, r.plan_id);
      insert.bind(4, r.check_id);
      insert.bind(5, r.quantity);
      insert.bind(6, r.value_mm);
      insert.bind(7, r.expanded_uncertainty_mm);
      insert.bind(8, r.coverage_factor);
      insert.bind(9, r.mpe_zone_mm.lower);
      insert.bind(10, r.mpe_zone_mm.upper);
      insert.bind(11, to_string(r.verdict));
      insert.bind(12, r.scan_id);
      insert.bind(13, r.software_version);
      insert.bind(14, r.git_commit);
      insert.bind(15, r.extras_json);
      const int rc = sqlite3_step(insert.get());
      if (rc == SQLITE_CONSTRAINT_UNIQUE)
        throw InputError(im.path + ": record " + std::to_string(i) + " (" + r.check_id +
                         "): run '" + r.run_id + "' already has this check in the history; " +
                         "nothing of this run was appended");
      if (rc != SQLITE_DONE) im.fail(rc, "appending record " + std::to_string(i));
    }
    im.exec("COMMIT", "committing the appended records");
  } catch (...) {
    sqlite3_exec(im.db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<HistoryRecord> VerificationHistory::history(const std::string& check_id,
                                                        const std::string& plan_id) const {
  const Impl& im = *impl_;
  Impl::Statement q(im,
                    "SELECT id, run_id, time_utc, plan_id, check_id, quantity, value_mm, U_mm, k, "
                    "mpe_lower_mm, mpe_upper_mm, verdict, scan_id, software_version, git_commit, "
                    "extras_json FROM records WHERE check_id = ?1 AND (?2 = '' OR plan_id = ?2) "
                    "ORDER BY julianday(time_utc), id");
  q.bind(1, check_id);
  q.bind(2, plan_id);
  std::vector<HistoryRecord> out;
  while (q.step("reading the history of " + check_id)) {
    HistoryRecord r;
    r.record_id = q.integer(0);
    r.run_id = q.text(1);
    r.time_utc = q.text(2);
    r.plan_id = q.text(3);
    r.check_id = q.text(4);
    r.quantity = q.text(5);
    r.value_mm = q.real(6);
    r.expanded_uncertainty_mm = q.real(7);
    r.coverage_factor = q.real(8);
    r.mpe_zone_mm = {q.real(9), q.real(10)};
    r.verdict = parse_verdict(q.text(11), im.path + ": record " + std::to_string(r.record_id));
    r.scan_id = q.text(12);
    r.software_version = q.text(13);
    r.git_commit = q.text(14);
    r.extras_json = q.text(15);
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<std::string> VerificationHistory::check_ids() const {
  Impl::Statement q(*impl_, "SELECT DISTINCT check_id FROM records ORDER BY check_id");
  std::vector<std::string> out;
  while (q.step("listing the check ids")) out.push_back(q.text(0));
  return out;
}

long long VerificationHistory::record_count() const {
  return impl_->query_integer("SELECT count(*) FROM records", "counting the records");
}

std::string VerificationHistory::integrity_check() const {
  Impl::Statement q(*impl_, "PRAGMA integrity_check");
  std::string out;
  while (q.step("checking integrity")) out += (out.empty() ? "" : "; ") + q.text(0);
  return out;
}

}  // namespace tracemet
