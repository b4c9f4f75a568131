#include "alper/campaign/config.h"

#include <filesystem>

#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::campaign {

CampaignConfig CampaignConfig::FromJson(const nlohmann::json& j, const std::string& src) {
  if (!j.is_object()) throw Error(src + ": a campaign config must be a JSON object");
  static const std::vector<std::string> kKeys = {
      "datasets", "datasets_root", "methods", "noise", "runs_per_config", "segment_length_m",
      "seed", "success_threshold_m", "characteristics", "description"};
  for (const auto& [key, value] : j.items())
    if (std::find(kKeys.begin(), kKeys.end(), key) == kKeys.end()) {
      std::string allowed;
      for (const auto& k : kKeys) allowed += (allowed.empty() ? "" : ", ") + k;
      throw Error(src + ": unknown key '" + key + "' (allowed: " + allowed + ")");
    }
  CampaignConfig c;
  const auto* ds = JsonFind(j, "datasets");
  if (!ds || !ds->is_array() || ds->empty())
    throw Error(src + ": key 'datasets' must be a non-empty array of dataset folders");
  for (size_t i = 0; i < ds->size(); ++i) {
    if (!(*ds)[i].is_string()) throw Error(src + ": datasets[" + std::to_string(i) + "] must be a string");
    c.datasets.push_back((*ds)[i].get<std::string>());
  }
  c.datasets_root = JsonGetOr<std::string>(j, "datasets_root", src, c.datasets_root);
  const auto* ms = JsonFind(j, "methods");
  if (!ms || !ms->is_array() || ms->empty())
    throw Error(src + ": key 'methods' must be a non-empty array");
  for (size_t i = 0; i < ms->size(); ++i) {
    const std::string where = src + ": methods[" + std::to_string(i) + "]";
    MethodConfig m;
    if ((*ms)[i].is_string()) {
      m.method = (*ms)[i].get<std::string>();
    } else {
      m.method = JsonGet<std::string>((*ms)[i], "method", where);
      if (const auto* o = JsonFind((*ms)[i], "options")) {
        if (!o->is_object()) throw Error(where + ": key 'options' must be an object");
        m.options = *o;
      }
      for (const auto& [key, value] : (*ms)[i].items())
        if (key != "method" && key != "options")
          throw Error(where + ": unknown key '" + key + "' (allowed: method, options)");
    }
    c.methods.push_back(m);
  }
  const auto* ns = JsonFind(j, "noise");
  if (ns == nullptr) {
    c.noise.push_back(NoiseConfig{});
  } else {
    if (!ns->is_array() || ns->empty()) throw Error(src + ": key 'noise' must be a non-empty array");
    for (size_t i = 0; i < ns->size(); ++i)
      c.noise.push_back(NoiseConfig::FromJson((*ns)[i], src + ": noise[" + std::to_string(i) + "]"));
  }
  c.runs_per_config = JsonGetOr<int>(j, "runs_per_config", src, c.runs_per_config);
  if (c.runs_per_config < 1) throw Error(src + ": key 'runs_per_config' must be >= 1");
  if (const auto* seg = JsonFind(j, "segment_length_m")) {
    if (!seg->is_array() || seg->size() != 2 || !(*seg)[0].is_number() || !(*seg)[1].is_number())
      throw Error(src + ": key 'segment_length_m' must be [min, max] in metres");
    c.min_segment_m = (*seg)[0].get<double>();
    c.max_segment_m = (*seg)[1].get<double>();
    if (!(c.min_segment_m >= 0 && c.max_segment_m >= c.min_segment_m))
      throw Error(src + ": key 'segment_length_m' must satisfy 0 <= min <= max");
  }
  const long long seed = JsonGetOr<long long>(j, "seed", src, 1);
  if (seed < 0) throw Error(src + ": key 'seed' must be >= 0");
  c.seed = static_cast<uint64_t>(seed);
  c.success_threshold_m = JsonGetOr<double>(j, "success_threshold_m", src, c.success_threshold_m);
  if (!(c.success_threshold_m > 0)) throw Error(src + ": key 'success_threshold_m' must be > 0");
  if (const auto* ch = JsonFind(j, "characteristics")) {
    if (!ch->is_array()) throw Error(src + ": key 'characteristics' must be an array of key paths");
    c.characteristics.clear();
    for (const auto& v : *ch) {
      if (!v.is_string()) throw Error(src + ": key 'characteristics' must hold strings");
      c.characteristics.push_back(v.get<std::string>());
    }
  }
  return c;
}

nlohmann::json CampaignConfig::ToJson() const {
  nlohmann::json j;
  j["datasets"] = datasets;
  j["datasets_root"] = datasets_root;
  j["methods"] = nlohmann::json::array();
  for (const auto& m : methods) j["methods"].push_back({{"method", m.method}, {"options", m.options}});
  j["noise"] = nlohmann::json::array();
  for (const auto& n : noise) j["noise"].push_back(n.ToJson());
  j["runs_per_config"] = runs_per_config;
  j["segment_length_m"] = {min_segment_m, max_segment_m};
  j["seed"] = seed;
  j["success_threshold_m"] = success_threshold_m;
  j["characteristics"] = characteristics;
  return j;
}

size_t CampaignConfig::TotalRuns() const {
  return datasets.size() * methods.size() * noise.size() * static_cast<size_t>(runs_per_config);
}

std::string CampaignConfig::DatasetPath(size_t i) const {
  const std::filesystem::path p(datasets.at(i));
  return p.is_absolute() ? p.string() : (std::filesystem::path(datasets_root) / p).string();
}

RunKey DecodeRunId(const CampaignConfig& c, size_t run_id) {
  RunKey k;
  k.run_id = run_id;
  size_t rest = run_id;
  k.roll = static_cast<int>(rest % c.runs_per_config);
  rest /= c.runs_per_config;
  k.noise = rest % c.noise.size();
  rest /= c.noise.size();
  k.method = rest % c.methods.size();
  rest /= c.methods.size();
  k.dataset = rest;
  if (k.dataset >= c.datasets.size()) throw Error("run id " + std::to_string(run_id) + " out of range");
  return k;
}

}  // namespace alper::campaign
