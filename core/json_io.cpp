#include "alper/core/json_io.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "alper/core/file_util.h"

namespace alper {

nlohmann::json LoadJsonFile(const std::string& path) {
  const std::string text = ReadTextFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.what() is "[json.exception.parse_error.101] parse error at line L, column C: ..."
    std::string what = e.what();
    const auto pos = what.find("] ");
    if (pos != std::string::npos) what = what.substr(pos + 2);
    throw Error(path + ": invalid JSON: " + what);
  }
}

void SaveJsonFileAtomic(const std::string& path, const nlohmann::json& j) {
  WriteFileAtomic(path, j.dump(2) + "\n");
}

const nlohmann::json* JsonFind(const nlohmann::json& j, const std::string& key_path) {
  const nlohmann::json* cur = &j;
  std::stringstream ss(key_path);
  std::string part;
  while (std::getline(ss, part, '.')) {
    if (!cur->is_object()) return nullptr;
    auto it = cur->find(part);
    if (it == cur->end()) return nullptr;
    cur = &*it;
  }
  return cur;
}

}  // namespace alper
