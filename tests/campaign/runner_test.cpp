#include "alper/campaign/runner.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "alper/campaign/metrics.h"
#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/core/json_io.h"
#include "alper/tests/core/test_dataset.h"

namespace fs = std::filesystem;

namespace alper::campaign {
namespace {

using alper::testing::FreshDir;

// A 60-frame straight traverse (tiny images: the dead-reckoning baseline
// does not look at them) written through the real dataset writer; its scene
// names a rock spacing, a terrain characteristic of the campaign's.
std::string WriteTraverse(const std::string& root, const std::string& name, double rock_spacing_m = 4) {
  DatasetContent c = alper::testing::TinyDatasetContent();
  c.name = name;
  c.scene = {{"terrain", {{"relief", "flat"}}}, {"rocks", {{"mean_distance_m", rock_spacing_m}}}};
  const auto frame = c.frames[0];
  c.frames.clear();
  c.poses.clear();
  c.odometry.clear();
  for (int i = 0; i < 60; ++i) {
    FramePose p;
    p.frame = i;
    p.t = i;
    p.world_from_rover = Pose3(QuaternionFromRpy(0, 0, 0.3), Eigen::Vector3d(0.3 * i * std::cos(0.3), 0.3 * i * std::sin(0.3), 0));
    c.poses.push_back(p);
    c.odometry.push_back(p);
    c.frames.push_back(frame);
  }
  WriteDataset(root + "/" + name, c);
  return name;
}

CampaignConfig SmallConfig(const std::string& root, double b_rock_spacing_m = 6) {
  const nlohmann::json j = {
      {"datasets", {WriteTraverse(root, "a"), WriteTraverse(root, "b", b_rock_spacing_m)}},
      {"datasets_root", root},
      {"methods", {"dr"}},
      {"noise", {{{"initial_offset_m", 5}}, {{"initial_offset_m", 2}, {"step_error_m", 0.1}}}},
      {"runs_per_config", 15},
      {"segment_length_m", {5, 12}},
      {"seed", 42}};
  return CampaignConfig::FromJson(j, "test");
}

// The small campaign run to its end in a fresh folder; the options to run
// it again with (a resume).
CampaignOptions RunToEnd(const CampaignConfig& config) {
  CampaignOptions opt;
  opt.out_dir = FreshDir("out");
  opt.progress = false;
  RunCampaign(config, opt);
  return opt;
}

// runs.csv without the runtime column, the only one that is wall time.
std::string RowsWithoutRuntime(const std::string& dir) {
  std::string s;
  for (auto r : ReadRuns(dir + "/runs.csv")) {
    r.runtime_ms = 0;
    for (const auto& c : r.ToCells()) s += c + ",";
    s += "\n";
  }
  return s;
}

TEST(Campaign, SameRowsWhateverThreadsOrShards) {
  const std::string root = FreshDir("data");
  const CampaignConfig config = SmallConfig(root);
  ASSERT_EQ(config.TotalRuns(), 2u * 1 * 2 * 15);
  const std::string out = FreshDir("out");
  CampaignOptions one;
  one.out_dir = out + "/t1";
  one.threads = 1;
  one.progress = false;
  EXPECT_EQ(RunCampaign(config, one).runs_done, 60u);
  CampaignOptions two = one;
  two.out_dir = out + "/t2";
  two.threads = 2;
  RunCampaign(config, two);
  EXPECT_EQ(RowsWithoutRuntime(out + "/t1"), RowsWithoutRuntime(out + "/t2"));

  std::vector<std::string> shards;
  for (int k = 0; k < 3; ++k) {
    CampaignOptions s = two;
    s.out_dir = out + "/s" + std::to_string(k);
    s.shard_index = k;
    s.shard_count = 3;
    EXPECT_EQ(RunCampaign(config, s).runs_done, 20u);
    shards.push_back(s.out_dir);
  }
  MergeCampaigns(shards, out + "/merged");
  EXPECT_EQ(RowsWithoutRuntime(out + "/t1"), RowsWithoutRuntime(out + "/merged"));
  // A missing shard is refused rather than summarised.
  EXPECT_THROW(MergeCampaigns({shards[0], shards[1]}, out + "/bad"), Error);
}

TEST(Campaign, DeadReckoningErrorsAreTheInputErrors) {
  const CampaignConfig config = SmallConfig(FreshDir("data"));
  CampaignOptions opt = RunToEnd(config);
  const auto runs = ReadRuns(opt.out_dir + "/runs.csv");
  for (const auto& r : runs) {
    ASSERT_TRUE(r.estimated);
    // dr answers its input: the error at the end is the input error there.
    EXPECT_NEAR(r.error_xy_m, r.input_error_xy_m, 1e-12);
    EXPECT_NEAR(r.final_error_xy_m, r.final_dr_error_xy_m, 1e-12);
    EXPECT_GE(r.segment_length_m, 5 - 0.3);
    if (r.noise_id == 0) {
      EXPECT_NEAR(r.error_xy_m, 5.0, 1e-9);  // no drift: the offset stays
    }
  }
  const nlohmann::json s = LoadJsonFile(opt.out_dir + "/summary.json");
  const auto& dr = s["methods"]["dr"];
  EXPECT_EQ(dr["runs"], 60);
  EXPECT_DOUBLE_EQ(dr["estimation_rate"].get<double>(), 1.0);
  EXPECT_NEAR(dr["per_noise"][0]["mean_error_m"].get<double>(), 5.0, 1e-9);
  EXPECT_DOUBLE_EQ(dr["per_noise"][0]["success_rate"].get<double>(), 0.0);  // 5 m > 1.25 m
  EXPECT_EQ(dr["per_terrain"]["scene.terrain.relief=flat"]["runs"], 60);
  // Per dataset: both traverses, 30 runs each, their estimates adding up.
  ASSERT_EQ(dr["per_dataset"].size(), 2u);
  int estimates = 0;
  for (const auto& [dataset, g] : dr["per_dataset"].items()) {
    EXPECT_EQ(g["runs"], 30) << dataset;
    estimates += g["estimates"].get<int>();
  }
  EXPECT_EQ(estimates, dr["estimates"].get<int>());
}

TEST(Campaign, ResumeRecoversACutLineAndRedoesOnlyMissingRuns) {
  const CampaignConfig config = SmallConfig(FreshDir("data"));
  CampaignOptions opt = RunToEnd(config);
  const std::string full = RowsWithoutRuntime(opt.out_dir);
  // Kill simulation: keep the header and 20 rows, then half of the 21st.
  const std::string path = opt.out_dir + "/runs.csv";
  std::string text = ReadTextFile(path);
  size_t pos = 0;
  for (int line = 0; line < 21; ++line) pos = text.find('\n', pos) + 1;
  text = text.substr(0, pos + 15);
  std::ofstream(path, std::ios::trunc) << text;
  opt.resume = true;
  const CampaignResult r = RunCampaign(config, opt);
  EXPECT_TRUE(r.recovered_cut_line);
  EXPECT_EQ(r.runs_skipped, 20u);
  EXPECT_EQ(r.runs_done, 40u);
  EXPECT_EQ(RowsWithoutRuntime(opt.out_dir), full);
  // Resuming another campaign in the same folder is refused.
  CampaignConfig other = config;
  other.seed = 7;
  EXPECT_THROW(RunCampaign(other, opt), Error);
}

// A folder with results is never replaced silently: without --resume the
// campaign refuses and writes nothing; a resume takes only rows that are
// this campaign's runs, each once, beside the config.json that says so;
// a folder another campaign is writing is refused.
TEST(Campaign, ResultsAreNeverReplacedSilently) {
  const CampaignConfig config = SmallConfig(FreshDir("data"));
  CampaignOptions opt = RunToEnd(config);
  const std::string path = opt.out_dir + "/runs.csv";
  const std::string rows = ReadTextFile(path);
  auto message = [&] {
    try {
      RunCampaign(config, opt);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message().find("runs.csv: this folder holds a campaign's results already; --resume"), std::string::npos);
  EXPECT_EQ(ReadTextFile(path), rows);
  opt.resume = true;
  const std::string header = rows.substr(0, rows.find('\n') + 1);
  const std::string first = rows.substr(header.size(), rows.find('\n', header.size()) + 1 - header.size());
  std::string other_id = first;
  other_id.replace(0, first.find(','), std::to_string(config.TotalRuns()));
  for (const auto& [text, why] : std::vector<std::pair<std::string, std::string>>{
           {rows + first, "run_id 0 appears twice"},
           {rows + other_id, "run_id " + std::to_string(config.TotalRuns()) + " is not a run of this campaign"}}) {
    std::ofstream(path, std::ios::trunc) << text;
    EXPECT_NE(message().find(why), std::string::npos) << why << ": " << message();
  }
  std::ofstream(path, std::ios::trunc) << rows;
  {
    // Another writer in the folder (here this process through a second lock).
    const FolderLock other(opt.out_dir, "campaign");
    EXPECT_NE(message().find(": in use by another campaign (pid "), std::string::npos) << message();
  }
  EXPECT_EQ(message(), "");  // the lock went with its holder: the resume runs
  fs::remove(opt.out_dir + "/config.json");
  EXPECT_NE(message().find("no config.json beside it"), std::string::npos) << message();
  EXPECT_EQ(ReadTextFile(path), rows);
}

// A runs.csv written before the drift columns existed resumes as a campaign
// without drift: its rows kept, the file rewritten in today's columns.
TEST(Campaign, ResumeReadsARunsFileWithoutTheDriftColumns) {
  const CampaignConfig config = SmallConfig(FreshDir("data"));
  CampaignOptions opt = RunToEnd(config);
  const std::string full = RowsWithoutRuntime(opt.out_dir);
  const std::string path = opt.out_dir + "/runs.csv";
  const CsvTable t = CsvTable::Read(path);
  const int drop = t.Column("scale_error_pct");
  ASSERT_EQ(t.Column("heading_drift_deg_per_m"), drop + 1);
  // The header and half of the rows, without the two drift cells.
  auto line = [&](std::vector<std::string> cells) {
    cells.erase(cells.begin() + drop, cells.begin() + drop + 2);
    std::string l;
    for (const auto& c : cells) l += (l.empty() ? "" : ",") + CsvWriter::Quote(c);
    return l + "\n";
  };
  std::string old = line(t.header());
  for (size_t r = 0; r < 30; ++r) {
    std::vector<std::string> cells;
    for (size_t c = 0; c < t.header().size(); ++c) cells.push_back(t.Cell(r, static_cast<int>(c)));
    old += line(cells);
  }
  std::ofstream(path, std::ios::trunc) << old;
  bool legacy = false;
  EXPECT_EQ(ReadRuns(path, nullptr, &legacy).size(), 30u);
  EXPECT_TRUE(legacy);
  opt.resume = true;
  const CampaignResult r = RunCampaign(config, opt);
  EXPECT_EQ(r.runs_skipped, 30u);
  EXPECT_EQ(r.runs_done, 30u);
  EXPECT_EQ(RowsWithoutRuntime(opt.out_dir), full);
  EXPECT_TRUE(CsvTable::Read(path).HasColumn("scale_error_pct"));
}

// --trace-run: one run alone, a line per acquisition, the row it has in the
// campaign; an id past the campaign's runs is refused naming the range.
TEST(Campaign, TraceRunGivesTheRunOfTheCampaign) {
  const CampaignConfig config = SmallConfig(FreshDir("data"));
  CampaignOptions opt = RunToEnd(config);
  const auto runs = ReadRuns(opt.out_dir + "/runs.csv");
  const std::string trace_path = FreshDir("trace") + "/trace.txt";
  std::FILE* f = std::fopen(trace_path.c_str(), "w");
  RunRecord traced = TraceRun(config, 37, f);
  std::fclose(f);
  RunRecord row = runs[37];
  traced.runtime_ms = row.runtime_ms = 0;
  EXPECT_EQ(traced.ToCells(), row.ToCells());
  const std::string text = ReadTextFile(trace_path);
  int acquisitions = 0;
  for (size_t pos = 0; (pos = text.find("\nframe ", pos)) != std::string::npos; ++pos) ++acquisitions;
  acquisitions += text.rfind("frame ", 0) == 0;
  EXPECT_EQ(acquisitions, row.last_frame - row.first_frame + 1);
  EXPECT_NE(text.find("run_id=37\n"), std::string::npos);
  try {
    TraceRun(config, 60, stdout);
    FAIL() << "run 60 of 60 was traced";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "--trace-run 60: the campaign has runs 0..59");
  }
}

// The runs are handed out interleaved: a permutation whose first tenth
// holds about a tenth of every tenth of the ids (a Weyl sequence: within a
// few points).
TEST(Campaign, RunsAreHandedOutInterleaved) {
  for (size_t n : {1000u, 1760u, 17000u}) {
    std::vector<size_t> ids(n);
    for (size_t i = 0; i < n; ++i) ids[i] = 3 * i + 1;  // a shard's ids
    const std::vector<size_t> order = InterleavedOrder(ids);
    std::vector<size_t> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(sorted, ids) << n;
    std::vector<int> per_tenth(10, 0);
    for (size_t i = 0; i < n / 10; ++i) ++per_tenth[((order[i] - 1) / 3) * 10 / n];
    // (By id, the first tenth would hold the first tenth only.)
    const double expected = n / 100.0;
    for (int t = 0; t < 10; ++t) EXPECT_NEAR(per_tenth[t], expected, 0.35 * expected) << n << " tenth " << t;
  }
  EXPECT_EQ(InterleavedOrder({4, 9}), (std::vector<size_t>{4, 9}));
}

TEST(Campaign, BadInputIsNamed) {
  const std::string root = FreshDir("data");
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  nlohmann::json j = {{"datasets", {"nowhere"}}, {"datasets_root", root}, {"methods", {"dr"}}};
  CampaignOptions opt;
  opt.out_dir = FreshDir("out");
  opt.progress = false;
  const CampaignConfig missing = CampaignConfig::FromJson(j, "c.json");
  EXPECT_EQ(message([&] { RunCampaign(missing, opt); }), root + "/nowhere: dataset folder not found");
  EXPECT_FALSE(fs::exists(opt.out_dir + "/runs.csv"));  // nothing half-started
  j["methods"] = {"magic"};
  EXPECT_EQ(message([&] { RunCampaign(CampaignConfig::FromJson(j, "c.json"), opt); }),
            "unknown localiser 'magic' (known: dr, cm, dicor, tpt)");
  j["methods"] = {{{"method", "dr"}, {"options", {{"window_m", 3}}}}};
  j["datasets"] = {WriteTraverse(root, "a")};
  EXPECT_EQ(message([&] { RunCampaign(CampaignConfig::FromJson(j, "c.json"), opt); }),
            "method 'dr': unknown option 'window_m' (it takes none)");
  EXPECT_EQ(message([&] { CampaignConfig::FromJson({{"datasets", {"a"}}, {"methods", {"dr"}}, {"runz", 3}}, "c.json"); }).rfind("c.json: unknown key 'runz'", 0), 0u);
  EXPECT_EQ(message([&] { CampaignConfig::FromJson({{"datasets", {"a"}}, {"methods", {"dr"}}, {"noise", {{{"initial_offset_m", -1}}}}}, "c.json"); }),
            "c.json: noise[0]: key 'initial_offset_m' must be a finite number >= 0");
  // A corrupt cell in the middle of runs.csv is an error, not a silent metric.
  j["methods"] = {"dr"};
  const CampaignConfig ok = CampaignConfig::FromJson(j, "c.json");
  RunCampaign(ok, opt);
  std::string text = ReadTextFile(opt.out_dir + "/runs.csv");
  const size_t second_line = text.find('\n') + 1;
  text.insert(second_line, "x");  // run_id "x0": not a number
  std::ofstream(opt.out_dir + "/runs.csv", std::ios::trunc) << text;
  opt.resume = true;
  EXPECT_NE(message([&] { RunCampaign(ok, opt); }).find("runs.csv:2: column 'run_id': 'x0' is not a number"),
            std::string::npos);
}

}  // namespace
}  // namespace alper::campaign

