// Fixed-width little- and big-endian loads and stores for the binary readers and writers of
// lib/io (STL, PLY, PCD). Byte by byte through an unsigned integer of the same width, so they
// are correct on any host and need no alignment; callers check the bounds first.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

namespace tracemet {
namespace byte_order_detail {

template <std::size_t N>
struct Unsigned;
template <>
struct Unsigned<1> {
  using type = std::uint8_t;
};
template <>
struct Unsigned<2> {
  using type = std::uint16_t;
};
template <>
struct Unsigned<4> {
  using type = std::uint32_t;
};
template <>
struct Unsigned<8> {
  using type = std::uint64_t;
};

}  // namespace byte_order_detail

// The sizeof(T) bytes at p as a little-endian T (an arithmetic type).
template <typename T>
[[nodiscard]] T load_le(const char* p) {
  static_assert(std::is_arithmetic_v<T>);
  using U = typename byte_order_detail::Unsigned<sizeof(T)>::type;
  U u = 0;
  for (int i = static_cast<int>(sizeof(T)) - 1; i >= 0; --i)
    u = static_cast<U>((u << 8) | static_cast<unsigned char>(p[i]));
  T value;
  std::memcpy(&value, &u, sizeof(T));
  return value;
}

// The sizeof(T) bytes at p as a big-endian T.
template <typename T>
[[nodiscard]] T load_be(const char* p) {
  char reversed[sizeof(T)];
  for (std::size_t i = 0; i < sizeof(T); ++i) reversed[i] = p[sizeof(T) - 1 - i];
  return load_le<T>(reversed);
}

// Appends `value` as sizeof(T) little-endian bytes.
template <typename T>
void append_le(std::string& out, T value) {
  static_assert(std::is_arithmetic_v<T>);
  using U = typename byte_order_detail::Unsigned<sizeof(T)>::type;
  U u;
  std::memcpy(&u, &value, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i)
    out.push_back(static_cast<char>((u >> (8 * i)) & 0xff));
}

}  // namespace tracemet
