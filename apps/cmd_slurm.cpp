// `alper slurm campaign|datasets|status|resubmit`: the campaign and the
// dataset generator as Slurm job arrays (docs/cluster.md). Each array task
// runs an existing command (`alper campaign --shard K/N --resume`, `alper
// generate`); a merge job that depends on the campaign array runs `alper
// campaign merge`. Everything a job needs is written under the output folder
// (scripts, the resolved config, logs, submit.json with the job ids), so the
// folder alone says what was submitted and what is left to do.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "alper/apps/commands.h"
#include "alper/campaign/config.h"
#include "alper/localizers/registry.h"
#include "alper/campaign/runner.h"
#include "alper/campaign/study.h"
#include "alper/core/dataset.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"
#include "alper/core/json_io.h"

namespace alper::apps {
namespace {

namespace fs = std::filesystem;

std::string Absolute(const std::string& p) { return fs::absolute(p).lexically_normal().string(); }

// 'text' for bash, with embedded single quotes escaped.
std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string JoinQuoted(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : " ") + Quote(s);
  return out;
}

std::string Now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// The alper executable that the jobs run: this one (the nodes must see the
// same path, as they see the output folder: a shared filesystem).
std::string SelfExe() { return fs::read_symlink("/proc/self/exe").string(); }

bool OnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "");
  std::string dir;
  while (std::getline(ss, dir, ':'))
    if (!dir.empty() && ::access((fs::path(dir) / name).c_str(), X_OK) == 0) return true;
  return false;
}

void RequireSlurm() {
  for (const char* tool : {"sbatch", "squeue"})
    if (!OnPath(tool))
      throw Error(std::string(tool) + " not found on PATH: run this on a Slurm login node (Debian: "
                  "apt-get install slurm-client; a private test cluster: scripts/slurm-local start "
                  "DIR), or give --dry-run to write the job scripts without submitting");
}

// Options that alper slurm sets itself and a user may not pass to sbatch.
void CheckSbatchArgs(const std::vector<std::string>& args) {
  static const std::vector<std::string> kOwn = {"--array", "-a", "--dependency", "-d", "--output",
                                                "-o", "--error", "-e", "--chdir", "-D", "--parsable",
                                                "--wrap", "-W"};
  for (const auto& a : args) {
    const std::string name = a.substr(0, a.find('='));
    for (const auto& own : kOwn)
      if (name == own)
        throw Error("sbatch option " + a + " is set by alper slurm itself (array indices, "
                    "dependencies, logs and working folder); leave it out");
  }
}

