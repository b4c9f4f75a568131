#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "alper/localizers/cm/cm_localizer.h"

namespace alper::cm {

// JSON form of the CM options: every member under its own name, nested
// structs as objects (e.g. {"extraction": {"cell_size_m": 1.5}}). FromJson
// starts from the defaults, overrides the keys present and throws
// alper::Error naming `source` and the key on an unknown key or a wrong type,
// so that a typo in a campaign config is an error, not a silent default.
nlohmann::json ToJson(const RockExtractionOptions& o);
nlohmann::json ToJson(const CmOptions& o);
CmOptions CmOptionsFromJson(const nlohmann::json& j, const std::string& source);

}  // namespace alper::cm
