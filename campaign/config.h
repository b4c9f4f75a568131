#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "alper/campaign/noise.h"

namespace alper::campaign {

// A localiser of a campaign: its method name and its options object, passed
// as they are to the method's factory (which validates them).
struct MethodConfig {
  std::string method;                                 // "dr", "cm", "dicor", "tpt"
  nlohmann::json options = nlohmann::json::object();
};

// A Monte-Carlo campaign (docs/campaigns.md). Parsed and validated in full
// before any run starts.
struct CampaignConfig {
  std::vector<std::string> datasets;   // dataset folders (relative to datasets_root unless absolute)
  std::string datasets_root = "datasets";
  std::vector<MethodConfig> methods;
  std::vector<NoiseConfig> noise;      // noise configurations
  int runs_per_config = 10;            // noise rolls per (dataset, method, noise)
  double min_segment_m = 15;           // sub-segment length range (m)
  double max_segment_m = 40;
  uint64_t seed = 1;                   // master seed
  double success_threshold_m = 1.25;   // 5 HiRISE pixels
  // Manifest keys (dot paths in manifest.json) that name a dataset's terrain
  // characteristics, for per-characteristic metrics.
  std::vector<std::string> characteristics = {"scene.terrain.relief", "scene.rocks.mean_distance_m",
                                              "scene.sun.rover.elevation_deg"};

  static CampaignConfig FromJson(const nlohmann::json& j, const std::string& source);
  nlohmann::json ToJson() const;
  // Total runs = datasets × methods × noise × runs_per_config.
  size_t TotalRuns() const;
  std::string DatasetPath(size_t dataset_index) const;
};

// The run a run id stands for. Run ids enumerate (dataset, method, noise,
// roll) with the roll fastest, so every shard gets a share of every config.
struct RunKey {
  size_t run_id = 0;
  size_t dataset = 0, method = 0, noise = 0;
  int roll = 0;
};
RunKey DecodeRunId(const CampaignConfig& c, size_t run_id);

}  // namespace alper::campaign