// sbatch --parsable ARGS SCRIPT: returns the job id.
long Sbatch(const std::vector<std::string>& args, const std::string& script) {
  std::vector<std::string> argv = {"sbatch", "--parsable"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.push_back(script);
  std::string out;
  const int status = RunProgram(argv, &out);
  if (status != 0)
    throw Error("sbatch failed (exit " + std::to_string(status) + ") for " + script +
                " (its message is above)");
  try {
    return std::stol(out.substr(0, out.find(';')));
  } catch (const std::exception&) {
    throw Error("sbatch printed no job id for " + script + ": '" + out + "'");
  }
}

// Which of `jobs` (job or array job ids) still have tasks queued or running.
std::set<long> ActiveJobs(const std::vector<long>& jobs) {
  std::set<long> active;
  if (jobs.empty()) return active;
  std::string out;
  const int status = RunProgram({"squeue", "--noheader", "--format=%F"}, &out);
  if (status != 0) throw Error("squeue failed (exit " + std::to_string(status) + "): is slurmctld up?");
  const std::set<long> wanted(jobs.begin(), jobs.end());
  std::stringstream ss(out);
  std::string line;
  while (std::getline(ss, line)) {
    try {
      const long id = std::stol(line);
      if (wanted.count(id)) active.insert(id);
    } catch (const std::exception&) {
    }
  }
  return active;
}

void WaitForJobs(const std::vector<long>& jobs) {
  std::printf("slurm: waiting for job(s)");
  for (long j : jobs) std::printf(" %ld", j);
  std::printf("\n");
  while (!ActiveJobs(jobs).empty()) std::this_thread::sleep_for(std::chrono::seconds(2));
}

// The job ids a submit.json records.
std::vector<long> RecordedJobs(const nlohmann::json& record) {
  std::vector<long> jobs;
  for (const auto& s : record.value("submissions", nlohmann::json::array()))
    for (const char* key : {"array_job", "merge_job", "report_job"})
      if (s.contains(key) && s[key].is_number_integer()) jobs.push_back(s[key].get<long>());
  return jobs;
}

void RefuseIfActive(const nlohmann::json& record, const std::string& what) {
  const std::set<long> active = ActiveJobs(RecordedJobs(record));
  if (active.empty()) return;
  std::string ids;
  for (long j : active) ids += (ids.empty() ? "" : ",") + std::to_string(j);
  throw Error(what + ": job(s) " + ids + " still queued or running; wait for them or scancel " +
              ids + " first");
}

// A bash job script: shebang, comment, #SBATCH lines, body.
std::string JobScript(const std::string& comment, const std::vector<std::string>& directives,
                      const std::string& body) {
  std::string s = "#!/bin/bash\n# " + comment + "\n# Written by `alper slurm`; see docs/cluster.md.\n";
  for (const auto& d : directives) s += "#SBATCH " + d + "\n";
  s += "set -euo pipefail\n" + body;
  return s;
}

void WriteScript(const std::string& path, const std::string& text) {
  WriteFileAtomic(path, text);
  fs::permissions(path, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                            fs::perms::others_read | fs::perms::others_exec);
}

// Sorted indices as Slurm's --array list: runs of consecutive indices as
// ranges ("0-9", "1-2,7,10-12"), then "%M" to run at most M at once.
std::string ArraySpec(const std::vector<int>& indices, int max_parallel) {
  std::string s;
  for (size_t i = 0; i < indices.size();) {
    size_t j = i;
    while (j + 1 < indices.size() && indices[j + 1] == indices[j] + 1) ++j;
    s += (s.empty() ? "" : ",") + std::to_string(indices[i]);
    if (j > i) s += "-" + std::to_string(indices[j]);
    i = j + 1;
  }
  if (max_parallel > 0) s += "%" + std::to_string(max_parallel);
  return s;
}

// ---------------------------------------------------------------- campaign

struct CampaignPaths {
  std::string out, slurm, config, array_script, merge_script, report_script, record, logs;
  std::string Shard(int k) const { return out + "/shards/" + std::to_string(k); }
  explicit CampaignPaths(const std::string& o) : out(Absolute(o)) {
    slurm = out + "/slurm";
    config = slurm + "/config.json";
    array_script = slurm + "/campaign-array.sh";
    merge_script = slurm + "/merge.sh";
    report_script = slurm + "/report.sh";
    record = slurm + "/submit.json";
    logs = slurm + "/logs";
  }
};

size_t RunsInShard(size_t total, int k, int n) {
  return static_cast<size_t>(k) < total ? (total - k + n - 1) / n : 0;
}

struct ShardState {
  int index = 0;
  size_t expected = 0, done = 0;
  bool complete() const { return done == expected; }
};

struct CampaignState {
  std::vector<ShardState> shards;
  size_t total = 0;
  bool merged = false;  // OUT/runs.csv holds every run and OUT/summary.json exists
  std::vector<int> Incomplete() const {
    std::vector<int> v;
    for (const auto& s : shards)
      if (!s.complete()) v.push_back(s.index);
    return v;
  }
};

// Finished runs of a shard folder: rows of its runs.csv if it holds this
// shard of this campaign (a cut last line does not count).
size_t FinishedRuns(const std::string& dir, const nlohmann::json& shard_config) {
  const fs::path runs = fs::path(dir) / "runs.csv", config = fs::path(dir) / "config.json";
  if (!fs::is_regular_file(runs) || !fs::is_regular_file(config)) return 0;
  if (LoadJsonFile(config.string()) != shard_config) return 0;
  return campaign::ReadRuns(runs.string()).size();
}

CampaignState ReadCampaignState(const CampaignPaths& p, const nlohmann::json& record) {
  const nlohmann::json config_json = LoadJsonFile(p.config);
  const auto config = campaign::CampaignConfig::FromJson(config_json, p.config);
  const int n = record.at("tasks").get<int>();
  CampaignState st;
  st.total = config.TotalRuns();
  for (int k = 0; k < n; ++k) {
    nlohmann::json shard_config = config_json;
    shard_config["shard"] = {{"index", k}, {"count", n}};
    ShardState s;
    s.index = k;
    s.expected = RunsInShard(st.total, k, n);
    s.done = FinishedRuns(p.Shard(k), shard_config);
    st.shards.push_back(s);
  }
  nlohmann::json merged_config = config_json;
  merged_config["shard"] = {{"index", 0}, {"count", 1}};
  st.merged = fs::is_regular_file(p.out + "/summary.json") &&
              FinishedRuns(p.out, merged_config) == st.total;
  return st;
}

void PrintCampaignState(const CampaignPaths& p, const CampaignState& st) {
  size_t done = 0;
  for (const auto& s : st.shards) {
    done += s.done;
    std::printf("  shard %d: %zu/%zu runs%s\n", s.index, s.done, s.expected,
                s.complete() ? " complete" : "");
  }
  std::printf("campaign %s: %zu/%zu runs in %zu shard(s), %zu incomplete; merged result %s\n",
              p.out.c_str(), done, st.total, st.shards.size(), st.Incomplete().size(),
              st.merged ? "complete" : "not written");
}

// Submits the array tasks `indices` (none: only the merge job) and the merge
// job after them; appends the submission to the record.
// With `after_job`, the array waits for that job (a study's renders). With
// record.report, a report job follows the merge.
void SubmitCampaign(const CampaignPaths& p, nlohmann::json& record, const std::vector<int>& indices,
                    int max_parallel, const std::vector<std::string>& extra_args, long after_job = 0) {
  std::vector<std::string> args = record.at("sbatch_args").get<std::vector<std::string>>();
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  nlohmann::json sub = {{"time", Now()}, {"indices", indices}, {"sbatch_args", args}};
  std::vector<std::string> merge_args = args;
  if (!indices.empty()) {
    std::vector<std::string> array_args = args;
    array_args.push_back("--array=" + ArraySpec(indices, max_parallel));
    if (after_job > 0) {
      array_args.push_back("--dependency=afterok:" + std::to_string(after_job));
      array_args.push_back("--kill-on-invalid-dep=yes");
      sub["after_job"] = after_job;
    }
    const long array_job = Sbatch(array_args, p.array_script);
    sub["array_job"] = array_job;
    record["submissions"].push_back(sub);  // recorded at once: the merge submission may fail
    SaveJsonFileAtomic(p.record, record);
    merge_args.push_back("--dependency=afterok:" + std::to_string(array_job));
    // A failed task can never satisfy the dependency: let Slurm drop the merge
    // job then, rather than leave it pending for ever.
    merge_args.push_back("--kill-on-invalid-dep=yes");
    std::printf("slurm: array job %ld: shard task(s) %s of %d\n", array_job,
                ArraySpec(indices, max_parallel).c_str(), record.at("tasks").get<int>());
  }
  const long merge_job = Sbatch(merge_args, p.merge_script);
  sub["merge_job"] = merge_job;
  std::printf("slurm: merge job %ld -> %s\n", merge_job, p.out.c_str());
  if (indices.empty()) record["submissions"].push_back(sub);
  else record["submissions"].back() = sub;
  SaveJsonFileAtomic(p.record, record);
  if (!record.value("report", false)) return;
  std::vector<std::string> report_args = args;
  report_args.push_back("--dependency=afterok:" + std::to_string(merge_job));
  report_args.push_back("--kill-on-invalid-dep=yes");
  const long report_job = Sbatch(report_args, p.report_script);
  record["submissions"].back()["report_job"] = report_job;
  SaveJsonFileAtomic(p.record, record);
  std::printf("slurm: report job %ld -> %s/summary.md\n", report_job, p.out.c_str());
}

// After --wait: the state, and an error naming what to do if it is not done.
void FinishWait(const CampaignPaths& p, const nlohmann::json& record) {
  nlohmann::json last = nlohmann::json::object();
  last["submissions"] = nlohmann::json::array({record["submissions"].back()});
  WaitForJobs(RecordedJobs(last));
  const CampaignState st = ReadCampaignState(p, record);
  PrintCampaignState(p, st);
  if (!st.merged)
    throw Error("the campaign's jobs ended without a complete result (logs: " + p.logs +
                "); `alper slurm resubmit " + p.out + "` reruns only the unfinished shards");
  if (record.value("report", false) && !fs::is_regular_file(p.out + "/summary.md"))
    throw Error("the report job wrote no " + p.out + "/summary.md (logs: " + p.logs + "); `alper report " +
                p.out + "` retries it");
}

struct SlurmCampaignArgs {
  std::string config, out;
  int tasks = 0, max_parallel = 0;
  bool wait = false, dry_run = false;
};

void CheckCampaignArgs(const SlurmCampaignArgs& a, const std::vector<std::string>& sbatch_args,
                       const std::string& what) {
  if (a.out.empty()) throw Error(what + ": --out is required");
  if (a.tasks < 1) throw Error(what + ": --tasks " + std::to_string(a.tasks) + ": expected an integer >= 1");
  if (a.max_parallel < 0) throw Error(what + ": --max-parallel: expected an integer >= 0");
  CheckSbatchArgs(sbatch_args);
  if (!a.dry_run) RequireSlurm();
}

// Writes the scripts of a validated campaign and submits them (after
// `after_job` when > 0; with a report job after the merge when `report`).
void SubmitNewCampaign(const campaign::CampaignConfig& config, const SlurmCampaignArgs& a,
                       const std::vector<std::string>& sbatch_args, long after_job, bool report) {
  for (const auto& m : config.methods) loc::FindMethod(m.method);
  if (static_cast<size_t>(a.tasks) > config.TotalRuns())
    throw Error("slurm campaign: --tasks " + std::to_string(a.tasks) + " exceeds the campaign's " +
                std::to_string(config.TotalRuns()) + " runs (a task would have nothing to do)");
  const CampaignPaths p(a.out);
  if (fs::exists(p.record))
    throw Error(p.record + ": this campaign was submitted already; `alper slurm status " + p.out +
                "` shows it, `alper slurm resubmit " + p.out + "` reruns what is unfinished");
  fs::create_directories(p.logs);
  fs::create_directories(p.out + "/shards");
  SaveJsonFileAtomic(p.config, config.ToJson());

  const std::string cwd = fs::current_path().string();  // datasets_root is relative to it
  const std::string alper = SelfExe();
  const std::string n = std::to_string(a.tasks);
  WriteScript(p.array_script,
              JobScript("ALPER campaign: array task K runs shard K/" + n + " (resumes its runs.csv).",
                        {"--job-name=alper-campaign", "--output=" + p.logs + "/shard-%a.%A.log",
                         "--chdir=" + cwd},
                        "K=${SLURM_ARRAY_TASK_ID:?not run as a Slurm array task}\n"
                        "exec " + Quote(alper) + " campaign --config " + Quote(p.config) +
                            " --out " + Quote(p.out + "/shards/") + "\"$K\" --shard \"$K/" + n +
                            "\" --resume --threads \"${SLURM_CPUS_PER_TASK:-1}\"\n"));
  std::vector<std::string> shard_dirs;
  for (int k = 0; k < a.tasks; ++k) shard_dirs.push_back(p.Shard(k));
  WriteScript(p.merge_script,
              JobScript("ALPER campaign: merge the " + n + " shards into the result.",
                        {"--job-name=alper-merge", "--output=" + p.logs + "/merge.%j.log",
                         "--chdir=" + cwd},
                        "exec " + Quote(alper) + " campaign merge --out " + Quote(p.out) + " " +
                            JoinQuoted(shard_dirs) + "\n"));
  if (report)
    WriteScript(p.report_script,
                JobScript("ALPER study: the report of the merged campaign.",
                          {"--job-name=alper-report", "--output=" + p.logs + "/report.%j.log", "--chdir=" + cwd},
                          "exec " + Quote(alper) + " report " + Quote(p.out) + "\n"));
  nlohmann::json record = {{"kind", "campaign"},   {"config", p.config}, {"tasks", a.tasks},
                           {"runs", config.TotalRuns()}, {"cwd", cwd},   {"sbatch_args", sbatch_args},
                           {"report", report},     {"submissions", nlohmann::json::array()}};
  std::vector<int> all;
  for (int k = 0; k < a.tasks; ++k) all.push_back(k);
  if (a.dry_run) {  // no record: a real submission may follow
    std::printf("slurm campaign: dry run; %zu runs in %d tasks; scripts in %s:\n"
                "  sbatch --array=%s %s%s\n  sbatch --dependency=afterok:<array job> %s%s\n",
                config.TotalRuns(), a.tasks, p.slurm.c_str(), ArraySpec(all, a.max_parallel).c_str(),
                (JoinQuoted(sbatch_args) + (sbatch_args.empty() ? "" : " ")).c_str(),
                p.array_script.c_str(),
                (JoinQuoted(sbatch_args) + (sbatch_args.empty() ? "" : " ")).c_str(),
                p.merge_script.c_str());
    return;
  }
  SaveJsonFileAtomic(p.record, record);
  std::printf("slurm campaign: %zu runs in %d tasks\n", config.TotalRuns(), a.tasks);
  record["max_parallel"] = a.max_parallel;
  SubmitCampaign(p, record, all, a.max_parallel, {}, after_job);
  if (a.wait) FinishWait(p, record);
}

void SlurmCampaign(const SlurmCampaignArgs& a, const std::vector<std::string>& sbatch_args) {
  if (a.config.empty()) throw Error("slurm campaign: --config is required");
  CheckCampaignArgs(a, sbatch_args, "slurm campaign");
  if (!fs::is_regular_file(a.config)) throw Error("slurm campaign: --config " + a.config + ": no such file");
  // Validate the whole campaign before anything is written or submitted.
  const auto config = campaign::CampaignConfig::FromJson(LoadJsonFile(a.config), a.config);
  for (size_t i = 0; i < config.datasets.size(); ++i) Dataset::Open(config.DatasetPath(i));
  SubmitNewCampaign(config, a, sbatch_args, 0, false);
}

nlohmann::json LoadCampaignRecord(const CampaignPaths& p) {
  if (!fs::is_regular_file(p.record))
    throw Error(p.out + ": not a campaign submitted with `alper slurm campaign` (no " + p.record + ")");
  nlohmann::json record = LoadJsonFile(p.record);
  if (record.value("kind", "") != "campaign") throw Error(p.record + ": not a campaign submission");
  return record;
}

void SlurmStatus(const std::string& out) {
  const CampaignPaths p(out);
  const nlohmann::json record = LoadCampaignRecord(p);
  PrintCampaignState(p, ReadCampaignState(p, record));
  if (OnPath("squeue")) {
    const std::set<long> active = ActiveJobs(RecordedJobs(record));
    for (long j : active) std::printf("  job %ld queued or running\n", j);
  }
}

void SlurmResubmit(const std::string& out, bool wait, const std::vector<std::string>& sbatch_args) {
  CheckSbatchArgs(sbatch_args);
  RequireSlurm();
  const CampaignPaths p(out);
  nlohmann::json record = LoadCampaignRecord(p);
  RefuseIfActive(record, "slurm resubmit");
  const CampaignState st = ReadCampaignState(p, record);
  PrintCampaignState(p, st);
  const std::vector<int> todo = st.Incomplete();
  if (todo.empty() && st.merged) {
    std::printf("slurm resubmit: nothing to do, the campaign is complete\n");
    return;
  }
  // A stale merged result must not survive a rerun of its shards.
  for (const char* f : {"runs.csv", "summary.json", "config.json"}) fs::remove(p.out + "/" + f);
  SubmitCampaign(p, record, todo, record.value("max_parallel", 0), sbatch_args);
  if (wait) FinishWait(p, record);
}

// ---------------------------------------------------------------- datasets

struct SlurmDatasetsArgs {
  std::string set = "default", root;
  int max_parallel = 0;
  bool wait = false, dry_run = false;
};

// Returns the array job's id, or 0 when nothing was submitted.
long SlurmDatasets(const SlurmDatasetsArgs& a, const std::vector<std::string>& sbatch_args) {
  if (a.max_parallel < 0) throw Error("slurm datasets: --max-parallel: expected an integer >= 0");
  CheckSbatchArgs(sbatch_args);
  if (!a.dry_run) RequireSlurm();
  const std::string root = DatasetsRoot(a.root);
  const std::string work = root + "/.slurm/" + a.set;
  const std::string record_path = work + "/submit.json";
  nlohmann::json record = {{"kind", "datasets"}, {"set", a.set}, {"root", root},
                           {"submissions", nlohmann::json::array()}};
  if (fs::is_regular_file(record_path)) {
    record = LoadJsonFile(record_path);
    if (!a.dry_run) RefuseIfActive(record, "slurm datasets --set " + a.set);
  }
  const nlohmann::json plan = PlanSet(a.set, root);
  std::vector<nlohmann::json> todo;
  for (const auto& d : plan.at("datasets")) {
    if (d.at("complete").get<bool>()) std::printf("%s: complete, skipped\n", d.at("name").get<std::string>().c_str());
    else todo.push_back(d);
  }
  std::printf("set %s: %zu dataset(s), %zu to generate into %s\n", a.set.c_str(), plan.at("datasets").size(),
              todo.size(), root.c_str());
  if (todo.empty()) {
    std::printf("slurm datasets: nothing to submit\n");
    return 0;
  }
  fs::create_directories(work + "/logs");
  const std::string alper = SelfExe();
  std::string cases = "case \"$K\" in\n";
  for (size_t i = 0; i < todo.size(); ++i)
    cases += "  " + std::to_string(i) + ") exec " + Quote(alper) + " generate --scene " +
             Quote(todo[i].at("scene").get<std::string>()) + " --out " +
             Quote(todo[i].at("out").get<std::string>()) + " ;;\n";
  cases += "  *) echo \"array index $K: no dataset\" >&2; exit 2 ;;\nesac\n";
  const std::string script = work + "/datasets-array.sh";
  WriteScript(script,
              JobScript("ALPER datasets: array task K renders the K-th unfinished dataset of set " + a.set + ".",
                        {"--job-name=alper-datasets-" + a.set, "--output=" + work + "/logs/%a.%A.log",
                         "--chdir=" + root},
                        "K=${SLURM_ARRAY_TASK_ID:?not run as a Slurm array task}\n"
                        "export ALPER_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"  # Blender's render threads\n" +
                            cases));
  std::vector<int> indices;
  for (size_t i = 0; i < todo.size(); ++i) indices.push_back(static_cast<int>(i));
  const std::string spec = ArraySpec(indices, a.max_parallel);
  if (a.dry_run) {
    std::printf("slurm datasets: dry run; script %s:\n  sbatch --array=%s %s%s\n", script.c_str(),
                spec.c_str(), (JoinQuoted(sbatch_args) + (sbatch_args.empty() ? "" : " ")).c_str(),
                script.c_str());
    return 0;
  }
  std::vector<std::string> args = sbatch_args;
  args.push_back("--array=" + spec);
  const long job = Sbatch(args, script);
  nlohmann::json names = nlohmann::json::array();
  for (const auto& d : todo) names.push_back(d.at("name"));
  record["submissions"].push_back({{"time", Now()}, {"array_job", job}, {"datasets", names},
                                   {"sbatch_args", sbatch_args}});
  SaveJsonFileAtomic(record_path, record);
  std::printf("slurm: array job %ld: %zu dataset(s) (logs: %s/logs)\n", job, todo.size(), work.c_str());
  if (!a.wait) return job;
  WaitForJobs({job});
  size_t left = 0;
  const nlohmann::json after = PlanSet(a.set, root);  // named: a range-for over a temporary's member dangles
  for (const auto& d : after.at("datasets"))
    if (!d.at("complete").get<bool>()) {
      ++left;
      std::printf("  %s: not complete\n", d.at("name").get<std::string>().c_str());
    }
  if (left)
    throw Error(std::to_string(left) + " dataset(s) of set " + a.set + " not complete after the jobs ended "
                "(logs: " + work + "/logs); the same command resubmits only those");
  std::printf("set %s: all %zu datasets complete\n", a.set.c_str(), plan.at("datasets").size());
  return job;
}

// ---------------------------------------------------------------- study

struct SlurmStudyArgs {
  std::string study, root;
  SlurmCampaignArgs campaign;
};

// The study as jobs: an array rendering the set's unfinished datasets, the
// campaign's shard array after it, the merge, then the report.
void SlurmStudy(const SlurmStudyArgs& a, const std::vector<std::string>& sbatch_args) {
  CheckCampaignArgs(a.campaign, sbatch_args, "slurm study");
  const PlannedStudy planned = PlanStudy(a.study, a.root);
  const auto& [study, root, plan, config] = planned;
  const CampaignPaths p(a.campaign.out);
  if (fs::exists(p.record))
    throw Error(p.record + ": this study was submitted already; `alper slurm status " + p.out +
                "` shows it, `alper slurm resubmit " + p.out + "` reruns what is unfinished");
  campaign::ClaimStudyFolder(p.out, study, a.study);
  SlurmDatasetsArgs da;
  da.set = study.scene_set;
  da.root = root;
  da.max_parallel = a.campaign.max_parallel;
  da.dry_run = a.campaign.dry_run;
  const long render_job = SlurmDatasets(da, sbatch_args);
  SubmitNewCampaign(config, a.campaign, sbatch_args, render_job, true);
}


}  // namespace

