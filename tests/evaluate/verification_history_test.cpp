// The verification history database (evaluate/verification_history.h): create, reopen, append,
// query; refusal of files that are not a tracemet history (bytes unchanged); migration from
// schema 1; all-or-nothing appends; two processes appending to one file at the same time.
#include "evaluate/verification_history.h"

#include <gtest/gtest.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "test_util.h"

extern char** environ;

namespace tracemet {
namespace {

namespace fs = std::filesystem;

HistoryRecord make_record(const std::string& run, const std::string& time, const std::string& check,
                          double value_mm) {
  HistoryRecord r;
  r.run_id = run;
  r.time_utc = time;
  r.plan_id = "plan-a";
  r.check_id = check;
  r.quantity = "step height error";
  r.value_mm = value_mm;
  r.expanded_uncertainty_mm = 0.12e-3;
  r.coverage_factor = 2.0;
  r.mpe_zone_mm = ToleranceZone::symmetric(1e-3);
  r.verdict = Verdict::kPass;
  r.scan_id = "sha256:" + run;
  r.software_version = "tracemet 0.1.0";
  r.git_commit = "e2c2e28";
  r.extras_json = R"({"en": 0.4})";
  return r;
}

// Runs SQL on a raw connection (to build foreign files and old layouts, and to read pragmas).
void raw_sql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  const std::string message = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(db);
  ASSERT_EQ(rc, SQLITE_OK) << message;
}

long long raw_integer(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr), SQLITE_OK) << sql;
  const long long v = sqlite3_step(st) == SQLITE_ROW ? sqlite3_column_int64(st, 0) : -1;
  sqlite3_finalize(st);
  sqlite3_close(db);
  return v;
}

TEST(VerificationHistory, CreatesReopensAppendsAndQueriesInTimeOrder) {
  const std::string path = (test::scratch_dir() / "history.sqlite").string();
  {
    VerificationHistory h(path);
    EXPECT_TRUE(h.open_summary().created);
    EXPECT_EQ(h.open_summary().journal_mode, "wal");
    EXPECT_EQ(h.record_count(), 0);
    // Run 2 is appended first but is older: queries order by time, not insertion.
    h.append({make_record("run-2", "2025-01-02T02:00:00Z", "step_error.L1", 0.2e-3),
              make_record("run-2", "2025-01-02T02:00:00Z", "linearity", 0.01e-3)});
    h.append({make_record("run-1", "2025-01-01T02:00:00.250Z", "step_error.L1", -0.1e-3)});
  }
  VerificationHistory h(path);
  EXPECT_FALSE(h.open_summary().created);
  EXPECT_EQ(h.open_summary().migrated_from_version, 0);
  EXPECT_EQ(h.record_count(), 3);
  EXPECT_EQ(h.check_ids(), (std::vector<std::string>{"linearity", "step_error.L1"}));
  const auto l1 = h.history("step_error.L1");
  ASSERT_EQ(l1.size(), 2u);
  EXPECT_EQ(l1[0].run_id, "run-1");
  EXPECT_EQ(l1[1].run_id, "run-2");
  // Every field round-trips; doubles are stored as IEEE doubles, so exactly.
  const HistoryRecord expected =
      make_record("run-2", "2025-01-02T02:00:00Z", "step_error.L1", 0.2e-3);
  EXPECT_EQ(l1[1].time_utc, expected.time_utc);
  EXPECT_EQ(l1[1].plan_id, expected.plan_id);
  EXPECT_EQ(l1[1].quantity, expected.quantity);
  EXPECT_EQ(l1[1].value_mm, expected.value_mm);
  EXPECT_EQ(l1[1].expanded_uncertainty_mm, expected.expanded_uncertainty_mm);
  EXPECT_EQ(l1[1].coverage_factor, expected.coverage_factor);
  EXPECT_EQ(l1[1].mpe_zone_mm.lower, expected.mpe_zone_mm.lower);
  EXPECT_EQ(l1[1].mpe_zone_mm.upper, expected.mpe_zone_mm.upper);
  EXPECT_EQ(l1[1].verdict, Verdict::kPass);
  EXPECT_EQ(l1[1].scan_id, expected.scan_id);
  EXPECT_EQ(l1[1].software_version, expected.software_version);
  EXPECT_EQ(l1[1].git_commit, expected.git_commit);
  EXPECT_EQ(l1[1].extras_json, expected.extras_json);
  EXPECT_TRUE(h.history("step_error.L1", "another-plan").empty());
  EXPECT_EQ(h.history("step_error.L1", "plan-a").size(), 2u);
  EXPECT_EQ(h.integrity_check(), "ok");
  EXPECT_EQ(raw_integer(path, "PRAGMA application_id"), kHistoryApplicationId);
  EXPECT_EQ(raw_integer(path, "PRAGMA user_version"), kHistorySchemaVersion);
}

