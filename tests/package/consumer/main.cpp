// Lists the localisers of the installed registry, validates a campaign
// config and composes two poses: the package's headers, libraries and
// dependencies all at work.
#include <cstdio>

#include <nlohmann/json.hpp>

#include "alper/campaign/config.h"
#include "alper/core/pose.h"
#include "alper/localizers/registry.h"

int main() {
  for (const auto& m : alper::loc::Methods()) std::printf("method %s\n", m.name.c_str());
  const auto config = alper::campaign::CampaignConfig::FromJson(
      {{"datasets", {"a", "b"}}, {"methods", {"dr", "cm"}}, {"runs_per_config", 3}}, "consumer");
  std::printf("runs %zu\n", config.TotalRuns());
  const alper::Pose2 a(1.0, 2.0, 0.5), b(0.5, 0.0, 0.0);
  const alper::Pose2 c = a * b;
  std::printf("pose %.3f %.3f\n", c.x, c.y);
  return 0;
}