void AddSlurmCommands(CLI::App& app) {
  auto* slurm = app.add_subcommand("slurm", "Run campaigns and dataset sets as Slurm job arrays "
                                            "(docs/cluster.md)");
  slurm->require_subcommand(1);
  const std::string extras = " Options alper does not know are passed to sbatch (e.g. "
                             "--partition=P --time=1:00:00 --cpus-per-task=4).";

  auto ca = std::make_shared<SlurmCampaignArgs>();
  auto* campaign = slurm->add_subcommand(
      "campaign", "Submit a campaign as an array of N shard tasks plus a merge job after them." + extras);
  campaign->add_option("--config", ca->config, "campaign config JSON (docs/campaigns.md)");
  campaign->add_option("--out", ca->out, "output folder: merged result, shards/K, slurm/ (scripts, logs)");
  campaign->add_option("--tasks", ca->tasks, "array tasks N: task K runs `alper campaign --shard K/N`");
  campaign->add_option("--max-parallel", ca->max_parallel, "at most this many tasks at once (0: no limit)");
  campaign->add_flag("--wait", ca->wait, "wait for the jobs; fail unless the merged result is complete");
  campaign->add_flag("--dry-run", ca->dry_run, "write the scripts and print the sbatch calls, submit nothing");
  campaign->allow_extras();
  campaign->callback([ca, campaign] { SlurmCampaign(*ca, campaign->remaining()); });

  auto da = std::make_shared<SlurmDatasetsArgs>();
  auto* datasets = slurm->add_subcommand(
      "datasets", "Submit one array task per unfinished dataset of a set; complete ones are "
                  "skipped, so running it again resubmits only what failed." + extras);
  datasets->add_option("--set", da->set, "set name (scenes/sets/NAME.json)");
  datasets->add_option("--root", da->root, "datasets folder (default: datasets/ of the source tree)");
  datasets->add_option("--max-parallel", da->max_parallel, "at most this many tasks at once (0: no limit)");
  datasets->add_flag("--wait", da->wait, "wait for the jobs; fail unless every dataset is complete");
  datasets->add_flag("--dry-run", da->dry_run, "write the script and print the sbatch call, submit nothing");
  datasets->allow_extras();
  datasets->callback([da, datasets] { SlurmDatasets(*da, datasets->remaining()); });

  auto sa = std::make_shared<SlurmStudyArgs>();
  auto* study = slurm->add_subcommand(
      "study", "Submit a study: the set's unfinished datasets as an array, the campaign's shard "
               "array after it, the merge, then the report (docs/campaigns.md)." + extras);
  study->add_option("STUDY", sa->study, "study JSON: scene_set and campaign")->required();
  study->add_option("--out", sa->campaign.out, "study folder: merged result, report, shards/K, slurm/");
  study->add_option("--root", sa->root, "datasets folder (default: datasets/ of the source tree)");
  study->add_option("--tasks", sa->campaign.tasks, "campaign array tasks N");
  study->add_option("--max-parallel", sa->campaign.max_parallel, "at most this many tasks at once (0: no limit)");
  study->add_flag("--wait", sa->campaign.wait, "wait for the jobs; fail unless the report is written");
  study->add_flag("--dry-run", sa->campaign.dry_run, "write the scripts and print the sbatch calls, submit nothing");
  study->allow_extras();
  study->callback([sa, study] { SlurmStudy(*sa, study->remaining()); });

  auto status_dir = std::make_shared<std::string>();
  auto* status = slurm->add_subcommand("status", "Runs done per shard of a submitted campaign, its jobs");
  status->add_option("OUT", *status_dir, "the campaign's --out folder")->required();
  status->callback([status_dir] { SlurmStatus(*status_dir); });

  auto rs_dir = std::make_shared<std::string>();
  auto rs_wait = std::make_shared<bool>(false);
  auto* resubmit = slurm->add_subcommand(
      "resubmit", "Resubmit only the unfinished shards of a campaign (their finished runs are "
                  "kept), then the merge job." + extras);
  resubmit->add_option("OUT", *rs_dir, "the campaign's --out folder")->required();
  resubmit->add_flag("--wait", *rs_wait, "wait for the jobs; fail unless the merged result is complete");
  resubmit->allow_extras();
  resubmit->callback([rs_dir, rs_wait, resubmit] { SlurmResubmit(*rs_dir, *rs_wait, resubmit->remaining()); });
}

}  // namespace alper::apps