TEST(VerificationHistory, FailingAppendLeavesTheDatabaseAsItWas) {
  const std::string path = (test::scratch_dir() / "history.sqlite").string();
  VerificationHistory h(path);
  h.append({make_record("run-1", "2025-01-01T02:00:00Z", "step_error.L1", 0.1e-3)});
  // The third record conflicts with a stored one: the database refuses it after two inserts,
  // and the rollback removes those two as well.
  const std::string conflict = test::input_error_message([&] {
    h.append({make_record("run-2", "2025-01-02T02:00:00Z", "step_error.L1", 0.1e-3),
              make_record("run-2", "2025-01-02T02:00:00Z", "step_error.L2", 0.1e-3),
              make_record("run-1", "2025-01-02T02:00:00Z", "step_error.L1", 0.1e-3)});
  });
  EXPECT_NE(conflict.find("already has this check"), std::string::npos) << conflict;
  EXPECT_EQ(h.record_count(), 1);

  HistoryRecord bad = make_record("run-3", "2025-01-03T02:00:00Z", "step_error.L1", NAN);
  EXPECT_NE(test::input_error_message([&] { h.append({bad}); }).find("value_mm is not finite"),
            std::string::npos);
  bad = make_record("run-3", "2025-01-03 02:00", "step_error.L1", 0.0);
  EXPECT_NE(test::input_error_message([&] { h.append({bad}); }).find("time_utc"),
            std::string::npos);
  bad = make_record("run-3", "2025-01-03T02:00:00Z", "step_error.L1", 0.0);
  bad.extras_json = "[1, 2]";
  EXPECT_NE(test::input_error_message([&] { h.append({bad}); }).find("JSON object"),
            std::string::npos);
  bad.extras_json = "{}";
  EXPECT_NE(test::input_error_message([&] {
              h.append({bad, bad});
            }).find("twice"),
            std::string::npos);
  EXPECT_EQ(h.record_count(), 1);
  EXPECT_EQ(h.integrity_check(), "ok");
}

