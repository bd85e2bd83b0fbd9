// The verification history: one SQLite database file that `tracemet verify` appends one record
// per check and run to, and that the trend report (control charts, evaluate/control_chart.h)
// reads back. Issue 8; the schema is in docs/formats.md "Verification history".
//
// Identification: PRAGMA application_id = kHistoryApplicationId ('TMVH'), PRAGMA user_version
// = the schema version, and a `meta` table that says the same in words. Any other file is
// refused before anything is written to it:
//   - a file that is not an SQLite database (a text file, a PLY, ...),
//   - an SQLite database of another application (other application_id, or tables without ours),
//   - a tracemet history of a newer schema than this program knows.
// The error is an InputError naming the file; the file's bytes stay as they were. A missing
// file, a 0-byte file and an SQLite database without any table are initialised as a new
// history (a 0-byte file is also what a concurrent `tracemet verify` sees while it creates
// the database, so the two must be treated alike).
//
// Older schemas are migrated on open, in one transaction: a failed migration leaves the file
// at its old version and throws.
//
// Concurrency: the database runs in WAL journal mode, every write is one BEGIN IMMEDIATE
// transaction and every connection has a busy timeout, so concurrent processes appending to
// the same file wait for each other instead of failing (SQLite's file locks serialise them;
// this holds on a local file system, not on NFS, which SQLite's WAL mode does not support).
// append() writes all its records or none: a record that is invalid or conflicts with one
// already stored rolls the whole call back.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/utc_time.h"  // utc_now_iso8601() for HistoryRecord::time_utc
#include "evaluate/decision.h"

namespace tracemet {

// 'T' 'M' 'V' 'H' (tracemet verification history), stored in the database header.
inline constexpr int kHistoryApplicationId = 0x544D5648;
// The schema this program writes. 1: the first nightly layout (micrometres, symmetric MPE
// only, table `checks`); 2: lengths in mm, tolerance zone lower/upper, git commit, extras JSON,
// table `records`. docs/formats.md documents both and the migration.
inline constexpr int kHistorySchemaVersion = 2;

// One check of one run. Lengths in mm; the linearity check is recorded as its largest
// deviation from the fitted line in mm (its MPE in % of full scale converted by the run's full
// scale; the percentages go into extras_json), so that every value in the history is a length.
struct HistoryRecord {
  long long record_id = 0;  // assigned by the database on append (ignored by append())
  std::string run_id;       // one `tracemet verify` run; unique per (run_id, check_id)
  std::string time_utc;     // ISO 8601 UTC, "2025-01-31T02:00:00Z" (fractional seconds allowed)
  std::string plan_id;      // the verification plan's id
  std::string check_id;     // e.g. "step_error.L2", "linearity", "flatness_error"
  std::string quantity;     // what value_mm is, e.g. "step height error"
  double value_mm = 0.0;    // the measured value of the check quantity
  double expanded_uncertainty_mm = 0.0;  // U, >= 0
  double coverage_factor = 2.0;          // k of U, > 0
  ToleranceZone mpe_zone_mm;  // the MPE as a tolerance zone [lower, upper], lower <= upper
  Verdict verdict = Verdict::kInconclusive;  // of the plan's decision rule
  std::string scan_id;                       // the scan's id (SHA-256 of its manifest)
  std::string software_version;              // e.g. "tracemet 0.1.0"
  std::string git_commit;                    // of the software, "" when unknown
  std::string extras_json = "{}";            // free JSON object (rule, E_n, percentages, ...)
};

// "pass" / "fail" / "inconclusive" → Verdict; InputError "<where>: unknown verdict ..." else.
[[nodiscard]] Verdict parse_verdict(const std::string& name, const std::string& where);

struct HistoryOpenOptions {
  // Create the file when it does not exist (false: IoError naming it).
  bool create_if_missing = true;
  // How long a connection waits for another process's write lock before giving up with an
  // IoError, ms. > 0. A nightly run appends a few dozen records in milliseconds; the default
  // leaves room for a slow disk and many concurrent runs.
  int busy_timeout_ms = 60000;
  void validate() const;
};

// What opening did.
struct HistoryOpenSummary {
  bool created = false;           // the file was initialised as a new history by this open
  int migrated_from_version = 0;  // schema version before the migration, 0 = none
  std::string journal_mode;       // "wal" after a successful open
};

// One open connection to a history file. Not for use from two threads at once; concurrent
// writers are separate objects (processes or threads), which SQLite serialises.
class VerificationHistory {
 public:
  // Opens (creating or migrating as described above) the history at `path`.
  // InputError: not a tracemet history, newer schema, or a migration that fails on the data.
  // IoError: cannot create/open/read the file, missing with create_if_missing = false, or the
  // lock is not obtained within busy_timeout_ms.
  explicit VerificationHistory(const std::string& path, const HistoryOpenOptions& options = {});
  ~VerificationHistory();
  VerificationHistory(VerificationHistory&&) noexcept;
  VerificationHistory& operator=(VerificationHistory&&) noexcept;
  VerificationHistory(const VerificationHistory&) = delete;
  VerificationHistory& operator=(const VerificationHistory&) = delete;

  // Appends every record in one IMMEDIATE transaction. InputError "<path>: record i (<check
  // id>): <what>" for an invalid record (empty run/check id, bad time, non-finite number,
  // U < 0, k <= 0, lower > upper, extras not a JSON object, the same (run, check) twice in the
  // call or already stored); IoError for a database failure. Either way nothing is stored.
  void append(const std::vector<HistoryRecord>& records);

  // Every record of `check_id` (of every plan when plan_id is empty), oldest first (by time,
  // then by insertion order).
  [[nodiscard]] std::vector<HistoryRecord> history(const std::string& check_id,
                                                   const std::string& plan_id = "") const;
  // The distinct check ids, sorted.
  [[nodiscard]] std::vector<std::string> check_ids() const;
  [[nodiscard]] long long record_count() const;
  // The result of PRAGMA integrity_check: "ok" for a sound file.
  [[nodiscard]] std::string integrity_check() const;

  [[nodiscard]] const std::string& path() const;
  [[nodiscard]] const HistoryOpenSummary& open_summary() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tracemet
