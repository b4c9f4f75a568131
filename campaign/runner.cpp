#include "alper/campaign/runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <numeric>
#include <set>

#include "alper/campaign/metrics.h"
#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/core/parallel.h"
#include "alper/core/json_io.h"
#include "alper/core/progress.h"
#include "alper/localizers/common/uncertainty.h"

namespace fs = std::filesystem;

namespace alper::campaign {
namespace {

std::string F(double v) { return CsvWriter::Format(v); }

double ParseD(const std::string& s, const std::string& where, const std::string& col) {
  try {
    size_t used = 0;
    const double v = std::stod(s, &used);
    if (used != s.size()) throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    throw Error(where + ": column '" + col + "': '" + s + "' is not a number");
  }
}

long long ParseI(const std::string& s, const std::string& where, const std::string& col) {
  const double v = ParseD(s, where, col);
  if (v != std::floor(v)) throw Error(where + ": column '" + col + "': '" + s + "' is not an integer");
  return static_cast<long long>(v);
}

double YawErrorDeg(const Pose2& estimate, const Pose2& truth) {
  return RadToDeg(WrapAngle(estimate.yaw - truth.yaw));
}

double XyError(const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace

const std::vector<std::string>& RunColumns() {
  static const std::vector<std::string> cols = {
      "run_id", "dataset", "method", "noise_id", "initial_offset_m", "initial_heading_deg",
      "step_error_m", "step_heading_deg", "scale_error_pct", "heading_drift_deg_per_m",
      "feature_noise_px", "orbital_noise_px", "roll",
      "first_frame", "last_frame", "segment_length_m", "estimated", "estimate_frame",
      "estimates", "error_xy_m", "error_yaw_deg", "input_error_xy_m", "input_error_yaw_deg",
      "dr_distance_m", "final_error_xy_m", "final_dr_error_xy_m", "runtime_ms", "inliers",
      "score", "terrain", "reason"};
  return cols;
}

std::vector<std::string> RunRecord::ToCells() const {
  return {std::to_string(run_id), dataset, method, std::to_string(noise_id),
          F(noise.initial_offset_m), F(noise.initial_heading_deg), F(noise.step_error_m),
          F(noise.step_heading_deg), F(noise.scale_error_pct), F(noise.heading_drift_deg_per_m),
          F(noise.feature_noise_px), F(noise.orbital_noise_px),
          std::to_string(roll), std::to_string(first_frame), std::to_string(last_frame),
          F(segment_length_m), estimated ? "1" : "0", std::to_string(estimate_frame),
          std::to_string(estimates), F(error_xy_m), F(error_yaw_deg), F(input_error_xy_m),
          F(input_error_yaw_deg), F(dr_distance_m), F(final_error_xy_m), F(final_dr_error_xy_m),
          F(runtime_ms), std::to_string(inliers), F(score), terrain, reason};
}

RunRecord RunRecord::FromCells(const std::vector<std::string>& c, const std::string& where) {
  const auto& n = RunColumns();
  if (c.size() != n.size())
    throw Error(where + ": " + std::to_string(c.size()) + " cells, expected " +
                std::to_string(n.size()));
  RunRecord r;
  int i = 0;
  auto d = [&] { const double v = ParseD(c[i], where, n[i]); ++i; return v; };
  auto k = [&] { const long long v = ParseI(c[i], where, n[i]); ++i; return v; };
  r.run_id = static_cast<size_t>(k());
  r.dataset = c[i++];
  r.method = c[i++];
  r.noise_id = static_cast<size_t>(k());
  r.noise.initial_offset_m = d();
  r.noise.initial_heading_deg = d();
  r.noise.step_error_m = d();
  r.noise.step_heading_deg = d();
  r.noise.scale_error_pct = d();
  r.noise.heading_drift_deg_per_m = d();
  r.noise.feature_noise_px = d();
  r.noise.orbital_noise_px = d();
  r.roll = static_cast<int>(k());
  r.first_frame = static_cast<int>(k());
  r.last_frame = static_cast<int>(k());
  r.segment_length_m = d();
  r.estimated = k() != 0;
  r.estimate_frame = static_cast<int>(k());
  r.estimates = static_cast<int>(k());
  r.error_xy_m = d();
  r.error_yaw_deg = d();
  r.input_error_xy_m = d();
  r.input_error_yaw_deg = d();
  r.dr_distance_m = d();
  r.final_error_xy_m = d();
  r.final_dr_error_xy_m = d();
  r.runtime_ms = d();
  r.inliers = static_cast<int>(k());
  r.score = d();
  r.terrain = c[i++];
  r.reason = c[i++];
  return r;
}

std::string TerrainLabel(const Dataset& dataset, const std::vector<std::string>& keys) {
  std::string label;
  for (const auto& key : keys) {
    const nlohmann::json* v = JsonFind(dataset.manifest(), key);
    std::string value = "?";
    if (v) value = v->is_string() ? v->get<std::string>() : v->dump();
    label += (label.empty() ? "" : "|") + key + "=" + value;
  }
  return label;
}

RunRecord RunOne(const CampaignConfig& config, const RunKey& key, const Dataset& dataset,
                 const loc::LocalizerFactory& factory, const std::string& terrain, std::FILE* trace) {
  const auto start = std::chrono::steady_clock::now();
  const loc::Method& info = loc::FindMethod(config.methods[key.method].method);
  RunRecord r;
  r.run_id = key.run_id;
  r.dataset = config.datasets[key.dataset];
  r.method = info.name;
  r.noise_id = key.noise;
  r.noise = config.noise[key.noise];
  r.roll = key.roll;
  r.terrain = terrain;
  // Two independent streams of the run: the noise roll (segment and input
  // poses) and the method's own (ground-segment noise).
  Rng roll_rng = Rng::ForStream(config.seed, 2 * key.run_id);
  Rng method_rng = Rng::ForStream(config.seed, 2 * key.run_id + 1);
  const auto [first, last] =
      PickSubSegment(dataset.poses(), config.min_segment_m, config.max_segment_m, roll_rng);
  r.first_frame = first;
  r.last_frame = last;
  const NoisyTrajectory traj = MakeNoisyTrajectory(dataset.poses(), first, last, r.noise, roll_rng);
  r.segment_length_m = traj.inputs.back().distance_m;
  std::unique_ptr<loc::Localizer> localizer =
      factory.NewRun(first, method_rng, {r.noise.feature_noise_px, r.noise.orbital_noise_px});
  loc::LocalizerEstimate last_estimate;
  for (size_t i = 0; i < traj.inputs.size(); ++i) {
    const loc::LocalizerInput& in = traj.inputs[i];
    const loc::LocalizerEstimate e = localizer->Process(in);
    if (trace) {
      const double input_error = XyError(in.world_from_rover, traj.truth[i]);
      char yaw[32] = "-";
      if (e.estimated && e.has_yaw) std::snprintf(yaw, sizeof yaw, "%.2f", YawErrorDeg(e.world_from_rover, traj.truth[i]));
      // The stated 1-sigma: the position's largest axis, the heading's.
      const double sigma_m = loc::MaxSigma(e.covariance.topLeftCorner<2, 2>());
      const double sigma_deg = RadToDeg(std::sqrt(std::max(0.0, e.covariance(2, 2))));
      if (e.estimated)
        std::fprintf(trace, "frame %d, %.2f m driven: estimate %.3f m, %s deg off%s (input %.3f m), %d inliers, score %.4g, sigma %.2f m, %.2f deg\n",
                     in.frame, in.distance_m, XyError(e.world_from_rover, traj.truth[i]), yaw,
                     e.degraded ? " (degraded)" : "", input_error, e.inliers, e.score, sigma_m, sigma_deg);
      else
        std::fprintf(trace, "frame %d, %.2f m driven: no estimate (input %.3f m): %s\n", in.frame,
                     in.distance_m, input_error, e.reason.c_str());
    }
    if (!e.estimated) {
      r.reason = e.reason;
      continue;
    }
    ++r.estimates;
    last_estimate = e;
    r.final_error_xy_m = XyError(e.world_from_rover, traj.truth[i]);
    if (r.estimates == 1 || !info.stop_at_first_estimate) {
      r.estimated = true;
      r.estimate_frame = in.frame;
      r.error_xy_m = XyError(e.world_from_rover, traj.truth[i]);
      r.error_yaw_deg = e.has_yaw ? YawErrorDeg(e.world_from_rover, traj.truth[i]) : NAN;
      r.input_error_xy_m = XyError(in.world_from_rover, traj.truth[i]);
      r.input_error_yaw_deg = YawErrorDeg(in.world_from_rover, traj.truth[i]);
      r.dr_distance_m = in.distance_m;
      r.inliers = e.inliers;
      r.score = e.score;
      r.reason.clear();
    }
    if (info.stop_at_first_estimate) break;
  }
  r.final_dr_error_xy_m = XyError(traj.inputs.back().world_from_rover, traj.truth.back());
  r.runtime_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return r;
}

std::vector<size_t> InterleavedOrder(const std::vector<size_t>& ids) {
  const size_t n = ids.size();
  if (n < 3) return ids;
  size_t stride = static_cast<size_t>(0.6180339887 * n);
  while (std::gcd(stride, n) != 1) ++stride;
  std::vector<size_t> out(n);
  for (size_t i = 0, k = 0; i < n; ++i, k = (k + stride) % n) out[i] = ids[k];
  return out;
}

RunRecord TraceRun(const CampaignConfig& config, size_t run_id, std::FILE* out) {
  if (run_id >= config.TotalRuns())
    throw Error("--trace-run " + std::to_string(run_id) + ": the campaign has runs 0.." +
                std::to_string(config.TotalRuns() - 1));
  const RunKey k = DecodeRunId(config, run_id);
  const Dataset dataset = Dataset::Open(config.DatasetPath(k.dataset));
  const auto factory = loc::MakeFactory(config.methods[k.method].method, dataset, config.methods[k.method].options);
  const RunRecord r = RunOne(config, k, dataset, *factory, TerrainLabel(dataset, config.characteristics), out);
  const auto& columns = RunColumns();
  const auto cells = r.ToCells();
  for (size_t i = 0; i < columns.size(); ++i) std::fprintf(out, "%s=%s\n", columns[i].c_str(), cells[i].c_str());
  return r;
}

std::vector<RunRecord> ReadRuns(const std::string& path, bool* dropped_cut_line, bool* legacy_columns) {
  const CsvTable t = CsvTable::Read(path, /*drop_incomplete_last_line=*/true);
  // A runs.csv written before the drift columns existed: read with no drift.
  const auto drift_at = std::find(RunColumns().begin(), RunColumns().end(), "scale_error_pct") - RunColumns().begin();
  const bool legacy = !t.HasColumn("scale_error_pct");
  std::vector<std::string> columns = RunColumns();
  if (legacy) columns.erase(columns.begin() + drift_at, columns.begin() + drift_at + 2);
  t.RequireColumns(columns);
  std::vector<RunRecord> runs;
  for (size_t row = 0; row < t.num_rows(); ++row) {
    std::vector<std::string> cells;
    for (size_t c = 0; c < columns.size(); ++c) cells.push_back(t.Cell(row, static_cast<int>(c)));
    if (legacy) cells.insert(cells.begin() + drift_at, 2, "0");
    runs.push_back(RunRecord::FromCells(cells, path + ":" + std::to_string(t.LineOf(row))));
  }
  if (dropped_cut_line) *dropped_cut_line = t.dropped_last_line();
  if (legacy_columns) *legacy_columns = legacy;
  return runs;
}

namespace {

void WriteRunsSorted(const std::string& path, std::vector<RunRecord> runs) {
  std::sort(runs.begin(), runs.end(),
            [](const RunRecord& a, const RunRecord& b) { return a.run_id < b.run_id; });
  std::string text;
  for (size_t i = 0; i < RunColumns().size(); ++i) text += (i ? "," : "") + RunColumns()[i];
  text += "\n";
  for (const auto& r : runs) {
    const auto cells = r.ToCells();
    for (size_t i = 0; i < cells.size(); ++i) text += (i ? "," : "") + CsvWriter::Quote(cells[i]);
    text += "\n";
  }
  WriteFileAtomic(path, text);
}

}  // namespace

CampaignResult RunCampaign(const CampaignConfig& config, const CampaignOptions& opt) {
  if (opt.shard_count < 1 || opt.shard_index < 0 || opt.shard_index >= opt.shard_count)
    throw Error("--shard " + std::to_string(opt.shard_index) + "/" +
                std::to_string(opt.shard_count) + ": expected K/N with 0 <= K < N");
  for (const auto& m : config.methods) loc::FindMethod(m.method);
  // Open every dataset before writing anything: a missing one is an error
  // that must not leave a half-started campaign behind.
  std::vector<Dataset> datasets;
  std::vector<std::string> terrains;
  for (size_t i = 0; i < config.datasets.size(); ++i) {
    datasets.push_back(Dataset::Open(config.DatasetPath(i)));
    terrains.push_back(TerrainLabel(datasets.back(), config.characteristics));
  }
  const FolderLock lock(opt.out_dir, "campaign");
  const std::string runs_path = (fs::path(opt.out_dir) / "runs.csv").string();
  const std::string config_path = (fs::path(opt.out_dir) / "config.json").string();
  nlohmann::json config_json = config.ToJson();
  config_json["shard"] = {{"index", opt.shard_index}, {"count", opt.shard_count}};

  CampaignResult result;
  std::set<size_t> done;
  std::vector<RunRecord> previous;
  if (opt.resume && fs::exists(runs_path)) {
    if (!fs::exists(config_path))
      throw Error(runs_path + ": no config.json beside it, so nothing tells which campaign its rows "
                  "belong to; use another --out");
    if (LoadJsonFile(config_path) != config_json)
      throw Error(config_path + ": the campaign in this folder differs from the one asked to "
                  "resume (config or shard); use another --out");
    bool legacy = false;
    previous = ReadRuns(runs_path, &result.recovered_cut_line, &legacy);
    // Every row must be one of this shard's runs, once.
    for (const auto& r : previous) {
      if (r.run_id >= config.TotalRuns() ||
          r.run_id % static_cast<size_t>(opt.shard_count) != static_cast<size_t>(opt.shard_index))
        throw Error(runs_path + ": run_id " + std::to_string(r.run_id) + " is not a run of this campaign" +
                    (opt.shard_count > 1 ? "'s shard " + std::to_string(opt.shard_index) + "/" +
                                               std::to_string(opt.shard_count)
                                         : std::string()) +
                    " (0.." + std::to_string(config.TotalRuns() - 1) + "); use another --out");
      if (!done.insert(r.run_id).second)
        throw Error(runs_path + ": run_id " + std::to_string(r.run_id) + " appears twice; use another --out");
    }
    // Rewrite without the cut line (or in today's columns), so appending
    // continues on a clean file.
    if (result.recovered_cut_line || legacy) WriteRunsSorted(runs_path, previous);
  } else if (!opt.resume) {
    // Finished or started results are never replaced silently.
    for (const char* name : {"runs.csv", "summary.json", "summary.md"})
      if (fs::exists(fs::path(opt.out_dir) / name))
        throw Error((fs::path(opt.out_dir) / name).string() +
                    ": this folder holds a campaign's results already; --resume continues it, or choose "
                    "another --out (nothing was written)");
  }
  SaveJsonFileAtomic(config_path, config_json);

  std::vector<size_t> pending;
  for (size_t id = opt.shard_index; id < config.TotalRuns(); id += opt.shard_count) {
    ++result.runs_total;
    if (done.count(id)) ++result.runs_skipped;
    else pending.push_back(id);
  }
  // Handed out in a fixed interleaved order rather than by run id, so that
  // the progress line's rate and ETA are those of the campaign's mix from
  // the start (by id, a dataset's dead-reckoning runs come first and take
  // no time; a CM campaign's widest noise comes last and takes half of it).
  // A run's rows do not depend on when it runs (its streams are its id's).
  pending = InterleavedOrder(pending);
  // Factories for the (dataset, method) pairs this shard needs. Datasets are
  // prepared in parallel (their caches are their own), each one's methods in
  // turn: a factory's serial parts overlap with another dataset's.
  std::map<std::pair<size_t, size_t>, std::unique_ptr<loc::LocalizerFactory>> factories;
  for (size_t id : pending) {
    const RunKey k = DecodeRunId(config, id);
    factories[{k.dataset, k.method}];
  }
  std::vector<size_t> needed;
  for (const auto& [key, f] : factories)
    if (needed.empty() || needed.back() != key.first) needed.push_back(key.first);
  ParallelFor(needed.size(), opt.threads, [&](size_t i) {
    for (auto it = factories.lower_bound({needed[i], 0}); it != factories.end() && it->first.first == needed[i]; ++it)
      it->second = loc::MakeFactory(config.methods[it->first.second].method, datasets[needed[i]],
                                    config.methods[it->first.second].options);
  });

  CsvWriter writer(runs_path, RunColumns(), /*append=*/true);
  std::mutex write_mutex;
  Progress progress("campaign", pending.size(), opt.progress);
  std::vector<RunRecord> fresh;
  // The first failure stops the handing out of runs; the finished ones are
  // in runs.csv already (a --resume continues from them).
  ParallelFor(pending.size(), opt.threads, [&](size_t i) {
    const RunKey k = DecodeRunId(config, pending[i]);
    RunRecord r = RunOne(config, k, datasets[k.dataset], *factories.at({k.dataset, k.method}), terrains[k.dataset]);
    {
      std::lock_guard<std::mutex> lock(write_mutex);
      writer.WriteRow(r.ToCells());
      fresh.push_back(std::move(r));
    }
    progress.Tick();
  });
  progress.Finish();
  result.runs_done = fresh.size();

  std::vector<RunRecord> all = previous;
  all.insert(all.end(), fresh.begin(), fresh.end());
  // Threads finish runs out of order; the finished file is in run-id order,
  // the same whatever the thread count or shard split.
  WriteRunsSorted(runs_path, all);
  SaveJsonFileAtomic((fs::path(opt.out_dir) / "summary.json").string(),
                     Summarize(all, config.success_threshold_m));
  return result;
}

void MergeCampaigns(const std::vector<std::string>& shard_dirs, const std::string& out_dir) {
  if (shard_dirs.empty()) throw Error("campaign merge: no shard folders given");
  nlohmann::json reference;
  std::vector<RunRecord> all;
  std::set<size_t> ids;
  std::set<int> shards;
  int shard_count = 0;
  for (const auto& dir : shard_dirs) {
    const std::string cpath = (fs::path(dir) / "config.json").string();
    nlohmann::json c = LoadJsonFile(cpath);
    const int index = JsonGet<int>(c, "shard.index", cpath);
    const int count = JsonGet<int>(c, "shard.count", cpath);
    c.erase("shard");
    if (reference.is_null()) {
      reference = c;
      shard_count = count;
    } else if (c != reference || count != shard_count) {
      throw Error(cpath + ": not a shard of the same campaign as " + shard_dirs.front());
    }
    if (!shards.insert(index).second) throw Error(cpath + ": shard " + std::to_string(index) + " given twice");
    bool cut = false;
    for (auto& r : ReadRuns((fs::path(dir) / "runs.csv").string(), &cut)) {
      if (!ids.insert(r.run_id).second)
        throw Error(dir + "/runs.csv: run " + std::to_string(r.run_id) + " appears twice");
      all.push_back(std::move(r));
    }
    if (cut) throw Error(dir + "/runs.csv: last line is cut; resume that shard before merging");
  }
  const CampaignConfig config = CampaignConfig::FromJson(reference, shard_dirs.front() + "/config.json");
  if (all.size() != config.TotalRuns())
    throw Error("campaign merge: " + std::to_string(all.size()) + " runs of " +
                std::to_string(config.TotalRuns()) + " (missing shards or unfinished runs)");
  const FolderLock lock(out_dir, "campaign");
  nlohmann::json merged = reference;
  merged["shard"] = {{"index", 0}, {"count", 1}};
  SaveJsonFileAtomic((fs::path(out_dir) / "config.json").string(), merged);
  WriteRunsSorted((fs::path(out_dir) / "runs.csv").string(), all);
  SaveJsonFileAtomic((fs::path(out_dir) / "summary.json").string(),
                     Summarize(all, config.success_threshold_m));
}

}  // namespace alper::campaign
