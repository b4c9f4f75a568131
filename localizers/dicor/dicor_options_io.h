#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "alper/localizers/dicor/dicor.h"

namespace alper::dicor {

// DicorOptions as JSON (for campaign configs and `--config` files): the
// members' names, nested as the structs are
//   {"preprocess": {...}, "buffer": {...}, "search": {...}, "analysis": {...},
//    "window_sigmas": 1, ...}
// Missing keys keep their defaults; unknown keys and wrong types are errors
// naming `source` and the key path; the result is Check()ed.
DicorOptions DicorOptionsFromJson(const nlohmann::json& j, const std::string& source);
nlohmann::json DicorOptionsToJson(const DicorOptions& options);

}  // namespace alper::dicor
