// PDF of the HTML report, printed by headless Chromium (package `chromium`; the flags of
// ../shared/PITFALLS.md keep it off the network) with the report's A4 print CSS.
//
// Failure modes: find_chromium() returns "" when no browser is installed (the caller says so
// and goes on: the PDF is optional); render_pdf() throws IoError naming the browser and its
// exit status when it fails or exceeds the time limit, and leaves no partial PDF behind.
#pragma once

#include <string>

namespace tracemet::reports {

// $TRACEMET_CHROMIUM if set and executable, else the first of chromium, chromium-browser,
// google-chrome on PATH; "" if none.
[[nodiscard]] std::string find_chromium();

struct PdfOptions {
  std::string chromium;        // the browser executable (find_chromium())
  double timeout_s = 120.0;    // > 0
};

// Prints `html_path` to `pdf_path` (written atomically).
void render_pdf(const std::string& html_path, const std::string& pdf_path,
                const PdfOptions& options);

}  // namespace tracemet::reports
