#include "reports/pdf_render.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>
#include <vector>

#include "core/error.h"

extern char** environ;

namespace tracemet::reports {

namespace fs = std::filesystem;

namespace {

bool executable(const fs::path& p) { return ::access(p.c_str(), X_OK) == 0 && fs::is_regular_file(p); }

// file:// URL of an absolute path, percent-encoding every byte but unreserved ones and '/'.
std::string file_url(const fs::path& path) {
  static const char* hex = "0123456789ABCDEF";
  std::string url = "file://";
  for (const unsigned char c : fs::absolute(path).string()) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '.' || c == '_' || c == '~') {
      url += static_cast<char>(c);
    } else {
      url += '%';
      url += hex[c >> 4];
      url += hex[c & 15];
    }
  }
  return url;
}

}  // namespace

std::string find_chromium() {
  if (const char* env = std::getenv("TRACEMET_CHROMIUM"); env && *env)
    return executable(env) ? std::string(env) : std::string();
  const char* path = std::getenv("PATH");
  const std::string dirs = path ? path : "/usr/bin:/bin";
  for (const char* name : {"chromium", "chromium-browser", "google-chrome"}) {
    std::size_t start = 0;
    while (start <= dirs.size()) {
      const std::size_t colon = dirs.find(':', start);
      const std::string dir = dirs.substr(start, colon == std::string::npos ? std::string::npos
                                                                             : colon - start);
      if (!dir.empty() && executable(fs::path(dir) / name)) return (fs::path(dir) / name).string();
      if (colon == std::string::npos) break;
      start = colon + 1;
    }
  }
  return "";
}

void render_pdf(const std::string& html_path, const std::string& pdf_path,
                const PdfOptions& options) {
  if (options.chromium.empty()) throw IoError("PDF: no Chromium executable given");
  if (!(options.timeout_s > 0.0)) throw InputError("PdfOptions.timeout_s: must be > 0");
  // A fresh profile per run (PITFALLS.md), removed afterwards.
  char profile_template[] = "/tmp/tracemet-chromium-XXXXXX";
  const char* profile = ::mkdtemp(profile_template);
  if (!profile) throw IoError("PDF: cannot create a temporary Chromium profile directory");
  const std::string tmp_pdf = pdf_path + ".tmp-" + std::to_string(::getpid());
  const std::string url = file_url(html_path);
  std::vector<std::string> args = {options.chromium,
                                   "--headless",
                                   "--no-sandbox",
                                   "--disable-gpu",
                                   "--no-first-run",
                                   "--disable-background-networking",
                                   "--disable-component-update",
                                   "--disable-sync",
                                   "--user-data-dir=" + std::string(profile),
                                   "--no-pdf-header-footer",
                                   "--print-to-pdf=" + tmp_pdf,
                                   url};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  // The browser's chatter goes to a log in the profile directory, not to our output.
  const std::string log = std::string(profile) + "/chromium.log";
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  // Its own process group, so that a time-out kills the renderer processes too.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, options.chromium.c_str(), &actions, &attr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  auto cleanup = [&] {
    std::error_code ec;
    fs::remove_all(profile, ec);
    fs::remove(tmp_pdf, ec);
  };
  if (rc != 0) {
    cleanup();
    throw IoError("PDF: cannot start " + options.chromium);
  }
  int status = 0;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration<double>(options.timeout_s);
  while (true) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(-pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      cleanup();
      throw IoError("PDF: " + options.chromium + " did not finish within " +
                    std::to_string(options.timeout_s) + " s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::error_code ec;
  const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::exists(tmp_pdf) &&
                  fs::file_size(tmp_pdf, ec) > 0;
  if (!ok) {
    cleanup();
    throw IoError("PDF: " + options.chromium + " failed (exit status " +
                  std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ") printing " +
                  html_path);
  }
  fs::rename(tmp_pdf, pdf_path, ec);
  if (ec) {
    cleanup();
    throw IoError("PDF: cannot move the PDF to " + pdf_path + ": " + ec.message());
  }
  fs::remove_all(profile, ec);
}

}  // namespace tracemet::reports
