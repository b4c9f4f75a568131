#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "alper/apps/commands.h"
#include "alper/core/error.h"

#ifndef ALPER_SOURCE_DIR
#error "ALPER_SOURCE_DIR must be defined by the build"
#endif

namespace alper::apps {

namespace fs = std::filesystem;

nlohmann::json PlanSet(const std::string& set, const std::string& root) {
  std::string out;
  const int status =
      RunProgram({kPython, SourceDir() + "/generator/cli.py", "datasets", "plan", "--set", set, "--root", root}, &out);
  if (status != 0) throw Error("the generator could not plan set '" + set + "' (above)");
  return nlohmann::json::parse(out);
}

std::string DatasetsRoot(const std::string& root) {
  return fs::absolute(root.empty() ? SourceDir() + "/datasets" : root).lexically_normal().string();
}

PlannedStudy PlanStudy(const std::string& study_path, const std::string& root) {
  PlannedStudy p;
  p.study = campaign::StudyConfig::Load(study_path);
  p.root = DatasetsRoot(root);
  p.plan = PlanSet(p.study.scene_set, p.root);
  std::vector<std::string> names;
  for (const auto& d : p.plan.at("datasets")) names.push_back(d.at("name"));
  p.config = p.study.Campaign(names, p.root, study_path);
  return p;
}

std::string SourceDir() {
  const char* env = std::getenv("ALPER_SOURCE_DIR");
  if (env && *env) return env;
  // An installed alper (<prefix>/bin/alper) runs the Python installed beside
  // it in <prefix>/share/alper, whatever became of the tree it was built in.
  static const std::string installed = [] {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec) return std::string();
    const fs::path share = exe.parent_path().parent_path() / "share" / "alper";
    return fs::is_regular_file(share / "generator" / "cli.py", ec) ? share.string() : std::string();
  }();
  return installed.empty() ? ALPER_SOURCE_DIR : installed;
}

int RunProgram(const std::vector<std::string>& args, std::string* output) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  int pipe_fd[2] = {-1, -1};
  if (output && ::pipe(pipe_fd) != 0) throw Error(std::string("pipe failed: ") + std::strerror(errno));
  std::fflush(nullptr);  // our output first, then the child's
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) throw Error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    // The child dies with alper, however alper ends (kill -9 included): a
    // generator left running would write into a folder nobody watches.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) std::_Exit(143);
    if (output) {
      ::dup2(pipe_fd[1], STDOUT_FILENO);
      ::close(pipe_fd[0]);
      ::close(pipe_fd[1]);
    }
    ::execvp(argv[0], argv.data());
    std::fprintf(stderr, "alper: error: cannot run %s: %s\n", argv[0], std::strerror(errno));
    std::_Exit(127);
  }
  if (output) {
    ::close(pipe_fd[1]);
    output->clear();
    char buf[4096];
    for (;;) {
      const ssize_t n = ::read(pipe_fd[0], buf, sizeof buf);
      if (n > 0) output->append(buf, static_cast<size_t>(n));
      else if (n == 0 || errno != EINTR) break;
    }
    ::close(pipe_fd[0]);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw Error(std::string("waitpid failed: ") + std::strerror(errno));
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

CLI::App* BenchSubcommand(CLI::App& app, const std::string& name, const std::string& description) {
  CLI::App* bench = app.get_subcommand("bench");
  return bench->add_subcommand(name, description);
}

}  // namespace alper::apps
