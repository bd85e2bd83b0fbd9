// The HTML report in a real browser (issue 7): headless Chromium loads report.html from disk,
// dumps its DOM, renders a screenshot (kept in the scratch directory as a test artefact) and a
// PDF; the page makes no network request (Chromium's NetLog: no request whose top frame is the
// file:// page, other than file: and data:) and logs no console message (CSP violations and
// errors are console messages). Both detectors are first shown to fire on pages that do make a
// request / log an error. Skips with a message when Chromium is not installed.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "core/file_util.h"
#include "core/json_reader.h"
#include "reports/pdf_render.h"
#include "test_util.h"
#include "tools/cli_run.h"

namespace tracemet {
namespace {

namespace fs = std::filesystem;

std::string q(const std::string& s) { return "'" + s + "'"; }

struct BrowserRun {
  int exit_code = -1;
  std::string dom, log;
  Json netlog;
};

// One headless Chromium run on `html` with the flags of ../shared/PITFALLS.md, plus
// `extra` (e.g. --screenshot=...); the DOM on stdout, the console in the log, a NetLog.
BrowserRun browse(const std::string& chromium, const fs::path& html, const fs::path& scratch,
                  const std::string& extra) {
  const fs::path profile = scratch / "profile", dom = scratch / "dom.html",
                 log = scratch / "chromium.log", net = scratch / "netlog.json";
  fs::remove_all(profile);
  const std::string cmd =
      "timeout 120 " + q(chromium) +
      " --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking"
      " --disable-component-update --disable-sync --user-data-dir=" + q(profile.string()) +
      " --enable-logging=stderr --v=0 --log-net-log=" + q(net.string()) + " " + extra +
      " --dump-dom " + q("file://" + fs::absolute(html).string()) + " >" + q(dom.string()) +
      " 2>" + q(log.string());
  const int status = std::system(cmd.c_str());
  BrowserRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.dom = read_file(dom.string());
  r.log = read_file(log.string());
  std::string text = fs::exists(net) ? read_file(net.string()) : std::string("{}");
  try {
    r.netlog = Json::parse(text);
  } catch (const std::exception&) {
    r.netlog = Json::parse(text + "]}");  // a NetLog cut at exit lacks its closing brackets
  }
  return r;
}

// URLs the page itself requested: URL_REQUEST_START_JOB events whose network isolation key is
// the file:// top frame, except file: and data: URLs. (Chromium's own background requests have
// other keys.)
std::vector<std::string> page_requests(const Json& netlog) {
  std::vector<std::string> urls;
  if (!netlog.contains("constants") || !netlog.contains("events")) return urls;
  const int start_job = netlog["constants"]["logEventTypes"].value("URL_REQUEST_START_JOB", -1);
  for (const auto& e : netlog["events"]) {
    if (e.value("type", -2) != start_job || !e.contains("params")) continue;
    const Json& p = e["params"];
    const std::string url = p.value("url", ""), nik = p.value("network_isolation_key", "");
    if (nik.rfind("file://", 0) != 0) continue;
    if (url.rfind("file:", 0) == 0 || url.rfind("data:", 0) == 0) continue;
    urls.push_back(url);
  }
  return urls;
}

std::vector<std::string> console_lines(const std::string& log) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start < log.size()) {
    const std::size_t end = log.find('\n', start);
    const std::string line = log.substr(start, end - start);
    if (line.find(":CONSOLE") != std::string::npos) lines.push_back(line);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return lines;
}

class ReportBrowser : public ::testing::Test {
 protected:
  void SetUp() override {
    chromium_ = reports::find_chromium();
    if (chromium_.empty() && std::getenv("TRACEMET_REQUIRE_BROWSER"))
      FAIL() << "TRACEMET_REQUIRE_BROWSER is set (CI) but Chromium is not installed";
    if (chromium_.empty())
      GTEST_SKIP() << "Chromium is not installed (package 'chromium'; scripts/install-deps.sh "
                      "installs it): the browser test is skipped";
  }
  std::string chromium_;
};

TEST_F(ReportBrowser, DetectorsFireOnAPageThatRequestsAndLogs) {
  const fs::path dir = test::scratch_dir();
  write_file_atomic((dir / "request.html").string(),
                    "<!DOCTYPE html><html><body><img src=\"http://198.51.100.1/x.png\">"
                    "<script>console.error('boom')</script></body></html>");
  const BrowserRun r = browse(chromium_, dir / "request.html", dir, "");
  ASSERT_EQ(r.exit_code, 0) << r.log;
  const auto urls = page_requests(r.netlog);
  ASSERT_EQ(urls.size(), 1u);
  EXPECT_EQ(urls[0], "http://198.51.100.1/x.png");
  EXPECT_FALSE(console_lines(r.log).empty());

  write_file_atomic((dir / "csp.html").string(),
                    "<!DOCTYPE html><html><head><meta http-equiv=\"Content-Security-Policy\" "
                    "content=\"default-src 'none'\"></head><body>"
                    "<img src=\"http://198.51.100.1/x.png\"></body></html>");
  const BrowserRun c = browse(chromium_, dir / "csp.html", dir, "");
  EXPECT_TRUE(page_requests(c.netlog).empty());  // the policy blocks it ...
  EXPECT_FALSE(console_lines(c.log).empty());    // ... and says so on the console
}

TEST_F(ReportBrowser, ReportRendersWithoutNetworkOrConsoleMessages) {
  const fs::path dir = test::scratch_dir();
  auto run = test::run_tracemet("simulate --out " + q((dir / "scan").string()) + " --seed 11", dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string cert =
      (fs::path(TRACEMET_SOURCE_DIR) / "artefacts/certificates/sim_step_master_20_50_100_300um.json")
          .string();
  run = test::run_tracemet("scan " + q((dir / "scan").string()) + " --calib " +
                               q((dir / "scan/truth.json").string()) + " --artefact " + q(cert) +
                               " --mpe-um 1 --out " + q((dir / "out").string()) + " --pdf on",
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;

  // The PDF that `tracemet scan --pdf on` printed.
  const std::string pdf = read_file((dir / "out/report.pdf").string());
  ASSERT_GT(pdf.size(), 10000u);
  EXPECT_EQ(pdf.substr(0, 5), "%PDF-");

  const fs::path shot = dir / "report-screenshot.png";
  const BrowserRun r = browse(chromium_, dir / "out/report.html", dir,
                              "--window-size=1100,3000 --screenshot=" + q(shot.string()));
  ASSERT_EQ(r.exit_code, 0) << r.log;
  EXPECT_GT(fs::file_size(shot), 20000u);  // kept as the test artefact
  EXPECT_NE(r.dom.find("data-verdict=\"pass\""), std::string::npos);
  const Json report = read_json_file((dir / "out/report.json").string());
  for (const auto& s : report["results"]["steps"]["steps"])
    EXPECT_NE(r.dom.find("id=\"step-row-" + s["name"].get<std::string>() + "\""),
              std::string::npos)
        << s["name"];
  for (const char* fig : {"fig-step-profile", "fig-depth-map", "fig-budget-0"})
    EXPECT_NE(r.dom.find(std::string("id=\"") + fig + "\""), std::string::npos) << fig;
  EXPECT_TRUE(page_requests(r.netlog).empty());
  for (const auto& line : console_lines(r.log)) ADD_FAILURE() << "console: " << line;
}

}  // namespace
}  // namespace tracemet
