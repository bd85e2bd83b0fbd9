#include "core/file_util.h"

#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include "core/error.h"

namespace tracemet {
namespace fs = std::filesystem;

std::string lowercase_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

std::string read_file(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw IoError(path + ": is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open for reading (" + std::strerror(errno) + ")");
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) throw IoError(path + ": read failed");
  return os.str();
}

namespace {

std::string temporary_name(const std::string& path) {
  return path + ".tmp-" + std::to_string(::getpid());
}

// Writes `bytes` completely to `tmp`; IoError naming `path` on failure (tmp removed).
void write_temporary(const std::string& path, const std::string& tmp, const std::string& bytes) {
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw IoError(path + ": cannot open for writing (" + std::strerror(errno) + ")");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.flush();
  if (!out) {
    out.close();
    std::remove(tmp.c_str());
    throw IoError(path + ": write failed (disk full?)");
  }
}

}  // namespace

void write_file_atomic(const std::string& path, const std::string& bytes) {
  write_files_atomic({{path, bytes}});
}

void write_files_atomic(const std::vector<std::pair<std::string, std::string>>& path_and_bytes) {
  std::vector<std::string> written;
  try {
    for (const auto& [path, bytes] : path_and_bytes) {
      write_temporary(path, temporary_name(path), bytes);
      written.push_back(temporary_name(path));
    }
  } catch (...) {
    for (const auto& tmp : written) std::remove(tmp.c_str());
    throw;
  }
  for (const auto& [path, bytes] : path_and_bytes) {
    std::error_code ec;
    fs::rename(temporary_name(path), path, ec);
    if (ec) {
      for (const auto& [p, b] : path_and_bytes) fs::remove(temporary_name(p), ec);
      throw IoError(path + ": cannot move the finished file into place");
    }
  }
}

StagedDirectory::StagedDirectory(fs::path final_path) : final_path_(std::move(final_path)) {
  std::error_code ec;
  if (fs::exists(final_path_, ec))
    throw IoError(final_path_.string() +
                  ": already exists; tracemet never overwrites an output directory, choose "
                  "another path or remove it");
  const fs::path parent = final_path_.has_parent_path() ? final_path_.parent_path() : ".";
  if (!fs::is_directory(parent, ec))
    throw IoError(final_path_.string() + ": parent directory '" + parent.string() +
                  "' does not exist");
  staging_path_ = parent / (final_path_.filename().string() + ".partial-" +
                            std::to_string(::getpid()));
  fs::remove_all(staging_path_, ec);
  if (!fs::create_directory(staging_path_, ec) || ec)
    throw IoError(staging_path_.string() + ": cannot create directory (" + ec.message() + ")");
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_path_, ec);
  }
}

void StagedDirectory::commit() {
  std::error_code ec;
  fs::rename(staging_path_, final_path_, ec);
  if (ec)
    throw IoError(final_path_.string() + ": cannot move the finished directory into place (" +
                  ec.message() + ")");
  committed_ = true;
}

}  // namespace tracemet
