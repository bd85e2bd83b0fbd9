// Helper process of verification_history_test: appends records to a history the way concurrent
// `tracemet verify` runs would, opening the file anew for every transaction.
//   history_append_helper DB RUN_PREFIX TRANSACTIONS RECORDS_PER_TRANSACTION
// Exit code 0 when every transaction was appended, the tracemet exit code otherwise.
#include <cstdio>
#include <string>
#include <vector>

#include "core/error.h"
#include "evaluate/verification_history.h"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s DB RUN_PREFIX TRANSACTIONS RECORDS_PER_TRANSACTION\n", argv[0]);
    return 2;
  }
  const std::string db = argv[1], prefix = argv[2];
  const int transactions = std::stoi(argv[3]), per_transaction = std::stoi(argv[4]);
  try {
    for (int t = 0; t < transactions; ++t) {
      tracemet::VerificationHistory history(db);
      std::vector<tracemet::HistoryRecord> records;
      for (int i = 0; i < per_transaction; ++i) {
        tracemet::HistoryRecord r;
        r.run_id = prefix + "-" + std::to_string(t);
        r.time_utc = tracemet::utc_now_iso8601();
        r.plan_id = "concurrency";
        r.check_id = "step_error.L" + std::to_string(i);
        r.quantity = "step height error";
        r.value_mm = 1e-4 * i;
        r.expanded_uncertainty_mm = 1e-4;
        r.mpe_zone_mm = tracemet::ToleranceZone::symmetric(1e-3);
        r.verdict = tracemet::Verdict::kPass;
        r.software_version = "helper";
        records.push_back(r);
      }
      history.append(records);
    }
  } catch (const tracemet::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(e.exit_code());
  }
  return 0;
}
