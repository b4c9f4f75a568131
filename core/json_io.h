#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "alper/core/error.h"

namespace alper {

// Parses a JSON file; errors name the file and the parse position.
nlohmann::json LoadJsonFile(const std::string& path);
// Writes through a temporary file and a rename, so a reader never sees half a
// file and a failed write leaves the old one intact.
void SaveJsonFileAtomic(const std::string& path, const nlohmann::json& j);

// Finds a dotted key path ("sun.elevation_deg") or returns nullptr.
const nlohmann::json* JsonFind(const nlohmann::json& j, const std::string& key_path);

namespace detail {
template <typename T>
const char* JsonTypeName() {
  if constexpr (std::is_same_v<T, bool>) return "a boolean";
  else if constexpr (std::is_integral_v<T>) return "an integer";
  else if constexpr (std::is_floating_point_v<T>) return "a number";
  else if constexpr (std::is_same_v<T, std::string>) return "a string";
  else return "a value of the expected type";
}
template <typename T>
bool JsonHasType(const nlohmann::json& v) {
  if constexpr (std::is_same_v<T, bool>) return v.is_boolean();
  else if constexpr (std::is_integral_v<T>) return v.is_number_integer();
  else if constexpr (std::is_floating_point_v<T>) return v.is_number();
  else if constexpr (std::is_same_v<T, std::string>) return v.is_string();
  else return true;
}
}  // namespace detail

// Reads `key_path` of `j` as T; throws alper::Error "<source>: key '<k>' ..."
// when it is missing or of another type.
template <typename T>
T JsonGet(const nlohmann::json& j, const std::string& key_path, const std::string& source) {
  const nlohmann::json* v = JsonFind(j, key_path);
  if (v == nullptr) throw Error(source + ": missing key '" + key_path + "'");
  if (!detail::JsonHasType<T>(*v))
    throw Error(source + ": key '" + key_path + "' must be " + detail::JsonTypeName<T>() +
                ", got " + v->type_name() + " (" + v->dump() + ")");
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    // An integer outside T's range would wrap (4294967297 read as 1).
    using L = std::numeric_limits<T>;
    const bool fits =
        v->is_number_unsigned()
            ? v->get<std::uint64_t>() <= static_cast<std::uint64_t>(L::max())
            : v->get<std::int64_t>() >= static_cast<std::int64_t>(L::min()) &&
                  (!std::is_unsigned_v<T> || v->get<std::int64_t>() >= 0) &&
                  (sizeof(T) >= sizeof(std::int64_t) || v->get<std::int64_t>() <= static_cast<std::int64_t>(L::max()));
    if (!fits)
      throw Error(source + ": key '" + key_path + "' = " + v->dump() + " is out of range (" +
                  std::to_string(L::min()) + " to " + std::to_string(L::max()) + ")");
  }
  try {
    return v->get<T>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(source + ": key '" + key_path + "': " + e.what());
  }
}

// As JsonGet, with a default when the key is absent (a present key of the
// wrong type is still an error).
template <typename T>
T JsonGetOr(const nlohmann::json& j, const std::string& key_path, const std::string& source,
            const T& fallback) {
  if (JsonFind(j, key_path) == nullptr) return fallback;
  return JsonGet<T>(j, key_path, source);
}

}  // namespace alper