namespace alper::campaign {
namespace {

// `alper report DIR`, which must succeed.
void Report(const std::string& dir) {
  std::string log;
  ASSERT_EQ(alper::testing::RunAlper("report " + dir, &log), 0) << log;
}

// Command-line values are checked, never ignored or half read: negative
// or zero run counts, a negative seed, shards with trailing text, three
// parts or hexadecimal digits. Nothing is written.
TEST(CampaignCommand, RefusesBadNumbers) {
  const std::string out = alper::testing::FreshDir("cli") + "/out";
  for (const auto& [args, expected] : std::vector<std::pair<std::string, std::string>>{
           {"--runs -5", "--runs: Value -5 not in range 1 to"},
           {"--runs 0", "--runs: Value 0 not in range 1 to"},
           {"--seed -7", "--seed: Value -7 not in range 0 to"},
           {"--shard 0/4/8", "--shard '0/4/8': expected K/N with decimal integers"},
           {"--shard 1/2x", "--shard '1/2x': expected K/N with decimal integers"},
           {"--shard 0x1/2", "--shard '0x1/2': expected K/N with decimal integers"}}) {
    std::string log;
    EXPECT_NE(alper::testing::RunAlper("campaign --datasets a --methods dr --out " + out + " " + args, &log), 0)
        << args;
    EXPECT_NE(log.find(expected), std::string::npos) << args << ": " << log;
    EXPECT_FALSE(fs::exists(out)) << args;
  }
}

TEST(Report, WritesTablesAndFiguresFromACampaign) {
  const CampaignOptions opt = RunToEnd(SmallConfig(alper::testing::FreshDir("data")));
  ASSERT_NO_FATAL_FAILURE(Report(opt.out_dir));
  const std::string md = ReadTextFile(opt.out_dir + "/summary.md");
  // 60 dr runs; the 5 m offset group never succeeds, the 2 m one neither.
  // Success over the estimates and over the runs.
  EXPECT_NE(md.find("| dr | 60 | 100.0 % | 0.0 % | 0.0 % |"), std::string::npos) << md;
  // A constant 5 m offset: its spread is 0, not a rounding residue.
  EXPECT_NE(md.find("| off 5 m | 30 | 100.0 % | 0.0 % | 0.0 % | 5 | 0 | 5 |"), std::string::npos) << md;
  // Dead reckoning's thousands of runs per core-second as a whole number.
  EXPECT_EQ(md.find("e+0"), std::string::npos) << md;
  for (const char* png : {"error_vs_noise_dr.png", "error_repartition.png", "terrain_deviation_dr.png"})
    EXPECT_GT(fs::file_size(opt.out_dir + "/" + png), 5000u) << png;
}

// Figure 11 draws the characteristics that vary: where every dataset has the
// same relief and rock spacing there is no deviation to draw.
TEST(Report, DrawsNoDeviationWhereNoCharacteristicVaries) {
  const CampaignOptions opt = RunToEnd(SmallConfig(alper::testing::FreshDir("data"), 4));
  ASSERT_NO_FATAL_FAILURE(Report(opt.out_dir));
  EXPECT_GT(fs::file_size(opt.out_dir + "/error_vs_noise_dr.png"), 5000u);
  EXPECT_FALSE(fs::exists(opt.out_dir + "/terrain_deviation_dr.png"));
}

}  // namespace
}  // namespace alper::campaign
