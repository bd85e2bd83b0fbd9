// What the running program was built from, for the provenance of reports. Generated at build
// time (reports/build_info.cmake) so that a new commit rebuilds this one file only.
#pragma once

namespace tracemet::reports {

// `git rev-parse HEAD` of the source tree at build time, or "unknown" outside a git checkout.
[[nodiscard]] const char* build_git_commit();
// Whether tracked files differed from that commit when the program was built.
[[nodiscard]] bool build_git_dirty();

}  // namespace tracemet::reports
