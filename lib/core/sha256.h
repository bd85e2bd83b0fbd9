// SHA-256 (FIPS 180-4) for the provenance hashes in scan manifests and reports. Written here
// because none of the project's dependencies exposes it (OpenSSL is not one of them); checked
// against the FIPS 180-2 example vectors in tests/core.
#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace tracemet {

class Sha256 {
 public:
  Sha256();
  void update(const void* data, std::size_t size);
  void update(const std::string& bytes) { update(bytes.data(), bytes.size()); }
  // Lower-case hex digest; the object must not be updated afterwards.
  [[nodiscard]] std::string hex_digest();

 private:
  void compress(const std::uint8_t* block);
  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffer_size_ = 0;
  std::uint64_t total_bytes_ = 0;
};

[[nodiscard]] std::string sha256_hex(const std::string& bytes);
// Hash of a file's bytes; IoError if it cannot be read.
[[nodiscard]] std::string sha256_file_hex(const std::string& path);

}  // namespace tracemet
