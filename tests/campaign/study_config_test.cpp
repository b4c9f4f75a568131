#include "alper/campaign/study.h"

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "alper/core/error.h"
#include "alper/core/json_io.h"
#include "alper/tests/core/test_dataset.h"

namespace fs = std::filesystem;

namespace alper::campaign {
namespace {

using alper::testing::FreshDir;

std::string Write(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

std::string LoadError(const std::string& path) {
  try {
    StudyConfig::Load(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

const char* kStudy = R"({"scene_set": "table1", "campaign": {"methods": ["dr"], "seed": 3}})";

// A bad study file is named with the key and what was expected.
TEST(StudyConfig, NamesTheFileAndTheKeyOfABadStudy) {
  const std::string dir = FreshDir("study_config");
  const std::string p1 = Write(dir, "unknown.json", R"({"scene_set": "t", "campaign": {}, "sets": 1})");
  EXPECT_NE(LoadError(p1).find(p1 + ": unknown key 'sets'"), std::string::npos) << LoadError(p1);
  const std::string p2 = Write(dir, "noset.json", R"({"campaign": {"methods": ["dr"]}})");
  EXPECT_NE(LoadError(p2).find(p2 + ": key 'scene_set' must name a set"), std::string::npos) << LoadError(p2);
  const std::string p3 = Write(dir, "datasets.json", R"({"scene_set": "t", "campaign": {"datasets": ["a"]}})");
  EXPECT_NE(LoadError(p3).find(p3 + ": campaign.datasets: a study's datasets are its scene set's"),
            std::string::npos) << LoadError(p3);
  const std::string p4 = Write(dir, "nocampaign.json", R"({"scene_set": "t"})");
  EXPECT_NE(LoadError(p4).find(p4 + ": key 'campaign' must be a campaign config"), std::string::npos);
}

TEST(StudyConfig, TheCampaignRunsOnTheSetsDatasets) {
  const std::string dir = FreshDir("study_config_campaign");
  const StudyConfig s = StudyConfig::Load(Write(dir, "s.json", kStudy));
  const CampaignConfig c = s.Campaign({"a", "b"}, "/data", "s.json");
  EXPECT_EQ(c.datasets, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(c.DatasetPath(1), "/data/b");
  EXPECT_EQ(c.seed, 3u);
}

// A method's options are checked before any dataset exists: a study refuses
// a typo before its render starts.
TEST(StudyConfig, RefusesABadMethodOptionWithoutADataset) {
  const std::string dir = FreshDir("study_config_options");
  for (const auto& [methods, expected] : std::vector<std::pair<std::string, std::string>>{
           {R"([{"method": "cm", "options": {"no_such_key": 1}}])", "method 'cm' options"},
           {R"([{"method": "dicor", "options": {"no_such_key": 1}}])", "method 'dicor' options"},
           {R"([{"method": "tpt", "options": {"no_such_key": 1}}])", "method 'tpt' options"},
           {R"([{"method": "dr", "options": {"no_such_key": 1}}])", "unknown option 'no_such_key'"},
           {R"(["cmm"])", "unknown localiser 'cmm'"}}) {
    const std::string path =
        Write(dir, "s.json", std::string(R"({"scene_set": "t", "campaign": {"methods": )") + methods + "}}");
    const StudyConfig s = StudyConfig::Load(path);
    try {
      s.Campaign({"a"}, "/data", path);
      ADD_FAILURE() << methods << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      if (expected.rfind("method", 0) == 0) {
        EXPECT_NE(std::string(e.what()).find("no_such_key"), std::string::npos) << e.what();
      }
    }
  }
  // Valid options pass.
  const std::string ok = Write(dir, "ok.json", R"({"scene_set": "t", "campaign": {"methods": ["dr", "cm", "dicor", "tpt"]}})");
  EXPECT_NO_THROW(StudyConfig::Load(ok).Campaign({"a"}, "/data", ok));
}

// A study folder holds its study; another study, or a plain campaign's
// results, are refused and left as they were.
TEST(StudyConfig, AFolderHoldsOneStudy) {
  const std::string dir = FreshDir("study_config_folder");
  const std::string path = Write(dir, "s.json", kStudy);
  const StudyConfig s = StudyConfig::Load(path);
  ClaimStudyFolder(dir + "/out", s, path);
  ClaimStudyFolder(dir + "/out", s, path);  // the same study again
  EXPECT_EQ(LoadJsonFile(dir + "/out/study.json"), s.file);
  const std::string other_path = Write(dir, "o.json", R"({"scene_set": "table1", "campaign": {"methods": ["dr"]}})");
  const StudyConfig other = StudyConfig::Load(other_path);
  try {
    ClaimStudyFolder(dir + "/out", other, other_path);
    ADD_FAILURE() << "another study was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("this folder holds another study"), std::string::npos) << e.what();
  }
  EXPECT_EQ(LoadJsonFile(dir + "/out/study.json"), s.file);
  fs::create_directories(dir + "/campaign");
  Write(dir + "/campaign", "runs.csv", "run_id\n");
  try {
    ClaimStudyFolder(dir + "/campaign", s, path);
    ADD_FAILURE() << "a campaign folder was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("holds a campaign that is not a study's"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir + "/campaign/study.json"));
}

}  // namespace
}  // namespace alper::campaign
