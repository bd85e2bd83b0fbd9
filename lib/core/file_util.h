// File helpers that implement the output policy: outputs appear atomically (temporary name,
// then rename) and existing outputs are never half-overwritten; inputs are only read.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace tracemet {

// The extension of `path` in lower case, with its dot (".stl"), "" when it has none. For
// readers that choose a format by extension.
[[nodiscard]] std::string lowercase_extension(const std::string& path);

// Whole file as bytes. IoError naming the path if it cannot be opened or read.
[[nodiscard]] std::string read_file(const std::string& path);

// Writes `bytes` to "<path>.tmp-<pid>" and renames it onto `path`, so a reader sees either the
// old file or the complete new one. Creates no directories. IoError on failure (the temporary
// file is removed).
void write_file_atomic(const std::string& path, const std::string& bytes);

// Writes several files so that a failure leaves none of them changed: every file is first
// written completely under a temporary name (this is where a full disk or a missing directory
// fails, and then all temporaries are removed), and only then are they renamed into place.
// IoError naming the file that failed.
void write_files_atomic(const std::vector<std::pair<std::string, std::string>>& path_and_bytes);

// A directory that is built under a temporary name next to its final path and renamed into
// place by commit(). If commit() is never called (an exception escaped), the destructor
// removes the temporary tree, so a failed run leaves no partial output.
class StagedDirectory {
 public:
  // Throws IoError if `final_path` already exists (raw data is never overwritten) or if the
  // temporary directory cannot be created.
  explicit StagedDirectory(std::filesystem::path final_path);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  // Where to write while staging.
  [[nodiscard]] const std::filesystem::path& path() const { return staging_path_; }
  [[nodiscard]] const std::filesystem::path& final_path() const { return final_path_; }
  // Renames the staging directory to the final path. IoError on failure.
  void commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path staging_path_;
  bool committed_ = false;
};

}  // namespace tracemet
