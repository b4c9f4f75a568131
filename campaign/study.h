#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "alper/campaign/config.h"

namespace alper::campaign {

// A study (docs/campaigns.md): a campaign over the datasets of a scene set,
// which `alper study run` renders first and reports after.
struct StudyConfig {
  std::string scene_set;   // a set of scenes/sets/
  nlohmann::json campaign; // a campaign config without datasets
  nlohmann::json file;     // the study file as read

  // Refuses unknown keys, a missing set or campaign, and campaign keys the
  // set supplies (datasets, datasets_root), naming the file and the key.
  static StudyConfig Load(const std::string& path);
  // The campaign on the set's datasets (their names) under `root`, validated
  // with its methods' options (no dataset needed).
  CampaignConfig Campaign(const std::vector<std::string>& datasets, const std::string& root,
                          const std::string& source) const;
};

// Makes `out` this study's folder: writes out/study.json, or checks that the
// study there is this one. Refuses another study, or a folder holding a
// campaign that is not a study's, before anything is written.
void ClaimStudyFolder(const std::string& out, const StudyConfig& study, const std::string& study_path);

}  // namespace alper::campaign
