#include "alper/campaign/study.h"

#include <filesystem>
#include <set>

#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/localizers/registry.h"

namespace fs = std::filesystem;

namespace alper::campaign {

StudyConfig StudyConfig::Load(const std::string& path) {
  StudyConfig s;
  s.file = LoadJsonFile(path);
  if (!s.file.is_object()) throw Error(path + ": expected a JSON object with 'scene_set' and 'campaign'");
  static const std::set<std::string> known = {"description", "scene_set", "campaign", "_comment"};
  for (const auto& [key, value] : s.file.items())
    if (!known.count(key))
      throw Error(path + ": unknown key '" + key + "' (expected description, scene_set, campaign)");
  const auto* set = JsonFind(s.file, "scene_set");
  if (!set || !set->is_string() || set->get<std::string>().empty())
    throw Error(path + ": key 'scene_set' must name a set of scenes/sets/ (e.g. \"table1\")");
  s.scene_set = set->get<std::string>();
  const auto* campaign = JsonFind(s.file, "campaign");
  if (!campaign || !campaign->is_object())
    throw Error(path + ": key 'campaign' must be a campaign config object (docs/campaigns.md)");
  for (const char* key : {"datasets", "datasets_root"})
    if (campaign->contains(key))
      throw Error(path + ": campaign." + key + ": a study's datasets are its scene set's; remove the key");
  s.campaign = *campaign;
  return s;
}

CampaignConfig StudyConfig::Campaign(const std::vector<std::string>& datasets, const std::string& root,
                                     const std::string& source) const {
  nlohmann::json j = campaign;
  j["datasets"] = datasets;
  j["datasets_root"] = root;
  CampaignConfig c = CampaignConfig::FromJson(j, source);
  for (const auto& m : c.methods) loc::CheckOptions(m.method, m.options);
  return c;
}

void ClaimStudyFolder(const std::string& out, const StudyConfig& study, const std::string& study_path) {
  const fs::path copy = fs::path(out) / "study.json";
  if (fs::exists(copy)) {
    if (LoadJsonFile(copy.string()) != study.file)
      throw Error(copy.string() + ": this folder holds another study than " + study_path +
                  "; use another --out (nothing was written)");
    return;
  }
  for (const char* name : {"runs.csv", "summary.json", "config.json"})
    if (fs::exists(fs::path(out) / name))
      throw Error((fs::path(out) / name).string() + ": this folder holds a campaign that is not a study's; "
                  "use another --out (nothing was written)");
  fs::create_directories(out);
  SaveJsonFileAtomic(copy.string(), study.file);
}

}  // namespace alper::campaign
