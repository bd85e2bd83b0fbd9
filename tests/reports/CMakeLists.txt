# SVG helpers, escaping, base64 (unit).
tracemet_add_test(reports svg_plot_test LABELS unit LIBS tracemet_reports)
# `tracemet scan` / `tracemet report` end to end on a simulated step master (~40 s): JSON Schema
# validation (Debian python3-jsonschema), field values, escaping, re-run determinism, changed
# inputs, bad inputs.
tracemet_add_test(reports report_cli_test LABELS integration TIMEOUT 900
  LIBS tracemet_reports tracemet_io tracemet_core opencv_imgcodecs)
add_dependencies(test_reports_report_cli_test tracemet)
# Headless Chromium loads the report: DOM, screenshot, PDF, no network request, no console
# message (skips with a message when Chromium is not installed; CI installs it).
tracemet_add_test(reports report_browser_test LABELS browser TIMEOUT 900
  LIBS tracemet_reports tracemet_io tracemet_core)
add_dependencies(test_reports_report_browser_test tracemet)