// A file that is not ours: InputError naming it, and not one byte changed.
void expect_refused_untouched(const std::string& path, const std::string& expected_text) {
  const std::string before = read_file(path);
  const std::string message = test::input_error_message([&] { VerificationHistory h(path); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find(expected_text), std::string::npos) << message;
  EXPECT_EQ(read_file(path), before);
  EXPECT_FALSE(fs::exists(path + "-wal"));
}

TEST(VerificationHistory, RefusesAForeignSqliteDatabaseAndLeavesItUntouched) {
  const std::string path = (test::scratch_dir() / "inventory.sqlite").string();
  raw_sql(path,
          "CREATE TABLE parts (id INTEGER PRIMARY KEY, name TEXT);"
          "INSERT INTO parts (name) VALUES ('gauge block');");
  expect_refused_untouched(path, "not a tracemet verification history");
  // Another application's id, with a table called like ours.
  const std::string other = (test::scratch_dir() / "other.sqlite").string();
  raw_sql(other, "PRAGMA application_id = 1234; CREATE TABLE records (x);");
  expect_refused_untouched(other, "application_id 0x000004D2");
}

TEST(VerificationHistory, RefusesATextFileAndANewerSchemaAndLeavesThemUntouched) {
  const fs::path dir = test::scratch_dir();
  const std::string text = (dir / "notes.txt").string();
  write_file_atomic(text, "run 1: all fine\nrun 2: all fine\n");
  expect_refused_untouched(text, "not an SQLite database file");
  // Shorter than an SQLite header.
  const std::string tiny = (dir / "tiny.sqlite").string();
  write_file_atomic(tiny, "x");
  expect_refused_untouched(tiny, "not an SQLite database file");

  const std::string newer = (dir / "newer.sqlite").string();
  raw_sql(newer, "PRAGMA application_id = " + std::to_string(kHistoryApplicationId) +
                     "; PRAGMA user_version = " + std::to_string(kHistorySchemaVersion + 1) +
                     "; CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT);");
  expect_refused_untouched(newer, "newer than this tracemet");
}

TEST(VerificationHistory, AnEmptyFileBecomesANewHistory) {
  const std::string path = (test::scratch_dir() / "empty.sqlite").string();
  write_file_atomic(path, "");
  VerificationHistory h(path);
  EXPECT_TRUE(h.open_summary().created);
  EXPECT_EQ(h.record_count(), 0);
}

TEST(VerificationHistory, MissingFileWithoutCreateIsAnIoError) {
  const std::string path = (test::scratch_dir() / "absent.sqlite").string();
  HistoryOpenOptions options;
  options.create_if_missing = false;
  EXPECT_THROW(VerificationHistory(path, options), IoError);
  EXPECT_FALSE(fs::exists(path));
}

// Schema 1 as docs/formats.md describes it (the first nightly layout: micrometres, a symmetric
// MPE, no git commit, table `checks`).
void write_schema1(const std::string& path, const std::string& rows) {
  raw_sql(path, "PRAGMA application_id = " + std::to_string(kHistoryApplicationId) +
                    "; PRAGMA user_version = 1;"
                    "CREATE TABLE meta (key TEXT PRIMARY KEY NOT NULL, value TEXT NOT NULL);"
                    "INSERT INTO meta VALUES ('application', 'tracemet.verification_history'),"
                    "  ('schema_version', '1');"
                    "CREATE TABLE checks (id INTEGER PRIMARY KEY, run_id TEXT NOT NULL,"
                    "  time_utc TEXT NOT NULL, plan_id TEXT NOT NULL, check_id TEXT NOT NULL,"
                    "  quantity TEXT NOT NULL, value_um REAL NOT NULL, U_um REAL NOT NULL,"
                    "  k REAL NOT NULL, mpe_um REAL NOT NULL, verdict TEXT NOT NULL,"
                    "  scan_id TEXT NOT NULL, software_version TEXT NOT NULL);" +
                    rows);
}

TEST(VerificationHistory, MigratesSchema1ToTheCurrentSchema) {
  const std::string path = (test::scratch_dir() / "v1.sqlite").string();
  write_schema1(path,
                "INSERT INTO checks (run_id, time_utc, plan_id, check_id, quantity, value_um,"
                " U_um, k, mpe_um, verdict, scan_id, software_version) VALUES"
                " ('r2', '2024-12-02T02:00:00Z', 'p', 'step_error.L1', 'step height error',"
                "  0.25, 0.12, 2, 1.5, 'pass', 's2', 'tracemet 0.0.9'),"
                " ('r1', '2024-12-01T02:00:00Z', 'p', 'step_error.L1', 'step height error',"
                "  -0.5, 0.1, 2, 1.5, 'pass', 's1', 'tracemet 0.0.9');");
  {
    VerificationHistory h(path);
    EXPECT_EQ(h.open_summary().migrated_from_version, 1);
    EXPECT_FALSE(h.open_summary().created);
    const auto rows = h.history("step_error.L1");
    ASSERT_EQ(rows.size(), 2u);
    EXPECT_EQ(rows[0].run_id, "r1");
    // µm / 1000 in SQLite and in C++ are the same IEEE operation: equal to the last bit.
    EXPECT_EQ(rows[0].value_mm, -0.5 / 1000.0);
    EXPECT_EQ(rows[1].value_mm, 0.25 / 1000.0);
    EXPECT_EQ(rows[1].expanded_uncertainty_mm, 0.12 / 1000.0);
    EXPECT_EQ(rows[1].mpe_zone_mm.lower, -1.5 / 1000.0);
    EXPECT_EQ(rows[1].mpe_zone_mm.upper, 1.5 / 1000.0);
    EXPECT_EQ(rows[1].git_commit, "");
    EXPECT_NE(rows[1].extras_json.find("migrated_from_schema"), std::string::npos);
    // New records go in after the migration.
    h.append({make_record("r3", "2024-12-03T02:00:00Z", "step_error.L1", 0.0)});
    EXPECT_EQ(h.record_count(), 3);
    EXPECT_EQ(h.integrity_check(), "ok");
  }
  EXPECT_EQ(raw_integer(path, "PRAGMA user_version"), kHistorySchemaVersion);
  EXPECT_EQ(raw_integer(path, "SELECT count(*) FROM sqlite_master WHERE name = 'checks'"), 0);
  EXPECT_EQ(raw_integer(path, "SELECT value FROM meta WHERE key = 'schema_version'"),
            kHistorySchemaVersion);
  VerificationHistory reopened(path);
  EXPECT_EQ(reopened.open_summary().migrated_from_version, 0);
}

TEST(VerificationHistory, AMigrationThatFailsOnTheDataLeavesTheFileAtItsOldSchema) {
  const std::string path = (test::scratch_dir() / "v1-dup.sqlite").string();
  // Schema 1 had no uniqueness: one run holding a check twice cannot become schema 2.
  write_schema1(path,
                "INSERT INTO checks (run_id, time_utc, plan_id, check_id, quantity, value_um,"
                " U_um, k, mpe_um, verdict, scan_id, software_version) VALUES"
                " ('r1', '2024-12-01T02:00:00Z', 'p', 'c', 'q', 1, 0.1, 2, 2, 'pass', 's', 'v'),"
                " ('r1', '2024-12-01T02:00:00Z', 'p', 'c', 'q', 2, 0.1, 2, 2, 'pass', 's', 'v');");
  const std::string before = read_file(path);
  const std::string message = test::input_error_message([&] { VerificationHistory h(path); });
  EXPECT_NE(message.find("migrating the history from schema 1 to 2"), std::string::npos) << message;
  EXPECT_EQ(read_file(path), before);
  EXPECT_EQ(raw_integer(path, "PRAGMA user_version"), 1);
}

// Two `tracemet verify`-like processes append to one (not yet existing) history at once.
TEST(VerificationHistory, TwoProcessesAppendingAtOnceBothSucceed) {
  constexpr int kTransactions = 50;          // per process, each opening the file anew
  constexpr int kRecordsPerTransaction = 4;  // 200 records per process
  const std::string path = (test::scratch_dir() / "shared.sqlite").string();
  const std::string helper = HISTORY_APPEND_HELPER;
  std::vector<pid_t> pids;
  for (const std::string prefix : {"A", "B"}) {
    const std::string transactions = std::to_string(kTransactions);
    const std::string records = std::to_string(kRecordsPerTransaction);
    std::vector<char*> argv = {
        const_cast<char*>(helper.c_str()),  const_cast<char*>(path.c_str()),
        const_cast<char*>(prefix.c_str()),  const_cast<char*>(transactions.c_str()),
        const_cast<char*>(records.c_str()), nullptr};
    pid_t pid = 0;
    ASSERT_EQ(posix_spawn(&pid, helper.c_str(), nullptr, nullptr, argv.data(), environ), 0);
    pids.push_back(pid);
  }
  for (pid_t pid : pids) {
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0) << "a helper process failed (see its stderr above)";
  }
  VerificationHistory h(path);
  EXPECT_EQ(h.record_count(), 2 * kTransactions * kRecordsPerTransaction);
  EXPECT_EQ(h.integrity_check(), "ok");
  for (const std::string prefix : {"A", "B"})
    EXPECT_EQ(
        raw_integer(path, "SELECT count(*) FROM records WHERE run_id LIKE '" + prefix + "-%'"),
        kTransactions * kRecordsPerTransaction);
  EXPECT_EQ(h.check_ids().size(), static_cast<std::size_t>(kRecordsPerTransaction));
}

TEST(VerificationHistory, Iso8601Validation) {
  EXPECT_TRUE(is_utc_iso8601("2025-01-31T23:59:60Z"));
  EXPECT_TRUE(is_utc_iso8601("2025-01-31T02:00:00.125Z"));
  EXPECT_FALSE(is_utc_iso8601("2025-01-31T02:00:00"));        // no zone
  EXPECT_FALSE(is_utc_iso8601("2025-01-31T02:00:00+01:00"));  // not UTC
  EXPECT_FALSE(is_utc_iso8601("2025-13-01T02:00:00Z"));
  EXPECT_FALSE(is_utc_iso8601("2025-01-31T02:00:00.Z"));
  EXPECT_TRUE(is_utc_iso8601(utc_now_iso8601()));
}

}  // namespace
}  // namespace tracemet
