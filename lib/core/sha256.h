// SHA-256 (FIPS 180-4) for the provenance hashes in scan manifests and reports, computed by
// OpenSSL's libcrypto (EVP; SHA-NI / AVX2 code paths, ~10x the portable C implementation that
// was here before: every frame of a scan is hashed on every read, and a report hashes them all).
// Checked against the FIPS 180-2 example vectors in tests/core.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

namespace tracemet {

class Sha256 {
 public:
  Sha256();  // tracemet::Error if libcrypto cannot make a SHA-256 context
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(const void* data, std::size_t size);
  void update(const std::string& bytes) { update(bytes.data(), bytes.size()); }
  // Lower-case hex digest; the object must not be updated afterwards.
  [[nodiscard]] std::string hex_digest();

 private:
  struct Context;
  std::unique_ptr<Context> context_;
};

[[nodiscard]] std::string sha256_hex(const std::string& bytes);
// Hash of a file's bytes; IoError if it cannot be read.
[[nodiscard]] std::string sha256_file_hex(const std::string& path);

}  // namespace tracemet
